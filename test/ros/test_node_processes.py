"""The node processes at their boundaries: signals, bad genome files, a silent controller,
the real-time watchdog and the topics a ROS user sees."""
import array
import fcntl
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_helpers import Probe, snn_policy, start_graph, TASK, wait_until, write_genome

from lowg_evolution.graph_client import GraphClient
from lowg_evolution.graph_evaluator import GraphEvaluator

pytestmark = pytest.mark.ros


def _wait_up(graph, names=('sim', 'controller'), timeout_s=30.0):
    assert graph.wait_ready(timeout_s), graph.describe()
    client = GraphClient(timeout_s=timeout_s, describe=graph.describe)
    try:
        if 'controller' in names:
            client.wait_for_graph(timeout_s, alive=lambda: not graph.exited())
        else:
            assert client._set_sim.wait_for_service(timeout_sec=timeout_s), graph.describe()
    finally:
        client.close()


@pytest.mark.parametrize(('signum', 'mode'), [(signal.SIGINT, 'lockstep'),
                                              (signal.SIGTERM, 'realtime')])
def test_signals_stop_nodes_cleanly(tmp_path, signum, mode):
    genome = write_genome(tmp_path / 'g.npz', snn_policy())
    graph = start_graph(tmp_path, controller_genome=genome, mode=mode)
    try:
        _wait_up(graph)
        time.sleep(0.5)  # running: commands flowing
        for process in graph.processes.values():
            process.send_signal(signum)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and any(
                p.poll() is None for p in graph.processes.values()):
            time.sleep(0.05)
        codes = {name: p.poll() for name, p in graph.processes.items()}
        logs = {name: graph.log_tail(name, 40) for name in codes}
    finally:
        graph.stop()
    assert codes == {'sim': 0, 'controller': 0}, (graph.describe(), logs)  # None: running
    for name in codes:
        log = graph.log_tail(name, 200)
        assert 'Traceback' not in log, log
        assert 'ready' in log, log


def _orphaned(shm: Path, names) -> set:
    """The Fast DDS segments among ``names`` whose owners are all gone: a live participant
    holds an flock on each segment's ``<name>_el``, so one that can be taken is orphaned.
    (Segments of other live participants, another test worker's say, are not.)"""
    orphaned = set()
    for name in names:
        if not name.endswith('_el'):
            continue
        try:
            fd = os.open(shm / name, os.O_RDWR)
        except FileNotFoundError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            pass  # held: its owner lives
        else:
            orphaned.add(name)
        finally:
            os.close(fd)
    return orphaned


def test_a_killed_node_leaves_no_shared_memory_behind(tmp_path):
    """A node that had to be killed (SIGKILL) leaves Fast DDS segments in /dev/shm; the
    supervisor removes them, so later nodes on this machine do not wait on them."""
    shm = Path('/dev/shm')
    if not shm.is_dir():
        pytest.skip('no /dev/shm here')
    before = {p.name for p in shm.glob('fastrtps_*')}
    graph = start_graph(tmp_path)
    assert graph.wait_ready(30.0), graph.describe()  # the node's own segments exist by now
    created = {p.name for p in shm.glob('fastrtps_*')} - before
    assert created, 'the sim made no shared-memory segment'
    assert not _orphaned(shm, created)
    graph.processes['sim'].kill()
    graph.processes['sim'].wait(10)
    assert _orphaned(shm, created), 'the kill left no segment behind'
    assert graph.stop() == {'sim': -signal.SIGKILL}
    assert not _orphaned(shm, created)


def test_controller_bad_genome_file_one_line(tmp_path):
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'PK\x03\x04 truncated')
    for path in (bad, tmp_path / 'missing.npz'):
        result = subprocess.run(
            [sys.executable, '-m', 'lowg_snn_controller.controller_node', '--genome', str(path)],
            capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0], result.stderr
        assert 'Traceback' not in result.stderr


