"""The benchmarks' physics timer counts from outside the vector env and changes no bit."""
import numpy as np
import pytest

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.tools.physics_timing import PhysicsTimer, TimedMakeVec
from lowg_rover_sim import make_vec
from lowg_rover_sim.open_loop import open_loop_controls
from lowg_snn_controller import make_policy


@pytest.mark.parametrize('task', ['moon', 'swimmer'])
def test_timer_counts_the_steps_and_leaves_the_episodes_unchanged(task):
    plain = make_vec(task, 6, seed=2, num_threads=1, autoreset=False)
    timed = make_vec(task, 6, seed=2, num_threads=1, autoreset=False)
    timer = PhysicsTimer(timed)
    controls = open_loop_controls(np.random.default_rng(0), 12, 6, plain.task.act_dim,
                                  plain.task.dt_s)
    controls[3, 1] = np.nan  # that episode ends as a failure: not stepped again
    for env in (plain, timed):
        env.reset(seed=5)
    stepped = 0
    for action in controls:
        active = ~timed.episode_done
        expected, got = plain.step(action), timed.step(action)
        stepped += int((active & np.isfinite(action).all(axis=1)).sum())
        np.testing.assert_array_equal(expected[0], got[0])
        np.testing.assert_array_equal(expected[1], got[1])
    assert timer.mj_steps == stepped * plain.task.frame_skip < 12 * 6 * plain.task.frame_skip
    assert timer.seconds > 0 and timer.mj_steps_per_s > 0
    with pytest.raises(ValueError, match='already timed'):
        PhysicsTimer(timed)
    timer.remove()
    assert timed.physics is timer.backend
    timed.step(controls[0])
    assert timer.mj_steps == stepped * plain.task.frame_skip  # no longer counting
    plain.close()
    timed.close()


def test_timed_evaluator_gives_the_same_fitness_and_counts_every_env():
    policy = make_policy('snn', 35, 13)
    genomes = policy.init_genomes(np.random.default_rng(1), 3)
    seeds = episode_seeds(0, 0, 2)
    timed = TimedMakeVec()
    results = []
    for factory in (make_vec, timed):
        evaluator = BatchEvaluator('moon', policy, threads=2, steps=15, env_factory=factory)
        results.append(evaluator.evaluate(genomes, seeds))
        evaluator.close()
    np.testing.assert_array_equal(results[0].returns, results[1].returns)
    assert len(timed.timers) == 2  # the pipelined halves, one env each
    assert timed.env_steps == results[1].env_steps and timed.seconds > 0
