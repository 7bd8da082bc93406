"""A batched, multi-threaded MuJoCo ``gymnasium.vector.VectorEnv`` for every task.

Each environment has its own physics state and its own random stream, so an episode
depends only on (task, its seed, its actions): bit-identical in a batch of 1 or of 1500,
with one thread or many. The observation, reward and termination are computed for the
whole batch in numpy. Physics runs on one of two paths:

- the rover: ``mujoco.rollout`` steps the whole batch in C++ threads from the stored
  full physics states (no Python per environment, so the batch runs at the physics
  limit). The solver warm start is not carried between control steps (rollout starts
  each call from a zero warm start); the ROS sim node uses this same path, so the
  results agree exactly.
- the Gymnasium benchmarks: one persistent ``MjData`` per environment, stepped by
  ``mj_step`` (which releases the GIL) in a Python thread pool, exactly as Gymnasium
  steps them (warm start kept, ``mj_rnePostConstraint`` after each step for Ant's
  contact forces), so they match ``gymnasium.make('<Name>-v5')``.

Bad input: an action batch of the wrong shape raises ValueError naming both shapes. A
row with a non-finite value never reaches the physics: that episode ends as a failure
(``info['failure']``) with reward 0. A MuJoCo instability (its automatic reset after a
NaN/Inf/huge state, seen as the clock going back, or a non-finite state) ends the
episode the same way.
"""
from concurrent.futures import ThreadPoolExecutor
import os
import time

import gymnasium as gym
from gymnasium.vector import AutoresetMode
import mujoco
import numpy as np

from lowg_rover_sim.tasks import make_task, RoverTask, StepBuffers, Task

FULL_PHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
CTRL = mujoco.mjtState.mjSTATE_CTRL.value
TIME_QPOS_QVEL = int(mujoco.mjtState.mjSTATE_TIME.value | mujoco.mjtState.mjSTATE_QPOS.value
                     | mujoco.mjtState.mjSTATE_QVEL.value)


