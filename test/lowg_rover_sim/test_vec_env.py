"""The batched VectorEnv: determinism, rewards, termination, bad input."""
import gymnasium as gym
import numpy as np
import pytest

import lowg_rover_sim
from lowg_rover_sim import make_vec, TASKS, UnknownTaskError
from lowg_rover_sim.open_loop import open_loop_controls
from lowg_rover_sim.tasks import RoverTask


def run_episode_rows(env, controls, seeds):
    """Step ``env`` with controls (steps, N, act); return per-row returns and observations."""
    obs, _ = env.reset(seed=seeds)
    out_obs, out_rew = [obs], []
    for action in controls:
        obs, reward, *_ = env.step(action)
        out_obs.append(obs)
        out_rew.append(reward)
    return np.array(out_obs), np.array(out_rew)


def assert_rows_as_alone(big, controls, seeds, rows):
    """Run ``big`` through controls (steps, N, act) from ``seeds``; each of ``rows`` gives
    the observations and rewards of its episode run alone, on one thread, bit for bit."""
    obs_big, rew_big = run_episode_rows(big, controls, seeds)
    single = make_vec(big.task.name, 1, num_threads=1, autoreset=False)
    for row in rows:
        obs_one, rew_one = run_episode_rows(single, controls[:, row:row + 1], [seeds[row]])
        assert np.array_equal(obs_one[:, 0], obs_big[:, row])
        assert np.array_equal(rew_one[:, 0], rew_big[:, row])
    single.close()


@pytest.mark.parametrize('task', TASKS)
def test_make_vec_builds_every_task(task):
    env = make_vec(task, 3, seed=0, num_threads=1)
    assert isinstance(env, gym.vector.VectorEnv)
    obs, _ = env.reset()
    assert obs.shape == (3, env.single_observation_space.shape[0])
    obs, reward, terminated, truncated, info = env.step(np.zeros((3, env.task.act_dim)))
    assert reward.shape == terminated.shape == truncated.shape == (3,)
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    env.close()


def test_unknown_task_lists_the_valid_ones():
    with pytest.raises(UnknownTaskError, match='valid tasks: mars, moon, ceres, earth, swimmer'):
        make_vec('pluto', 1)


@pytest.mark.parametrize('task', ['moon', 'halfcheetah', 'ant'])
def test_episode_is_bit_identical_whatever_the_batch_and_threads(task):
    steps = 60
    big = make_vec(task, 64, num_threads=2, autoreset=False)
    seeds = list(range(100, 164))
    controls = open_loop_controls(np.random.default_rng(1), steps, 64, big.task.act_dim,
                                  big.task.dt_s)
    assert_rows_as_alone(big, controls, seeds, (0, 37, 63))
    big.close()


@pytest.mark.parametrize('task', ['moon', 'ant'])
def test_a_batch_with_ended_episodes_steps_the_others_exactly_as_alone(task):
    """Once some episodes end, only the others are stepped (a subset of the rows): they
    still give the bits of an episode run alone."""
    steps, n = 30, 12
    big = make_vec(task, n, num_threads=2, autoreset=False)
    seeds = list(range(200, 200 + n))
    controls = open_loop_controls(np.random.default_rng(2), steps, n, big.task.act_dim,
                                  big.task.dt_s)
    controls[3, 1::3, 0] = np.nan  # these end at step 3, as failures
    assert_rows_as_alone(big, controls, seeds, (0, 5, 11))
    assert big.episode_done[1::3].all() and not big.episode_done[0::3].any()
    big.close()


def test_the_gymnasium_tasks_python_loop_gives_the_compiled_loops_bits():
    """Without numba the threads run the Python loop over environments: the same calls, so
    the same bits as the compiled loop."""
    compiled = make_vec('ant', 16, num_threads=2, autoreset=False)
    python = make_vec('ant', 16, num_threads=2, autoreset=False)
    python.physics._chunk = python.physics._python_chunk
    assert compiled.physics._chunk != compiled.physics._python_chunk
    controls = open_loop_controls(np.random.default_rng(3), 20, 16, 8, 0.05)
    seeds = list(range(16))
    for a, b in zip(run_episode_rows(compiled, controls, seeds),
                    run_episode_rows(python, controls, seeds)):
        assert np.array_equal(a, b)
    assert np.array_equal(compiled.buffers.cfrc_ext, python.buffers.cfrc_ext)
    compiled.close()
    python.close()


def test_int_seed_gives_each_env_its_own_stream_depending_only_on_seed_and_index():
    a = make_vec('moon', 4, seed=7, num_threads=1).reset()[0]
    b = make_vec('moon', 8, seed=7, num_threads=2).reset()[0]
    c = make_vec('moon', 4, seed=8, num_threads=1).reset()[0]
    assert np.array_equal(a, b[:4])
    assert not np.array_equal(a[0], a[1])
    assert not np.array_equal(a, c)


def test_zero_noise_gives_a_deterministic_start():
    env = make_vec('moon', 3, reset_noise_scale=0.0, num_threads=1)
    obs, _ = env.reset(seed=[1, 2, 3])
    assert np.array_equal(obs[0], obs[1]) and np.array_equal(obs[1], obs[2])


