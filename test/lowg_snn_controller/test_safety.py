"""The controller's safety logic without ROS: the safe command, the tilt latch, the soft
start, the effort limits, non-finite efforts, the loop timing figures, and the two
control loops that use them (lowg_snn_controller.safety, .control_loop)."""
import math

import numpy as np
import pytest

from lowg_rover_sim.spec import ACTUATED_JOINTS, rover_spec, WHEEL_JOINT
from lowg_snn_controller import make_policy, save_genome
from lowg_snn_controller.control_loop import ExactLoop, RealtimeLoop
from lowg_snn_controller.input_monitor import AgeLimits, ExactPairing, RealtimePairing
from lowg_snn_controller.rover_controller import RoverController
from lowg_snn_controller.safety import (
    LoopTiming,
    roll_pitch,
    SafetyConfig,
    SafetyGuard,
    SETTINGS,
    tilt_problem,
)

SPEC = rover_spec()
LIMITS = SPEC.effort_limits_nm
DT = SPEC.control_dt_s
VELOCITY = np.linspace(-9.0, 9.0, 13)  # rad/s; at kd 10 the fastest ask for more than 60 N m
LEVEL = (0.0, 0.0, 0.0, 1.0)


def quat_about(axis, angle):
    """(x, y, z, w) of a rotation by ``angle`` about ``axis`` (0 x, 1 y, 2 z)."""
    q = [0.0, 0.0, 0.0, math.cos(angle / 2)]
    q[axis] = math.sin(angle / 2)
    return tuple(q)


def test_settings_defaults_and_ranges():
    config = SafetyConfig()
    assert {s.name: s.default for s in SETTINGS} == vars(config)
    assert config.max_tilt_rad == 0.6 and config.soft_start_s == 1.5
    for s in SETTINGS:
        assert s.low <= s.default <= s.high and s.description
    with pytest.raises(ValueError, match=r'max_tilt_rad must be a number in \[0.05, 3.14\]'):
        SafetyConfig(max_tilt_rad=0.0)
    with pytest.raises(ValueError, match='soft_start_s'):
        SafetyConfig(soft_start_s=math.nan)
    with pytest.raises(ValueError, match='effort_limit_scale'):
        SafetyConfig(effort_limit_scale=True)


def test_safe_command_is_leg_damping_within_the_limits_and_zero_without_velocity():
    guard = SafetyGuard(LIMITS, DT, SafetyConfig(safe_damping_nms_per_rad=10.0))
    safe = guard.safe(VELOCITY)
    wheel = ACTUATED_JOINTS.index(WHEEL_JOINT)
    expected = np.clip(-10.0 * VELOCITY, -LIMITS, LIMITS)
    expected[wheel] = 0.0
    np.testing.assert_array_equal(safe, expected)
    assert np.all(np.abs(safe) <= LIMITS) and (np.abs(safe) == LIMITS).any()  # some clipped
    assert not np.signbit(safe[safe == 0.0]).any()  # no -0.0
    np.testing.assert_array_equal(guard.safe(None), np.zeros(13))
    off = SafetyGuard(LIMITS, DT, SafetyConfig(safe_damping_nms_per_rad=0.0))
    np.testing.assert_array_equal(off.safe(VELOCITY), np.zeros(13))
    assert off.safe_command_name == 'zero efforts'
    assert guard.safe_command_name == 'leg damping 10 N m s/rad'


@pytest.mark.parametrize(('q', 'roll', 'pitch'), [
    (LEVEL, 0.0, 0.0),
    (quat_about(0, 0.3), 0.3, 0.0),
    (quat_about(1, -0.4), 0.0, -0.4),
    (quat_about(0, math.pi), math.pi, 0.0),   # on its back
    (quat_about(2, 1.0), 0.0, 0.0),           # yaw alone is no tilt
])
def test_roll_pitch(q, roll, pitch):
    r, p = roll_pitch(q)
    assert abs(abs(r) - abs(roll)) < 1e-9 and abs(p - pitch) < 1e-9
    assert roll_pitch(tuple(2 * v for v in q)) == pytest.approx((r, p))  # not normalised