#: rollout work units per thread and batch: the threads finish a step within one small
#: chunk of each other (rollout's default, 10, left one thread idle for up to 5% of a step)
ROLLOUT_CHUNKS_PER_THREAD = 24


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
                 autoreset: bool = True):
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
        if task.name in ('swimmer', 'halfcheetah', 'ant'):
            low, high = self.model.actuator_ctrlrange.T.astype(np.float32)
            self.single_action_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (task.obs_dim,),
                                                       np.float64)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              num_envs)
        self._use_rollout = isinstance(task, RoverTask)
        self._buf = StepBuffers.allocate(self.model, self.num_envs, task.needs_cfrc_ext)
        if self._use_rollout:
            from mujoco import rollout

            self._nstate = mujoco.mj_stateSize(self.model, FULL_PHYSICS)
            self._state = np.zeros((self.num_envs, self._nstate))
            # one thread: rollout runs in the calling thread (a one-thread pool would add a
            # hand-off and a wake-up to every step)
            self._rollout = rollout.Rollout(nthread=self.num_threads if self.num_threads > 1
                                            else 0)
            self._thread_datas = [mujoco.MjData(self.model) for _ in range(self.num_threads)]
            fs, nu = task.frame_skip, self.model.nu
            # rollout's own argument checks and allocations cost as much as the physics of
            # a small batch: the buffers are made once and the checks skipped
            self._model_list = [self.model] * self.num_envs
            self._ctrl_seq = np.zeros((self.num_envs, fs, nu))
            self._out_state = np.zeros((self.num_envs, fs, self._nstate))
            self._out_sensors = np.zeros((self.num_envs, fs, self.model.nsensordata))
            self._scratch = mujoco.MjData(self.model)
            self._datas = None
            nq, nv = self.model.nq, self.model.nv
            # the buffers' time, qpos and qvel are views of the stored states (layout
            # [time, qpos, qvel] for this model: no act, mocap or plugin state), so a
            # step copies each state once
            if self._nstate != 1 + nq + nv:
                raise RuntimeError(f'rover state has {self._nstate} numbers, expected '
                                   f'time + qpos + qvel = {1 + nq + nv}')
            b = self._buf
            b.time_s, b.qpos = self._state[:, 0], self._state[:, 1:1 + nq]
            b.qvel, b.main_xpos = self._state[:, 1 + nq:], self._state[:, 1:4]
        else:
            self._datas = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
            self._py_state = np.zeros((self.num_envs, 1 + self.model.nq + self.model.nv))
        self._ctrl = np.zeros((self.num_envs, task.act_dim))
        self._seed = seed
        self._rngs = [None] * self.num_envs
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.ones(self.num_envs, dtype=bool)
        self._pending_reset = np.zeros(self.num_envs, dtype=bool)
        self._step_time_s = float(self.model.opt.timestep) * task.frame_skip
        self.mj_steps = 0
        self.physics_seconds = 0.0
        """``mj_step`` calls made, and wall seconds spent in the physics calls (with one
        thread on the Python-thread path, only inside the ``mj_step`` calls)."""
        # several chunks per thread: a thread that finishes early takes the next one
        self._chunks = np.array_split(np.arange(self.num_envs),
                                      min(self.num_envs, 8 * self.num_threads))
        self._pool = (ThreadPoolExecutor(self.num_threads, thread_name_prefix='lowg-physics')
                      if self.num_threads > 1 else None)

    # -- physics -------------------------------------------------------------------------
    def _physics_rows(self, rows) -> float:
        """Step the given environments by one control step and copy their state out;
        return the seconds spent inside ``mj_step``."""
        m, fs, datas, ctrl = self.model, self.task.frame_skip, self._datas, self._ctrl
        b, main, post = self._buf, self.task.main_body, self.task.needs_cfrc_ext
        step, rne, clock = mujoco.mj_step, mujoco.mj_rnePostConstraint, time.perf_counter
        get_state, set_state = mujoco.mj_getState, mujoco.mj_setState
        state, sensors = self._py_state, m.nsensordata > 0
        inside = 0.0
        for i in rows:  # few Python calls per environment: the GIL is held only here
            d = datas[i]
            set_state(m, d, ctrl[i], CTRL)
            t0 = clock()
            step(m, d, fs)
            inside += clock() - t0
            if post:
                rne(m, d)
                b.cfrc_ext[i] = d.cfrc_ext
            get_state(m, d, state[i], TIME_QPOS_QVEL)
            b.main_xpos[i] = d.xpos[main]
            if sensors:
                b.sensordata[i] = d.sensordata
        return inside

    def _rollout_rows(self, mask: np.ndarray) -> None:
        """Step the masked rover environments by one control step with mujoco.rollout."""
        fs, b = self.task.frame_skip, self._buf
        everyone = bool(mask.all())
        rows = slice(None) if everyone else np.flatnonzero(mask)
        n = self.num_envs if everyone else rows.size
        state = self._state if everyone else np.ascontiguousarray(self._state[rows])
        ctrl = self._ctrl_seq[:n]
        ctrl[:] = self._ctrl[rows][:, None, :]
        out_state, out_sensors = self._out_state[:n], self._out_sensors[:n]
        t0 = time.perf_counter()
        self._rollout.rollout(self._model_list[:n], self._thread_datas, state, ctrl,
                              control_spec=CTRL, skip_checks=True, nstep=fs,
                              state=out_state, sensordata=out_sensors,
                              chunk_size=max(1, n // (ROLLOUT_CHUNKS_PER_THREAD
                                                      * max(1, self.num_threads))))
        self.physics_seconds += time.perf_counter() - t0
        self._state[rows] = out_state[:, -1]  # also the buffers' time, qpos and qvel
        b.sensordata[rows] = out_sensors[:, -1]
        peak = out_sensors[:, 0].copy()
        for k in range(1, fs):  # elementwise, much faster than a reduce over this axis
            np.maximum(peak, out_sensors[:, k], out=peak)
        b.sensor_max[rows] = peak

    def _run_physics(self, mask: np.ndarray) -> None:
        if not mask.any():
            return
        self.mj_steps += int(mask.sum()) * self.task.frame_skip
        if self._use_rollout:
            self._rollout_rows(mask)
            return
        if self._pool is None:
            self.physics_seconds += self._physics_rows(np.flatnonzero(mask).tolist())
        else:
            # wall time of the parallel physics (as on the rover path), not thread-seconds
            jobs = [chunk[mask[chunk]].tolist() for chunk in self._chunks]
            t0 = time.perf_counter()
            for future in [self._pool.submit(self._physics_rows, rows) for rows in jobs if rows]:
                future.result()
            self.physics_seconds += time.perf_counter() - t0
        nq, b, state = self.model.nq, self._buf, self._py_state
        b.time_s[mask] = state[mask, 0]
        b.qpos[mask] = state[mask, 1:1 + nq]
        b.qvel[mask] = state[mask, 1 + nq:]

    def _start_from(self, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Start a new episode of environment ``i`` in state (qpos, qvel), as Gymnasium's
        ``set_state`` does (reset, set, ``mj_forward``), and copy its state out."""
        m, b = self.model, self._buf
        d = self._scratch if self._use_rollout else self._datas[i]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        b.sensordata[i] = d.sensordata
        if self._use_rollout:  # time, qpos, qvel and main_xpos are views of the state
            mujoco.mj_getState(m, d, self._state[i], FULL_PHYSICS)
            b.sensor_max[i] = d.sensordata
        else:
            b.qpos[i], b.qvel[i], b.time_s[i] = d.qpos, d.qvel, d.time
            b.main_xpos[i] = d.xpos[self.task.main_body]
        if b.cfrc_ext is not None:
            b.cfrc_ext[i] = d.cfrc_ext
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
        actions = self._checked(actions, 'action')
        return self._step(actions, self.task.action_to_effort(actions))

    def step_efforts(self, efforts):
        """Step with motor commands (``ctrl`` units: N m for the rover), as the ROS sim node
        receives them; the energy term sees ``effort_to_action(efforts)``."""
        efforts = self._checked(efforts, 'effort')
        return self._step(self.task.effort_to_action(efforts), efforts)

    def _checked(self, values, what):
        values = np.asarray(values, dtype=np.float64)
        expected = (self.num_envs, self.task.act_dim)
        if values.shape != expected:
            raise ValueError(f'{what} batch has shape {values.shape}, expected {expected} '
                             f'(num_envs, action size of task {self.task.name!r})')
        return values

    def _step(self, actions, efforts):
        n = self.num_envs
        resetting = self._pending_reset.copy()
        if resetting.any():
            self._reset_rows(np.flatnonzero(resetting).tolist())
        # a row sum is finite exactly when every number is (or when one is so large that
        # the sum overflows: no meaningful command either): one pass per array
        finite = np.isfinite(efforts.sum(axis=1)) & np.isfinite(actions.sum(axis=1))
        live = ~self._done & ~resetting
        stepping = live & finite
        everyone = bool(stepping.all())  # the common case: no masked copies
        x_before = self.task.x_position(self._buf)
        if everyone:
            self._ctrl[:] = efforts
        else:
            self._ctrl[stepping] = efforts[stepping]
        self._run_physics(stepping)
        self._steps[stepping] += 1

        safe_actions = actions if everyone else np.where(finite[:, None], actions, 0.0)
        terms, terminated = self.task.reward(self._buf, x_before, safe_actions)
        # row sums again: a state beyond any physical value is an instability too
        state_ok = (np.isfinite(self._buf.qpos.sum(axis=1) + self._buf.qvel.sum(axis=1))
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
        obs = self.task.observe(self._buf)
        if failure.any():
            obs[failure] = 0.0
        ended = terminated | truncated
        self._done |= ended
        if self.autoreset:
            self._pending_reset = ended.copy()
        info.update(x_velocity=np.where(counted, (self.task.x_position(self._buf) - x_before)
                                        / self.task.dt_s, 0.0),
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
        """An MjData holding environment ``index``'s current state, forward-computed (for
        rendering, bags and the ROS node). On the rollout path it is a fresh copy."""
        if not self._use_rollout:
            return self._datas[index]
        d = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, d, self._state[index], FULL_PHYSICS)
        mujoco.mj_forward(self.model, d)
        return d

    def close_extras(self, **kwargs) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self._use_rollout and self._rollout is not None:
            self._rollout.close()
            self._rollout = None


def make_vec(task: str, num_envs: int, *, seed: int | None = None,
             reset_noise_scale: float | None = None, num_threads: int | None = None,
             autoreset: bool = True, sim_config=None) -> BatchedMujocoVecEnv:
    """Return a batched VectorEnv of ``num_envs`` copies of ``task`` (see ``TASKS``).

    ``seed``: run seed; environment i's stream is ``SeedSequence([seed, i])``.
    ``reset_noise_scale``: initial-state noise (0 = fully deterministic start);
    None takes the task's default. ``num_threads``: physics threads (default: all
    cores). ``autoreset=False`` for fixed-length evaluation (see the class).
    """
    return BatchedMujocoVecEnv(make_task(task, sim_config=sim_config), num_envs, seed=seed,
                               reset_noise_scale=reset_noise_scale, num_threads=num_threads,
                               autoreset=autoreset)
