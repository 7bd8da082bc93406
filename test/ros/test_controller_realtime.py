"""The controller node on a rover's drivers (input_pairing realtime, the default), against
an independent driver process (not the sim node): joint states at 50 Hz, reliable, in the
driver's own joint order; IMU at 100 Hz, best effort, stamped 3 ms off the joint states.

The driver publishes the same readings every time (only the stamps move), so within an
episode the k-th command computed is the k-th step of the policy from its initial state on
that observation: the test computes that sequence with the controller's own core and
compares the commands bit for bit (joint reordering, fresh episode state after stale
input, genome swap). An RNN genome is used: stateful, and with non-zero efforts from the
first step, so a computed command is told apart from the safe (zero) command.
"""
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from ros_helpers import Probe, wait_until

from lowg_rover_sim.spec import ACTUATED_JOINTS
from lowg_snn_controller import make_policy, save_genome
from lowg_snn_controller.input_monitor import imu_reading, joint_reading, observation
from lowg_snn_controller.rover_controller import RoverController

pytestmark = pytest.mark.ros

PERMUTATION = [12, 3, 7, 0, 11, 5, 1, 9, 2, 10, 6, 4, 8]
POSITION = [0.01 * i - 0.05 for i in range(13)]
VELOCITY = [0.3 - 0.1 * i for i in range(13)]
QUAT_XYZW, GYRO, ACCEL = [0.0, 0.1, 0.0, 0.995], [0.01, -0.02, 0.03], [0.1, 0.2, 1.62]
MAX_JOINT_AGE_S, MAX_IMU_AGE_S = 0.25, 0.2
CONTROL_HZ = 50.0