def test_reward_terms_are_named_reported_and_sum_to_the_reward():
    env = make_vec('moon', 16, seed=3, num_threads=2)
    env.reset()
    controls = open_loop_controls(np.random.default_rng(0), 80, 16, 13, env.task.dt_s)
    seen = set()
    for action in controls:
        _, reward, _, _, info = env.step(action)
        terms = [info[name] for name in RoverTask.reward_terms]
        np.testing.assert_allclose(sum(terms), reward, rtol=0, atol=1e-12)
        seen |= {name for name in RoverTask.reward_terms if np.any(info[name] != 0)}
    assert {'reward_forward', 'reward_energy', 'reward_survive'} <= seen


def test_energy_cost_scales_down_with_gravity():
    costs = {}
    for task in ('earth', 'moon', 'ceres'):
        env = make_vec(task, 1, reset_noise_scale=0.0, num_threads=1)
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.full((1, 13), 0.5))
        costs[task] = -info['reward_energy'][0]
    assert costs['earth'] > costs['moon'] > costs['ceres'] > 0
    assert costs['moon'] / costs['earth'] == pytest.approx(1.62 / 9.81)


def test_body_touching_the_ground_ends_the_episode():
    env = make_vec('earth', 1, reset_noise_scale=0.0, num_threads=1, autoreset=False)
    env.reset(seed=0)
    lift_legs = np.zeros((1, 13))
    lift_legs[0, 1:12:3] = -1.0   # shoulder pitch up: the body drops onto the ground
    for step in range(1, 51):  # 1 s of sim time; the body lands within about 0.25 s
        _, reward, terminated, truncated, info = env.step(lift_legs)
        if terminated[0]:
            break
    assert terminated[0] and not truncated[0] and not info['failure'][0], \
        f'the body should have touched the ground within 1 s (step {step})'
    assert info['reward_survive'][0] == 0.0
    assert env.episode_done.all()  # the episode has ended: the env is frozen


def test_episode_is_truncated_after_the_configured_length():
    env = make_vec('moon', 2, num_threads=1, autoreset=False)
    env.reset(seed=0)
    n = env.task.max_episode_steps
    for step in range(n):
        _, _, terminated, truncated, info = env.step(np.zeros((2, 13)))
    assert n == 1000 and truncated.all() and not terminated.any()
    assert env.episode_done.all()


def test_without_autoreset_an_ended_episode_is_frozen():
    env = make_vec('moon', 2, num_threads=1, autoreset=False)
    env.reset(seed=0)
    actions = np.zeros((2, 13))
    actions[0, 0] = np.nan
    env.step(actions)
    _, reward, terminated, truncated, info = env.step(np.zeros((2, 13)))
    assert not info['active'][0] and reward[0] == 0.0 and not terminated[0]
    assert info['active'][1]
    obs, _ = env.reset(options={'reset_mask': np.array([True, False])})
    assert not env.episode_done[0]


def test_autoreset_next_step_starts_a_new_episode():
    env = make_vec('moon', 1, seed=0, num_threads=1, autoreset=True)
    first, _ = env.reset()
    bad = np.full((1, 13), np.inf)
    _, _, terminated, _, _ = env.step(bad)
    assert terminated[0]
    _, reward, terminated, truncated, info = env.step(np.zeros((1, 13)))
    assert reward[0] == 0.0 and info['episode_step'][0] == 0 and not terminated[0]


def test_wrong_action_shape_names_both_shapes():
    env = make_vec('moon', 4, num_threads=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r'\(4, 12\).*expected \(4, 13\)'):
        env.step(np.zeros((4, 12)))


def test_non_finite_action_ends_that_episode_as_a_failure_and_spares_the_others():
    env = make_vec('moon', 3, num_threads=1, autoreset=False)
    env.reset(seed=0)
    actions = np.zeros((3, 13))
    actions[1, 4] = np.nan
    obs, reward, terminated, _, info = env.step(actions)
    assert info['failure'].tolist() == [False, True, False]
    assert terminated.tolist() == [False, True, False]
    assert np.isfinite(reward).all() and reward[1] == 0.0 and reward[0] > 0
    assert np.isfinite(obs).all()


def test_unstable_physics_ends_the_episode_as_a_failure():
    env = make_vec('moon', 2, num_threads=1, autoreset=False)
    env.reset(seed=0)
    qpos, qvel = env.buffers.qpos[0].copy(), env.buffers.qvel[0].copy()
    qvel[6:] = 1e12   # MuJoCo resets such a state with a warning
    env.set_state(0, qpos, qvel)
    _, reward, terminated, _, info = env.step(np.zeros((2, 13)))
    assert info['failure'][0] and terminated[0] and np.isfinite(reward).all()
    assert not info['failure'][1]


def test_rover_tasks_are_registered_gymnasium_envs_matching_the_batch():
    assert lowg_rover_sim.env_id('moon') == 'lowg/Rover-Moon-v0'
    env = gym.make('lowg/Rover-Moon-v0')
    obs, _ = env.reset(seed=11)
    batch = make_vec('moon', 2, num_threads=1, autoreset=False)
    batch_obs, _ = batch.reset(seed=[5, 11])
    assert np.array_equal(obs, batch_obs[1])
    action = np.full(13, 0.2)
    obs, reward, *_ = env.step(action)
    batch_obs, batch_reward, *_ = batch.step(np.stack([action, action]))
    assert np.array_equal(obs, batch_obs[1]) and reward == batch_reward[1]
    env.close()
    gym.make('lowg/Rover-Ceres-v0').close()
