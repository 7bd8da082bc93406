"""ROS tests: real rclpy, loopback-only DDS and a ROS domain of this test session's own.

The domain (:func:`ros_test_domain`) is set before anything imports rclpy; node subprocesses
inherit it.
"""
import os

import pytest


def ros_test_domain() -> int:
    """``LOWG_TEST_ROS_DOMAIN_ID`` if set, else one of 61-100 picked from the process id; a
    pytest-xdist worker ``gwN`` adds N (its session's workers share the base: the base comes
    from their common parent), so that no two workers share a domain."""
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    index = int(worker[2:]) if worker.startswith('gw') and worker[2:].isdigit() else 0
    if 'LOWG_TEST_ROS_DOMAIN_ID' in os.environ:
        return int(os.environ['LOWG_TEST_ROS_DOMAIN_ID']) + index
    session = os.getppid() if worker else os.getpid()
    return 61 + 4 * (session % 10) + index % 4

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(ros_test_domain())

pytest.importorskip('rclpy', reason='needs real rclpy (the .[ros] extra)')

from lowg_evolution.graph_supervisor import clean_shared_memory  # noqa: E402 - after the environment

clean_shared_memory()  # segments that nodes killed in an earlier run left behind