# Driver schedule, seconds after its start: no IMU in [3, 4) (a 1 s gap); at 5.5 one joint
# state lacking rear_right_elbow, then none for 80 ms; at 6.2 one IMU sample with a NaN,
# then none for 80 ms (each within the age limits: the steps are skipped, not stale).
DRIVER = textwrap.dedent("""
    import ast, sys, time
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState

    NAMES, POSITION, VELOCITY, QUAT, GYRO, ACCEL, DURATION = ast.literal_eval(sys.argv[1])
    rclpy.init()
    node = Node('fake_rover_drivers')
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    joints_pub = node.create_publisher(JointState, 'joint_states', reliable)
    imu_pub = node.create_publisher(Imu, 'imu', qos_profile_sensor_data)
    deadline = time.monotonic() + 60.0  # discovery: the controller and the test's probe
    while (joints_pub.get_subscription_count() < 1 or imu_pub.get_subscription_count() < 2) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    print('driver publishing', flush=True)
    start = time.monotonic()
    joint_count, imu_count = 0, 0  # message k of each is due at 0.02 k s / 0.003 + 0.01 k s
    while True:
        due_joints, due_imu = start + 0.02 * joint_count, start + 0.003 + 0.01 * imu_count
        due = min(due_joints, due_imu)
        if due - start > DURATION:
            break
        time.sleep(max(0.0, due - time.monotonic()))
        stamp = node.get_clock().now().to_msg()
        if due_joints <= due_imu:
            k, joint_count = joint_count, joint_count + 1
            if 276 <= k < 280:  # 5.52-5.58 s: nothing after the bad message
                continue
            names, position, velocity = list(NAMES), list(POSITION), list(VELOCITY)
            if k == 275:  # 5.5 s: rear_right_elbow missing
                drop = names.index('rear_right_elbow')
                del names[drop], position[drop], velocity[drop]
            msg = JointState(name=names, position=position, velocity=velocity)
            msg.header.stamp = stamp
            joints_pub.publish(msg)
        else:
            m, imu_count = imu_count, imu_count + 1
            if 300 <= m < 400 or 621 <= m < 628:  # the 1 s gap; nothing after the NaN
                continue
            msg = Imu()
            msg.header.stamp, msg.header.frame_id = stamp, 'base_link'
            msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = QUAT
            gyro = [float('nan'), 0.0, 0.0] if m == 620 else GYRO  # 6.203 s: a NaN
            (msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z) = gyro
            (msg.linear_acceleration.x, msg.linear_acceleration.y,
             msg.linear_acceleration.z) = ACCEL
            imu_pub.publish(msg)
    print('driver done', flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")
DRIVER_S = 8.0


def write_rnn_genome(path, seed):
    policy = make_policy('rnn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    return save_genome(path, genome, policy.description(), 'moon', 0.0)


def expected_efforts(path, steps):
    """The first ``steps`` commands of an episode of genome ``path`` on the driver's
    (constant) readings, as (steps, 13) float64."""
    core = RoverController.from_file(str(path))
    core.start_episode()
    names = [ACTUATED_JOINTS[i] for i in PERMUTATION]
    obs = observation(joint_reading(names, [POSITION[i] for i in PERMUTATION],
                                    [VELOCITY[i] for i in PERMUTATION]),
                      imu_reading(QUAT_XYZW, GYRO, ACCEL))
    return np.array([core.efforts(obs) for _ in range(steps)])


def start_controller(genome, log_path, *ros_args):
    log = open(log_path, 'w')
    process = subprocess.Popen(
        [sys.executable, '-m', 'lowg_snn_controller.controller_node', '--genome', str(genome),
         '--ros-args', *ros_args], stdout=log, stderr=subprocess.STDOUT, text=True)
    return process, log


def log_text(path):
    return path.read_text() if path.exists() else ''


def run_swap(probe, path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = probe.node.create_client(SetParameters, '/lowg_controller/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    request = SetParameters.Request(parameters=[Parameter(
        name='genome_path', value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                 string_value=str(path)))])
    future = client.call_async(request)
    wait_until(future.done, 30.0, probe.spin, 'the genome swap answer')
    return future.result().results[0]


def runs_of_computed(commands, times, start, end):
    """Indices of computed (non-zero) commands received in [start, end)."""
    return [i for i, (t, c) in enumerate(zip(times, commands))
            if start <= t < end and np.any(c != 0.0)]


def test_realtime_control_from_independent_drivers(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64MultiArray

    genome = write_rnn_genome(tmp_path / 'best.npz', seed=0)
    swapped = write_rnn_genome(tmp_path / 'other.npz', seed=1)
    snn = make_policy('snn', 35, 13)
    misfit = save_genome(tmp_path / 'snn.npz', snn.init_genomes(np.random.default_rng(0), 1)[0],
                         snn.description(), 'moon', 0.0)
    log_path = tmp_path / 'controller.log'
    # armed at start, zero efforts as the safe command and no soft start: this test is
    # about pairing the inputs (test_controller_lifecycle.py: arming, damping, the ramp)
    controller, log = start_controller(genome, log_path,
                                       '-p', f'max_joint_state_age_s:={MAX_JOINT_AGE_S}',
                                       '-p', f'max_imu_age_s:={MAX_IMU_AGE_S}',
                                       '-p', 'autostart:=true', '-p', 'soft_start_s:=0.0',
                                       '-p', 'safe_damping_nms_per_rad:=0.0')
    probe = Probe('lowg_test_realtime_probe')
    commands, command_times, imu_times, diagnostics = [], [], [], []
    probe.node.create_subscription(
        Float64MultiArray, '/effort_controller/commands',
        lambda msg: (commands.append(np.array(msg.data)), command_times.append(time.monotonic())),
        10)
    probe.node.create_subscription(Imu, '/imu', lambda msg: imu_times.append(time.monotonic()),
                                   qos_profile_sensor_data)
    probe.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: diagnostics.append((time.monotonic(), msg.status[0])), 10)
    driver = None
    try:
        wait_until(lambda: 'controller ready' in log_text(log_path) or
                   controller.poll() is not None, 120.0, what='the controller to start')
        assert controller.poll() is None, log_text(log_path)
        # before any input: zero efforts at the control rate, not silence
        wait_until(lambda: len(commands) >= 5, 60.0, probe.spin, 'commands before input')
        assert all(not c.any() for c in commands)
        names = [ACTUATED_JOINTS[i] for i in PERMUTATION]
        spec = repr((names, [POSITION[i] for i in PERMUTATION],
                     [VELOCITY[i] for i in PERMUTATION], QUAT_XYZW, GYRO, ACCEL, DRIVER_S))
        driver = subprocess.Popen([sys.executable, '-c', DRIVER, spec], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
        swap_answers = []
        gap_end = None
        while driver.poll() is None:
            probe.spin(0.01)
            if gap_end is None and len(imu_times) > 1 and imu_times[-1] - imu_times[-2] > 0.5:
                gap_end = imu_times[-1]
            if gap_end is not None and not swap_answers and time.monotonic() > gap_end + 0.8:
                swap_answers.append((run_swap(probe, misfit), time.monotonic()))
                swap_sent = time.monotonic()
                swap_answers.append((run_swap(probe, swapped), time.monotonic()))
        probe.spin_for(0.3)
        driver_out = driver.stdout.read()
        assert driver.returncode == 0, driver_out
    finally:
        if driver is not None and driver.poll() is None:
            driver.kill()
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(timeout=30)
        finally:
            log.close()
            probe.close()
    text = log_text(log_path)
    assert controller.returncode == 0, text

    # every command: 13 finite efforts
    assert all(c.shape == (13,) and np.isfinite(c).all() for c in commands)
    # at the control rate (+-10%), the controller's clock setting it, input or not
    first_imu, last_imu = imu_times[0], imu_times[-1]
    window = [t for t in command_times if first_imu + 0.5 <= t < last_imu - 0.5]
    rate = (len(window) - 1) / (window[-1] - window[0])
    assert 0.9 * CONTROL_HZ <= rate <= 1.1 * CONTROL_HZ, rate

    # the 1 s IMU gap (in the probe's receipt times)
    gaps = [(a, b) for a, b in zip(imu_times, imu_times[1:]) if b - a > 0.5]
    assert len(gaps) == 1 and 0.8 < gaps[0][1] - gaps[0][0] < 1.3, gaps
    gap_start, gap_end = gaps[0]
    slack_s = 0.15  # the probe and the controller see the last sample at slightly different times
    zeros_by = gap_start + MAX_IMU_AGE_S + slack_s
    during = [c for t, c in zip(command_times, commands) if zeros_by <= t < gap_end - 0.05]
    assert len(during) > 0.5 * CONTROL_HZ * (gap_end - zeros_by)
    assert all(not c.any() for c in during), 'a command computed from stale IMU data'
    assert 'stale input, sending the safe command: /imu is' in text
    assert 'control resumes with a new episode' in text

    # episode 1 (start .. gap): the policy's steps from its initial state, bit for bit,
    # through the driver's joint order
    expected = expected_efforts(genome, 400)
    before = runs_of_computed(commands, command_times, first_imu, zeros_by)
    assert len(before) > 0.8 * CONTROL_HZ * (gap_start - command_times[before[0]])
    assert np.array_equal([commands[i] for i in before], expected[:len(before)])

    # after the gap: a fresh episode, until the genome swap
    (refused, _), (accepted, swapped_at) = swap_answers
    assert not refused.successful and 'the running rnn controller takes' in refused.reason
    assert accepted.successful, accepted.reason
    after = runs_of_computed(commands, command_times, zeros_by, swap_sent)
    assert command_times[after[0]] < gap_end + 0.3, 'control did not resume'
    assert np.array_equal([commands[i] for i in after], expected[:len(after)])

    # the new genome from the next control step on, from its initial state; the bad
    # joint state and IMU sample skipped (zero efforts) without disturbing its sequence
    new = runs_of_computed(commands, command_times, swap_sent, last_imu + 1.0)
    expected_new = expected_efforts(swapped, 400)
    start = next(k for k, i in enumerate(new) if np.array_equal(commands[i], expected_new[0]))
    assert command_times[new[start]] < swapped_at + 0.2
    assert np.array_equal([commands[i] for i in new[start:]], expected_new[:len(new) - start])
    assert f'new genome in use: {swapped}' in text
    assert 'joint state rejected: joint state lacks rear_right_elbow' in text
    assert 'IMU sample rejected: non-finite IMU angular_velocity' in text
    assert 'step skipped, sending the safe command' in text

    # /diagnostics: about 1 Hz, what happened, the genome in use
    times = [t for t, _ in diagnostics]
    assert len(diagnostics) >= 8 and 0.7 < np.median(np.diff(times)) < 1.3
    last_t, last = max((d for d in diagnostics if d[0] <= last_imu), key=lambda d: d[0])
    assert last_t > last_imu - 1.5
    values = {kv.key: kv.value for kv in last.values}
    assert values['input_pairing'] == 'realtime'
    assert values['genome'] == str(swapped)
    assert (values['rejected_joint_states'], values['rejected_imu_samples'],
            values['stale_periods']) == ('1', '1', '1'), values
    assert int(values['skipped_steps']) >= 4, values  # two 80 ms holds at 20 ms a step
    assert 0.9 * CONTROL_HZ <= float(values['loop_rate_hz']) <= 1.1 * CONTROL_HZ, values
    assert float(values['imu_age_s']) < MAX_IMU_AGE_S
    warned = [s for t, s in diagnostics if gap_start < t < gap_end + 1.5
              and s.level == s.WARN and 'stale' in s.message]
    assert warned, [(t, s.message) for t, s in diagnostics]
    assert last.name == '/lowg_controller: control loop'


@pytest.mark.parametrize(('args', 'message'), [
    (['-p', 'max_imu_age_s:=-1.0'], 'max_imu_age_s out of range'),
    (['-p', 'max_joint_state_age_s:=0.0'], 'max_joint_state_age_s out of range'),
    (['-p', 'max_imu_age_s:=fast'], "expecting type 'DOUBLE'"),
    (['-p', 'input_pairing:=latest'], "input_pairing 'latest': expected one of realtime, exact"),
    (['-p', 'max_tilt_rad:=0.0'], 'max_tilt_rad out of range'),
    (['-p', 'soft_start_s:=-1.0'], 'soft_start_s out of range'),
    (['-p', 'effort_limit_scale:=1.5'], 'effort_limit_scale out of range'),
    (['-p', 'safe_damping_nms_per_rad:=soft'], "expecting type 'DOUBLE'"),
    (['-p', 'autostart:=maybe'], "expecting type 'BOOL'"),
])
def test_bad_parameter_refused_in_one_line(tmp_path, args, message):
    genome = write_rnn_genome(tmp_path / 'best.npz', seed=0)
    done = subprocess.run(
        [sys.executable, '-m', 'lowg_snn_controller.controller_node', '--genome', str(genome),
         '--ros-args', *args], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr
