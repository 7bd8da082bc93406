"""The controller node's ROS-free core: genome -> efforts without a simulator, and which
inputs make a control step (exact pairing, real time with age limits, bad readings)."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from lowg_rover_sim.spec import ACTUATED_JOINTS, ALL_ROVER_TASKS, rover_spec
from lowg_snn_controller import make_policy, save_genome
from lowg_snn_controller.input_monitor import (
    AgeLimits,
    BadReadingError,
    ExactPairing,
    joint_reading,
    LoopRate,
    RealtimePairing,
)
from lowg_snn_controller.rover_controller import RoverController

POSITION = np.arange(13) * 0.01 - 0.05
VELOCITY = np.arange(13) * -0.1 + 0.3
QUAT_XYZW, GYRO, ACCEL = (0.0, 0.1, 0.0, 0.995), (0.01, -0.02, 0.03), (0.1, 0.2, 1.62)
PERMUTATION = [12, 3, 7, 0, 11, 5, 1, 9, 2, 10, 6, 4, 8]


def write_genome(path, arch='rnn', task='moon', seed=0):
    policy = make_policy(arch, 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    return save_genome(path, genome, policy.description(), task, 0.0)


def permuted(drop=None):
    """The driver's message: joints in its own order (PERMUTATION), ``drop`` left out."""
    order = [i for i in PERMUTATION if ACTUATED_JOINTS[i] != drop]
    return [ACTUATED_JOINTS[i] for i in order], POSITION[order], VELOCITY[order]


def test_controller_package_imports_and_runs_without_mujoco_or_gymnasium(tmp_path):
    """The node's non-ROS core builds from a genome file with mujoco and gymnasium
    unimportable, loads no simulator module, and drives all 13 joints."""
    path = write_genome(tmp_path / 'best.npz')
    script = textwrap.dedent(f"""
        import pkgutil, sys
        sys.modules['mujoco'] = None
        sys.modules['gymnasium'] = None
        import numpy as np
        import lowg_snn_controller
        for module in pkgutil.iter_modules(lowg_snn_controller.__path__):
            __import__(f'lowg_snn_controller.{{module.name}}')
        from lowg_snn_controller.controller_node import ControllerNode
        from lowg_snn_controller.controller_main import main
        from lowg_snn_controller.rover_controller import RoverController
        core = RoverController.from_file({str(path)!r})
        efforts = core.efforts(np.linspace(-1, 1, 35))
        assert efforts.shape == (13,) and np.isfinite(efforts).all(), efforts
        assert 'mujoco' not in sys.modules or sys.modules['mujoco'] is None
        sim = sorted(m for m in sys.modules if m.startswith('lowg_rover_sim.'))
        print(' '.join(sim))
    """)
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    loaded = set(done.stdout.split())
    # the spec and what it reads its numbers with (the loader's ConfigError is the cli's
    # UserError), the genome file's write-then-rename, the parameter schema and its
    # declaration; nothing of the sim core
    assert loaded <= {'lowg_rover_sim.spec', 'lowg_rover_sim.config',
                      'lowg_rover_sim.base.typed_config', 'lowg_rover_sim.base.resources',
                      'lowg_rover_sim.base.cli', 'lowg_rover_sim.base.node_parameters',
                      'lowg_rover_sim.base.ros_parameters', 'lowg_rover_sim.base.atomic_write',
                      'lowg_rover_sim.base'}, loaded


@pytest.mark.parametrize('task', ALL_ROVER_TASKS)
def test_spec_effort_limits_are_the_models_ctrlrange(task):
    """Efforts are action * the spec's limits: the same bits as the sim's own product."""
    from lowg_rover_sim.tasks import make_task

    sim_task = make_task(task)
    spec = rover_spec()
    assert spec.joint_names == ACTUATED_JOINTS
    np.testing.assert_array_equal(spec.effort_limits_nm, sim_task.model.actuator_ctrlrange[:, 1])
    np.testing.assert_array_equal(-spec.effort_limits_nm,
                                  sim_task.model.actuator_ctrlrange[:, 0])
    assert spec.control_dt_s == sim_task.dt_s
    action = np.random.default_rng(0).uniform(-1, 1, (4, 13))
    assert spec.action_to_effort(action).tobytes() == sim_task.action_to_effort(action).tobytes()