def test_tilt_problem_names_the_axis_and_the_limit():
    assert tilt_problem(quat_about(0, 0.59), 0.6) is None
    assert tilt_problem(quat_about(1, 0.61), 0.6) == \
        'tilted: pitch +0.610 rad beyond the limit of 0.6 rad'
    assert 'roll +3.142 rad' in tilt_problem(quat_about(0, math.pi), 0.6)


def test_tilt_latches_until_cleared_and_clearing_is_refused_while_tilted():
    guard = SafetyGuard(LIMITS, DT)
    assert guard.watch(None) is None and guard.watch(LEVEL) is None and not guard.stopped
    reason = guard.watch(quat_about(1, 0.7))
    assert reason.startswith('tilt stop: tilted: pitch +0.700') and guard.stopped
    assert guard.watch(quat_about(1, 0.9)) is None  # already latched: no new stop
    assert guard.watch(LEVEL) is None and guard.stopped  # level again: still latched
    assert 'still tilted' in guard.clear_stop(quat_about(1, 0.7))
    assert guard.stopped
    assert guard.clear_stop(LEVEL) is None and not guard.stopped
    assert guard.counters.tilt_stops == 1


def test_soft_start_ramps_from_the_safe_command_in_soft_start_s():
    guard = SafetyGuard(LIMITS, DT, SafetyConfig(soft_start_s=1.0))
    assert guard.ramp_steps == 50
    policy = LIMITS * np.linspace(-1, 1, 13)
    safe = guard.safe(VELOCITY)
    guard.restart_ramp()
    out = []
    for k in range(1, 61):
        efforts, problem = guard.shape(policy, VELOCITY)
        assert problem is None
        out.append(efforts)
        a = min(1.0, k / 50)
        expected = policy if a == 1.0 else safe + a * (policy - safe)
        np.testing.assert_array_equal(efforts, expected)
    out = np.array(out)
    steps = np.abs(np.diff(np.vstack([safe, out]), axis=0))
    assert np.all(steps <= np.abs(policy - safe) / 50 + 1e-12)  # never more than 1/N a step
    np.testing.assert_array_equal(out[49:], np.tile(policy, (11, 1)))  # full, same bits
    assert guard.ramp_fraction == 1.0


def test_no_ramp_when_off_or_on_the_exact_path():
    for guard in (SafetyGuard(LIMITS, DT, SafetyConfig(soft_start_s=0.0)),
                  SafetyGuard(LIMITS, DT, ramp=False)):
        guard.restart_ramp()
        policy = LIMITS * 0.5
        np.testing.assert_array_equal(guard.shape(policy, VELOCITY)[0], policy)


def test_limits_clip_count_and_keep_the_bits_of_efforts_within():
    guard = SafetyGuard(LIMITS, DT, ramp=False)
    within = LIMITS * np.sin(np.linspace(-3, 3, 13))
    out, problem = guard.limit(within)
    assert problem is None and out.tobytes() == within.tobytes()
    assert guard.counters.clamped_steps == 0
    out, _ = guard.limit(LIMITS * 7.0)
    np.testing.assert_array_equal(out, LIMITS)
    assert guard.counters.clamped_steps == 1
    scaled = SafetyGuard(LIMITS, DT, SafetyConfig(effort_limit_scale=0.25), ramp=False)
    np.testing.assert_array_equal(scaled.limit(-LIMITS)[0], -0.25 * LIMITS)


def test_non_finite_efforts_are_never_sent():
    guard = SafetyGuard(LIMITS, DT)
    bad = LIMITS * 0.5
    bad[[2, 12]] = [math.nan, math.inf]
    efforts, problem = guard.shape(bad, VELOCITY)
    np.testing.assert_array_equal(efforts, guard.safe(VELOCITY))
    assert problem == f'non-finite policy effort (NaN/inf) for {ACTUATED_JOINTS[2]}, ' \
        f'{WHEEL_JOINT}'
    assert guard.counters.nonfinite_efforts == 1 and guard.counters.safe_steps == 1