def test_silent_controller_is_a_clear_timeout(tmp_path):
    from sensor_msgs.msg import JointState

    graph = start_graph(tmp_path, autostart=False)
    probe = Probe()
    client = None
    try:
        probe.node.create_subscription(JointState, '/joint_states', lambda msg: None, 10)
        _wait_up(graph, names=('sim',))
        client = GraphClient(timeout_s=1.5, describe=graph.describe)
        assert client._set_sim.wait_for_service(timeout_sec=20)
        start = time.monotonic()
        with pytest.raises(TimeoutError, match='controller sent no commands'):
            client.run_episode(3)
        assert time.monotonic() - start < 10
    finally:
        if client is not None:
            client.close()
        probe.close()
        codes = graph.stop()
    assert codes == {'sim': 0}


def test_graph_evaluator_stalled_controller_times_out(tmp_path):
    policy = snn_policy()
    genome = policy.init_genomes(np.random.default_rng(1), 1)
    # 5 s: a loaded 2-core machine once took over 2 s for an answer (2026-12-24)
    evaluator = GraphEvaluator(TASK, policy, steps=20, timeout_s=5.0)
    try:
        assert evaluator.evaluate(genome, [5]).lengths[0, 0] == 20
        evaluator.graph.processes['controller'].send_signal(signal.SIGSTOP)
        with pytest.raises(TimeoutError, match='within 5 s'):
            evaluator.evaluate(genome, [5])
    finally:
        codes = evaluator.close()
    assert codes == {'sim': 0, 'controller': 0}


def test_two_graphs_one_stalled_controller_times_out_and_both_stop(tmp_path):
    """With graphs side by side, a pair whose controller stalls ends the evaluation with
    the same clear error (raised from its thread), the other pair stops after its
    episode, and every node still shuts down cleanly."""
    policy = snn_policy()
    genomes = policy.init_genomes(np.random.default_rng(1), 4)
    # 5 s: long enough for every answer on a loaded 2-core machine running four nodes
    evaluator = GraphEvaluator(TASK, policy, steps=20, timeout_s=5.0, graphs=2)
    try:
        assert (evaluator.evaluate(genomes, [5]).lengths == 20).all()
        evaluator.graph.processes['controller_1'].send_signal(signal.SIGSTOP)
        stalled = evaluator.clients[1].namespace
        with pytest.raises(TimeoutError, match=rf'{stalled}/lowg_(controller|sim).*within 5 s'):
            evaluator.evaluate(genomes, [5, 6])
    finally:
        codes = evaluator.close()
    assert codes == {'sim': 0, 'controller': 0, 'sim_1': 0, 'controller_1': 0}


