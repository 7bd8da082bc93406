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


def test_blas_runs_on_one_thread_while_evaluating_and_is_restored_after():
    """OpenBLAS' spinning threads fight the physics threads for the cores (13x slower for
    two MLP runs side by side on 2 cores): an evaluation computes the controllers with one
    BLAS thread, and leaves the process' setting as it found it."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return {i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'}

    seen = []

    class Recording(type(make_policy('mlp', 1, 1))):
        def step(self, *args, **kwargs):
            seen.append(blas_threads())
            return super().step(*args, **kwargs)

    base = make_policy('mlp', 35, 13)
    policy = Recording(base.arch, base.obs_dim, base.act_dim, base.config)
    with threadpool_limits(limits=2, user_api='blas'):
        before = blas_threads()
        if before != {2}:
            pytest.skip(f'this BLAS cannot run 2 threads here: {before}')
        BatchEvaluator('moon', policy, threads=2, steps=5).evaluate(
            policy.init_genomes(np.random.default_rng(0), 2), [1])
        assert blas_threads() == {2}
    assert seen and all(threads == {1} for threads in seen)
