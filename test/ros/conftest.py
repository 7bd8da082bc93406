"""ROS tests: real rclpy, loopback-only DDS and a ROS domain of this test session's own.

The domain is ``LOWG_TEST_ROS_DOMAIN_ID`` if set, else one of 61-69 picked from the
process id, set before anything imports rclpy; node subprocesses inherit it.
"""
import os

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = os.environ.get('LOWG_TEST_ROS_DOMAIN_ID',
                                             str(61 + os.getpid() % 9))

pytest.importorskip('rclpy', reason='needs real rclpy (the .[ros] extra)')

from lowg_evolution.graph_supervisor import clean_shared_memory  # noqa: E402 - after the environment

clean_shared_memory()  # segments that nodes killed in an earlier run left behind
