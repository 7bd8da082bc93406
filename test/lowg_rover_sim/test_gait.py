"""Gait metrics (lowg_rover_sim.gait): what the rover did, from the physics state."""
import json

import numpy as np
import pytest

from lowg_rover_sim.gait import GaitRecorder, summarise, verdict
from lowg_rover_sim.vec_env import make_vec


def run_episodes(task, actions_fn, n=2, steps=150, seed=0):
    env = make_vec(task, n, num_threads=1, autoreset=False)
    try:
        env.reset(seed=seed)
        gait = GaitRecorder(env.task, env.buffers, n)
        returns = np.zeros(n)
        for k in range(steps):
            actions = actions_fn(k, n, env.task.act_dim)
            _, reward, terminated, truncated, info = env.step(actions)
            returns += reward
            gait.step(env.buffers, actions, info['active'], terminated, truncated,
                      info['failure'])
        return gait.episodes(), returns, env
    finally:
        env.close()


def test_a_zero_command_stands_with_no_distance_and_no_cost_of_transport():
    episodes, _, _ = run_episodes('moon', lambda k, n, a: np.zeros((n, a)))
    for e in episodes:
        assert e['verdict'] == 'stands'
        assert abs(e['distance_m']) < 0.05
        assert e['energy_j'] == 0.0 and e['mean_action_sq'] == 0.0
        assert e['cost_of_transport'] is None and e['cost_of_transport_earth'] is None
        assert e['ended_by'] == 'cap' and e['steps'] == 150
    json.dumps(episodes, allow_nan=False)  # JSON-able, no NaN


def test_motion_costs_positive_work_and_is_counted_per_step():
    rng = np.random.default_rng(0)
    episodes, _, _ = run_episodes('moon', lambda k, n, a: rng.uniform(-1, 1, (n, a)))
    for e in episodes:
        assert e['energy_j'] > 0
        assert 0.2 < e['mean_action_sq'] / 13 < 0.5  # uniform(-1, 1)^2 has mean 1/3
        assert 0.0 <= e['airborne_fraction'] <= 1.0
        assert e['max_tilt_rad'] >= 0


def test_the_distance_is_the_body_displacement_of_the_episode():
    env = make_vec('moon', 1, num_threads=1, autoreset=False)
    try:
        env.reset(seed=3)
        start = env.buffers.qpos[0, 0]
        gait = GaitRecorder(env.task, env.buffers, 1)
        push = np.full((1, 13), 0.3)
        for _ in range(100):
            _, _, terminated, truncated, info = env.step(push)
            gait.step(env.buffers, push, info['active'], terminated, truncated,
                      info['failure'])
        (e,) = gait.episodes()
        assert e['distance_m'] == env.buffers.qpos[0, 0] - start
    finally:
        env.close()


@pytest.mark.parametrize('ended_by, speed, expected', [
    ('touch', 1.0, 'falls'), ('failure', 0.0, 'falls'), ('truncation', 0.2, 'walks'),
    ('truncation', -0.2, 'backwards'), ('cap', 0.01, 'stands'), ('truncation', 0.05, 'walks'),
])
def test_verdicts_follow_the_documented_thresholds(ended_by, speed, expected):
    assert verdict(ended_by, speed) == expected


def test_the_summary_counts_verdicts_and_skips_undefined_values():
    episodes = [{'verdict': 'walks', 'ended_by': 'truncation', 'cost_of_transport': 2.0},
                {'verdict': 'falls', 'ended_by': 'touch', 'cost_of_transport': None}]
    for e in episodes:
        for name in ('distance_m', 'speed_mps', 'speed_body_lengths_ps', 'lateral_drift_m',
                     'energy_j', 'cost_of_transport_earth', 'mean_action_sq',
                     'airborne_fraction', 'max_tilt_rad'):
            e.setdefault(name, 1.0)
    summary = summarise(episodes)
    assert summary['verdicts'] == {'walks': 1, 'stands': 0, 'falls': 1, 'backwards': 0}
    assert summary['fall_rate'] == 0.5
    assert summary['cost_of_transport'] == {'median': 2.0, 'q25': 2.0, 'q75': 2.0,
                                            'defined': 1}
    json.dumps(summary, allow_nan=False)
