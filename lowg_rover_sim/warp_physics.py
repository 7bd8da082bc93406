"""The rover's batch on MuJoCo Warp (``--physics warp``): every environment one Warp world.

A third backend beside :mod:`lowg_rover_sim.physics`' two, with the same contract
(``bind``, ``step``, ``start``, ``data``, ``close``), so the vector env, the tasks' numpy
observation, reward and termination, and the controllers run unchanged on top of it. It
is imported only when it is chosen; ``mujoco-warp`` and ``warp-lang`` come with the
``gpu`` extra (``pip install -e '.[gpu]'``).

- The host keeps each environment's state (time, qpos, qvel) in float64 in the vector
  env's :class:`~lowg_rover_sim.task_base.StepBuffers`, as the other backends do. A
  control step uploads qpos, qvel and ctrl (float32), zeroes the solver warm start (as
  :class:`~lowg_rover_sim.physics.BatchPhysics` does before every control step), runs
  ``frame_skip`` ``mujoco_warp.step`` calls, each followed by a small kernel that keeps
  the elementwise maximum of the sensors, then downloads qpos, qvel and the sensors. The
  first control step runs them one launch at a time (it loads the kernels); every later
  one replays them as a captured Warp graph, on the CPU device as on CUDA: the same
  kernels in the same order, the same bits (tested), without Python's cost per launch
  (on the CPU device 16 rovers step 17 times faster: 1.4 ms per control step, not 11.6).
- Every world steps in every call (a GPU steps a batch, not rows). An environment that is
  not in ``rows`` gets a parked state (the model's ``qpos0``, at rest) on the device and
  keeps its own state on the host, so a frozen or resetting environment is untouched, as
  on the other backends.
- The clock is kept on the host in float64, one ``timestep`` added per physics step, as
  MuJoCo C adds it. A world whose contact or constraint buffers overflowed in a step
  (``Data.overflow``) does not advance its clock: the vector env then ends that episode
  as a failure, as it does for MuJoCo C's reset after an instability.
- A new episode's state is forward-computed by MuJoCo C (``mj_forward`` on the host), so
  both physics start every episode from the same float64 observation.

Determinism: on Warp's CPU device kernels run one world after another, and the same
batch gives the same bits. On a GPU, MuJoCo Warp does not promise bit-identical runs
(contacts are gathered with atomics): repeated runs agree to float32 rounding, not bit for
bit. Precision: float32 throughout (MuJoCo C is float64); the fidelity tests
(``test/lowg_rover_sim/test_warp_physics.py``) hold the difference within documented
tolerances.
"""
import time

import mujoco
import numpy as np

from lowg_rover_sim.physics import forwarded
from lowg_rover_sim.task_base import StepBuffers, Task

CONTACTS_PER_WORLD = 64
"""Contacts allocated per world (MuJoCo Warp's guess for the rover is 48): the rover lying
on its back touches the ground with the body, the wheel and every leg segment."""
CONSTRAINT_ROWS_PER_WORLD = 320
"""Constraint rows per world: 64 pyramidal contacts of condim 3 are 256 rows, plus the
joint limits and the frictional dofs."""


def parse_device(device: str | None) -> str:
    """``'cpu'``, ``'cuda'`` or ``'cuda:N'`` (None: ``'cpu'``); ValueError, one line,
    otherwise."""
    device = 'cpu' if device is None else str(device)
    head, colon, index = device.partition(':')
    if device == 'cpu' or (head == 'cuda' and (not colon or index.isdigit())):
        return device
    raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:N', got {device!r}")


def _missing_extra(detail) -> ImportError:
    return ImportError("--physics warp needs the 'gpu' extra: pip install -e '.[gpu]' "
                       f'({detail})')


def _import_warp_lang():
    """warp (quiet), or ImportError with the install line."""
    try:
        import warp
    except ImportError as error:
        raise _missing_extra(f'mujoco-warp and warp-lang; {error}') from None
    warp.config.log_level = warp.LOG_WARNING  # no banner, no per-module compile lines
    return warp


