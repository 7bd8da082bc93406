"""A node whose ROS teardown hangs still ends soon after SIGINT: with exit 0 and a note, or,
when it hangs holding the GIL, with exit 1 and every thread's stack."""
import os
import signal
import subprocess
import sys
import time

from lowg_evolution.graph_supervisor import clean_shared_memory
from lowg_rover_sim.base.node_runner import TEARDOWN_BACKSTOP_S, TEARDOWN_GRACE_S

HANGING_NODE = """
import sys, time
from rclpy.node import Node
from lowg_rover_sim.base.node_runner import run_node

class Hanging(Node):
    def __init__(self):
        super().__init__('lowg_hanging_teardown')
        self.create_timer(0.05, lambda: print('up', flush=True))

    def destroy_node(self):
        time.sleep(600)  # a teardown that never ends

sys.exit(run_node(Hanging, []))
"""


def test_a_hanging_teardown_ends_within_the_grace_time():
    process = subprocess.Popen([sys.executable, '-c', HANGING_NODE], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        assert process.stdout.readline().strip() == 'up'
        start = time.monotonic()
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=TEARDOWN_GRACE_S + 10)
        elapsed = time.monotonic() - start
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        clean_shared_memory()  # the cut-short teardown left its segments behind
    assert code == 0
    assert TEARDOWN_GRACE_S - 0.5 <= elapsed <= TEARDOWN_GRACE_S + 5
    assert 'teardown did not finish' in process.stderr.read()


GIL_HOLDING_NODE = HANGING_NODE.replace(
    'time.sleep(600)  # a teardown that never ends',
    'import ctypes; ctypes.PyDLL(None).sleep(600)  # never ends, and holds the GIL')


def test_a_teardown_hanging_with_the_gil_held_ends_and_shows_where():
    """The Python watchdog cannot run while a C call holds the GIL; faulthandler's can."""
    process = subprocess.Popen([sys.executable, '-c', GIL_HOLDING_NODE],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dict(os.environ))
    try:
        assert process.stdout.readline().strip() == 'up'
        start = time.monotonic()
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=TEARDOWN_GRACE_S + TEARDOWN_BACKSTOP_S + 10)
        elapsed = time.monotonic() - start
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        clean_shared_memory()
    assert code == 1
    assert elapsed <= TEARDOWN_GRACE_S + TEARDOWN_BACKSTOP_S + 5
    err = process.stderr.read()
    assert 'most recent call first' in err and 'destroy_node' in err
