"""Evolution attached to a graph that is already running (the launch file's evolve:=true).

In a module of its own: no other sim or controller of the test session may be alive on
the domain, or the evaluator could attach to that one instead.
"""
import numpy as np
import pytest
from ros_helpers import snn_policy, TASK

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_evolution.graph_supervisor import controller_command, Graph, sim_command
from lowg_snn_controller import save_genome

pytestmark = pytest.mark.ros
STEPS = 60
SEEDS = [11]


def test_evolution_attaches_to_a_running_graph(tmp_path):
    """The sim and controller are started first; the evaluator only drives them."""
    policy = snn_policy()
    genomes = policy.init_genomes(np.random.default_rng(0), 1)
    seed_genome = save_genome(tmp_path / 'seed.npz', np.zeros(policy.genome_size),
                              policy.description(), TASK, 0.0)
    running = Graph({'sim': sim_command(TASK, 'lockstep', autostart=False),
                     'controller': controller_command(seed_genome)},
                    log_dir=tmp_path / 'logs')
    running.start()
    try:
        assert running.wait_ready(60.0), running.describe()
        with GraphEvaluator(TASK, policy, steps=STEPS, timeout_s=20.0,
                            attach=True) as attached:
            through_ros = attached.evaluate(genomes, SEEDS)
    finally:
        codes = running.stop()
    headless = BatchEvaluator(TASK, policy, threads=1, steps=STEPS).evaluate(genomes, SEEDS)
    assert through_ros.returns[0, 0] == pytest.approx(headless.returns[0, 0], rel=1e-9)
    assert codes == {'sim': 0, 'controller': 0}
