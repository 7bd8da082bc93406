"""No orphaned nodes, no cross-talk (issue 15, finding 1): the nodes of a supervisor that
dies (SIGKILL, or a plain SIGTERM that runs no cleanup) end within seconds; a supervisor
talks only to the nodes it started, never to stale ones on the same ROS domain; and a
``--graph`` run killed with SIGKILL resumes to the headless run's bits."""
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_helpers import snn_policy, start_graph, TASK, write_genome
import yaml

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.evolve_cli import main as evolve_main
from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_snn_controller import load_genome

pytestmark = pytest.mark.ros
NODES_END_WITHIN_S = 20.0  # PR_SET_PDEATHSIG: about a second; the watcher: a few

SUPERVISOR = """
import json, sys, time
import numpy as np
from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_snn_controller import make_policy

policy = make_policy('snn', 35, 13)
evaluator = GraphEvaluator('moon', policy, steps=100000, timeout_s=60.0)
print(json.dumps({n: p.pid for n, p in evaluator.graph.processes.items()}), flush=True)
genome = policy.init_genomes(np.random.default_rng(0), 1)
evaluator.evaluate(genome, [1])  # a long episode: the nodes are busy when it is killed
"""

# The graph started from a thread that then ends: the kernel's parent-death signal would
# follow that thread, so the supervisor does not ask for it; the nodes must live on, and
# end through run_node's watcher once the supervisor is killed.
THREAD_SUPERVISOR = """
import json, threading, time
from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_snn_controller import make_policy

made = []
starter = threading.Thread(target=lambda: made.append(
    GraphEvaluator('moon', make_policy('snn', 35, 13), steps=50, timeout_s=60.0)))
starter.start()
starter.join()
print(json.dumps({n: p.pid for n, p in made[0].graph.processes.items()}), flush=True)
time.sleep(600)
"""


def _gone(pid: int) -> bool:
    """Ended: no such process, or a zombie nobody has reaped yet."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except (OSError, IndexError):
        return True


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _wait_gone(pids, timeout_s: float) -> list[int]:
    """The pids still alive after up to ``timeout_s`` (empty: all ended)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        alive = [p for p in pids if not _gone(p)]
        if not alive:
            return []
        time.sleep(0.1)
    return [p for p in pids if not _gone(p)]


def _kill_all(pids):
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _reap(supervisor: subprocess.Popen, nodes: dict) -> None:
    """Whatever a test left running: the supervisor, then any node still alive."""
    if supervisor.poll() is None:
        supervisor.kill()
        supervisor.wait()
    _kill_all([p for p in nodes.values() if not _gone(p)])


@pytest.mark.parametrize('signum', [signal.SIGKILL, signal.SIGTERM])
def test_nodes_end_when_their_supervisor_dies(signum):
    supervisor = subprocess.Popen([sys.executable, '-c', SUPERVISOR], stdout=subprocess.PIPE,
                                  text=True, env=dict(os.environ))
    nodes = {}
    try:
        line = supervisor.stdout.readline()  # once the graph is up: the nodes' pids
        assert line, 'the supervisor did not start its graph'
        nodes = json.loads(line)
        assert set(nodes) == {'sim', 'controller'}
        assert not [p for p in nodes.values() if _gone(p)]
        time.sleep(1.0)  # the episode under way (not a timing the test depends on)
        supervisor.send_signal(signum)  # SIGTERM: Python's default, no cleanup runs
        supervisor.wait(30)
        start = time.monotonic()
        alive = _wait_gone(nodes.values(), NODES_END_WITHIN_S)
        elapsed = time.monotonic() - start
    finally:
        _reap(supervisor, nodes)
    assert not alive, f'nodes {alive} outlived their supervisor by {NODES_END_WITHIN_S} s'
    print(f'nodes ended {elapsed:.2f} s after their supervisor')


