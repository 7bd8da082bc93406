"""The rover description and its MuJoCo model (thesis 1.1.1, Table 1)."""
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.config import ConfigError, load_sim_config, load_worlds
from lowg_rover_sim.rover_model import (
    ACTUATED_JOINTS,
    build_rover_model,
    LEG_JOINTS,
    LEGS,
    rover_index,
    WHEEL_JOINT,
)


@pytest.fixture(scope='module')
def model():
    return build_rover_model(1.62, load_sim_config())


def test_urdf_declares_four_legs_of_three_limited_joints_and_a_continuous_wheel():
    root = ET.parse(resource_path('urdf', 'rover.urdf')).getroot()
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert len(joints) == 13
    for leg in LEGS:
        for kind, axis in (('shoulder_yaw', '0 0 1'), ('shoulder_pitch', '0 1 0'),
                           ('elbow', '0 1 0')):
            joint = joints[f'{leg}_{kind}']
            assert joint.get('type') == 'revolute'
            assert joint.find('axis').get('xyz') == axis
            limit = joint.find('limit')
            assert float(limit.get('lower')) < 0 < float(limit.get('upper'))
    assert joints[WHEEL_JOINT].get('type') == 'continuous'
    sizes = {link.get('name'): link.find('collision/geometry/*') for link in root.findall('link')
             if link.find('collision') is not None}
    assert sizes['base_link'].get('size') == '1.0 0.4 1.0'   # Table 1: 1 x 1 x 0.4
    assert sizes['front_left_arm'].get('size') == '0.8 0.32 0.32'
    assert sizes['front_left_forearm'].get('size') == '0.32 0.32 0.8'
    assert float(sizes['wheel'].get('radius')) * 2 == pytest.approx(0.8)
    assert float(sizes['wheel'].get('length')) == pytest.approx(0.32)


def test_model_has_thirteen_motors_in_declared_order_with_effort_limits(model):
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == [f'{j}_motor' for j in ACTUATED_JOINTS]
    limits = model.actuator_ctrlrange
    assert np.all(limits[:12] == [-60.0, 60.0]) and np.all(limits[12] == [-10.0, 10.0])
    for j in LEG_JOINTS:
        assert model.jnt_limited[model.joint(j).id]
    assert not model.jnt_limited[model.joint(WHEEL_JOINT).id]


def test_legs_sit_on_the_long_sides_near_the_corners(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = data.xpos[model.body('base_link').id]
    for leg in LEGS:
        shoulder = data.xpos[model.body(f'{leg}_shoulder').id] - body
        assert abs(shoulder[0]) == pytest.approx(0.4) and abs(shoulder[1]) == pytest.approx(0.2)
    wheel = data.xpos[model.body('wheel').id] - body
    assert np.allclose(wheel, 0.0)


def test_only_ground_contacts_are_possible(model):
    floor = model.geom('floor').id
    for g in range(model.ngeom):
        if g == floor:
            continue
        for h in range(model.ngeom):
            if h in (g, floor):
                continue
            collide = (model.geom_contype[g] & model.geom_conaffinity[h]) or \
                      (model.geom_contype[h] & model.geom_conaffinity[g])
            assert not collide, 'self-collision enabled between rover parts'
        assert model.geom_contype[g] & model.geom_conaffinity[floor]


def test_imu_and_touch_sensors_are_named(model):
    index = rover_index(model)
    assert index.imu_quat.stop - index.imu_quat.start == 4
    assert index.imu_gyro.stop - index.imu_gyro.start == 3
    assert index.imu_accel.stop - index.imu_accel.start == 3
    assert index.limb_touch.size == 8


def test_control_step_must_be_a_whole_multiple_of_the_physics_step():
    sim = load_sim_config()
    assert sim.control_dt_s == pytest.approx(sim.timestep_s * sim.frame_skip)
    with pytest.raises(ConfigError, match='frame_skip'):
        load_sim_config(frame_skip=0)
    with pytest.raises(ConfigError, match='unknown key'):
        load_sim_config(frame_skips=2)
    with pytest.raises(ConfigError, match='frame_skip: expected int'):
        load_sim_config(frame_skip=2.5)


@pytest.mark.parametrize('name', ['leg_stiffness_nm_per_rad', 'leg_damping_nms_per_rad'])
@pytest.mark.parametrize('value', [-1.0, float('nan'), float('inf')])
def test_leg_compliance_must_be_finite_and_not_negative(name, value):
    assert getattr(load_sim_config(**{name: 0.0}), name) == 0.0  # a limp (or undamped) leg
    with pytest.raises(ConfigError, match=f'{name}: expected a finite number >= 0'):
        load_sim_config(**{name: value})


def test_worlds_declare_the_thesis_gravities_and_scale_costs_with_gravity():
    worlds = load_worlds()
    assert {n: w.gravity_mps2 for n, w in worlds.items() if n in ('mars', 'moon', 'ceres',
                                                                   'earth')} == \
        {'mars': 3.71, 'moon': 1.62, 'ceres': 0.28, 'earth': 9.81}
    moon, earth = worlds['moon'], worlds['earth']
    assert moon.energy_weight / earth.energy_weight == pytest.approx(1.62 / 9.81)
    assert moon.impact_weight / earth.impact_weight == pytest.approx(1.62 / 9.81)
    variant = worlds['ceres_low_movement_cost']
    assert variant.gravity_mps2 == 0.28 and variant.energy_weight < worlds['ceres'].energy_weight


def test_gravity_reaches_the_model():
    sim = load_sim_config()
    for g in (0.28, 9.81):
        assert build_rover_model(g, sim).opt.gravity[2] == pytest.approx(-g)


def test_rover_stands_on_its_legs_at_zero_effort():
    model = build_rover_model(9.81, load_sim_config())
    index = rover_index(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for _ in range(400):
        mujoco.mj_step(model, data)
    assert data.sensordata[index.body_touch] == 0.0
    assert data.sensordata[index.limb_touch].sum() > 0.0
