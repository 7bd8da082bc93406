"""The controller as a managed node a rover operator can trust (issue 23), in real rclpy
processes: an unconfigured / inactive node drives nothing, ``activate`` arms it with a soft
start, a tilt past the limit latches the safe command until re-armed, no effort beyond the
limits is ever published, and a rover falling in the realtime sim is stopped.

The drivers are a process of the test's own (not the sim node): joint states at 50 Hz
and IMU at 100 Hz, each stamped with its own clock, the same readings every time but for
the IMU orientation, which follows a schedule. With constant readings the k-th computed
command of an episode is the k-th step of the policy from its initial state, which the
test computes with the controller's own core; the safe command is computed with the
controller's own :class:`~lowg_snn_controller.safety.SafetyGuard` from the driver's joint
velocities.
"""
import itertools
import math
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from ros_helpers import Probe, wait_until

from lowg_evolution.graph_supervisor import controller_command, Graph, sim_command
from lowg_rover_sim.spec import ACTUATED_JOINTS, rover_spec
from lowg_snn_controller import make_policy, save_genome
from lowg_snn_controller.input_monitor import imu_reading, joint_reading, observation
from lowg_snn_controller.rover_controller import RoverController
from lowg_snn_controller.safety import SafetyConfig, SafetyGuard

pytestmark = pytest.mark.ros

POSITION = [0.01 * i - 0.05 for i in range(13)]
VELOCITY = [0.9 - 0.15 * i for i in range(13)]
LEVEL = (0.0, 0.0, 0.0, 1.0)
GYRO, ACCEL = [0.01, -0.02, 0.03], [0.1, 0.2, 1.62]
CONTROL_HZ = 50.0
AGE_S = 0.5  # the controller's input age limits: generous, the machine is shared
SPEC = rover_spec()

