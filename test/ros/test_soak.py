"""Soak (issue 15): a long lockstep evaluation through the graph, on request only.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST LOWG_TEST_ROS_DOMAIN_ID=21 \\
        .venv/bin/python -m pytest -m slow -s test/ros/test_soak.py

runs at least ``LOWG_SOAK_STEPS`` (default 100,000) lockstep control steps through one
sim + controller pair (``GraphEvaluator``), in chunks of ``CHUNK`` 1000-step episodes,
and reports each node process's resident memory (VmRSS from /proc) after the first chunk
(warm: kernels compiled, buffers allocated) and at the end. It asserts what a user
depends on over a long run: no message lost (every episode of every chunk gives the
headless run's result: its length, so every step got its command, and its return to
1e-9) and memory growth under ``MAX_GROWTH`` per node.
"""
import os
from pathlib import Path
import time

import numpy as np
import pytest
from ros_helpers import snn_policy, TASK

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.graph_evaluator import GraphEvaluator

pytestmark = [pytest.mark.ros, pytest.mark.slow]
STEPS = 1000
CHUNK = 10
MAX_GROWTH = 0.05


def rss_kib(pid: int) -> int:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise AssertionError(f'no VmRSS for process {pid}')


def test_soak_lockstep_steps_memory_and_no_message_lost():
    total_steps = int(os.environ.get('LOWG_SOAK_STEPS', '100000'))
    policy = snn_policy()
    genome = np.zeros((1, policy.genome_size))  # the rover stands: full-length episodes
    headless = BatchEvaluator(TASK, policy, threads=1, steps=STEPS)
    steps, chunks, start_rss, seed = 0, 0, None, 1000
    graph_seconds, began = 0.0, time.monotonic()
    with GraphEvaluator(TASK, policy, steps=STEPS, timeout_s=60.0) as evaluator:
        pids = {name: p.pid for name, p in evaluator.graph.processes.items()}
        while steps < total_steps:
            seeds = np.arange(seed, seed + CHUNK)
            seed += CHUNK
            start = time.perf_counter()
            through_ros = evaluator.evaluate(genome, seeds)
            graph_seconds += time.perf_counter() - start
            expected = headless.evaluate(genome, seeds)
            np.testing.assert_array_equal(through_ros.lengths, expected.lengths)
            np.testing.assert_allclose(through_ros.returns, expected.returns, rtol=1e-9)
            steps += through_ros.env_steps
            chunks += 1
            if start_rss is None:
                start_rss = {name: rss_kib(pid) for name, pid in pids.items()}
        end_rss = {name: rss_kib(pid) for name, pid in pids.items()}
    print(f'\nsoak: {steps} lockstep steps in {chunks * CHUNK} episodes through the graph, '
          f'{graph_seconds:.0f} s in the graph ({steps / graph_seconds:.0f} steps/s), '
          f'{time.monotonic() - began:.0f} s with the headless checks; no message lost')
    for name in pids:
        growth = end_rss[name] / start_rss[name] - 1
        print(f'  {name}: VmRSS {start_rss[name]} KiB after the first chunk, '
              f'{end_rss[name]} KiB at the end ({growth:+.2%})')
    assert steps >= total_steps
    for name in pids:
        assert end_rss[name] <= start_rss[name] * (1 + MAX_GROWTH), (name, start_rss, end_rss)
