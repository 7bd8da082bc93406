"""Two sim + controller pairs side by side (GraphEvaluator(graphs=2)).

In a module of its own, as test_graph_attach is: no other graph of the test session is
alive while these four nodes start and stop.
"""
import numpy as np
import pytest
from ros_helpers import snn_policy, TASK

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.graph_evaluator import GraphEvaluator

pytestmark = pytest.mark.ros
STEPS = 100
SEEDS = [11, 12]


def test_two_graphs_side_by_side_equal_headless():
    """Two sim + controller pairs in namespaces /lowg_<token>_0 and /lowg_<token>_1 share
    the episodes out (by genome, and by seed for a single genome) and give the headless
    results."""
    policy = snn_policy()
    three = policy.init_genomes(np.random.default_rng(0), 3)
    headless = BatchEvaluator(TASK, policy, threads=1, steps=STEPS)
    with GraphEvaluator(TASK, policy, steps=STEPS, timeout_s=20.0, graphs=2) as evaluator:
        token = evaluator.clients[0].namespace[len('/lowg_'):-len('_0')]
        assert [c.sim for c in evaluator.clients] == [f'/lowg_{token}_0/lowg_sim',
                                                      f'/lowg_{token}_1/lowg_sim']
        for batch, seeds in ((three, SEEDS), (three[:1], [3, 4, 5])):
            expected = headless.evaluate(batch, seeds)
            through_ros = evaluator.evaluate(batch, seeds)
            relative = np.abs(through_ros.returns - expected.returns) / np.abs(expected.returns)
            assert relative.max() <= 1e-9
            np.testing.assert_array_equal(through_ros.lengths, expected.lengths)
        logs = {name: (evaluator._dir / 'logs' / f'{name}.log').read_text()
                for name in ('controller', 'controller_1')}
        codes = evaluator.close()
    assert codes == {'sim': 0, 'controller': 0, 'sim_1': 0, 'controller_1': 0}, codes
    for log in logs.values():  # both pairs did work: each swapped to a genome of its own
        assert 'genome_' in log and 'accepted' in log