def test_realtime_topics_and_watchdog(tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, String

    graph = start_graph(tmp_path, mode='realtime', real_time_factor=4.0,
                        sim_args=['--ros-args', '-p', 'command_timeout_s:=0.3'])
    probe = Probe()
    seen = {'joints': [], 'imu': [], 'clock': [], 'odom': [], 'description': []}
    try:
        node = probe.node
        node.create_subscription(JointState, '/joint_states',
                                 lambda m: seen['joints'].append((time.monotonic(), m)), 10)
        node.create_subscription(Imu, '/imu', lambda m: seen['imu'].append(m), 10)
        node.create_subscription(Clock, '/clock', lambda m: seen['clock'].append(m), 10)
        node.create_subscription(Odometry, '/odom', lambda m: seen['odom'].append(m), 10)
        node.create_subscription(
            String, '/robot_description', lambda m: seen['description'].append(m),
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub = node.create_publisher(Float64MultiArray, '/effort_controller/commands', 10)
        wait_until(lambda: pub.get_subscription_count() > 0 and seen['joints'], 30,
                   probe.spin, 'the sim')
        command = Float64MultiArray()
        command.data = array.array('d', [2.0] * 13)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            pub.publish(command)
            probe.spin_for(0.03)
        last_command = time.monotonic()
        probe.spin_for(1.0)
    finally:
        probe.close()
        codes = graph.stop()
    assert codes == {'sim': 0}
    held = [m for t, m in seen['joints'] if t < last_command]
    assert any(list(m.effort) == [2.0] * 13 for m in held)
    late = [m for t, m in seen['joints'] if t > last_command + 0.5]
    assert late and all(list(m.effort) == [0.0] * 13 for m in late)
    assert 'zero efforts' in graph.log_tail('sim', 100)
    joints = seen['joints'][-1][1]
    assert len(joints.name) == 13 and len(joints.position) == 13
    assert seen['imu'][-1].header.frame_id == 'base_link'
    odom = seen['odom'][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert seen['clock'] and '<robot' in seen['description'][0].data


def test_lockstep_pause_and_step(tmp_path):
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool, Trigger

    genome = write_genome(tmp_path / 'g.npz', snn_policy())
    graph = start_graph(tmp_path, controller_genome=genome, max_steps=100000,
                        reset_noise_scale=0.0)
    probe = Probe()
    clock = []
    try:
        _wait_up(graph)
        node = probe.node
        node.create_subscription(Clock, '/clock', lambda m: clock.append(
            m.clock.sec + m.clock.nanosec * 1e-9), 10)
        pause = node.create_client(SetBool, '/lowg_sim/pause')
        step = node.create_client(Trigger, '/lowg_sim/step')
        assert pause.wait_for_service(timeout_sec=20) and step.wait_for_service(timeout_sec=20)

        def call(client, request):
            future = client.call_async(request)
            probe.executor.spin_until_future_complete(future, timeout_sec=10)
            assert future.done()
            return future.result()

        refused = call(step, Trigger.Request())
        assert not refused.success and 'pause' in refused.message
        reset = node.create_client(Trigger, '/lowg_sim/reset')
        assert reset.wait_for_service(timeout_sec=20)
        assert call(reset, Trigger.Request()).success  # a fresh 1000-step episode
        wait_until(lambda: len(clock) > 5, 20, probe.spin, 'steps')
        assert call(pause, SetBool.Request(data=True)).success
        probe.spin_for(0.3)
        frozen = clock[-1]
        probe.spin_for(0.3)
        assert clock[-1] == frozen
        assert call(step, Trigger.Request()).success
        probe.spin_for(0.3)
        assert abs(clock[-1] - frozen - 0.02) < 1e-9
        assert call(pause, SetBool.Request(data=False)).success
        wait_until(lambda: clock[-1] > frozen + 0.1, 20, probe.spin, 'running again')
    finally:
        probe.close()
        codes = graph.stop()
    assert codes == {'sim': 0, 'controller': 0}


def test_realtime_sim_stamps_its_imu_apart_and_the_realtime_controller_drives_it(tmp_path):
    """lowg-sim --mode realtime stamps /imu 3 ms after /joint_states, as a separate IMU
    driver would, and a controller pairing the latest inputs (the hardware path) drives
    it: the joint states carry its efforts, not the watchdog's zeros."""
    from sensor_msgs.msg import Imu, JointState

    genome = write_genome(tmp_path / 'g.npz', snn_policy())
    graph = start_graph(tmp_path, controller_genome=genome, mode='realtime',
                        input_pairing='realtime')
    probe = Probe()
    joints, imu = [], []
    try:
        _wait_up(graph)
        probe.node.create_subscription(JointState, '/joint_states', joints.append, 50)
        probe.node.create_subscription(Imu, '/imu', imu.append, 50)
        wait_until(lambda: sum(any(m.effort) for m in joints) >= 20, 60, probe.spin,
                   'joint states that carry the efforts of the controller')
    finally:
        probe.close()
        codes = graph.stop()
    assert codes == {'sim': 0, 'controller': 0}, graph.describe()

    def ns(msg):
        return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec

    joint_stamps, imu_stamps = {ns(m) for m in joints}, {ns(m) for m in imu}
    assert not joint_stamps & imu_stamps  # never the encoders' instant
    offsets = {i - j for j in joint_stamps for i in imu_stamps if 0 <= i - j < 20_000_000}
    assert offsets == {3_000_000}
    efforts = [np.asarray(m.effort) for m in joints if any(m.effort)]
    assert all(e.shape == (13,) and np.isfinite(e).all() for e in efforts)
