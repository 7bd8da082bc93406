"""MuJoCo Warp against MuJoCo C, on Warp's CPU device (``--physics warp``): the physics of
the rover on every world, the backend's contract and its refusals.

The Warp kernels compile once per test session (the first test of the ``warp`` group,
``test/conftest.py``; Warp keeps them in its kernel cache).
"""
import numpy as np
import pytest

from lowg_rover_sim import make_vec
from lowg_rover_sim.spec import ROVER_TASKS
from lowg_rover_sim.warp_physics import check_device, parse_device

SECONDS = 1.0
ENVS = 16
QPOS_TOLERANCE = 1e-4
"""Largest |qpos| difference (m, rad) after 1 s of random controls from the same initial
states, 16 environments: float32 against float64 (measured on 2026-12-24, mujoco-warp
4.2.0: at most 2.9e-6, Ceres)."""
QVEL_TOLERANCE = 1e-3
"""Largest |qvel| difference (m/s, rad/s) after 1 s (measured: at most 8.9e-5, Ceres)."""
SENSOR_TOLERANCE = 0.1
"""Largest sensor difference after 1 s, touch forces (N) included (measured: at most
9.3e-3, Earth)."""


def _random_controls(physics: str, task: str, steps: int):
    env = make_vec(task, ENVS, autoreset=False, physics=physics,
                   device='cpu' if physics == 'warp' else None)
    try:
        env.reset(seed=5)
        rng = np.random.default_rng(11)
        returns = np.zeros(ENVS)
        for _ in range(steps):
            _, reward, _, _, info = env.step(rng.uniform(-1, 1, (ENVS, env.task.act_dim)))
            returns += reward
        assert not info['failure'].any()
        buf = env.buffers
        return buf.qpos.copy(), buf.qvel.copy(), buf.sensordata.copy(), returns, \
            buf.time_s.copy()
    finally:
        env.close()


@pytest.mark.parametrize('task', ROVER_TASKS)
def test_one_second_of_random_controls_matches_mujoco_c(task):
    from lowg_rover_sim.tasks import make_task

    steps = round(SECONDS / make_task(task).dt_s)
    c_qpos, c_qvel, c_sensors, c_returns, c_time = _random_controls('mujoco', task, steps)
    w_qpos, w_qvel, w_sensors, w_returns, w_time = _random_controls('warp', task, steps)
    assert np.abs(w_qpos - c_qpos).max() < QPOS_TOLERANCE
    assert np.abs(w_qvel - c_qvel).max() < QVEL_TOLERANCE
    assert np.array_equal(w_time, c_time)  # the clock: float64, as MuJoCo C adds it
    np.testing.assert_allclose(w_returns, c_returns, rtol=1e-3)
    assert np.abs(w_sensors - c_sensors).max() < SENSOR_TOLERANCE


def test_the_same_batch_on_the_cpu_device_gives_the_same_bits():
    first = _random_controls('warp', 'moon', 20)
    second = _random_controls('warp', 'moon', 20)
    for a, b in zip(first, second):
        assert np.array_equal(a, b)


def test_the_graph_replay_gives_the_bits_of_launching_every_kernel():
    from lowg_rover_sim.warp_physics import WarpPhysics

    outcomes = []
    for graph in (True, False):
        env = make_vec('moon', 4, autoreset=False, physics='warp', device='cpu')
        env.physics.close()
        env.physics = WarpPhysics(env.task, 4, 1, 'cpu', graph=graph)
        env.physics.bind(env.buffers)
        try:
            env.reset(seed=2)
            rng = np.random.default_rng(4)
            for _ in range(30):
                env.step(rng.uniform(-1, 1, (4, env.task.act_dim)))
            buf = env.buffers
            outcomes.append((buf.qpos.copy(), buf.qvel.copy(), buf.sensor_max.copy()))
        finally:
            env.close()
    for replayed, launched in zip(*outcomes):
        assert np.array_equal(replayed, launched)


def test_environments_not_stepped_keep_their_state():
    env = make_vec('moon', 4, autoreset=False, physics='warp', device='cpu')
    try:
        env.reset(seed=1)
        buf = env.buffers
        before = buf.qpos.copy(), buf.qvel.copy(), buf.time_s.copy()
        rows = np.array([0, 2])
        env.physics.step(np.zeros((2, env.task.act_dim)), rows, buf)
        for now, then in zip((buf.qpos, buf.qvel, buf.time_s), before):
            assert np.array_equal(now[[1, 3]], then[[1, 3]])
            assert not np.array_equal(now[rows], then[rows])
        env.physics.step(np.zeros((4, env.task.act_dim)), None, buf)
        assert np.allclose(buf.time_s, np.array([2, 1, 2, 1]) * env.task.dt_s)
        d = env.data(2)  # a MuJoCo C MjData in the Warp world's state, as the bags use it
        assert np.array_equal(d.qpos, buf.qpos[2]) and d.time == buf.time_s[2]
    finally:
        env.close()


def test_bad_devices_and_tasks_are_refused_in_one_line():
    assert parse_device(None) == 'cpu' and parse_device('cuda:1') == 'cuda:1'
    for bad in ('gpu', 'cuda:', 'cuda:x', ''):
        with pytest.raises(ValueError, match="device must be 'cpu', 'cuda' or 'cuda:N'"):
            parse_device(bad)
    with pytest.raises(ValueError, match='CUDA device'):  # this machine has no GPU
        check_device('cuda:7')
    with pytest.raises(ValueError, match='steps the rover tasks'):
        make_vec('ant', 2, physics='warp')
    with pytest.raises(ValueError, match="physics must be one of 'mujoco', 'warp'"):
        make_vec('moon', 2, physics='brax')
    with pytest.raises(ValueError, match='is for --physics warp'):
        make_vec('moon', 2, device='cuda')