def test_nodes_started_from_a_thread_outlive_the_thread_not_the_supervisor():
    supervisor = subprocess.Popen([sys.executable, '-c', THREAD_SUPERVISOR],
                                  stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    nodes = {}
    try:
        line = supervisor.stdout.readline()
        assert line, 'the supervisor did not start its graph'
        nodes = json.loads(line)
        # the thread that started them has ended; they run on (a second and more)
        still = _wait_gone(nodes.values(), 2.0)
        assert sorted(still) == sorted(nodes.values()), 'a node ended with its thread'
        supervisor.kill()
        supervisor.wait(30)
        alive = _wait_gone(nodes.values(), NODES_END_WITHIN_S)
    finally:
        _reap(supervisor, nodes)
    assert not alive, f'nodes {alive} outlived their supervisor by {NODES_END_WITHIN_S} s'


def test_stale_nodes_on_the_domain_cannot_answer_a_new_run(tmp_path):
    """A sim and a controller left running on the domain (root namespace, lockstep, a
    genome of their own: what an orphaned graph looks like) do not touch the results of
    a new evaluator, which talks only to the nodes it started."""
    policy = snn_policy()
    stale_genome = write_genome(tmp_path / 'stale.npz', policy, seed=9)
    stale = start_graph(tmp_path, controller_genome=stale_genome, autostart=False,
                        max_steps=40)
    genomes = policy.init_genomes(np.random.default_rng(0), 2)
    try:
        assert stale.wait_ready(60.0), stale.describe()
        with GraphEvaluator(TASK, policy, steps=40, timeout_s=20.0) as evaluator:
            through_ros = evaluator.evaluate(genomes, [11, 12])
        assert not stale.exited(), stale.describe()
    finally:
        codes = stale.stop()
    headless = BatchEvaluator(TASK, policy, threads=1, steps=40).evaluate(genomes, [11, 12])
    np.testing.assert_allclose(through_ros.returns, headless.returns, rtol=1e-9)
    np.testing.assert_array_equal(through_ros.lengths, headless.lengths)
    assert codes == {'sim': 0, 'controller': 0}
    stale_log = stale.log_tail('controller', 200)
    assert 'accepted' not in stale_log, 'a genome swap reached the stale controller'


def test_graph_run_killed_then_resumed_gives_the_headless_bits(tmp_path):
    config = tmp_path / 'tiny.yaml'
    config.write_text(yaml.safe_dump({
        'task': 'moon', 'arch': 'snn', 'algo': 'ga', 'generations': 3, 'population': 4,
        'episodes': 1, 'epoch': 2, 'retest_episodes': 1, 'final_episodes': 2, 'steps': 60,
        'early_stop': False, 'seed': 3, 'hyper': {}}))
    common = ['--config', str(config), '--no-progress', '--threads', '1']
    graph_dir = tmp_path / 'graph'
    run = subprocess.Popen([sys.executable, '-m', 'lowg_evolution.evolve_cli', *common,
                            '--graph', '--out', str(graph_dir)], env=dict(os.environ),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    nodes = []
    try:
        deadline = time.monotonic() + 180
        while not (graph_dir / 'history.csv').is_file():  # generation 0 evaluated
            assert run.poll() is None, f'the --graph run ended early: {run.stderr.read()}'
            assert time.monotonic() < deadline, 'no generation done within 180 s'
            time.sleep(0.01)
        nodes = _children(run.pid)
        run.kill()
        run.wait(30)
        assert not (graph_dir / 'final.json').exists(), 'the run ended before the kill'
        assert len(nodes) == 2, f'expected a sim and a controller process, found {nodes}'
        alive = _wait_gone(nodes, NODES_END_WITHIN_S)
        assert not alive, f'nodes {alive} outlived the killed run'
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
        _kill_all([p for p in nodes if not _gone(p)])
    assert evolve_main(common + ['--graph', '--resume', '--out', str(graph_dir)]) == 0
    assert evolve_main(common + ['--out', str(tmp_path / 'headless')]) == 0
    a = load_genome(tmp_path / 'headless' / 'best.npz')
    b = load_genome(graph_dir / 'best.npz')
    assert np.array_equal(a.genome, b.genome)
    assert b.fitness == pytest.approx(a.fitness, rel=1e-9)
    final_a = json.loads((tmp_path / 'headless' / 'final.json').read_text())
    final_b = json.loads((graph_dir / 'final.json').read_text())
    np.testing.assert_allclose(final_b['returns'], final_a['returns'], rtol=1e-9)