def test_core_steps_the_policy_like_the_batch_evaluator(tmp_path):
    """One row, padded like the evaluator's: the efforts are action_to_effort of the
    policy's own steps, bit for bit, and start_episode returns to the initial state."""
    path = write_genome(tmp_path / 'best.npz')
    core = RoverController.from_file(str(path))
    policy, params = core.policy, core.params
    state = policy.initial_state(1, 1)
    observations = np.random.default_rng(1).normal(size=(5, 35))
    expected = []
    for obs in observations:
        action, state = policy.step(params, state, obs[None, None, :])
        expected.append(core.spec.action_to_effort(action[0, 0]))
    got = [core.efforts(obs) for obs in observations]
    assert np.array_equal(got, expected)
    assert core.start_episode() is None and core.episodes == 1
    assert np.array_equal([core.efforts(obs) for obs in observations], expected)


def test_core_refuses_a_genome_that_is_not_for_the_rover(tmp_path):
    policy = make_policy('mlp', 17, 6)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    path = save_genome(tmp_path / 'cheetah.npz', genome, policy.description(), 'halfcheetah',
                       0.0)
    with pytest.raises(ValueError, match=r"task 'halfcheetah' \(obs 17, action 6\).*rover"):
        RoverController.from_file(str(path))


def test_genome_swap_checked_at_once_and_taken_at_episode_start(tmp_path):
    core = RoverController.from_file(str(write_genome(tmp_path / 'a.npz')))
    other = write_genome(tmp_path / 'b.npz', seed=1)
    snn = write_genome(tmp_path / 'snn.npz', arch='snn')
    problem = core.offer_genome(str(snn))
    assert str(snn) in problem and 'the running rnn controller takes' in problem
    assert 'missing.npz' in core.offer_genome(str(tmp_path / 'missing.npz'))
    assert not core.genome_pending
    before = core.params
    assert core.offer_genome(str(other)) is None and core.genome_pending
    assert core.params is before  # not within the episode
    assert core.start_episode() == str(other)
    assert core.genome_path == str(other) and not core.genome_pending
    assert core.params is not before


def test_joint_reading_reorders_by_name_and_rejects_missing_or_non_finite():
    reading = joint_reading(*permuted())
    assert np.array_equal(reading.position, POSITION)
    assert np.array_equal(reading.velocity, VELOCITY)
    names, position, velocity = permuted()
    extra = joint_reading(names + ['camera_pan'], list(position) + [9.0],
                          list(velocity) + [9.0])
    assert np.array_equal(extra.position, POSITION)
    with pytest.raises(BadReadingError, match='lacks rear_left_elbow'):
        joint_reading(*permuted(drop='rear_left_elbow'))
    position = position.copy()
    position[names.index('wheel_joint')] = np.nan
    with pytest.raises(BadReadingError, match='non-finite joint position.*wheel_joint'):
        joint_reading(names, position, velocity)
    with pytest.raises(BadReadingError, match='13 joint names but 12 positions'):
        joint_reading(names, position[:12], velocity)


def feed(inputs, now_s, stamp=(1, 0), joints=None, imu=None):
    if joints is not False:
        inputs.on_joint_state(*(joints or permuted()), stamp, now_s)
    if imu is not False:
        inputs.on_imu(*(imu or (QUAT_XYZW, GYRO, ACCEL)), stamp, now_s)


def test_exact_pairing_by_stamp_one_step_per_pair_and_episodes_by_stamp():
    inputs = ExactPairing()
    inputs.on_joint_state(*permuted(), (0, 20_000_000), 0.0)
    assert inputs.pair() is None
    inputs.on_imu(QUAT_XYZW, GYRO, ACCEL, (0, 40_000_000), 0.0)  # another instant
    assert inputs.pair() is None
    inputs.on_joint_state(*permuted(), (0, 40_000_000), 0.0)
    step = inputs.pair()
    assert step.kind == 'control' and step.new_episode and step.stamp == (0, 40_000_000)
    assert np.array_equal(step.observation[:12], POSITION[:12])
    assert inputs.pair() is None  # each message is used once
    feed(inputs, 0.0, stamp=(0, 60_000_000))
    assert not inputs.pair().new_episode
    feed(inputs, 0.0, stamp=(0, 20_000_000))  # the sim reset: its clock went back
    assert inputs.pair().new_episode
    feed(inputs, 0.0, stamp=(0, 40_000_000), joints=permuted(drop='front_left_elbow'))
    step = inputs.pair()
    assert step.kind == 'skip' and 'front_left_elbow' in step.reason
    assert (inputs.counters.rejected_joint_states, inputs.counters.skipped_steps,
            inputs.counters.control_steps) == (1, 1, 3)


