"""The rover on flat ground in a low-gravity world (thesis 1.1, 4.5): :class:`RoverTask`,
one per entry of ``config/worlds.yaml`` (:func:`lowg_rover_sim.tasks.make_task` builds it).
"""
import functools

import numpy as np

from lowg_rover_sim.config import SimConfig, WorldConfig
from lowg_rover_sim.rover_kernels import rover_step_outputs
from lowg_rover_sim.rover_model import build_rover_model, rover_index
from lowg_rover_sim.task_base import StepOutputs, Task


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
    physics_backend = 'batch'
    clamps_to_limits = True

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
