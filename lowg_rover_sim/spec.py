"""The rover's spec: names, sizes, limits and layouts that do not need a simulator.

Thesis 1.1.1 (the rover), 4.5 (its tasks). Everything a controller needs to drive the
rover, in simulation or on hardware, from a genome file and this module alone (the
pattern of MuJoCo Playground's ``go1_constants.py``; a ros2_control controller likewise
knows only its joints and interface names): the declared joint order, the effort limits,
the observation layout, the control step, and the ROS topic and frame names. It imports
neither mujoco nor gymnasium; the sim core (``rover_model``, ``tasks``) builds on it.

Observation (35,), float64, in this order (``OBSERVATION_LAYOUT``):

| slice  | field                                                    | unit  |
|--------|----------------------------------------------------------|-------|
| 0-11   | leg joint positions, ``LEG_JOINTS`` order                | rad   |
| 12-24  | joint velocities, ``ACTUATED_JOINTS`` order              | rad/s |
| 25-28  | body orientation quaternion (w, x, y, z) in the world    | -     |
| 29-31  | body angular velocity (IMU gyro, body frame)             | rad/s |
| 32-34  | body linear acceleration (IMU, body frame, with gravity) | m/s^2 |

Action (13,) in [-1, 1]: one effort per ``ACTUATED_JOINTS`` entry as a fraction of its
limit; :meth:`RoverSpec.action_to_effort` gives N m, the one product every path uses.
"""
from dataclasses import dataclass
import functools

import numpy as np

from lowg_rover_sim import config
from lowg_rover_sim.config import load_sim_config, SimConfig

LEGS = ('front_left', 'front_right', 'rear_left', 'rear_right')
LEG_JOINT_KINDS = ('shoulder_yaw', 'shoulder_pitch', 'elbow')
LEG_JOINTS = tuple(f'{leg}_{kind}' for leg in LEGS for kind in LEG_JOINT_KINDS)
WHEEL_JOINT = 'wheel_joint'
ACTUATED_JOINTS = LEG_JOINTS + (WHEEL_JOINT,)
"""The declared joint order: one effort per entry, on /effort_controller/commands too."""
NUM_LEG_JOINTS = len(LEG_JOINTS)

BODY_LENGTH_M = 1.0
"""The body's length along the walking direction (thesis 1.1: body 1 x 1 x 0.4 m, height x
length x width): the unit of the gait metrics' body lengths per second."""

LIMB_LINKS = tuple(f'{leg}_{part}' for leg in LEGS for part in ('arm', 'forearm'))
BODY_LINK = 'base_link'
WHEEL_LINK = 'wheel'

DEFAULT_TASK = 'moon'
"""The task of a run, a node or a command that names none (``make evolve``'s)."""


def rover_task_names(worlds_path=None) -> tuple[str, ...]:
    """Every task this spec describes, the worlds then their variants, as
    ``config/worlds.yaml`` (or ``worlds_path``, or ``$LOWG_WORLDS``) lists them: a
    controller node drives any of them."""
    return config.world_names(worlds_path) + config.variant_names(worlds_path)


_NAMES = {
    'ROVER_TASKS': config.world_names,
    'VARIANT_TASKS': config.variant_names,
    'ALL_ROVER_TASKS': rover_task_names,
}


def __getattr__(name: str):
    """``ROVER_TASKS`` (the worlds), ``VARIANT_TASKS`` (their variants, Appendix B) and
    ``ALL_ROVER_TASKS`` (both): read from the worlds file at each use, never typed here."""
    if name in _NAMES:
        return _NAMES[name]()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')

OBSERVATION_LAYOUT = (
    ('leg_joint_position', slice(0, 12)),
    ('joint_velocity', slice(12, 25)),
    ('body_orientation_wxyz', slice(25, 29)),
    ('body_angular_velocity', slice(29, 32)),
    ('body_linear_acceleration', slice(32, 35)),
)
OBS_DIM = 35
ACT_DIM = len(ACTUATED_JOINTS)

