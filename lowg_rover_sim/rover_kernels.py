"""Compiled (numba) reward, termination and observation of the rover task, one pass per row.

The NumPy code of :class:`~lowg_rover_sim.rover_task.RoverTask` (``observe``, ``reward``) is
the definition; this kernel computes the same numbers in one pass over the rows instead
of a few dozen NumPy calls, each of which reads the batch again from memory the physics
threads have just written. ``RoverTask.step_outputs`` runs it for every rover step.

Its operations are the definition's, with two sums in an order of their own: the energy
adds the squared actions in NumPy's pairwise order (:func:`numpy_row_sum`, which is what
``np.sum(.., axis=1)`` does on a C-ordered array; an F-ordered one NumPy sums left to
right), the impact adds the limbs left to right (NumPy's order for eight numbers depends
on their layout too). So the results are the definition's bits, except in those two terms
where the orders differ, which agree to rounding (tested). Module level, so that numba's
on-disk cache finds the kernel again in the next process.
"""
import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline='always')
def numpy_row_sum(row):
    """``row.sum()`` with numpy's own order for fewer than 128 numbers (its pairwise sum:
    eight partial sums, then the rest in turn; below eight, left to right)."""
    n = row.size
    if n < 8:
        total = 0.0
        for k in range(n):
            total += row[k]
        return total
    r0, r1, r2, r3 = row[0], row[1], row[2], row[3]
    r4, r5, r6, r7 = row[4], row[5], row[6], row[7]
    k = 8
    while k < n - n % 8:
        r0 += row[k]
        r1 += row[k + 1]
        r2 += row[k + 2]
        r3 += row[k + 3]
        r4 += row[k + 4]
        r5 += row[k + 5]
        r6 += row[k + 6]
        r7 += row[k + 7]
        k += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while k < n:
        total += row[k]
        k += 1
    return total


@numba.njit(cache=True, nogil=True, boundscheck=False)
def rover_step_outputs(qpos, qvel, sensordata, sensor_max, x_before, actions, dt_s,
                       forward_weight, energy_weight, impact_weight, impact_threshold_n,
                       survival_reward, fall_cost, limb_touch, body_touch, wheel_touch,
                       obs_qpos, obs_qvel, obs_sensors, terms, touched, finite, obs,
                       x_velocity):
    """Fill, per row: ``terms`` (4, N) forward, energy (actions summed pairwise, as NumPy
    does on C-ordered rows), impact (limbs summed left to right), survive (``0.0 -
    fall_cost`` at the step the body or the wheel touches: +0.0 with no cost); ``touched``;
    ``finite`` (qpos and qvel sums finite); ``obs`` (N, 35) from the qpos, qvel and
    sensordata addresses ``obs_*``; ``x_velocity`` (m/s). See ``RoverTask.reward``."""
    n_limbs, n_act = limb_touch.size, actions.shape[1]
    excess = np.empty(n_limbs)
    squares = np.empty(n_act)
    for i in range(qpos.shape[0]):
        velocity = (qpos[i, 0] - x_before[i]) / dt_s
        x_velocity[i] = velocity
        for k in range(n_limbs):
            excess[k] = max(sensor_max[i, limb_touch[k]] - impact_threshold_n, 0.0)
        for k in range(n_act):
            squares[k] = actions[i, k] * actions[i, k]
        hit = sensor_max[i, body_touch] > 0 or sensor_max[i, wheel_touch] > 0
        touched[i] = hit
        terms[0, i] = forward_weight * velocity
        terms[1, i] = -energy_weight * numpy_row_sum(squares)
        impact = excess[0]
        for k in range(1, n_limbs):
            impact += excess[k]
        terms[2, i] = -impact_weight * impact
        terms[3, i] = (0.0 - fall_cost) if hit else survival_reward
        finite[i] = np.isfinite(numpy_row_sum(qpos[i])) and np.isfinite(
            numpy_row_sum(qvel[i]))
        column = 0
        for k in obs_qpos:
            obs[i, column] = qpos[i, k]
            column += 1
        for k in obs_qvel:
            obs[i, column] = qvel[i, k]
            column += 1
        for k in obs_sensors:
            obs[i, column] = sensordata[i, k]
            column += 1