def import_warp():
    """(warp, mujoco_warp), or ImportError with the install line."""
    warp = _import_warp_lang()
    try:
        import mujoco_warp
    except ImportError as error:
        raise _missing_extra(f'mujoco-warp and warp-lang; {error}') from None
    return warp, mujoco_warp


_SENSOR_MAX_KERNEL = None


def _sensor_max_kernel(wp):
    """A Warp kernel: ``peak[w, k] = max(peak[w, k], sensors[w, k])``, compiled once."""
    global _SENSOR_MAX_KERNEL
    if _SENSOR_MAX_KERNEL is None:
        @wp.kernel(module='unique')
        def sensor_max(sensors: wp.array2d(dtype=wp.float32),
                       peak: wp.array2d(dtype=wp.float32)):
            world, k = wp.tid()
            peak[world, k] = wp.max(peak[world, k], sensors[world, k])

        _SENSOR_MAX_KERNEL = sensor_max
    return _SENSOR_MAX_KERNEL


class WarpPhysics:
    """``num_envs`` rover environments as Warp worlds on ``device`` (see the module).

    ``threads`` is accepted for the backends' common signature and not used: Warp's CPU
    device runs a kernel on one thread, a GPU on its own cores. ``graph=False`` launches
    every kernel of every step from Python (the reference the graph replay is tested
    against).
    """

    def __init__(self, task: Task, num_envs: int, threads: int, device: str | None = None,
                 graph: bool = True):
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self.device = parse_device(device)
        self.model, self.frame_skip = task.model, task.frame_skip
        self.num_envs = int(num_envs)
        m = self.model
        self._scratch = mujoco.MjData(m)
        mujoco.mj_forward(m, self._scratch)
        self._parked_qpos = np.array(m.qpos0, dtype=np.float32)
        self._ctrl_host = np.zeros((self.num_envs, m.nu))
        self._clock = np.zeros(self.num_envs)
        with wp.ScopedDevice(self.device):
            self._wmodel = mjw.put_model(m)
            self._wmodel.opt.warn_overflow = 0  # read per world from Data.overflow instead
            self._wdata = mjw.put_data(m, self._scratch, nworld=self.num_envs,
                                       nconmax=CONTACTS_PER_WORLD,
                                       njmax=CONSTRAINT_ROWS_PER_WORLD)
            self._peak = wp.zeros((self.num_envs, m.nsensordata), dtype=wp.float32)
        self._kernel = _sensor_max_kernel(wp)
        self._graph = None
        self._replay = bool(graph)
        self._loaded = False  # the first control step runs eagerly: it loads the kernels

    def bind(self, buf: StepBuffers) -> None:
        """The buffers' time, qpos and qvel are this backend's host state."""
        self._buf = buf
        buf.main_xpos = buf.qpos[:, 0:3]  # the body's free joint: its world position

    def _physics_steps(self) -> None:
        wp, mjw, d = self._wp, self._mjw, self._wdata
        for _ in range(self.frame_skip):
            mjw.step(self._wmodel, d)
            wp.launch(self._kernel, dim=self._peak.shape, inputs=[d.sensordata, self._peak])

    def step(self, efforts: np.ndarray, rows: np.ndarray | None, buf: StepBuffers) -> float:
        """One control step of ``rows`` (None: all) with ``efforts`` (len(rows), nu)."""
        wp, d = self._wp, self._wdata
        everyone = rows is None
        select = slice(None) if everyone else rows
        qpos = np.empty((self.num_envs, self.model.nq), dtype=np.float32)
        qvel = np.zeros((self.num_envs, self.model.nv), dtype=np.float32)
        ctrl = np.zeros((self.num_envs, self.model.nu), dtype=np.float32)
        if everyone:
            qpos[:], qvel[:], ctrl[:] = buf.qpos, buf.qvel, efforts
        else:
            qpos[:] = self._parked_qpos
            qpos[rows], qvel[rows], ctrl[rows] = buf.qpos[rows], buf.qvel[rows], efforts
        t0 = time.perf_counter()
        with wp.ScopedDevice(self.device):
            d.qpos.assign(qpos)
            d.qvel.assign(qvel)
            d.ctrl.assign(ctrl)
            d.qacc_warmstart.zero_()
            d.overflow.zero_()
            self._peak.fill_(-np.inf)
            if not (self._loaded and self._replay):
                self._physics_steps()
                self._loaded = True
            else:
                if self._graph is None:  # the kernels are loaded: capture, then replay
                    with wp.ScopedCapture() as capture:
                        self._physics_steps()
                    self._graph = capture.graph
                wp.capture_launch(self._graph)
            new_qpos, new_qvel = d.qpos.numpy(), d.qvel.numpy()
            sensors, peak = d.sensordata.numpy(), self._peak.numpy()
            ok = d.overflow.numpy() == 0
        seconds = time.perf_counter() - t0
        buf.qpos[select] = new_qpos[select]
        buf.qvel[select] = new_qvel[select]
        buf.sensordata[select] = sensors[select]
        buf.sensor_max[select] = peak[select]
        self._ctrl_host[select] = efforts
        clock = self._clock[select]
        for _ in range(self.frame_skip):  # float64 and one step at a time, as MuJoCo C
            clock = np.where(ok[select], clock + self.model.opt.timestep, clock)
        self._clock[select] = clock
        buf.time_s[select] = clock
        return seconds

    def start(self, i: int, qpos: np.ndarray, qvel: np.ndarray, buf: StepBuffers) -> None:
        """Environment ``i`` starts in (qpos, qvel): reset, set, ``mj_forward`` (MuJoCo C)."""
        d = forwarded(self.model, self._scratch, qpos, qvel)
        buf.qpos[i], buf.qvel[i] = d.qpos, d.qvel
        buf.time_s[i] = self._clock[i] = d.time
        self._ctrl_host[i] = 0.0
        buf.sensordata[i] = buf.sensor_max[i] = d.sensordata

    def data(self, i: int) -> mujoco.MjData:
        """A fresh MjData in environment ``i``'s host state, forward-computed."""
        d = mujoco.MjData(self.model)
        d.time = self._clock[i]
        d.qpos[:], d.qvel[:] = self._buf.qpos[i], self._buf.qvel[i]
        d.ctrl[:] = self._ctrl_host[i]
        mujoco.mj_forward(self.model, d)
        return d

    def close(self) -> None:
        self._graph = self._wdata = self._wmodel = None