def test_loop_timing_figures():
    timing = LoopTiming(0.02, window_s=2.5)
    assert timing.summary()['period_mean_ms'] == 'none yet'
    t = 100.0
    periods = [0.02] * 90 + [0.021] * 5 + [0.041, 0.062, 0.015, 0.025, 0.02]  # 2.059 s
    timing.tick(t, {'joint_states': 0.004, 'imu': None})
    for p in periods:
        t += p
        timing.tick(t, {'joint_states': 0.004, 'imu': 0.001})
        timing.computed(0.0005)
    figures = timing.summary()
    assert figures['timing_window_periods'] == 100 and figures['timing_window_s'] == 2.5
    assert figures['period_mean_ms'] == f'{np.mean(periods) * 1e3:.3f}'
    assert figures['period_p50_ms'] == '20.000'
    assert figures['period_worst_deviation_ms'] == '42.000'
    assert figures['missed_deadlines'] == 1 + 2  # 41 ms: one step missed; 62 ms: two
    assert figures['missed_deadlines_total'] == 3
    assert figures['joint_states_age_max_ms'] == '4.000'
    assert figures['imu_age_p50_ms'] == '1.000'
    assert figures['step_compute_p99_ms'] == '0.500'
    for _ in range(130):  # 2.6 s on: the window has moved past them; the totals stay
        t += 0.02
        timing.tick(t)
    figures = timing.summary()
    assert figures['timing_window_periods'] in (125, 126)  # 2.5 s of 20 ms periods
    assert figures['missed_deadlines'] == 0 and figures['missed_deadlines_total'] == 3
    assert figures['period_worst_deviation_ms'] == '0.000'
    assert figures['period_worst_deviation_total_ms'] == '42.000'
    assert figures['joint_states_age_max_ms'] == 'none yet'  # none recorded in the window
    # a window in time, not in steps: a stalled loop's gap is in it
    t += 0.5
    timing.tick(t)
    assert timing.summary(t + 0.01)['missed_deadlines'] == 24
    with pytest.raises(ValueError):
        LoopTiming(0.02, 0.01)


# the loops, with a real genome and the controller's core

POSITION = np.arange(13) * 0.01 - 0.05
VEL = np.arange(13) * -0.1 + 0.3
GYRO, ACCEL = (0.01, -0.02, 0.03), (0.1, 0.2, 1.62)


@pytest.fixture(scope='module')
def genome(tmp_path_factory):
    policy = make_policy('rnn', 35, 13)
    path = tmp_path_factory.mktemp('g') / 'rnn.npz'
    return save_genome(path, policy.init_genomes(np.random.default_rng(0), 1)[0],
                       policy.description(), 'moon', 0.0)


def feed(inputs, now, q=LEVEL):
    assert inputs.on_joint_state(ACTUATED_JOINTS, POSITION, VEL, (0, 0), now) is None
    assert inputs.on_imu(q, GYRO, ACCEL, (0, 0), now) is None


def policy_sequence(genome, steps, q=LEVEL):
    from lowg_snn_controller.input_monitor import imu_reading, joint_reading, observation

    core = RoverController.from_file(str(genome))
    core.start_episode()
    obs = observation(joint_reading(ACTUATED_JOINTS, POSITION, VEL), imu_reading(q, GYRO, ACCEL))
    return [core.efforts(obs) for _ in range(steps)]


def test_realtime_loop_unarmed_armed_ramped_tilted_rearmed(genome):
    config = SafetyConfig(soft_start_s=0.1)  # 5 steps
    loop = RealtimeLoop(RoverController.from_file(str(genome)),
                        RealtimePairing(AgeLimits(0.1, 0.1)), config)
    safe = loop.guard.safe(VEL)
    now = 10.0
    tick = loop.tick(now)  # nothing yet, not armed
    assert tick.kind == 'unarmed'
    np.testing.assert_array_equal(tick.efforts, np.zeros(13))
    feed(loop.inputs, now)
    for _ in range(3):  # not armed: the safe command for as long as it lasts
        now += DT
        feed(loop.inputs, now)
        tick = loop.tick(now)
        assert tick.kind == 'unarmed'
        np.testing.assert_array_equal(tick.efforts, safe)
    assert loop.arm() is None
    expected = policy_sequence(genome, 12)
    for k in range(12):
        now += DT
        feed(loop.inputs, now)
        tick = loop.tick(now)
        assert tick.kind == 'control' and tick.new_episode == (k == 0)
        a = min(1.0, (k + 1) / 5)
        want = expected[k] if a == 1.0 else safe + a * (expected[k] - safe)
        np.testing.assert_array_equal(tick.efforts, np.clip(want, -LIMITS, LIMITS))
    # a tilt past the limit: the very next step sends the safe command, latched
    now += DT
    feed(loop.inputs, now, quat_about(1, 0.65))
    tick = loop.tick(now)
    assert tick.kind == 'stopped' and tick.new_stop and 'pitch +0.650' in tick.reason
    np.testing.assert_array_equal(tick.efforts, safe)
    for _ in range(3):  # level again: still stopped
        now += DT
        feed(loop.inputs, now)
        tick = loop.tick(now)
        assert tick.kind == 'stopped' and not tick.new_stop
        np.testing.assert_array_equal(tick.efforts, safe)
    assert loop.rearm() is None  # level: re-armed, a new episode, soft-started
    now += DT
    feed(loop.inputs, now)
    tick = loop.tick(now)
    assert tick.kind == 'control' and tick.new_episode
    np.testing.assert_array_equal(tick.efforts, safe + 0.2 * (expected[0] - safe))
    loop.disarm()
    now += DT
    feed(loop.inputs, now)
    assert loop.tick(now).kind == 'unarmed'
    # tilted while disarmed: activation refused
    now += DT
    feed(loop.inputs, now, quat_about(0, 1.0))
    assert 'still tilted: roll +1.000' in loop.arm() and not loop.armed