# ROS names (relative, so a namespace moves them all, but /diagnostics) and frames: the
# sim node, the controller node, the graph client and the bags all use these.
JOINT_STATES_TOPIC = 'joint_states'
IMU_TOPIC = 'imu'
COMMAND_TOPIC = 'effort_controller/commands'
CLOCK_TOPIC = 'clock'
ODOM_TOPIC = 'odom'
TF_TOPIC = 'tf'
ROBOT_DESCRIPTION_TOPIC = 'robot_description'
EPISODE_RESULT_TOPIC = 'episode_result'
"""The sim node's private topic (``~/episode_result``, i.e. ``<sim node>/episode_result``)."""
DIAGNOSTICS_TOPIC = '/diagnostics'
ODOM_FRAME = 'odom'
BODY_FRAME = BODY_LINK

EFFORTS_LABEL_PREFIX = 'efforts@'
"""A command names the observation it answers in its first layout dimension's label:
``efforts@<sec>.<nanosec, 9 digits>`` (:func:`efforts_label`), the observation's stamp."""


def stamp_text(sec: int, nanosec: int) -> str:
    """``<sec>.<nanosec, 9 digits>``: a stamp as a command's label names it."""
    return f'{sec}.{nanosec:09d}'


def efforts_label(sec: int, nanosec: int) -> str:
    """The label of a command that answers the observation stamped ``sec``, ``nanosec``."""
    return EFFORTS_LABEL_PREFIX + stamp_text(sec, nanosec)


def answered_stamp(label: str) -> str | None:
    """The stamp (:func:`stamp_text`) a command's label names, or None for a plain label."""
    if not label.startswith(EFFORTS_LABEL_PREFIX):
        return None
    return label[len(EFFORTS_LABEL_PREFIX):]


@dataclass(frozen=True)
class RoverSpec:
    """The rover as a controller sees it: joint order, effort limits, control step.

    Built from ``config/rover.yaml`` by :func:`rover_spec`; the MuJoCo model is built
    from the same :class:`SimConfig`, so its actuator limits are these numbers.
    """

    joint_names: tuple[str, ...]
    effort_limits_nm: np.ndarray   # (13,) N m at |action| = 1, ACTUATED_JOINTS order
    control_dt_s: float            # seconds per control step
    episode_steps: int             # control steps per episode
    obs_dim: int = OBS_DIM
    act_dim: int = ACT_DIM

    def action_to_effort(self, actions: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1], (..., 13) -> efforts in N m (the sim's ``ctrl``)."""
        return actions * self.effort_limits_nm


def effort_limits(sim: SimConfig) -> np.ndarray:
    """(13,) read-only effort limits (N m) of ``sim``: legs, then the wheel."""
    limits = np.array([sim.leg_effort_nm] * NUM_LEG_JOINTS + [sim.wheel_effort_nm])
    limits.flags.writeable = False
    return limits


@functools.lru_cache(maxsize=8)
def _spec(sim: SimConfig) -> RoverSpec:
    return RoverSpec(joint_names=ACTUATED_JOINTS, effort_limits_nm=effort_limits(sim),
                     control_dt_s=sim.control_dt_s, episode_steps=sim.episode_steps)


def rover_spec(sim: SimConfig | None = None) -> RoverSpec:
    """The :class:`RoverSpec` of ``sim`` (default: ``config/rover.yaml``)."""
    return _spec(sim or load_sim_config())


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) as MuJoCo stores it -> (x, y, z, w) as ROS does."""
    return np.asarray(q)[..., [1, 2, 3, 0]]


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w), ROS -> (w, x, y, z), MuJoCo."""
    return np.asarray(q)[..., [3, 0, 1, 2]]


def observation_from_readings(joint_position, joint_velocity, imu_orientation_xyzw,
                              imu_angular_velocity, imu_linear_acceleration) -> np.ndarray:
    """The (35,) observation from JointState fields (``ACTUATED_JOINTS`` order, 13 each)
    and Imu fields.

    A pure reordering of float64 values: bit-identical to the sim's ``RoverTask.observe``.
    """
    return np.concatenate([
        np.asarray(joint_position, np.float64)[:NUM_LEG_JOINTS],
        np.asarray(joint_velocity, np.float64),
        xyzw_to_wxyz(np.asarray(imu_orientation_xyzw, np.float64)),
        np.asarray(imu_angular_velocity, np.float64),
        np.asarray(imu_linear_acceleration, np.float64),
    ])
