"""BatchEvaluator: the pipelined halves give the one-batch results, bit for bit."""
import numpy as np
import pytest

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_snn_controller import make_policy


@pytest.mark.parametrize('population', [2, 5])
def test_pipelined_evaluation_equals_one_batch(population):
    policy = make_policy('snn', 35, 13)
    genomes = policy.init_genomes(np.random.default_rng(3), population)
    seeds = episode_seeds(11, 0, 3)
    results = []
    for pipelined in (False, True):
        evaluator = BatchEvaluator('moon', policy, threads=2, steps=40, pipelined=pipelined)
        results.append(evaluator.evaluate(genomes, seeds))
        evaluator.close()
    one_batch, pipelined = results
    assert pipelined.returns.shape == (population, 3)
    np.testing.assert_array_equal(pipelined.returns, one_batch.returns)
    np.testing.assert_array_equal(pipelined.lengths, one_batch.lengths)
    np.testing.assert_array_equal(pipelined.failures, one_batch.failures)
    assert np.all(one_batch.lengths == 40)


def test_pipelined_evaluation_stops_when_every_episode_has_ended():
    policy = make_policy('mlp', 35, 13)
    genomes = 50.0 * policy.init_genomes(np.random.default_rng(4), 4)  # violent gaits
    seeds = episode_seeds(12, 0, 2)
    results = [BatchEvaluator('earth', policy, threads=2, steps=300, pipelined=p)
               .evaluate(genomes, seeds) for p in (False, True)]
    assert results[0].lengths.max() < 300  # all fell: the loop ended early
    np.testing.assert_array_equal(results[1].lengths, results[0].lengths)
    np.testing.assert_array_equal(results[1].returns, results[0].returns)