# publishes the readings until DURATION s; the IMU orientation is SCHEDULE's last entry
# (start s, quaternion) that has begun; prints 'phase <i> <monotonic s>' at each change
DRIVER = textwrap.dedent("""
    import ast, sys, time
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState

    NAMES, POSITION, VELOCITY, GYRO, ACCEL, SCHEDULE, DURATION, SUBSCRIBERS = \
        ast.literal_eval(sys.argv[1])
    rclpy.init()
    node = Node('fake_rover_drivers')
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    joints_pub = node.create_publisher(JointState, 'joint_states', reliable)
    imu_pub = node.create_publisher(Imu, 'imu', qos_profile_sensor_data)
    deadline = time.monotonic() + 60.0
    while (joints_pub.get_subscription_count() < SUBSCRIBERS[0]
           or imu_pub.get_subscription_count() < SUBSCRIBERS[1]) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    print('driver publishing', time.monotonic(), flush=True)
    start = time.monotonic()
    joint_count, imu_count, phase = 0, 0, -1
    while True:
        due_joints, due_imu = start + 0.02 * joint_count, start + 0.003 + 0.01 * imu_count
        due = min(due_joints, due_imu)
        if due - start > DURATION:
            break
        time.sleep(max(0.0, due - time.monotonic()))
        stamp = node.get_clock().now().to_msg()
        if due_joints <= due_imu:
            joint_count += 1
            msg = JointState(name=list(NAMES), position=list(POSITION), velocity=list(VELOCITY))
            msg.header.stamp = stamp
            joints_pub.publish(msg)
        else:
            imu_count += 1
            now = due - start
            current = max(i for i, (begins, _) in enumerate(SCHEDULE) if begins <= now)
            if current != phase:
                phase = current
                print('phase', phase, time.monotonic(), flush=True)
            msg = Imu()
            msg.header.stamp, msg.header.frame_id = stamp, 'base_link'
            (msg.orientation.x, msg.orientation.y, msg.orientation.z,
             msg.orientation.w) = SCHEDULE[phase][1]
            (msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z) = GYRO
            (msg.linear_acceleration.x, msg.linear_acceleration.y,
             msg.linear_acceleration.z) = ACCEL
            imu_pub.publish(msg)
    print('driver done', time.monotonic(), flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def pitched(angle):
    return (0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2))


def write_genome(path, arch='rnn', seed=0, genome=None):
    policy = make_policy(arch, 35, 13)
    if genome is None:
        genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    return save_genome(path, genome, policy.description(), 'moon', 0.0)


def policy_efforts(path, steps, orientation=LEVEL):
    """The first ``steps`` efforts of an episode of genome ``path`` on the driver's
    readings, (steps, 13)."""
    core = RoverController.from_file(str(path))
    core.start_episode()
    obs = observation(joint_reading(ACTUATED_JOINTS, POSITION, VELOCITY),
                      imu_reading(orientation, GYRO, ACCEL))
    return np.array([core.efforts(obs) for _ in range(steps)])


def safe_command(**settings):
    guard = SafetyGuard(SPEC.effort_limits_nm, SPEC.control_dt_s, SafetyConfig(**settings))
    return guard.safe(np.array(VELOCITY)), guard


class Controller:
    """A controller node process, its log, and a probe that records its commands and
    /diagnostics and calls its lifecycle and re-arm services."""

    def __init__(self, tmp_path, genome, *params):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray

        self.log_path = tmp_path / 'controller.log'
        self._log = open(self.log_path, 'w')
        args = ['-p', f'max_joint_state_age_s:={AGE_S}', '-p', f'max_imu_age_s:={AGE_S}']
        for param in params:
            args += ['-p', param]
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'lowg_snn_controller.controller_node', '--genome',
             str(genome), '--ros-args', *args], stdout=self._log, stderr=subprocess.STDOUT,
            text=True)
        self.probe = Probe('lowg_test_lifecycle_probe')
        self.commands, self.times, self.diagnostics = [], [], []
        self.probe.node.create_subscription(
            Float64MultiArray, '/effort_controller/commands',
            lambda msg: (self.commands.append(np.array(msg.data)),
                         self.times.append(time.monotonic())), 100)
        self.probe.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda msg: self.diagnostics.append((time.monotonic(), msg.status[0])), 10)
        self.driver = None

    def log(self):
        return self.log_path.read_text() if self.log_path.exists() else ''

    def wait_log(self, text, timeout_s=120.0):
        wait_until(lambda: text in self.log() or self.process.poll() is not None, timeout_s,
                   self.probe.spin, f'{text!r} in the controller log')
        assert self.process.poll() is None, self.log()

    def start_driver(self, schedule=((0.0, LEVEL),), duration_s=10.0, subscribers=(1, 1)):
        """The fake drivers, publishing once ``subscribers`` (joint states, IMU) have matched:
        a test whose probe listens to a topic too counts it, or the drivers may start
        before the controller has matched that topic."""
        spec = repr((list(ACTUATED_JOINTS), POSITION, VELOCITY, GYRO, ACCEL,
                     [(t, list(q)) for t, q in schedule], duration_s, list(subscribers)))
        self.driver = subprocess.Popen([sys.executable, '-c', DRIVER, spec],
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                       text=True)

    def driver_output(self):
        """Wait for the driver to end: its phases' start times (monotonic s)."""
        while self.driver.poll() is None:
            self.probe.spin(0.01)
        out = self.driver.stdout.read()
        assert self.driver.returncode == 0, out
        self.driver_done = float(out.split('driver done')[1].split()[0])
        return [float(line.split()[2]) for line in out.splitlines()
                if line.startswith('phase ')]

    def spin_for(self, seconds):
        self.probe.spin_for(seconds)

    def call(self, service_type, name, request, timeout_s=30.0):
        client = self.probe.node.create_client(service_type, f'/lowg_controller/{name}')
        assert client.wait_for_service(timeout_sec=timeout_s), name
        future = client.call_async(request)
        wait_until(future.done, timeout_s, self.probe.spin, f'the {name} answer')
        self.probe.node.destroy_client(client)
        return future.result()

    def transition(self, label):
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        ids = {'configure': Transition.TRANSITION_CONFIGURE,
               'activate': Transition.TRANSITION_ACTIVATE,
               'deactivate': Transition.TRANSITION_DEACTIVATE,
               'cleanup': Transition.TRANSITION_CLEANUP}
        answer = self.call(ChangeState, 'change_state',
                           ChangeState.Request(transition=Transition(id=ids[label])))
        return answer.success

    def state(self):
        from lifecycle_msgs.srv import GetState

        return self.call(GetState, 'get_state', GetState.Request()).current_state.label

    def rearm(self):
        from std_srvs.srv import Trigger

        return self.call(Trigger, 'rearm', Trigger.Request())

    def since(self, start, end=math.inf):
        return [(t, c) for t, c in zip(self.times, self.commands) if start <= t < end]

    def diagnostics_between(self, start, end=math.inf):
        return [s for t, s in self.diagnostics if start <= t < end]

    def stop(self):
        try:
            if self.driver is not None and self.driver.poll() is None:
                self.driver.kill()
                self.driver.wait(10)
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                raise
        finally:
            self._log.close()
            self.probe.close()
        return self.process.returncode


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def test_not_armed_until_activated_then_soft_start_then_disarmed(tmp_path):
    genome = write_genome(tmp_path / 'rnn.npz')
    node = Controller(tmp_path, genome)  # no autostart: an operator arms it
    safe, guard = safe_command()
    ramp_steps = round(1.5 / SPEC.control_dt_s)
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu, JointState

    seen = []  # the probe listens too, so the driver publishes before the controller does
    node.probe.node.create_subscription(JointState, '/joint_states',
                                        lambda msg: seen.append(msg), 10)
    node.probe.node.create_subscription(Imu, '/imu', lambda msg: None,
                                        qos_profile_sensor_data)
    try:
        node.wait_log('controller unconfigured')
        assert node.state() == 'unconfigured'
        node.start_driver(duration_s=16.0)
        wait_until(lambda: seen, 60.0, node.probe.spin, 'the driver')
        node.spin_for(2.0)
        assert node.commands == [], 'an unconfigured controller published commands'
        assert node.transition('configure') and node.state() == 'inactive'
        configured = time.monotonic()
        node.spin_for(2.5)
        inactive_diagnostics = node.diagnostics_between(configured + 1.2)
        activated = time.monotonic()  # before the request: nothing before it is armed
        assert node.transition('activate') and node.state() == 'active'
        node.spin_for(3.0)
        assert node.transition('deactivate') and node.state() == 'inactive'
        deactivated = time.monotonic()
        node.spin_for(1.0)
        assert node.transition('cleanup') and node.state() == 'unconfigured'
        cleaned = time.monotonic()
        node.spin_for(1.0)
        node.driver.kill()
    finally:
        code = node.stop()
    text = node.log()
    assert code == 0, text

    # inactive: no driving command, only the safe command (damping on the driver's joint
    # velocities; zeros before its first joint state), at the control rate
    # (the counts at 30% of the rate: at a load average of 9 on this 2-core machine the
    # loop stalled for a second at a time; what is sent is checked on every command)
    inactive = node.since(configured, activated)
    assert len(inactive) > 0.3 * CONTROL_HZ * 2.5
    assert all(np.array_equal(c, safe) or not c.any() for _, c in inactive)
    assert sum(np.array_equal(c, safe) for _, c in inactive) > 0.25 * CONTROL_HZ * 2.5
    assert safe.any() and not safe[-1]  # damping on the legs, nothing on the wheel
    assert inactive_diagnostics and all(
        s.level == s.OK and s.message.startswith('inactive: not armed, sending the safe '
                                                 'command; inputs fresh')
        for s in inactive_diagnostics), [s.message for s in inactive_diagnostics]
    values = values_of(inactive_diagnostics[-1])
    assert values['lifecycle_state'] == 'inactive'
    # the loop's timing figures: the period and the inputs' ages at the step, in ms
    assert 15.0 < float(values['period_p50_ms']) < 25.0, values
    assert float(values['period_p99_ms']) >= float(values['period_p50_ms'])
    assert int(values['missed_deadlines']) >= 0 and float(values['timing_window_s']) == 10.0
    assert 0.0 <= float(values['joint_states_age_p50_ms']) < 1e3 * AGE_S, values
    assert 0.0 <= float(values['imu_age_max_ms']) and float(values['step_compute_max_ms']) > 0

    # active: commands at the control rate, the policy's from its initial state, rising
    # from the safe command over soft_start_s (1.5 s), never faster than the ramp allows
    active = [c for t, c in node.since(activated, deactivated)]
    times = [t for t, _ in node.since(activated, deactivated)]
    rate = (len(times) - 1) / (times[-1] - times[0])
    # (80%: at a load average of 10 on this 2-core machine the loop ran at 44.6 Hz, its
    # missed deadlines counted on /diagnostics; benchmarks/controller_timing.py)
    assert 0.8 * CONTROL_HZ <= rate <= 1.1 * CONTROL_HZ, rate
    first = next(i for i, c in enumerate(active) if not np.array_equal(c, safe) and c.any())
    assert all(np.array_equal(c, safe) or not c.any() for c in active[:first])
    assert times[first] < activated + 1.0, 'the policy did not start within 1 s'
    # until the deactivation's own safe command (it may come before its service answer)
    driven = np.array(list(itertools.takewhile(
        lambda c: not np.array_equal(c, safe) and c.any(), active[first:])))
    assert len(driven) > 1.6 * CONTROL_HZ, \
        f'control stopped after {len(driven)} steps (the machine stalled?): {text[-2000:]}'
    policy = policy_efforts(genome, len(driven))
    for k, command in enumerate(driven, start=1):
        a = min(1.0, k / ramp_steps)
        expected = policy[k - 1] if a == 1.0 else safe + a * (policy[k - 1] - safe)
        np.testing.assert_array_equal(command, np.clip(expected, -SPEC.effort_limits_nm,
                                                       SPEC.effort_limits_nm), f'step {k}')
    first_second = driven[:50]
    assert np.all(np.abs(first_second - safe) <=
                  np.arange(1, 51)[:, None] / ramp_steps * np.abs(policy[:50] - safe) + 1e-12)
    steps = np.abs(np.diff(np.vstack([safe, first_second]), axis=0))
    assert steps.max() <= 2 * SPEC.effort_limits_nm.max() / ramp_steps
    assert len(driven) > 1.6 * CONTROL_HZ and np.array_equal(driven[-1], policy[len(driven) - 1])

    # deactivated: the safe command again (zeros in a moment without a fresh joint
    # state); cleaned up: one last zero command (it may come before cleanup's service
    # answer), then nothing
    after = [c for _, c in node.since(deactivated + 0.1)]
    assert len(after) > 0.3 * CONTROL_HZ * 0.9
    assert all(np.array_equal(c, safe) or not c.any() for c in after) and not after[-1].any()
    assert not node.since(cleaned + 0.3)
    assert 'armed: the policy drives (soft start over 1.5 s)' in text
    assert 'disarmed: sending the safe command' in text


def test_tilt_stop_latches_until_rearmed(tmp_path):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    genome = write_genome(tmp_path / 'rnn.npz', seed=3)
    node = Controller(tmp_path, genome, 'autostart:=true', 'soft_start_s:=0.0')
    safe, _ = safe_command()
    # level for 3 s (a loaded machine can stall the first second of control), then
    # pitched 0.8 rad (past the 0.6 rad default) for 2 s, then level again
    schedule = ((0.0, LEVEL), (3.0, pitched(0.8)), (5.0, LEVEL))
    seen = []  # (probe time, pitched?) of each IMU sample
    node.probe.node.create_subscription(
        Imu, '/imu', lambda msg: seen.append((time.monotonic(), msg.orientation.y > 0.1)),
        qos_profile_sensor_data)

    def held_for(tilted, seconds):
        changes = [t for (t, a), (_, b) in zip(seen, seen[1:]) if a != b] if seen else []
        return seen and seen[-1][1] == tilted and changes and \
            time.monotonic() - changes[-1] > seconds

    refused = accepted = rearmed_at = None
    try:
        node.wait_log('armed: the policy drives')
        node.start_driver(schedule, duration_s=10.0, subscribers=(1, 2))  # the probe's /imu
        while node.driver.poll() is None:
            node.spin_for(0.05)
            if refused is None and held_for(True, 0.5):
                refused = node.rearm()
            if refused is not None and accepted is None and held_for(False, 1.5):
                rearmed_at = time.monotonic()
                accepted = node.rearm()
        phases = node.driver_output()
        node.spin_for(0.3)
    finally:
        code = node.stop()
    text = node.log()
    assert code == 0, text
    published, tilted, level = phases
    assert refused is not None and not refused.success, refused
    assert refused.message.startswith('the rover is still tilted: pitch +0.800'), refused.message
    assert accepted is not None and accepted.success, accepted.message

    # before the tilt: the policy drives, from its first fresh inputs on
    before = list(itertools.dropwhile(lambda c: np.array_equal(c, safe) or not c.any(),
                                      (c for _, c in node.since(published, tilted))))
    assert before and not any(np.array_equal(c, safe) for c in before)
    # from the first tilted sample on: at most the step in flight and one whose timer was
    # ready in the same wake-up, then the safe command on every step until re-armed
    stopped = node.since(tilted, rearmed_at)
    late = next(i for i, (_, c) in enumerate(stopped) if np.array_equal(c, safe))
    assert late <= 2, late
    hold = [c for _, c in stopped[late:]]
    assert len(hold) > 0.3 * CONTROL_HZ * (rearmed_at - tilted - 0.1)  # a loaded machine
    # (zeros: the safe command in a moment without a fresh joint state)
    assert all(np.array_equal(c, safe) or not c.any() for c in hold)
    assert 'tilt stop: tilted: pitch +0.800 rad beyond the limit of 0.6 rad' in text

    # /diagnostics: ERROR with the reason, also once level again, until re-armed
    errors = node.diagnostics_between(tilted + 1.1, rearmed_at)
    assert errors  # (about 1 Hz; fewer when the loaded machine stalls the node)
    assert all(s.level == s.ERROR and 'tilt stop: tilted: pitch +0.800' in s.message
               for s in errors), [s.message for s in errors]
    assert any(t > level + 0.5 for t, s in node.diagnostics if t < rearmed_at and
               s.level == s.ERROR), 'not ERROR once level again'
    assert int(values_of(errors[-1])['tilt_stops']) == 1

    # re-armed: a new episode of the policy from its initial state
    resumed = [c for _, c in node.since(rearmed_at, node.driver_done)]
    driven = list(itertools.takewhile(lambda c: c.any(), itertools.dropwhile(
        lambda c: np.array_equal(c, safe) or not c.any(), resumed)))
    assert len(driven) > 0.3 * CONTROL_HZ * 1.5
    np.testing.assert_array_equal(driven, policy_efforts(genome, len(driven)))
    assert 're-armed: the policy drives again' in text
    healthy = node.diagnostics_between(rearmed_at + 1.2)
    assert healthy and all(s.level != s.ERROR for s in healthy)


def test_no_effort_beyond_the_limits_is_published(tmp_path):
    """An MLP genome whose outputs saturate at +-1 (every effort at its full limit), with
    effort_limit_scale 0.25: every published effort is within a quarter of the limits."""
    policy = make_policy('mlp', 35, 13)
    genome = np.zeros(policy.genome_size)
    genome[policy.layout['out.bias']] = np.tile([50.0, -50.0], 7)[:13]
    path = write_genome(tmp_path / 'loud.npz', 'mlp', genome=genome)
    efforts = policy_efforts(path, 3)
    assert np.array_equal(np.abs(efforts[0]), SPEC.effort_limits_nm), efforts[0]
    node = Controller(tmp_path, path, 'autostart:=true', 'effort_limit_scale:=0.25',
                      'soft_start_s:=0.2')
    try:
        node.wait_log('armed: the policy drives')
        node.start_driver(duration_s=3.0)
        node.driver_output()
        node.spin_for(1.2)
    finally:
        code = node.stop()
    assert code == 0, node.log()
    limit = 0.25 * SPEC.effort_limits_nm
    assert len(node.commands) > 0.3 * CONTROL_HZ * 3
    assert all(np.all(np.abs(c) <= limit) for c in node.commands)
    assert any(np.array_equal(np.abs(c), limit) for c in node.commands)
    values = values_of(node.diagnostics[-1][1])
    assert int(values['clamped_steps']) > 10, values  # counted (fewer on a loaded machine)
    assert values['effort_limit_scale'] == '0.25'


def test_a_fall_in_the_realtime_sim_triggers_the_stop(tmp_path):
    """The realtime sim with a pushed start (reset noise 1.0, seed 0: the body's velocities
    throw it over onto its back within a few seconds, again after each reset) and the
    controller armed at start: the tilt stop latches, /diagnostics says ERROR, and the
    commands are the safe command of the rover's own joint velocities."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    snn = make_policy('snn', 35, 13)
    genome = write_genome(tmp_path / 'still.npz', 'snn', genome=np.zeros(snn.genome_size))
    graph = Graph({'sim': sim_command('moon', 'realtime', seed=0, reset_noise_scale=1.0),
                   'controller': controller_command(genome, input_pairing='realtime')},
                  log_dir=tmp_path / 'logs').start()
    probe = Probe('lowg_test_fall_probe')
    commands, safe_commands, errors = [], set(), []
    _, guard = safe_command()
    probe.node.create_subscription(
        Float64MultiArray, '/effort_controller/commands',
        lambda msg: commands.append((time.monotonic(), np.array(msg.data))), 100)
    probe.node.create_subscription(
        JointState, '/joint_states',
        lambda msg: safe_commands.add(guard.safe(np.array(msg.velocity)).tobytes()), 1000)
    probe.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: errors.extend((time.monotonic(), s) for s in msg.status
                                  if s.level == s.ERROR), 10)
    try:
        assert graph.wait_ready(60.0), graph.describe()
        wait_until(lambda: errors or graph.exited(), 90.0, probe.spin,
                   'a tilt stop on /diagnostics')
        assert not graph.exited(), graph.describe()
        stop_seen = errors[0][0]
        probe.spin_for(2.0)
    finally:
        probe.close()
        codes = graph.stop()
    log = (tmp_path / 'logs' / 'controller.log').read_text()
    assert codes == {'sim': 0, 'controller': 0}, (codes, log)
    assert 'tilt stop: tilted:' in errors[0][1].message, errors[0][1].message
    assert 'tilt stop: tilted:' in log and 'until re-armed' in log
    held = [c for t, c in commands if t > stop_seen + 0.1]
    assert len(held) > 0.3 * CONTROL_HZ * 1.8  # (30%: the machine is shared and loaded)
    # most are the damping of joint velocities the probe saw too (a policy's output would
    # match none). Not always all: in 2 of 6 runs one afternoon 47-56 of 75 matched; that
    # evening all did in each of 6 (3 alone, 3 beside three busy processes; 2026-12-24)
    matched = sum(c.tobytes() in safe_commands and c.any() for c in held)
    zeros = sum(not c.any() for c in held)  # no fresh joint state: the safe command is 0
    assert matched > len(held) / 2, (f'{matched} of {len(held)} held commands damp a joint '
                                     f'state the probe saw, {zeros} are zero, '
                                     f'{len(held) - matched - zeros} damp none it saw')
