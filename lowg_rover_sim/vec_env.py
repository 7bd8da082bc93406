"""A batched, multi-threaded MuJoCo ``gymnasium.vector.VectorEnv`` for every task.

Each environment has its own physics state and its own random stream, so an episode
depends only on (task, its seed, its actions): bit-identical in a batch of 1 or of 1500,
with one thread or many. The observation, reward and termination are computed for the
whole batch in numpy. Physics runs in threads, the caller's among them, on
one of two paths (:mod:`lowg_rover_sim.physics`): ``mujoco.batch.Batch`` for the rover,
and Gymnasium's own ``mj_step`` (plus ``mj_rnePostConstraint`` for Ant's contact forces,
warm start kept) for the benchmarks, which match ``gymnasium.make('<Name>-v5')``. With
``physics='warp'`` the rover's batch steps on MuJoCo Warp instead, every environment a
Warp world on one device (:mod:`lowg_rover_sim.warp_physics`).

Bad input: an action batch of the wrong shape raises ValueError naming both shapes. A
row with a non-finite value never reaches the physics: that episode ends as a failure
(``info['failure']``) with reward 0. A MuJoCo instability (its automatic reset after a
NaN/Inf/huge state, seen as the clock going back, or a non-finite state) ends the
episode the same way.

Limits (the rover's tasks): a finite action beyond [-1, 1] (``step``) or effort beyond
the spec's ``effort_limits`` (``step_efforts``) is clamped to the limit and counted in
``clamped_values`` (:func:`lowg_rover_sim.efforts.clamp_to_limits`, the rule the sim node
shares), so the physics, the energy term and the reported effort all see the clamped
value; values within the limits pass untouched, bit for bit. The Gymnasium benchmarks
keep Gymnasium's semantics (MuJoCo clamps ``ctrl`` to its range, the control cost sees
the action as given).
"""
import os

import gymnasium as gym
from gymnasium.vector import AutoresetMode
import mujoco
import numpy as np

from lowg_rover_sim.config import PHYSICS
from lowg_rover_sim.efforts import clamp_to_limits
from lowg_rover_sim.physics import BACKENDS
from lowg_rover_sim.task_base import finite_rows, StepBuffers, Task
from lowg_rover_sim.tasks import make_task


