"""The sim node applies, counts and echoes only efforts within the rover's limits (issue
22 part 4): a 10x-limit and a 1e300 command come back on /joint_states clamped."""
import array
import time

import numpy as np
import pytest
from ros_helpers import Probe, start_graph, wait_until

pytestmark = pytest.mark.ros

LIMITS = np.array([60.0] * 12 + [10.0])
SIGNS = np.array([1.0, -1.0] * 6 + [-1.0])


def test_the_sim_node_echoes_the_clamped_effort(tmp_path):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    graph = start_graph(tmp_path, mode='realtime', real_time_factor=4.0,
                        sim_args=['--ros-args', '-p', 'command_timeout_s:=5.0'])
    probe = Probe()
    seen = []
    try:
        node = probe.node
        node.create_subscription(JointState, '/joint_states',
                                 lambda m: seen.append((time.monotonic(), m)), 50)
        pub = node.create_publisher(Float64MultiArray, '/effort_controller/commands', 10)
        wait_until(lambda: pub.get_subscription_count() > 0 and seen, 30, probe.spin,
                   'the sim')
        phases = []
        for scale in (10.0 * LIMITS, np.full(13, 1e300)):
            command = Float64MultiArray()
            command.data = array.array('d', (scale * SIGNS).tolist())
            start = time.monotonic()
            while time.monotonic() < start + 0.8:
                pub.publish(command)
                probe.spin_for(0.03)
            phases.append((start, time.monotonic()))
    finally:
        probe.close()
        codes = graph.stop()
    assert codes == {'sim': 0}
    efforts = np.array([list(m.effort) for _, m in seen])
    assert np.all(np.abs(efforts) <= LIMITS), 'an effort beyond the limits was echoed'
    clamped = (LIMITS * SIGNS).tolist()
    for start, end in phases:  # each phase's command, once applied, is echoed clamped
        echoed = [list(m.effort) for t, m in seen if start + 0.3 < t <= end]
        assert clamped in echoed, echoed[:3]
        # (zeros: the first state of an episode the sim started after a fall)
        assert all(e in (clamped, [0.0] * 13) for e in echoed), echoed
    log = graph.log_tail('sim', 200)
    assert 'clamped 13 effort(s)' in log, log
    assert 'Traceback' not in log
