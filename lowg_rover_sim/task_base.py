"""The base of every task: :class:`Task`, and the per-environment buffers it reads
(:class:`StepBuffers`) and the outputs it computes (:class:`StepOutputs`).

A task owns a compiled MuJoCo model and computes, for a whole batch at once, the
observation, the named reward terms and the termination from the per-environment
buffers the vector env gathers after each control step. Nothing here steps physics;
nothing here imports ROS. A task says which backend of :mod:`lowg_rover_sim.physics`
steps it (``physics_backend``), so the vector env asks the task, not its class.
"""
from dataclasses import dataclass
import functools

import mujoco
import numpy as np

from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS


@dataclass
class StepBuffers:
    """What the vector env copies out of each MjData, one row per environment."""

    qpos: np.ndarray       # (N, nq)
    qvel: np.ndarray       # (N, nv)
    sensordata: np.ndarray  # (N, nsensordata)
    main_xpos: np.ndarray  # (N, 3) world position of the task's main body
    time_s: np.ndarray     # (N,)
    sensor_max: np.ndarray  # (N, nsensordata) max over the control step's physics steps
    cfrc_ext: np.ndarray | None = None  # (N, nbody, 6), only for tasks that observe it

    @classmethod
    def allocate(cls, model: mujoco.MjModel, n: int, with_cfrc_ext: bool) -> 'StepBuffers':
        return cls(np.zeros((n, model.nq)), np.zeros((n, model.nv)),
                   np.zeros((n, model.nsensordata)), np.zeros((n, 3)), np.zeros(n),
                   np.zeros((n, model.nsensordata)),
                   np.zeros((n, model.nbody, 6)) if with_cfrc_ext else None)


@dataclass
class StepOutputs:
    """What a task computes from the buffers after a control step, one row per env."""

    terms: dict            # name -> (N,) reward term; they sum to the reward
    terminated: np.ndarray  # (N,) bool, by the task's rule
    obs: np.ndarray        # (N, obs_dim)
    x_velocity: np.ndarray  # (N,) m/s of the forward position
    state_finite: np.ndarray  # (N,) bool: qpos and qvel sums finite


def finite_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows of (N, .) ``a`` and ``b`` whose sums are finite, which is when
    every number is (or when one is so large that the sum overflows: no meaningful value
    either). The common case, all finite, costs one sum of each array."""
    if np.isfinite(a.sum() + b.sum()):
        return np.ones(a.shape[0], dtype=bool)
    return np.isfinite(a.sum(axis=1)) & np.isfinite(b.sum(axis=1))


class Task:
    """A batched task. Subclasses define the model, observation, reward and termination.

    Attributes: ``name``, ``model``, ``frame_skip``, ``dt_s`` (control step, s),
    ``max_episode_steps``, ``obs_dim``, ``act_dim``, ``main_body`` (body id whose x
    velocity is rewarded), ``needs_cfrc_ext``, ``reward_terms`` (names in ``info``),
    ``default_reset_noise_scale``, ``physics_backend`` (the key of
    :data:`lowg_rover_sim.physics.BACKENDS` that steps it), ``clamps_to_limits``
    (whether the vector env clamps actions and efforts to the limits, the rover's rule)
    and ``ctrlrange_action_space`` (Gymnasium's: the action space is the actuators'
    ``ctrlrange`` in float32, not [-1, 1]).
    """

    name: str
    model: mujoco.MjModel
    frame_skip: int
    max_episode_steps: int = DEFAULT_EPISODE_STEPS
    main_body: int = 1
    needs_cfrc_ext: bool = False
    reward_terms: tuple[str, ...] = ()
    default_reset_noise_scale: float = 0.1
    physics_backend: str = 'threaded'
    clamps_to_limits: bool = False
    ctrlrange_action_space: bool = False

    @functools.cached_property
    def dt_s(self) -> float:
        return float(self.model.opt.timestep * self.frame_skip)

    @property
    def act_dim(self) -> int:
        return int(self.model.nu)

    obs_dim: int

    @property
    def effort_limits(self) -> np.ndarray:
        """(act_dim,) what an action of 1 means in ``ctrl`` units (N m for the rover)."""
        return np.ones(self.act_dim)

    def action_to_effort(self, actions: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1] -> motor commands (``ctrl``); the one place this is computed."""
        return actions * self.effort_limits

    def effort_to_action(self, efforts: np.ndarray) -> np.ndarray:
        return efforts / self.effort_limits

    def initial_state(self, rng: np.random.Generator, noise_scale: float):
        """Return (qpos, qvel) of a new episode drawn from ``rng``."""
        raise NotImplementedError

    def x_position(self, buf: StepBuffers) -> np.ndarray:
        """(N,) the forward position whose rate is rewarded (m)."""
        return buf.qpos[:, 0].copy()

    def observe(self, buf: StepBuffers, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        raise NotImplementedError

    def reward(self, buf: StepBuffers, x_before: np.ndarray, actions: np.ndarray):
        """Return (terms: name -> (N,) array, terminated (N,) bool). Reward = sum(terms)."""
        raise NotImplementedError

    def step_outputs(self, buf: StepBuffers, x_before: np.ndarray,
                     actions: np.ndarray) -> StepOutputs:
        """Everything the vector env needs after a step: reward terms, termination,
        observation, forward velocity and the finiteness of the state, for every row."""
        terms, terminated = self.reward(buf, x_before, actions)
        return StepOutputs(terms, terminated, self.observe(buf),
                           (self.x_position(buf) - x_before) / self.dt_s,
                           finite_rows(buf.qpos, buf.qvel))
