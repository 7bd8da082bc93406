"""Clean stops, always (issue 22, part 6): a node that gets SIGTERM and then SIGINT a few
milliseconds later still tears down and exits 0; a stop while the node is being built is
clean and quiet (no ``Exception ignored in Executor.__del__ ... '_sigint_gc'``).

Real rclpy processes (``run_node`` with a node of the test's own). The stress run over
the project's own nodes is ``benchmarks/signal_stops.py`` (benchmarks/README.md)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from lowg_evolution.graph_supervisor import clean_shared_memory

pytestmark = pytest.mark.ros

# A node under load: a 1 ms timer that computes; 'up' once it spins, 'torn down' at the
# end of its teardown (destroy_node), so the test sees that the teardown ran.
BUSY_NODE = """
import sys, time
from rclpy.node import Node
from lowg_rover_sim.base.node_runner import run_node

class Busy(Node):
    def __init__(self):
        super().__init__('lowg_signal_stops')
        self.ticks = 0
        self.create_timer(0.001, self.tick)

    def tick(self):
        self.ticks += 1
        if self.ticks == 1:
            print('up', flush=True)
        sum(range(3000))

    def destroy_node(self):
        super().destroy_node()
        print('torn down', flush=True)

sys.exit(run_node(Busy, []))
"""

# A node that takes its time to build: 'building' first, then 0.4 s of work in __init__.
SLOW_NODE = BUSY_NODE.replace(
    '        self.create_timer(0.001, self.tick)\n',
    "        self.create_timer(0.001, self.tick)\n"
    "        print('building', flush=True)\n"
    "        end = time.monotonic() + 0.4\n"
    "        while time.monotonic() < end:\n"
    "            pass\n")


def start(script: str, marker: str) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    line = process.stdout.readline().strip()
    if line != marker:
        process.kill()
        raise AssertionError(f'expected {marker!r}, got {line!r}: {process.stderr.read()}')
    return process


def stop(process: subprocess.Popen, signals, gap_s: float) -> tuple[int, str, str]:
    for i, signum in enumerate(signals):
        if i:
            time.sleep(gap_s)
        process.send_signal(signum)
    try:
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, out, err


@pytest.mark.parametrize('gap_ms', [5, 20, 40, 80])
def test_sigterm_then_sigint_ms_later_still_tears_down_and_exits_0(gap_ms):
    """The second signal used to find Python's finalization (or the moment before the
    teardown) without a handler and end the process with -2, after or without its
    teardown. Three tries per gap: the window was hit every time at 20 ms and more."""
    try:
        for _ in range(3):
            process = start(BUSY_NODE, 'up')
            time.sleep(0.2)  # spinning under load
            code, out, err = stop(process, (signal.SIGTERM, signal.SIGINT), gap_ms / 1000)
            assert (code, out.split('\n')[-2:], err) == (0, ['torn down', ''], ''), err
    finally:
        clean_shared_memory()


@pytest.mark.parametrize('signals', [(signal.SIGTERM,), (signal.SIGINT,),
                                     (signal.SIGINT, signal.SIGTERM)],
                         ids=['SIGTERM', 'SIGINT', 'SIGINT+SIGTERM'])
def test_a_stop_while_the_node_is_built_is_clean_and_quiet(signals):
    """A signal while the node is being built: no spin, the teardown, exit 0, and nothing
    on stderr (it printed "Exception ignored in: <function Executor.__del__ ...>
    AttributeError: ... '_sigint_gc'", or a KeyboardInterrupt's traceback)."""
    try:
        for _ in range(2):
            process = start(SLOW_NODE, 'building')
            code, out, err = stop(process, signals, 0.003)
            assert (code, err) == (0, ''), err
            assert out.split('\n')[-2:] == ['torn down', ''] and 'up' not in out, out
    finally:
        clean_shared_memory()


def test_a_signal_before_the_node_runs_at_all_is_a_clean_stop():
    """SIGINT while rclpy is still starting (before its handler is in place): noticed once
    rclpy.init returns; no node is built, exit 0, no traceback."""
    script = ('import os, signal, sys\n'
              'import rclpy\n'
              'from lowg_rover_sim.base import node_runner\n'
              'real_init = rclpy.init\n'
              'def init(*a, **k):\n'
              '    os.kill(os.getpid(), signal.SIGINT)  # arrives during rclpy.init\n'
              '    return real_init(*a, **k)\n'
              'rclpy.init = init\n'
              'def never():\n'
              '    raise AssertionError("built a node after the stop")\n'
              'sys.exit(node_runner.run_node(never, []))\n')
    try:
        result = subprocess.run([sys.executable, '-c', script], capture_output=True,
                                text=True, timeout=60, env=dict(os.environ))
    finally:
        clean_shared_memory()
    assert (result.returncode, result.stderr) == (0, '')
