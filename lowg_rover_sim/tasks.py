"""The tasks: the rover in its worlds (thesis 4.5, :class:`RoverTask`) and Gymnasium's v5
benchmarks (4.4, :mod:`lowg_rover_sim.benchmark_tasks`), built by name with
:func:`make_task`.

A task owns a compiled MuJoCo model and computes, for a whole batch at once, the
observation, the named reward terms and the termination from the per-environment
buffers the vector env gathers after each control step (:class:`StepBuffers`).
Nothing here steps physics; nothing here imports ROS.
"""
from dataclasses import dataclass
import functools

import mujoco
import numpy as np

from lowg_rover_sim.cli import UserError
from lowg_rover_sim.config import load_sim_config, load_worlds, SimConfig, WorldConfig
from lowg_rover_sim.rover_kernels import rover_step_outputs
from lowg_rover_sim.rover_model import build_rover_model, rover_index
from lowg_rover_sim.spec import ROVER_TASKS, VARIANT_TASKS
from lowg_rover_sim.task_definition import check, resolve, TaskDefinition

BENCHMARK_TASKS = ('swimmer', 'halfcheetah', 'ant')
TASKS = ROVER_TASKS + BENCHMARK_TASKS + VARIANT_TASKS


class UnknownTaskError(UserError):
    """An unknown task name; the message lists the valid ones."""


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
    ``default_reset_noise_scale``.
    """

    name: str
    model: mujoco.MjModel
    frame_skip: int
    max_episode_steps: int = 1000
    main_body: int = 1
    needs_cfrc_ext: bool = False
    reward_terms: tuple[str, ...] = ()
    default_reset_noise_scale: float = 0.1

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


def _copy_plan(parts):
    """Observation columns as (obs columns, source, source columns) copies, each a slice
    where the addresses run consecutively (a slice copy is a view; a fancy index is not).

    ``parts``: (source, addresses) in observation order; addresses an int array or a
    slice."""
    plan, column = [], 0
    for source, addresses in parts:
        if isinstance(addresses, slice):
            addresses = np.arange(addresses.start, addresses.stop)
        runs = np.split(addresses, np.flatnonzero(np.diff(addresses) != 1) + 1)
        for run in runs:
            plan.append((slice(column, column + run.size), source,
                         slice(int(run[0]), int(run[-1]) + 1)))
            column += run.size
    return tuple(plan)


class RoverTask(Task):
    """The rover on flat ground in a low-gravity world (thesis 1.1, 4.5).

    ## Action space
    ``Box(-1, 1, (13,))``: efforts as fractions of the effort limits (60 N m legs, 10 N m
    wheel; the motors get ``action_to_effort(action)`` in N m), in
    ``rover_model.ACTUATED_JOINTS`` order (12 leg joints, front_left ... rear_right, each
    shoulder_yaw, shoulder_pitch, elbow; then the reaction wheel).

    Efforts never exceed the limits: the vector env and the sim node clamp a finite
    action beyond [-1, 1] (an effort beyond the limits) to the limit before it is applied,
    costed or reported (:func:`lowg_rover_sim.efforts.clamp_to_limits`, counted), and an
    evolved policy cannot ask for more: ``Policy.step`` returns actions clipped to
    [-1, 1] (NaN -> 0), on top of each architecture's own bound (SNN ``sin`` decoding,
    MLP/RNN ``tanh`` outputs), and ``action_to_effort`` of such an action is within
    ``effort_limits`` exactly (``|a| <= 1`` gives ``|a * limit| <= limit`` in floating
    point).

    ## Observation space (35,) -- all of it is what /joint_states and /imu carry
    | index  | observation                                      | unit     |
    |--------|--------------------------------------------------|----------|
    | 0-11   | leg joint positions (ACTUATED_JOINTS order)      | rad      |
    | 12-24  | joint velocities, 12 legs then the wheel          | rad/s    |
    | 25-28  | body orientation quaternion (w, x, y, z), world  | -        |
    | 29-31  | body angular velocity (IMU gyro, body frame)     | rad/s    |
    | 32-34  | body linear acceleration (IMU accelerometer, body frame, includes gravity) | m/s^2 |

    ## Reward: the sum of the named terms (each in ``info``)
    | term             | value per control step                                            |
    |------------------|-------------------------------------------------------------------|
    | reward_forward   | forward_weight * body x velocity (m/s)                            |
    | reward_energy    | -energy_weight * g/9.81 * sum(action^2)                           |
    | reward_impact    | -impact_weight * g/9.81 * sum over limbs of max(0, F - threshold*g/9.81) |
    |                  | F: the limb's peak ground contact force over the control step (N)  |
    | reward_survive   | survival_reward while the episode runs; -fall_cost at the step the |
    |                  | body or the wheel touches the ground (0 by default)               |

    ## Episode end
    Terminated when the body or the wheel touches the ground (touch sensor > 0 in any
    physics step of the control step), whatever the force; truncated after
    ``episode_steps`` (1000) control steps.
    """

    reward_terms = ('reward_forward', 'reward_energy', 'reward_impact', 'reward_survive')
    obs_dim = 35

    def __init__(self, world: WorldConfig, sim: SimConfig):
        self.name = world.name
        self.world = world
        self.sim = sim
        self.model = build_rover_model(world.gravity_mps2, sim)
        self.index = rover_index(self.model)
        self.frame_skip = sim.frame_skip
        self.max_episode_steps = sim.episode_steps
        self.main_body = self.index.body_id
        self.default_reset_noise_scale = sim.reset_noise_scale
        self._init_qpos = self.model.qpos0.copy()
        self._init_qpos[2] = sim.spawn_height_m
        self._obs_plan = _copy_plan([
            ('qpos', self.index.leg_qpos), ('qvel', self.index.joint_qvel),
            ('sensors', self.index.imu_quat), ('sensors', self.index.imu_gyro),
            ('sensors', self.index.imu_accel)])
        sensors = [np.arange(part.start, part.stop) for part in
                   (self.index.imu_quat, self.index.imu_gyro, self.index.imu_accel)]
        self._obs_addresses = (self.index.leg_qpos.astype(np.int64),
                               self.index.joint_qvel.astype(np.int64),
                               np.concatenate(sensors).astype(np.int64))

    @functools.cached_property
    def effort_limits(self):
        limits = self.model.actuator_ctrlrange[:, 1].copy()
        limits.flags.writeable = False
        return limits

    def initial_state(self, rng, noise_scale):
        """Legs and wheel get uniform noise in [-scale, scale] (rad, rad/s); the body spawns
        upright at ``spawn_height_m`` with the same noise on its velocities."""
        qpos = self._init_qpos.copy()
        qvel = np.zeros(self.model.nv)
        legs = self.index.leg_qpos
        qpos[legs] += rng.uniform(-noise_scale, noise_scale, legs.size)
        qvel += rng.uniform(-noise_scale, noise_scale, self.model.nv)
        return qpos, qvel

    def observe(self, buf, rows=slice(None)):
        sources = {'qpos': buf.qpos[rows], 'qvel': buf.qvel[rows],
                   'sensors': buf.sensordata[rows]}
        obs = np.empty((sources['qpos'].shape[0], self.obs_dim))
        for column, source, index in self._obs_plan:
            obs[:, column] = sources[source][:, index]
        return obs

    def step_outputs(self, buf, x_before, actions):
        """As :meth:`Task.step_outputs` (:meth:`observe` and :meth:`reward`, the definition),
        in one compiled pass over the rows (``rover_kernels.rover_step_outputs``): the same
        numbers, the same bits except for the order of two sums (tested)."""
        world, i, n = self.world, self.index, buf.qpos.shape[0]
        terms, touched = np.empty((len(self.reward_terms), n)), np.empty(n, dtype=bool)
        finite, obs, x_velocity = np.empty(n, dtype=bool), np.empty((n, self.obs_dim)), \
            np.empty(n)
        rover_step_outputs(
            buf.qpos, buf.qvel, buf.sensordata, buf.sensor_max, x_before,
            np.ascontiguousarray(actions, dtype=np.float64), self.dt_s,
            world.reward.forward_weight, world.energy_weight, world.impact_weight,
            world.impact_threshold_n, world.reward.survival_reward, world.reward.fall_cost,
            i.limb_touch,
            i.body_touch, i.wheel_touch, *self._obs_addresses, terms, touched, finite, obs,
            x_velocity)
        return StepOutputs(dict(zip(self.reward_terms, terms)), touched, obs, x_velocity,
                           finite)

    def reward(self, buf, x_before, actions):
        world, i = self.world, self.index
        x_velocity = (self.x_position(buf) - x_before) / self.dt_s
        excess = np.maximum(buf.sensor_max[:, i.limb_touch] - world.impact_threshold_n, 0.0)
        touched = (buf.sensor_max[:, i.body_touch] > 0) | (buf.sensor_max[:, i.wheel_touch] > 0)
        terms = {
            'reward_forward': world.reward.forward_weight * x_velocity,
            'reward_energy': -world.energy_weight * np.sum(np.square(actions), axis=1),
            'reward_impact': -world.impact_weight * np.sum(excess, axis=1),
            'reward_survive': np.where(touched, 0.0 - world.reward.fall_cost,
                                       world.reward.survival_reward),
        }
        return terms, touched


def make_task(name, *, sim_config: SimConfig | None = None,
              worlds_path: str | None = None) -> Task:
    """Build the task ``name``: a name of TASKS, or a
    :class:`~lowg_rover_sim.task_definition.TaskDefinition` (a task under a fitness regime,
    with overrides; ConfigError, one line, for a bad one)."""
    if isinstance(name, TaskDefinition):
        definition, name = name, name.task
        if name not in TASKS:
            raise UnknownTaskError(f'unknown task {name!r}; valid tasks: {", ".join(TASKS)}')
        check(definition, rover_task=name not in BENCHMARK_TASKS)
        if not definition.is_default:
            world, sim = resolve(definition, sim_config=sim_config, worlds_path=worlds_path)
            return RoverTask(world, sim)
    if name in BENCHMARK_TASKS:
        # imported here: it imports gymnasium (for its model files), which the rover's
        # tasks do not need, and it builds on this module's Task
        from lowg_rover_sim.benchmark_tasks import BENCHMARK_TASK_CLASSES
        return BENCHMARK_TASK_CLASSES[name]()
    if name in ROVER_TASKS + VARIANT_TASKS:
        worlds = load_worlds(worlds_path)
        return RoverTask(worlds[name], sim_config or load_sim_config())
    raise UnknownTaskError(f'unknown task {name!r}; valid tasks: {", ".join(TASKS)}')
