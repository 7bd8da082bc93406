"""Swimmer, HalfCheetah and Ant behave exactly as Gymnasium's v5 environments."""
import gymnasium as gym
import numpy as np
import pytest

from lowg_rover_sim import make_vec

GYM_IDS = {'swimmer': 'Swimmer-v5', 'halfcheetah': 'HalfCheetah-v5', 'ant': 'Ant-v5'}


@pytest.mark.parametrize('task', sorted(GYM_IDS))
def test_same_state_and_actions_give_gymnasiums_rewards_and_terminations(task):
    reference = gym.make(GYM_IDS[task])
    ref_obs, _ = reference.reset(seed=3)
    raw = reference.unwrapped
    env = make_vec(task, 1, num_threads=1)
    obs = env.set_state(0, raw.data.qpos.copy(), raw.data.qvel.copy())
    np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=1e-12)
    assert env.single_observation_space.shape == reference.observation_space.shape
    assert env.single_action_space.shape == reference.action_space.shape
    rng = np.random.default_rng(0)
    for _ in range(150):
        action = rng.uniform(-1, 1, reference.action_space.shape)
        ref_obs, ref_reward, ref_term, ref_trunc, ref_info = reference.step(action)
        obs, reward, term, _, info = env.step(action[None])
        np.testing.assert_allclose(obs[0], ref_obs, rtol=1e-9, atol=1e-9)
        assert reward[0] == pytest.approx(ref_reward, rel=1e-9, abs=1e-9)
        assert bool(term[0]) == ref_term
        for name in ('reward_forward', 'reward_ctrl'):
            assert info[name][0] == pytest.approx(ref_info[name], rel=1e-9, abs=1e-12)
        if ref_term:
            break
    reference.close()
    env.close()


def test_ant_terminates_when_unhealthy_like_gymnasium():
    reference = gym.make('Ant-v5')
    reference.reset(seed=0)
    raw = reference.unwrapped
    qpos = raw.data.qpos.copy()
    qpos[2] = 1.5   # torso too high: unhealthy (healthy_z_range 0.2..1.0)
    raw.set_state(qpos, raw.data.qvel.copy())
    env = make_vec('ant', 1, num_threads=1)
    env.set_state(0, qpos, raw.data.qvel.copy())
    action = np.zeros(8)
    _, ref_reward, ref_term, _, _ = reference.step(action)
    _, reward, term, _, _ = env.step(action[None])
    assert ref_term and term[0]
    assert reward[0] == pytest.approx(ref_reward, rel=1e-9)