def test_realtime_loop_stale_input_is_the_safe_command_then_a_new_soft_start(genome):
    loop = RealtimeLoop(RoverController.from_file(str(genome)),
                        RealtimePairing(AgeLimits(0.1, 0.05)), SafetyConfig(soft_start_s=0.0))
    assert loop.arm() is None
    now = 0.0
    feed(loop.inputs, now)
    assert loop.tick(now).kind == 'control'
    # the IMU goes quiet, the joints keep coming: damping on the fresh joint velocities
    for _ in range(5):
        now += DT
        loop.inputs.on_joint_state(ACTUATED_JOINTS, POSITION, VEL, (0, 0), now)
        tick = loop.tick(now)
    assert tick.kind == 'stale' and '/imu is' in tick.reason
    np.testing.assert_array_equal(tick.efforts, loop.guard.safe(VEL))
    # both quiet: no fresh velocity, zero efforts
    now += 0.2
    tick = loop.tick(now)
    assert tick.kind == 'stale'
    np.testing.assert_array_equal(tick.efforts, np.zeros(13))
    now += DT
    feed(loop.inputs, now)
    tick = loop.tick(now)
    assert tick.kind == 'control' and tick.new_episode
    np.testing.assert_array_equal(tick.efforts, policy_sequence(genome, 1)[0])


def test_realtime_loop_non_finite_effort_sends_the_safe_command_and_restarts(genome):
    core = RoverController.from_file(str(genome))
    loop = RealtimeLoop(core, RealtimePairing(), SafetyConfig(soft_start_s=0.0))
    loop.arm()
    real_efforts = core.efforts
    core.efforts = lambda obs: np.full(13, math.nan)  # a broken policy
    feed(loop.inputs, 0.0)
    tick = loop.tick(0.0)
    assert tick.kind == 'nonfinite' and 'NaN/inf' in tick.reason
    np.testing.assert_array_equal(tick.efforts, loop.guard.safe(VEL))
    core.efforts = real_efforts
    feed(loop.inputs, DT)
    tick = loop.tick(DT)
    assert tick.kind == 'control' and tick.new_episode
    assert loop.guard.counters.nonfinite_efforts == 1


def test_exact_loop_keeps_the_policy_bits_and_sends_nothing_unarmed(genome):
    loop = ExactLoop(RoverController.from_file(str(genome)), ExactPairing())
    inputs = loop.inputs
    feed(inputs, 0.0)
    assert loop.step(inputs.pair()) is None  # not armed: no command
    loop.arm()
    expected = policy_sequence(genome, 30, q=quat_about(1, 1.2))  # tilted: no stop here
    for k in range(30):
        inputs.on_joint_state(ACTUATED_JOINTS, POSITION, VEL, (1, k), 0.0)
        inputs.on_imu(quat_about(1, 1.2), GYRO, ACCEL, (1, k), 0.0)
        tick = loop.step(inputs.pair())
        assert tick.kind == 'control' and tick.new_episode == (k == 0)
        assert tick.efforts.tobytes() == expected[k].tobytes()
    assert not loop.guard.stopped and loop.guard.counters.safe_steps == 0
