"""The compiled rover step outputs (rover_kernels.py) give the NumPy definition's numbers:
its bits, except where the kernel sums in another order (the impact's limbs, and the
energy of F-ordered actions), which agree to rounding."""
import numba
import numpy as np

from lowg_rover_sim import make_vec
from lowg_rover_sim.open_loop import open_loop_controls
from lowg_rover_sim.tasks import Task


def test_the_kernels_row_sum_is_numpys_row_sum():
    from lowg_rover_sim.rover_kernels import numpy_row_sum

    row_sum = numba.njit(lambda row: numpy_row_sum(row))
    rng = np.random.default_rng(0)
    for n in range(1, 21):
        values = rng.standard_normal((300, n)) * np.exp(rng.uniform(-12, 12, (300, n)))
        assert np.array_equal(values.sum(axis=1), [row_sum(row) for row in values]), n


def _assert_same(fast, slow, actions):
    """Bit for bit where the kernel adds in the definition's order; to rounding (sums of a
    few non-negative numbers: a relative 1e-13) where it does not."""
    assert fast.terms.keys() == slow.terms.keys()
    reordered = {'reward_impact'} | ({'reward_energy'} if not actions.flags.c_contiguous
                                     else set())
    for name in fast.terms:
        if name in reordered:
            np.testing.assert_allclose(fast.terms[name], slow.terms[name], rtol=1e-13, atol=0,
                                       err_msg=name)
        else:
            assert np.array_equal(fast.terms[name], slow.terms[name], equal_nan=True), name
    for field in ('terminated', 'obs', 'x_velocity', 'state_finite'):
        assert np.array_equal(getattr(fast, field), getattr(slow, field), equal_nan=True), \
            field


def test_compiled_step_outputs_equal_the_numpy_ones_along_episodes():
    env = make_vec('moon', 48, seed=5, num_threads=2, autoreset=True)
    env.reset(seed=5)
    controls = open_loop_controls(np.random.default_rng(4), 120, 48, 13, env.task.dt_s)
    impacts = touches = 0
    for k, action in enumerate(controls):
        x_before = env.task.x_position(env.buffers)
        env.step(action)
        actions = np.asfortranarray(action) if k % 2 else action  # either layout
        fast = env.task.step_outputs(env.buffers, x_before, actions)
        slow = Task.step_outputs(env.task, env.buffers, x_before, actions)
        _assert_same(fast, slow, actions)
        impacts += int((slow.terms['reward_impact'] < 0).sum())
        touches += int(slow.terminated.sum())
    assert impacts > 0 and touches > 0  # the terms that depend on the contacts were covered
    env.close()


def test_compiled_step_outputs_flag_a_non_finite_state_as_numpy_does():
    env = make_vec('moon', 4, seed=0, num_threads=1, autoreset=False)
    env.reset(seed=0)
    env.step(np.zeros((4, 13)))
    x_before = env.task.x_position(env.buffers)
    env.buffers.qvel[2, 3] = np.nan
    actions = np.zeros((4, 13))
    fast = env.task.step_outputs(env.buffers, x_before, actions)
    slow = Task.step_outputs(env.task, env.buffers, x_before, actions)
    _assert_same(fast, slow, actions)
    assert fast.state_finite.tolist() == [True, True, False, True]


def test_compiled_step_outputs_equal_the_numpy_ones_on_hard_landings():
    """Many limbs above the impact threshold at once, where the order of the sum shows; the
    actions in both layouts."""
    env = make_vec('moon', 2000, seed=1, num_threads=1, autoreset=False)
    env.reset(seed=1)
    rng = np.random.default_rng(6)
    buf, limbs = env.buffers, env.task.index.limb_touch
    threshold = env.task.world.impact_threshold_n
    buf.sensor_max[:, limbs] = threshold * rng.uniform(0.0, 8.0, (2000, limbs.size))
    actions = np.asfortranarray(rng.uniform(-1, 1, (2000, 13)))
    x_before = env.task.x_position(buf) - 0.01
    fast = env.task.step_outputs(buf, x_before, actions)
    slow = Task.step_outputs(env.task, buf, x_before, actions)
    _assert_same(fast, slow, actions)
    contiguous = np.ascontiguousarray(actions)
    _assert_same(env.task.step_outputs(buf, x_before, contiguous),
                 Task.step_outputs(env.task, buf, x_before, contiguous), contiguous)
