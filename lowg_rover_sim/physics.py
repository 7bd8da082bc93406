"""The two ways the vector env steps a batch of simulations of one model.

Both keep each environment's whole integration state (``mjSTATE_INTEGRATION``: time,
qpos, qvel, warm start, ctrl, ...) as one row of an (N, nstate) array, and step it in an
``MjData`` per thread, never one per environment: a thread's data stays in its cache,
where 1500 persistent datas (Ant's is 0.5 MB) would stream through memory at every step
and the threads would wait on it. The calling thread is one of the workers. Results are
the same, bit for bit, with any number of threads.

- :class:`BatchPhysics` (the rover): ``mujoco.batch.Batch`` runs whole control steps in
  C++ threads with no Python per environment. The solver warm start is zeroed before
  every control step, as ``mujoco.rollout`` (which this replaced) started each call; the
  ROS sim node steps this same path, so headless and graph results agree exactly.
- :class:`ThreadedPhysics` (the Gymnasium benchmarks): per environment, the row is loaded,
  ``mj_step`` runs ``frame_skip`` times and ``mj_rnePostConstraint`` after them where the
  task observes contact forces, exactly as Gymnasium steps its persistent ``MjData`` (the
  warm start is part of the row). The Python loop (``ThreadedPhysics._run``) is the
  definition and runs on one thread, where it times ``mj_step`` alone; with several
  threads its compiled form (:mod:`.physics_kernels`: the same calls, the same bits)
  steps each chunk and holds no GIL.

``step`` returns the seconds to count as physics: the wall time of the parallel step, or
with one Python thread only the time inside ``mj_step`` (the single-thread reference of
``lowg-bench``). Each fills the vector env's
:class:`~lowg_rover_sim.task_base.StepBuffers`: ``time_s``, ``qpos`` and ``qvel`` are views of
the state rows; the rest is copied after each step.
"""
from concurrent.futures import ThreadPoolExecutor
import functools
import itertools
import time

import mujoco
from mujoco.batch import Batch, SimulationError
import numpy as np

from lowg_rover_sim import physics_kernels
from lowg_rover_sim.task_base import StepBuffers, Task

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION.value
CTRL = mujoco.mjtState.mjSTATE_CTRL.value

#: work units per thread and step on the Python-thread path: a thread that finishes early
#: takes the next one, so the threads end a step close together
CHUNKS_PER_THREAD = 8


class BatchPhysics:
    """The rover's batch on ``mujoco.batch.Batch`` (``threads`` threads, the caller's
    included)."""

    def __init__(self, task: Task, num_envs: int, threads: int):
        self.model, self.frame_skip = task.model, task.frame_skip
        self.batch = Batch(self.model, num_envs, nthread=threads)
        self.rows = self.batch.state
        self._ctrl = self.batch.bind('ctrl')
        self._warmstart = self.batch.bind('qacc_warmstart')
        self._sensors = np.zeros((num_envs, self.frame_skip, self.model.nsensordata))
        self._scratch = mujoco.MjData(self.model)

    def bind(self, buf: StepBuffers) -> None:
        """Make the buffers' time, qpos, qvel and main_xpos views of the state rows."""
        buf.time_s, buf.qpos = self.batch.bind('time'), self.batch.bind('qpos')
        buf.qvel = self.batch.bind('qvel')
        buf.main_xpos = buf.qpos[:, 0:3]  # the body's free joint: its world position

    def step(self, efforts: np.ndarray, rows: np.ndarray | None, buf: StepBuffers) -> float:
        """One control step of ``rows`` (None: all) with ``efforts`` (len(rows), nu)."""
        everyone = rows is None
        select = slice(None) if everyone else rows
        self._ctrl[select] = efforts
        self._warmstart[select] = 0.0
        sensors = self._sensors[:self._sensors.shape[0] if everyone else rows.size]
        t0 = time.perf_counter()
        try:
            self.batch.rollout(self.frame_skip, record=('sensordata',), ids=rows,
                               out={'sensordata': sensors})
        except SimulationError:
            pass  # those keep their state: their clock stands still, a failure upstream
        seconds = time.perf_counter() - t0
        buf.sensordata[select] = sensors[:, -1]
        peak = buf.sensor_max if everyone else np.empty_like(sensors[:, 0])
        peak[:] = sensors[:, 0]
        for k in range(1, self.frame_skip):  # elementwise, much faster than a reduce
            np.maximum(peak, sensors[:, k], out=peak)
        if not everyone:
            buf.sensor_max[rows] = peak
        return seconds

    def start(self, i: int, qpos: np.ndarray, qvel: np.ndarray, buf: StepBuffers) -> None:
        """Environment ``i`` starts in (qpos, qvel): reset, set, ``mj_forward``."""
        d = forwarded(self.model, self._scratch, qpos, qvel)
        mujoco.mj_getState(self.model, d, self.rows[i], INTEGRATION)
        self.batch.warning[i] = 0
        buf.sensordata[i] = buf.sensor_max[i] = d.sensordata

    def data(self, i: int) -> mujoco.MjData:
        return _data_of(self.model, self.rows[i])

    def close(self) -> None:
        self.batch = None


