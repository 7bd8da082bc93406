"""Efforts within the rover's limits, headless (issue 22 part 4): a finite command beyond
them is clamped (and counted) before it is applied, costed or reported; values within
them keep every bit."""
import numpy as np
import pytest

from lowg_rover_sim import make_vec
from lowg_rover_sim.efforts import clamp_to_limits

LIMITS = np.array([60.0] * 12 + [10.0])


def test_values_within_the_limits_are_the_same_array_bit_for_bit():
    rng = np.random.default_rng(0)
    inside = rng.uniform(-1.0, 1.0, (200, 13)) * LIMITS
    inside[0] = LIMITS
    inside[1] = -LIMITS
    inside[2] = -0.0
    inside[3] = 5e-324
    inside[4] = np.nextafter(LIMITS, 0.0)
    before = inside.copy()
    out, count = clamp_to_limits(inside, LIMITS)
    assert out is inside and count == 0
    assert out.tobytes() == before.tobytes()
    # np.clip itself changes no bit of a value within its bounds either
    assert np.clip(before, -LIMITS, LIMITS).tobytes() == before.tobytes()
    actions = rng.uniform(-1.0, 1.0, (200, 13))
    out, count = clamp_to_limits(actions, 1.0)
    assert out is actions and count == 0


def test_finite_values_beyond_are_clamped_and_counted_non_finite_kept():
    values = np.array([[600.0, -600.0, 1e300, -1e300, np.nextafter(60.0, 61.0), 30.0,
                        np.nan, np.inf, -np.inf, 0.0, 60.0, -60.0, 11.0]])
    out, count = clamp_to_limits(values, LIMITS)
    assert count == 6  # 600, -600, 1e300, -1e300, the next double after 60, the wheel's 11
    np.testing.assert_array_equal(
        out, [[60.0, -60.0, 60.0, -60.0, 60.0, 30.0, np.nan, np.inf, -np.inf, 0.0, 60.0,
               -60.0, 10.0]])
    assert np.isnan(values[0, 6]) and values[0, 0] == 600.0  # the input is not modified
    only_nan = np.full((1, 13), np.nan)
    assert clamp_to_limits(only_nan, LIMITS)[0] is only_nan


@pytest.fixture()
def env():
    env = make_vec('moon', 6, num_threads=1, autoreset=False, reset_noise_scale=0.0)
    yield env
    env.close()


def _step_all(env, rows, method):
    env.reset(seed=[3] * env.num_envs)
    return getattr(env, method)(np.array(rows, dtype=np.float64))


def test_a_huge_effort_costs_what_the_limit_costs(env):
    limits = env.task.effort_limits
    np.testing.assert_array_equal(limits, LIMITS)
    rows = [limits, 10 * limits, np.full(13, 1e300), -limits, -10 * limits,
            np.full(13, -1e300)]
    obs, reward, terminated, _, info = _step_all(env, rows, 'step_efforts')
    assert np.isfinite(reward).all() and not info['failure'].any()
    assert env.clamped_values == 4 * 13
    for same in ((0, 1, 2), (3, 4, 5)):
        for i in same[1:]:
            assert reward[i] == reward[same[0]]
            assert info['reward_energy'][i] == info['reward_energy'][same[0]]
            assert obs[i].tobytes() == obs[same[0]].tobytes()
            assert (env.buffers.qpos[i].tobytes()
                    == env.buffers.qpos[same[0]].tobytes())
    # the energy term of the limit: every action at |1|
    assert info['reward_energy'][2] == info['reward_energy'][0]
    np.testing.assert_allclose(
        info['reward_energy'][0],
        -env.task.world.energy_weight * 13.0, rtol=1e-12)


def test_actions_beyond_one_are_clamped_too(env):
    rows = [np.ones(13), 10 * np.ones(13), np.full(13, 1e300), -np.ones(13),
            np.full(13, -10.0), np.full(13, -1e300)]
    _, reward, _, _, info = _step_all(env, rows, 'step')
    assert np.isfinite(reward).all() and env.clamped_values == 4 * 13
    assert reward[0] == reward[1] == reward[2] and reward[3] == reward[4] == reward[5]


def test_in_range_actions_keep_their_bits(env):
    """step() with actions in [-1, 1] is the unclamped step, bit for bit, over a few
    steps (the same physics, reward and observation as before the rule)."""
    rng = np.random.default_rng(5)
    actions = [rng.uniform(-1.0, 1.0, (6, 13)) for _ in range(5)]
    actions[0][0] = 1.0
    actions[0][1] = -1.0
    reference = make_vec('moon', 6, num_threads=1, autoreset=False, reset_noise_scale=0.0)
    try:
        env.reset(seed=list(range(6)))
        reference.reset(seed=list(range(6)))
        for a in actions:
            got = env.step(a)
            want = reference._step(a, reference.task.action_to_effort(a))  # no rule
            for x, y in zip(got[:4], want[:4]):
                assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
            assert env.buffers.qpos.tobytes() == reference.buffers.qpos.tobytes()
            efforts = reference.task.action_to_effort(a)
            assert np.all(np.abs(efforts) <= LIMITS)
        assert env.clamped_values == 0
    finally:
        reference.close()


def test_a_non_finite_effort_still_fails_the_episode(env):
    rows = [np.full(13, 1.0)] * 5 + [np.full(13, np.inf)]
    _, reward, terminated, _, info = _step_all(env, rows, 'step_efforts')
    assert info['failure'].tolist() == [False] * 5 + [True]
    assert reward[5] == 0.0 and terminated[5]


def test_benchmarks_keep_gymnasium_semantics():
    env = make_vec('swimmer', 1, num_threads=1, autoreset=False)
    try:
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.full((1, 2), 3.0))
        assert env.clamped_values == 0
        assert info['reward_ctrl'][0] == pytest.approx(-1e-4 * 2 * 9.0)
    finally:
        env.close()
