"""What the rover reports each control step, as plain numbers (no ROS types).

The sim node fills ``sensor_msgs/JointState``, ``sensor_msgs/Imu``, ``nav_msgs/Odometry``
and ``/tf`` from a :class:`Telemetry`; ``lowg-record`` writes the same values into bags.
The controller rebuilds the policy observation from the JointState and Imu fields with
:func:`observation_from_telemetry`; that is a pure reordering of float64 values, so the
observation is bit-identical to the headless one (see ``RoverTask``'s table).
"""
from dataclasses import dataclass

import numpy as np

from lowg_rover_sim.spec import (
    ACTUATED_JOINTS,
    NUM_LEG_JOINTS,
    observation_from_readings,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
)


@dataclass(frozen=True)
class Telemetry:
    """One control step of one rover. Frames: ``odom`` (world) and ``base_link`` (body)."""

    time_s: float                 # sim time
    joint_names: tuple[str, ...]  # ACTUATED_JOINTS
    joint_position: np.ndarray    # (13,) rad: 12 legs, then the wheel angle
    joint_velocity: np.ndarray    # (13,) rad/s
    joint_effort: np.ndarray      # (13,) N m, the last command applied
    imu_orientation_xyzw: np.ndarray  # (4,) body orientation in the world
    imu_angular_velocity: np.ndarray  # (3,) rad/s, body frame
    imu_linear_acceleration: np.ndarray  # (3,) m/s^2, body frame, includes gravity
    body_position: np.ndarray     # (3,) m, world
    body_orientation_xyzw: np.ndarray  # (4,)
    body_linear_velocity: np.ndarray   # (3,) m/s, body frame (Odometry twist convention)
    body_angular_velocity: np.ndarray  # (3,) rad/s, body frame


def _rotate_to_body(quat_wxyz: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return rot.T @ v_world


def telemetry_from_env(env, index: int = 0, efforts: np.ndarray | None = None) -> Telemetry:
    """Telemetry of environment ``index`` of a rover ``BatchedMujocoVecEnv``, as of its
    last reset or step; ``efforts``: the command last applied (N m), zeros if None."""
    task = env.task
    buf, idx = env.buffers, task.index
    qpos, qvel, sensors = buf.qpos[index], buf.qvel[index], buf.sensordata[index]
    position = np.concatenate([qpos[idx.leg_qpos], qpos[[idx.wheel_qpos]]])
    body_quat = qpos[3:7]
    return Telemetry(
        time_s=float(buf.time_s[index]),
        joint_names=ACTUATED_JOINTS,
        joint_position=position,
        joint_velocity=qvel[idx.joint_qvel].copy(),
        joint_effort=np.zeros(task.act_dim) if efforts is None else np.asarray(efforts, float),
        imu_orientation_xyzw=wxyz_to_xyzw(sensors[idx.imu_quat]),
        imu_angular_velocity=sensors[idx.imu_gyro].copy(),
        imu_linear_acceleration=sensors[idx.imu_accel].copy(),
        body_position=qpos[0:3].copy(),
        body_orientation_xyzw=wxyz_to_xyzw(body_quat),
        body_linear_velocity=_rotate_to_body(body_quat, qvel[0:3]),
        body_angular_velocity=qvel[3:6].copy(),
    )


observation_from_telemetry = observation_from_readings


def qpos_from_telemetry(model, index, joint_position, body_position,
                        body_orientation_xyzw) -> np.ndarray:
    """Rebuild the rover's qpos from recorded telemetry (for replaying a bag)."""
    qpos = model.qpos0.copy()
    qpos[0:3] = body_position
    qpos[3:7] = xyzw_to_wxyz(np.asarray(body_orientation_xyzw))
    qpos[index.leg_qpos] = np.asarray(joint_position)[:NUM_LEG_JOINTS]
    qpos[index.wheel_qpos] = np.asarray(joint_position)[NUM_LEG_JOINTS]
    return qpos
