"""Gait metrics: what a rover did in an episode, beside the return it scored.

The thesis warns that "a good result in the numbers is not necessarily connected to a
desired behaviour" (3.2, 5.3.1, Appendix B: its spiking rovers "slide lazily"), so every
place that reports a return also reports these, per episode, computed from the physics
state of the batch after each control step (:class:`GaitRecorder`, a few numpy
operations on (N,) arrays per step).

| metric                 | unit  | meaning                                                     |
|------------------------|-------|-------------------------------------------------------------|
| distance_m             | m     | forward (world x) displacement of the body, end - start      |
| speed_mps              | m/s   | distance_m / (steps survived x control step)                 |
| speed_body_lengths_ps  | 1/s   | speed_mps / the body's length (``spec.BODY_LENGTH_M``, 1 m)  |
| lateral_drift_m        | m     | world y displacement of the body, end - start                |
| heading_change_rad     | rad   | yaw at the end - yaw at the start, wrapped to [-pi, pi]      |
| energy_j               | J     | positive mechanical work of the 13 motors: sum over control  |
|                        |       | steps and joints of max(0, effort x joint velocity) x dt     |
| cost_of_transport      | -     | energy_j / (mass x g x distance_m), the world's g; null when  |
|                        |       | the rover did not advance (distance_m < MIN_ADVANCE_M)       |
| cost_of_transport_earth| -     | the same with Earth's g (9.81 m/s^2)                         |
| mean_action_sq         | -     | mean over control steps of sum(action^2) (actions in [-1, 1])|
| steps                  | -     | control steps survived                                       |
| ended_by               | -     | touch (body or wheel on the ground), truncation (the         |
|                        |       | episode's full length), failure (non-finite action or        |
|                        |       | unstable physics), cap (a shorter evaluation stopped it)     |
| airborne_fraction      | -     | fraction of control steps in which no limb touched the ground |
| max_tilt_rad           | rad   | largest angle between the body's z axis and the world's      |
| verdict                | -     | walks, stands, falls or backwards (:func:`verdict`)          |

The joint velocity of the energy term is the one at the end of each control step (the
state the buffers hold), so ``energy_j`` is a first-order estimate of the work; it counts
only positive work (a motor braking does not give energy back).
"""
from __future__ import annotations

import math

import numpy as np

from lowg_rover_sim.config import EARTH_GRAVITY_MPS2
from lowg_rover_sim.spec import BODY_LENGTH_M

MIN_ADVANCE_M = 0.1
"""Below this forward distance the rover did not advance: cost of transport is null."""
WALK_SPEED_MPS = 0.05
"""A survived episode whose mean forward speed reaches this (0.05 body lengths/s, 1 m over
a 20 s episode) ``walks``; at -WALK_SPEED_MPS or below it goes ``backwards``; between, it
``stands`` (including sliding or shuffling on the spot)."""

VERDICTS = ('walks', 'stands', 'falls', 'backwards')
ENDINGS = ('touch', 'truncation', 'failure', 'cap')
METRICS = ('distance_m', 'speed_mps', 'speed_body_lengths_ps', 'lateral_drift_m',
           'heading_change_rad', 'energy_j', 'cost_of_transport', 'cost_of_transport_earth',
           'mean_action_sq', 'steps', 'ended_by', 'airborne_fraction', 'max_tilt_rad',
           'verdict')
"""Every per-episode metric, in the order of the table above."""
SUMMARY_METRICS = ('distance_m', 'speed_mps', 'speed_body_lengths_ps', 'lateral_drift_m',
                   'energy_j', 'cost_of_transport', 'cost_of_transport_earth',
                   'mean_action_sq', 'airborne_fraction', 'max_tilt_rad')