def test_realtime_stale_or_missing_input_stops_control_and_fresh_input_restarts_it():
    inputs = RealtimePairing(AgeLimits(joint_states_s=0.1, imu_s=0.05))
    step = inputs.tick(0.0)
    assert step.kind == 'stale' and 'no /joint_states yet' in step.reason
    feed(inputs, 0.0, imu=False)
    assert inputs.tick(0.01).reason == 'no /imu yet'
    feed(inputs, 0.02, joints=False)
    first = inputs.tick(0.03)
    assert first.kind == 'control' and first.new_episode
    assert not inputs.tick(0.05).new_episode
    # the IMU stops: within its 0.05 s the latest sample is used, then it is stale
    feed(inputs, 0.06, joints=None, imu=False)
    assert inputs.tick(0.065).kind == 'control'
    stale = inputs.tick(0.08)
    assert stale.kind == 'stale' and '/imu is 0.060 s old (limit 0.05 s)' in stale.reason
    assert inputs.tick(0.10).kind == 'stale'
    assert inputs.counters.stale_periods == 1 and inputs.counters.stale_steps == 4
    feed(inputs, 0.11)
    back = inputs.tick(0.12)
    assert back.kind == 'control' and back.new_episode
    assert np.array_equal(back.observation, first.observation)
    assert inputs.counters.control_steps == 4


def test_realtime_bad_latest_message_skips_the_step_and_ages_count_from_good_ones():
    inputs = RealtimePairing(AgeLimits(0.1, 0.1))
    feed(inputs, 0.0)
    assert inputs.tick(0.0).kind == 'control'
    nan_gyro = (np.nan, 0.0, 0.0)
    assert 'angular_velocity' in inputs.on_imu(QUAT_XYZW, nan_gyro, ACCEL, (2, 0), 0.01)
    skipped = inputs.tick(0.02)
    assert skipped.kind == 'skip' and 'IMU: non-finite IMU angular_velocity' in skipped.reason
    assert skipped.observation is None
    feed(inputs, 0.03, imu=False)
    inputs.on_imu(QUAT_XYZW, GYRO, (np.inf, 0, 0), (3, 0), 0.05)
    assert inputs.tick(0.06).kind == 'skip'
    # bad IMU samples keep coming: once the last good one is too old, the input is stale
    inputs.on_imu(QUAT_XYZW, nan_gyro, ACCEL, (4, 0), 0.09)
    assert inputs.tick(0.11).kind == 'stale'
    feed(inputs, 0.12)
    assert inputs.tick(0.13).new_episode
    counters = inputs.counters
    assert (counters.rejected_imu_samples, counters.skipped_steps, counters.stale_periods,
            counters.control_steps) == (3, 2, 1, 2)


def test_realtime_restart_starts_a_new_episode_at_the_next_control_step():
    inputs = RealtimePairing()
    feed(inputs, 0.0)
    assert inputs.tick(0.0).new_episode and not inputs.tick(0.02).new_episode
    inputs.restart()
    assert inputs.tick(0.04).new_episode and not inputs.tick(0.06).new_episode


def test_health_summary_reports_stale_and_events_since_the_last_report():
    inputs = RealtimePairing(AgeLimits(0.1, 0.1))
    ok, summary = inputs.health(0.0, inputs.snapshot())
    assert not ok and 'no /joint_states yet' in summary
    since = inputs.snapshot()
    feed(inputs, 0.0)
    inputs.tick(0.0)
    assert inputs.health(0.01, since) == (True, 'controlling')
    feed(inputs, 0.02, joints=permuted(drop='wheel_joint'))
    inputs.tick(0.03)
    ok, summary = inputs.health(0.04, since)
    assert not ok and summary == 'since the last report: 1 rejected joint states, ' \
        '1 skipped steps'


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), float('inf'), True, '0.1'])
def test_age_limits_must_be_positive_seconds(bad):
    with pytest.raises(ValueError, match='must be a number of seconds > 0'):
        AgeLimits(joint_states_s=bad)


def test_loop_rate_over_the_report_window():
    rate = LoopRate()
    assert np.isnan(rate.report(10.0))
    for _ in range(49):
        rate.step()
    assert rate.report(11.0) == pytest.approx(49.0)