def default_threads() -> int:
    """The CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def episode_rng(seed: int | None, index: int) -> np.random.Generator:
    """The random stream of environment ``index`` under run seed ``seed``."""
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


class BatchedMujocoVecEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of a task, stepped in parallel threads.

    Autoreset: with ``autoreset=True`` Gymnasium's NEXT_STEP mode (the step after an
    episode ends resets that environment). With ``autoreset=False`` (fixed-length
    evaluation) an ended environment is frozen: it is not stepped again, its reward is 0
    and ``info['active']`` is False for it, until ``reset`` (optionally with
    ``options={'reset_mask': mask}``) starts a new episode.

    ``info`` holds, per environment, every named reward term (they sum to the reward),
    ``x_velocity``, ``failure`` (non-finite action or unstable physics), ``active``
    (stepped in this call) and ``episode_step``.
    """

    def __init__(self, task: Task, num_envs: int, *, seed: int | None = None,
                 reset_noise_scale: float | None = None, num_threads: int | None = None,
                 autoreset: bool = True, physics: str | None = None,
                 device: str | None = None):
        if int(num_envs) < 1:
            raise ValueError(f'num_envs must be >= 1, got {num_envs}')
        self.task = task
        self.num_envs = int(num_envs)
        self.model = task.model
        self.reset_noise_scale = (task.default_reset_noise_scale if reset_noise_scale is None
                                  else float(reset_noise_scale))
        if not (0.0 <= self.reset_noise_scale < 10.0):
            raise ValueError(f'reset_noise_scale must be in [0, 10), got {reset_noise_scale}')
        self.num_threads = default_threads() if num_threads is None else int(num_threads)
        if self.num_threads < 1:
            raise ValueError(f'num_threads must be >= 1, got {num_threads}')
        self.autoreset = bool(autoreset)
        self.metadata = {'autoreset_mode': AutoresetMode.NEXT_STEP if autoreset
                         else AutoresetMode.DISABLED, 'render_fps': round(1 / task.dt_s)}
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (task.act_dim,), np.float64)
        if task.ctrlrange_action_space:
            low, high = self.model.actuator_ctrlrange.T.astype(np.float32)
            self.single_action_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (task.obs_dim,),
                                                       np.float64)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              num_envs)
        self._buf = StepBuffers.allocate(self.model, self.num_envs, task.needs_cfrc_ext)
        self.physics = make_physics(task, self.num_envs, self.num_threads, physics, device)
        """The backend that steps the batch (:mod:`lowg_rover_sim.physics`): one
        ``step(efforts, rows, buffers) -> seconds`` call per control step, ``efforts`` the
        C-ordered (len(rows), nu) rows of the environments that step (``rows`` None: all of
        them), the seconds being the backend's own physics time. The env counts nothing;
        a measurement may put a wrapper here that forwards every call and counts."""
        self.physics.bind(self._buf)
        self._seed = seed
        self._rngs = [None] * self.num_envs
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.ones(self.num_envs, dtype=bool)
        self._pending_reset = np.zeros(self.num_envs, dtype=bool)
        self._step_time_s = float(self.model.opt.timestep) * task.frame_skip
        self._clamps = task.clamps_to_limits  # the limits rule: see the module
        self.clamped_values = 0
        """Finite actions or efforts clamped to their limits so far (rover tasks)."""

    # -- physics -------------------------------------------------------------------------
    def _run_physics(self, mask: np.ndarray, efforts: np.ndarray) -> None:
        """Step the environments of ``mask`` with their rows of ``efforts`` (N, nu)."""
        if not mask.any():
            return
        everyone = bool(mask.all())
        rows = None if everyone else np.flatnonzero(mask)
        # C order: the compiled loop hands MuJoCo each row's address
        efforts = np.ascontiguousarray(efforts if everyone else efforts[rows])
        self.physics.step(efforts, rows, self._buf)

    def _start_from(self, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Start a new episode of environment ``i`` in state (qpos, qvel), as Gymnasium's
        ``set_state`` does (reset, set, ``mj_forward``)."""
        self.physics.start(i, qpos, qvel, self._buf)
        self._steps[i] = 0
        self._done[i] = False
        self._pending_reset[i] = False

    def _reset_rows(self, rows) -> None:
        for i in rows:
            self._start_from(i, *self.task.initial_state(self._rngs[i], self.reset_noise_scale))

    # -- Gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Start new episodes.

        ``seed``: an int (environment i then draws from ``SeedSequence([seed, i])``), a
        sequence of ``num_envs`` ints (one episode seed per environment, used as is), or
        None (continue the current streams; the first reset uses ``make_vec``'s seed).
        ``options={'reset_mask': (num_envs,) bool}`` resets only those environments.
        """
        mask = np.ones(self.num_envs, dtype=bool)
        if options and 'reset_mask' in options:
            mask = np.asarray(options['reset_mask'], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f'reset_mask must have shape ({self.num_envs},), '
                                 f'got {mask.shape}')
        rows = np.flatnonzero(mask)
        if seed is not None and not np.isscalar(seed):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f'expected {self.num_envs} seeds, got {len(seeds)}')
            for i in rows:
                self._rngs[i] = np.random.default_rng(int(seeds[i]))
        elif seed is not None or self._rngs[0] is None:
            base = self._seed if seed is None else int(seed)
            for i in rows:
                self._rngs[i] = episode_rng(base, i)
        self._reset_rows(rows.tolist())
        obs = self.task.observe(self._buf)
        return obs, {'episode_step': self._steps.copy()}

    def step(self, actions):
        """Step every live environment by one control step with ``actions`` in [-1, 1]."""
        actions = self._checked(actions, 'action', 1.0)
        return self._step(actions, self.task.action_to_effort(actions))

    def step_efforts(self, efforts):
        """Step with motor commands (``ctrl`` units: N m for the rover), as the ROS sim node
        receives them, clamped to ``effort_limits`` (rover tasks); the energy term sees
        ``effort_to_action(efforts)`` of the clamped efforts."""
        efforts = self._checked(efforts, 'effort', self.task.effort_limits)
        return self._step(self.task.effort_to_action(efforts), efforts)

    def _checked(self, values, what, limits):
        values = np.asarray(values, dtype=np.float64)
        expected = (self.num_envs, self.task.act_dim)
        if values.shape != expected:
            raise ValueError(f'{what} batch has shape {values.shape}, expected {expected} '
                             f'(num_envs, action size of task {self.task.name!r})')
        if self._clamps:  # within the limits: the same array, the same bits
            values, clamped = clamp_to_limits(values, limits)
            self.clamped_values += clamped
        return values

    def _step(self, actions, efforts):
        n = self.num_envs
        resetting = self._pending_reset.copy()
        if resetting.any():
            self._reset_rows(np.flatnonzero(resetting).tolist())
        finite = finite_rows(efforts, actions)
        live = ~self._done & ~resetting
        stepping = live & finite
        everyone = bool(stepping.all())  # the common case: no masked copies
        x_before = self.task.x_position(self._buf)
        self._run_physics(stepping, efforts)
        self._steps[stepping] += 1

        safe_actions = actions if everyone else np.where(finite[:, None], actions, 0.0)
        out = self.task.step_outputs(self._buf, x_before, safe_actions)
        terms, terminated = out.terms, out.terminated
        # a state beyond any physical value (its row sum not finite) is an instability too
        state_ok = (out.state_finite
                    & (np.abs(self._buf.time_s - self._steps * self._step_time_s)
                       < 0.5 * self.model.opt.timestep))
        failure = live & ~(finite & state_ok)
        counted = stepping & ~failure
        all_counted = bool(counted.all())
        reward = np.zeros(n)
        info = {}
        for name, value in terms.items():
            if not all_counted:
                value = np.where(counted, value, 0.0)
            info[name] = value
            reward += value
        terminated = live & (failure | (terminated & counted))
        truncated = counted & ~terminated & (self._steps >= self.task.max_episode_steps)
        obs = out.obs
        if failure.any():
            obs[failure] = 0.0
        ended = terminated | truncated
        self._done |= ended
        if self.autoreset:
            self._pending_reset = ended.copy()
        info.update(x_velocity=np.where(counted, out.x_velocity, 0.0),
                    failure=failure, active=live | resetting,
                    episode_step=self._steps.copy())
        return obs, reward, terminated, truncated, info

    def set_state(self, index: int, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Put environment ``index`` in state (qpos, qvel), as Gymnasium's ``set_state``
        does (then ``mj_forward``); returns its observation. The episode clock restarts."""
        self._start_from(index, qpos, qvel)
        return self.task.observe(self._buf, slice(index, index + 1))[0]

    @property
    def buffers(self) -> StepBuffers:
        """The state copied out after the last reset or step (read-only by convention)."""
        return self._buf

    @property
    def episode_done(self) -> np.ndarray:
        """(num_envs,) bool: the environments whose episode has ended."""
        return self._done.copy()

    def data(self, index: int) -> mujoco.MjData:
        """A fresh MjData holding environment ``index``'s current state, forward-computed
        (for rendering, bags and the ROS node)."""
        return self.physics.data(index)

    def close_extras(self, **kwargs) -> None:
        if self.physics is not None:
            self.physics.close()
            self.physics = None


def make_physics(task: Task, num_envs: int, threads: int, physics: str | None = None,
                 device: str | None = None):
    """The backend that steps ``task``: its own (``Task.physics_backend``) for ``physics``
    None or ``'mujoco'``; MuJoCo Warp on ``device`` for ``'warp'`` (the rover's tasks
    only; :mod:`lowg_rover_sim.warp_physics`, imported only here). ValueError, one line,
    for an unknown name or a device given without Warp."""
    if physics in (None, PHYSICS[0]):
        if device not in (None, 'cpu'):
            raise ValueError(f'device {device!r} is for --physics warp; MuJoCo C runs on '
                             'the CPU')
        return BACKENDS[task.physics_backend](task, num_envs, threads)
    if physics != 'warp':
        raise ValueError(f"physics must be one of {', '.join(map(repr, PHYSICS))}, "
                         f'got {physics!r}')
    if task.physics_backend != 'batch':
        raise ValueError(f'--physics warp steps the rover tasks, not {task.name!r}')
    from lowg_rover_sim.warp_physics import WarpPhysics

    return WarpPhysics(task, num_envs, threads, device)


def make_vec(task: str, num_envs: int, *, seed: int | None = None,
             reset_noise_scale: float | None = None, num_threads: int | None = None,
             autoreset: bool = True, sim_config=None, physics: str | None = None,
             device: str | None = None) -> BatchedMujocoVecEnv:
    """Return a batched VectorEnv of ``num_envs`` copies of ``task`` (see ``TASKS``).

    ``seed``: run seed; environment i's stream is ``SeedSequence([seed, i])``.
    ``reset_noise_scale``: initial-state noise (0 = fully deterministic start);
    None takes the task's default. ``num_threads``: physics threads (default: all
    cores). ``autoreset=False`` for fixed-length evaluation (see the class).
    ``physics``/``device``: see :func:`make_physics` (default: MuJoCo C).
    """
    return BatchedMujocoVecEnv(make_task(task, sim_config=sim_config), num_envs, seed=seed,
                               reset_noise_scale=reset_noise_scale, num_threads=num_threads,
                               autoreset=autoreset, physics=physics, device=device)
