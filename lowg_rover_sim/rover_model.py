"""The rover's MuJoCo model, built from ``urdf/rover.urdf`` (thesis 1.1.1, Table 1).

Motors take efforts in N m (``ctrl``, clamped to the effort limits): the policy's action
in [-1, 1] times the effort limit, a product computed in one place
(:meth:`Task.action_to_effort`) on every path, headless or ROS.

MuJoCo compiles the URDF; this module adds what a URDF cannot say: a free joint for the
body, the ground plane, 13 motors (12 leg joints, then the reaction wheel) with effort
limits, the IMU (orientation, angular velocity, linear acceleration at the body centre),
touch sensors for termination and impacts, and the physics options.

Contacts: only rover-vs-ground (rover geoms have contype 1 / conaffinity 0, the floor
contype 0 / conaffinity 1), so limbs never collide with each other or the body; the joint
limits keep them apart instead.
"""
from dataclasses import dataclass

import mujoco
import numpy as np

from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.config import SimConfig
from lowg_rover_sim.spec import (  # noqa: F401 - re-exported: the model's names
    ACTUATED_JOINTS,
    BODY_LINK,
    LEG_JOINT_KINDS,
    LEG_JOINTS,
    LEGS,
    LIMB_LINKS,
    WHEEL_JOINT,
    WHEEL_LINK,
)

SITE_MARGIN_M = 0.03


@dataclass(frozen=True)
class RoverIndex:
    """Named addresses into the compiled model (no magic indices elsewhere)."""

    leg_qpos: np.ndarray        # (12,) qpos addresses of the leg joints, ACTUATED_JOINTS order
    joint_qvel: np.ndarray      # (13,) qvel addresses of the actuated joints
    wheel_qpos: int
    body_id: int
    imu_quat: slice             # sensordata slices
    imu_gyro: slice
    imu_accel: slice
    body_touch: int
    wheel_touch: int
    limb_touch: np.ndarray      # (8,) sensordata addresses, LIMB_LINKS order


def _add_touch_site(body: mujoco.MjsBody, name: str, geom: mujoco.MjsGeom) -> None:
    """A site enclosing ``geom`` with a margin, for a touch sensor over the whole part."""
    site = body.add_site(name=name, pos=geom.pos, quat=geom.quat, group=4)
    if geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
        site.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        site.size = [geom.size[0] + SITE_MARGIN_M, geom.size[1] + SITE_MARGIN_M, 0]
    else:
        site.type = mujoco.mjtGeom.mjGEOM_BOX
        site.size = np.asarray(geom.size) + SITE_MARGIN_M


def _set_first(joint: mujoco.MjsJoint, name: str, value: float) -> None:
    """Set a joint coefficient that is a scalar in MuJoCo 3 and a small array in MuJoCo 4."""
    current = getattr(joint, name)
    if np.ndim(current):
        current = np.array(current, dtype=float)
        current[0] = value
        setattr(joint, name, current)
    else:
        setattr(joint, name, value)


def build_rover_spec(gravity_mps2: float, sim: SimConfig) -> mujoco.MjSpec:
    """Return the MjSpec of the rover on flat ground under ``gravity_mps2`` (m/s^2, down)."""
    spec = mujoco.MjSpec.from_file(str(resource_path('urdf', 'rover.urdf')))
    spec.modelname = 'lowg_rover'
    spec.option.timestep = sim.timestep_s
    spec.option.gravity = [0.0, 0.0, -gravity_mps2]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.compiler.autolimits = True

    body = spec.body(BODY_LINK)
    body.pos = [0.0, 0.0, sim.spawn_height_m]
    body.add_freejoint(name='root')
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 0
        geom.friction = [sim.friction, 0.005, 0.0001]
    colours = {BODY_LINK: [0.7, 0.7, 0.72, 1], WHEEL_LINK: [0.2, 0.35, 0.8, 1]}
    for b in spec.bodies:
        for geom in b.geoms:
            geom.rgba = colours.get(b.name, [0.9, 0.5, 0.15, 1])
            _add_touch_site(b, f'{b.name}_touch', geom)

    world = spec.worldbody
    world.add_geom(name='floor', type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                   contype=0, conaffinity=1, friction=[sim.friction, 0.005, 0.0001],
                   rgba=[0.55, 0.5, 0.45, 1])
    world.add_light(pos=[0, 0, 6], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    body.add_site(name='imu', pos=[0, 0, 0], size=[0.02, 0.02, 0.02], group=4)
    body.add_camera(name='track', mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                    pos=[0.0, -6.0, 2.0], xyaxes=[1, 0, 0, 0, 0.3, 1])

    for joint in ACTUATED_JOINTS:
        effort = sim.wheel_effort_nm if joint == WHEEL_JOINT else sim.leg_effort_nm
        spec.add_actuator(name=f'{joint}_motor', target=joint,
                          trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[1, 0, 0, 0, 0, 0], ctrlrange=[-effort, effort], ctrllimited=True)
    for j in spec.joints:
        if j.name in LEG_JOINTS:
            j.armature = 0.05
            _set_first(j, 'stiffness', sim.leg_stiffness_nm_per_rad)
            _set_first(j, 'damping', sim.leg_damping_nms_per_rad)
    spec.add_sensor(name='imu_quat', type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname='imu')
    spec.add_sensor(name='imu_gyro', type=mujoco.mjtSensor.mjSENS_GYRO,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname='imu')
    spec.add_sensor(name='imu_accel', type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname='imu')
    for link in (BODY_LINK, WHEEL_LINK) + LIMB_LINKS:
        spec.add_sensor(name=f'{link}_touch', type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f'{link}_touch')
    return spec


def build_rover_model(gravity_mps2: float, sim: SimConfig) -> mujoco.MjModel:
    """Compile the rover model; checks the control step against the physics step."""
    model = build_rover_spec(gravity_mps2, sim).compile()
    ratio = sim.control_dt_s / model.opt.timestep
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f'control step {sim.control_dt_s} s is not a whole multiple of the '
                         f'physics step {model.opt.timestep} s')
    return model


def rover_index(model: mujoco.MjModel) -> RoverIndex:
    """Look up every address the task needs, by name."""
    def sensor(name):
        s = model.sensor(name)
        return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

    return RoverIndex(
        leg_qpos=np.array([model.joint(j).qposadr[0] for j in LEG_JOINTS]),
        joint_qvel=np.array([model.joint(j).dofadr[0] for j in ACTUATED_JOINTS]),
        wheel_qpos=int(model.joint(WHEEL_JOINT).qposadr[0]),
        body_id=int(model.body(BODY_LINK).id),
        imu_quat=sensor('imu_quat'),
        imu_gyro=sensor('imu_gyro'),
        imu_accel=sensor('imu_accel'),
        body_touch=sensor(f'{BODY_LINK}_touch').start,
        wheel_touch=sensor(f'{WHEEL_LINK}_touch').start,
        limb_touch=np.array([sensor(f'{link}_touch').start for link in LIMB_LINKS]),
    )
