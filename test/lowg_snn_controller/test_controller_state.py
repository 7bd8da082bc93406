"""The controller node's state without ROS (:mod:`lowg_snn_controller.controller_state`):
the lifecycle and arming decisions, the genome swap, stale spells and the /diagnostics
status the node publishes (``test/ros/test_controller_lifecycle.py`` and
``test_controller_realtime.py`` check the same status on the running node)."""
import numpy as np
import pytest

from lowg_rover_sim.spec import ACTUATED_JOINTS, rover_spec
from lowg_snn_controller import make_policy, save_genome
from lowg_snn_controller.controller_state import ControllerState, ERROR, OK, WARN
from lowg_snn_controller.input_monitor import AgeLimits
from lowg_snn_controller.safety import SafetyConfig

LEVEL_QUAT = (0.0, 0.0, 0.0, 1.0)
TILTED_QUAT = (0.0, float(np.sin(0.4)), 0.0, float(np.cos(0.4)))  # pitch 0.8 rad


def feed(inputs, now_s, imu, stamp=(1, 0)):
    """A joint state (all joints at rest) and the IMU sample ``imu`` at ``now_s``."""
    inputs.on_joint_state(list(ACTUATED_JOINTS), np.zeros(13), np.zeros(13), stamp, now_s)
    inputs.on_imu(*imu, stamp, now_s)


@pytest.fixture
def genome(tmp_path):
    policy = make_policy('rnn', 35, 13)
    values = policy.init_genomes(np.random.default_rng(0), 1)[0]
    return str(save_genome(tmp_path / 'best.npz', values, policy.description(), 'moon', 0.0))


def state(pairing='realtime', autostart=False):
    return ControllerState(pairing, AgeLimits(0.1, 0.1), SafetyConfig(), rover_spec(),
                           autostart=autostart)


def test_unconfigured_and_a_refused_configure(tmp_path):
    control = state()
    assert control.health(0.0) == (OK, 'unconfigured: configure to load the genome', {
        'lifecycle_state': 'unconfigured', 'input_pairing': 'realtime', 'autostart': False})
    problem = control.configure(str(tmp_path / 'missing.npz'))
    assert problem.startswith('configure refused: ') and control.problem == problem
    level, message, _ = control.health(0.0)
    assert level == ERROR and message == f'unconfigured: {problem}'
    assert control.rearm() == (False, 'unconfigured: nothing to re-arm (activate instead)')


def test_exact_pairing_inactive_then_active(genome):
    control = state('exact', autostart=True)
    assert control.configure(genome) is None and control.state == 'inactive'
    assert 'input_pairing exact: every joint state + IMU pair of equal stamp' in \
        control.ready_message(genome)
    level, message, values = control.health(0.0)
    assert level == OK and message.startswith('inactive: not armed, no commands; ')
    assert values['tilt_stop'] == values['soft_start'] == 'off (exact pairing)'
    assert values['autostart'] is True and values['genome'] == genome
    assert 'max_tilt_rad' not in values
    assert control.activate() is None and control.state == 'active'
    assert control.armed_message() == 'armed: the policy drives'
    assert control.rearm() == (False, 'exact pairing has no tilt stop')


def test_realtime_health_reports_inputs_tilt_and_timing(genome):
    control = state()
    control.configure(genome)
    level, message, values = control.health(0.0)
    assert level == WARN and message.startswith(
        'inactive: not armed, sending the safe command; ')
    assert values['joint_states_age_s'] == values['imu_age_s'] == 'none yet'
    assert values['max_joint_state_age_s'] == 0.1 and 'soft_start_fraction' in values
    feed(control.inputs, 1.0, imu=(LEVEL_QUAT, (0, 0, 0), (0, 0, 1.62)))
    control.loop.tick(1.0)
    level, message, values = control.health(1.01)
    assert (level, message) == (OK, 'inactive: not armed, sending the safe command; '
                                'inputs fresh')
    assert values['roll_rad'] == values['pitch_rad'] == '0.0000'
    feed(control.inputs, 1.02, imu=(TILTED_QUAT, (0, 0, 0), (0, 0, 1.62)))
    level, message, _ = control.health(1.03)
    assert level == WARN and message.endswith(': activation would be refused')
    problem = control.activate()
    assert problem.startswith('activate refused: ') and control.state == 'inactive'
    assert control.health(1.04)[0] == ERROR


def test_realtime_arming_stale_spells_and_the_genome_swap(genome, tmp_path):
    control = state()
    control.configure(genome)
    assert control.activate() is None and control.state == 'active'
    assert control.armed_message().startswith('armed: the policy drives (soft start over ')
    assert control.rearm() == (False, 'no stop latched')
    stale = control.loop.tick(0.0)
    assert stale.kind == 'stale' and control.fresh_message(stale, 0.0) is None
    feed(control.inputs, 0.5, imu=(LEVEL_QUAT, (0, 0, 0), (0, 0, 1.62)))
    tick = control.loop.tick(0.5)
    assert tick.kind == 'control'
    assert control.fresh_message(tick, 0.5) == 'inputs fresh after 0.50 s: control starts'
    assert control.fresh_message(control.loop.tick(0.52), 0.52) is None
    assert control.offer_genome(str(tmp_path / 'missing.npz')) is not None
    assert control.offer_genome(genome) is None and control.core.genome_pending
    control.deactivate()
    assert control.state == 'inactive' and not control.loop.armed
    control.released()
    assert control.loop is None and control.offer_genome(genome) is None