class ThreadedPhysics:
    """Gymnasium's stepping, one ``MjData`` per thread, on ``threads`` threads."""

    def __init__(self, task: Task, num_envs: int, threads: int):
        self.model, self.frame_skip = task.model, task.frame_skip
        self.main_body, self.post = task.main_body, task.needs_cfrc_ext
        self.rows = np.zeros((num_envs, mujoco.mj_stateSize(self.model, INTEGRATION)))
        self.threads = threads
        self._datas = [mujoco.MjData(self.model) for _ in range(threads)]
        self._pool, self._chunk = None, self._python_chunk
        if threads > 1:
            self._pool = ThreadPoolExecutor(threads - 1, thread_name_prefix='lowg-physics')
            self._chunk = functools.partial(physics_kernels.run, self)

    def bind(self, buf: StepBuffers) -> None:
        nq, nv = self.model.nq, self.model.nv
        buf.time_s, buf.qpos = self.rows[:, 0], self.rows[:, 1:1 + nq]
        buf.qvel = self.rows[:, 1 + nq:1 + nq + nv]

    def _run(self, d: mujoco.MjData, positions: np.ndarray, envs: np.ndarray, efforts,
             buf: StepBuffers, timed: bool) -> float:
        """Step environments ``envs`` (with ``efforts[positions]``) in ``d``; return the
        seconds inside ``mj_step`` when ``timed``."""
        m, fs, states, post, main = self.model, self.frame_skip, self.rows, self.post, \
            self.main_body
        step, rne, clock = mujoco.mj_step, mujoco.mj_rnePostConstraint, time.perf_counter
        get_state, set_state = mujoco.mj_getState, mujoco.mj_setState
        sensors = m.nsensordata > 0
        inside = 0.0
        for k, i in zip(positions.tolist(), envs.tolist()):  # the GIL is held only here
            set_state(m, d, states[i], INTEGRATION)
            set_state(m, d, efforts[k], CTRL)
            if timed:
                t0 = clock()
                step(m, d, fs)
                inside += clock() - t0
            else:
                step(m, d, fs)
            if post:
                rne(m, d)
                buf.cfrc_ext[i] = d.cfrc_ext
            get_state(m, d, states[i], INTEGRATION)
            buf.main_xpos[i] = d.xpos[main]
            if sensors:
                buf.sensordata[i] = d.sensordata
        return inside

    def _python_chunk(self, d, positions, envs, efforts, buf) -> None:
        self._run(d, positions, envs, efforts, buf, False)

    def step(self, efforts: np.ndarray, rows: np.ndarray | None, buf: StepBuffers) -> float:
        envs = np.arange(self.rows.shape[0]) if rows is None else rows
        positions = np.arange(envs.size)
        if self._pool is None:
            return self._run(self._datas[0], positions, envs, efforts, buf, True)
        t0 = time.perf_counter()
        parts = min(envs.size, CHUNKS_PER_THREAD * self.threads)
        chunks = list(zip(np.array_split(positions, parts), np.array_split(envs, parts)))
        claim = itertools.count()  # next() on it is atomic: each chunk runs once
        def work(d):
            while (j := next(claim)) < len(chunks):
                self._chunk(d, *chunks[j], efforts, buf)

        helpers = [self._pool.submit(work, d) for d in self._datas[1:]]
        work(self._datas[0])
        for future in helpers:
            future.result()
        return time.perf_counter() - t0

    def start(self, i: int, qpos: np.ndarray, qvel: np.ndarray, buf: StepBuffers) -> None:
        d = forwarded(self.model, self._datas[0], qpos, qvel)
        mujoco.mj_getState(self.model, d, self.rows[i], INTEGRATION)
        buf.main_xpos[i] = d.xpos[self.main_body]
        buf.sensordata[i] = d.sensordata
        if buf.cfrc_ext is not None:
            buf.cfrc_ext[i] = d.cfrc_ext

    def data(self, i: int) -> mujoco.MjData:
        return _data_of(self.model, self.rows[i])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def forwarded(m: mujoco.MjModel, d: mujoco.MjData, qpos, qvel) -> mujoco.MjData:
    """``d`` reset to (qpos, qvel) and forward-computed, as Gymnasium's ``set_state`` (every
    backend starts an episode so, :mod:`lowg_rover_sim.warp_physics` too)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = qpos
    d.qvel[:] = qvel
    mujoco.mj_forward(m, d)
    return d


def _data_of(m: mujoco.MjModel, row: np.ndarray) -> mujoco.MjData:
    """A fresh MjData in the state ``row``, forward-computed."""
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, row, INTEGRATION)
    mujoco.mj_forward(m, d)
    return d


BACKENDS = {'batch': BatchPhysics, 'threaded': ThreadedPhysics}
"""Backend name -> class; a task names its own (``Task.physics_backend``)."""