def _yaw(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _tilt(quat_wxyz: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body's z axis and the world's."""
    _, x, y, _ = quat_wxyz.T
    return np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def verdict(ended_by: str, speed_mps: float) -> str:
    """``falls`` when the body or the wheel touched the ground (or the physics failed),
    else ``walks`` / ``backwards`` by the mean forward speed (``WALK_SPEED_MPS``), else
    ``stands``."""
    if ended_by in ('touch', 'failure'):
        return 'falls'
    if speed_mps >= WALK_SPEED_MPS:
        return 'walks'
    if speed_mps <= -WALK_SPEED_MPS:
        return 'backwards'
    return 'stands'


class GaitRecorder:
    """Accumulates the gait metrics of ``n`` rover episodes (one per row of a vector env).

    ``task``: a :class:`~lowg_rover_sim.rover_task.RoverTask`; ``buffers``: the env's
    :class:`~lowg_rover_sim.task_base.StepBuffers`, holding the episodes' start states when
    the recorder is made. Call :meth:`step` after every control step, :meth:`episodes`
    at the end.
    """

    def __init__(self, task, buffers, n: int):
        self.index, self.dt_s = task.index, task.dt_s
        self.mass_kg = float(np.sum(task.model.body_mass))
        self.gravity_mps2 = float(task.world.gravity_mps2)
        self.effort_limits = np.asarray(task.effort_limits)
        self.max_episode_steps = task.max_episode_steps
        self.start_xy = buffers.qpos[:, 0:2].copy()
        self.start_yaw = _yaw(buffers.qpos[:, 3:7])
        self.steps = np.zeros(n, dtype=np.int64)
        self.energy_j = np.zeros(n)
        self.action_sq = np.zeros(n)
        self.airborne = np.zeros(n, dtype=np.int64)
        self.max_tilt = _tilt(buffers.qpos[:, 3:7])
        self.ended = np.full(n, 'cap', dtype=object)
        self.open = np.ones(n, dtype=bool)
        self.end_xy = self.start_xy.copy()
        self.end_yaw = self.start_yaw.copy()

    def step(self, buffers, actions: np.ndarray, stepped: np.ndarray, terminated: np.ndarray,
             truncated: np.ndarray, failure: np.ndarray) -> None:
        """Account for one control step. ``actions`` (n, 13) in [-1, 1], the ones the env
        applied; ``stepped`` (n,) bool: rows that ran this step (the env's ``active``);
        the rest as the env returned them."""
        rows = stepped & self.open & ~failure
        if rows.any():
            i = self.index
            safe = np.where(rows[:, None], actions, 0.0)
            power = safe * self.effort_limits * buffers.qvel[:, i.joint_qvel]
            self.energy_j += np.maximum(power, 0.0).sum(axis=1) * self.dt_s
            self.action_sq += np.square(safe).sum(axis=1)
            self.steps += rows
            touching = (buffers.sensor_max[:, i.limb_touch] > 0).any(axis=1)
            self.airborne += rows & ~touching
            quat = buffers.qpos[:, 3:7]
            self.max_tilt = np.where(rows, np.maximum(self.max_tilt, _tilt(quat)),
                                     self.max_tilt)
            self.end_xy = np.where(rows[:, None], buffers.qpos[:, 0:2], self.end_xy)
            self.end_yaw = np.where(rows, _yaw(quat), self.end_yaw)
        for name, mask in (('failure', failure), ('touch', terminated & ~failure),
                           ('truncation', truncated)):
            ending = mask & self.open
            if ending.any():
                self.ended[ending] = name
                self.open &= ~ending

    def episodes(self) -> list[dict]:
        """The metrics of each episode (the module's table), JSON-able: None where a metric
        is undefined, never NaN."""
        distance = self.end_xy[:, 0] - self.start_xy[:, 0]
        drift = self.end_xy[:, 1] - self.start_xy[:, 1]
        heading = np.angle(np.exp(1j * (self.end_yaw - self.start_yaw)))
        out = []
        for k in range(distance.size):
            steps = int(self.steps[k])
            seconds = steps * self.dt_s
            speed = float(distance[k] / seconds) if steps else 0.0
            advanced = distance[k] >= MIN_ADVANCE_M
            weight_n = self.mass_kg * float(distance[k])
            out.append({
                'distance_m': float(distance[k]),
                'speed_mps': speed,
                'speed_body_lengths_ps': speed / BODY_LENGTH_M,
                'lateral_drift_m': float(drift[k]),
                'heading_change_rad': float(heading[k]),
                'energy_j': float(self.energy_j[k]),
                'cost_of_transport': float(self.energy_j[k] / (weight_n * self.gravity_mps2))
                if advanced and self.gravity_mps2 > 0 else None,
                'cost_of_transport_earth':
                    float(self.energy_j[k] / (weight_n * EARTH_GRAVITY_MPS2))
                    if advanced else None,
                'mean_action_sq': float(self.action_sq[k] / steps) if steps else 0.0,
                'steps': steps,
                'ended_by': str(self.ended[k]),
                'airborne_fraction': float(self.airborne[k] / steps) if steps else 0.0,
                'max_tilt_rad': float(self.max_tilt[k]),
                'verdict': verdict(str(self.ended[k]), speed),
            })
        return out


def summarise(episodes: list[dict]) -> dict:
    """Median (and the other quartiles) of each numeric metric over the episodes that
    define it, the fall rate and the verdict counts: the summary ``final.json``, the
    evaluation JSON and the reports show."""
    summary = {'episodes': len(episodes)}
    for name in SUMMARY_METRICS:
        values = np.array([e[name] for e in episodes if e[name] is not None], dtype=float)
        summary[name] = None if values.size == 0 else {
            'median': float(np.median(values)), 'q25': float(np.quantile(values, 0.25)),
            'q75': float(np.quantile(values, 0.75)), 'defined': int(values.size)}
    verdicts = [e['verdict'] for e in episodes]
    summary['verdicts'] = {v: verdicts.count(v) for v in VERDICTS}
    summary['fall_rate'] = (summary['verdicts']['falls'] / len(episodes)) if episodes \
        else None
    endings = [e['ended_by'] for e in episodes]
    summary['ended_by'] = {v: endings.count(v) for v in ENDINGS}
    counts = summary['verdicts']
    summary['verdict'] = max(VERDICTS, key=lambda v: (counts[v], -VERDICTS.index(v))) \
        if episodes else None
    return summary


def finite_or_none(value):
    """JSON has no NaN: a non-finite number becomes None."""
    return value if value is None or math.isfinite(value) else None