def check_device(device: str | None) -> str:
    """The Warp device ``device`` names, checked before any work: ImportError (the
    install line) without the extra, ValueError (one line) for a malformed name or a CUDA
    device this machine does not have. Imports Warp, not MuJoCo Warp (2 s to import)."""
    import importlib.util

    device = parse_device(device)
    wp = _import_warp_lang()
    if importlib.util.find_spec('mujoco_warp') is None:
        raise _missing_extra('mujoco-warp is not installed')
    if device != 'cpu':
        count = wp.get_cuda_device_count()
        index = int(device.partition(':')[2] or 0)
        if index >= count:
            raise ValueError(f'device {device!r}: this machine has {count} CUDA device(s) '
                             'Warp can use; use --device cpu (slow, for tests) or run on a '
                             'machine with an NVIDIA GPU')
    return device


def warm_up(device: str = 'cpu') -> float:
    """Compile (or load from Warp's kernel cache) every kernel a rover step uses on
    ``device``, by one control step of one rover; returns the seconds it took."""
    from lowg_rover_sim.spec import DEFAULT_TASK
    from lowg_rover_sim.tasks import make_task

    task = make_task(DEFAULT_TASK)
    t0 = time.perf_counter()
    physics = WarpPhysics(task, 1, 1, device)
    buf = StepBuffers.allocate(task.model, 1, False)
    physics.bind(buf)
    physics.start(0, *task.initial_state(np.random.default_rng(0), 0.0), buf)
    physics.step(np.zeros((1, task.act_dim)), None, buf)
    physics.close()
    return time.perf_counter() - t0


if __name__ == '__main__':  # `make venv` runs this beside pip: the kernels of the tests
    from lowg_rover_sim.warp_physics import warm_up as package_warm_up  # the same kernels

    print(f'MuJoCo Warp kernels ready in {package_warm_up():.1f} s')
