"""What stands between a genome and the rover's motors: the controller's safety logic.

ROS-free (numpy only): the controller node (:mod:`lowg_snn_controller.controller_node`)
and its ROS-free control loops (:mod:`lowg_snn_controller.control_loop`) call it; the
unit tests drive it with plain arrays.

- **The safe command** (:meth:`SafetyGuard.safe`): the one command sent for every fault
  (a node that is not armed, stale or bad input, a tilt stop, a non-finite effort): joint
  damping on the twelve leg joints, ``effort = -kd * joint velocity`` (``kd`` =
  ``safe_damping_nms_per_rad``), clipped to the effort limits; the reaction wheel gets
  zero effort (braking it would put its torque into the body, the opposite of what a
  stop wants). Damping needs a fresh joint velocity: with none (no joint state yet, or
  the latest older than its age limit) and with ``kd = 0`` the safe command is zero
  efforts.
- **Tilt stop** (:class:`SafetyGuard`, :func:`roll_pitch`): while armed, the IMU's
  orientation with ``|roll|`` or ``|pitch|`` beyond ``max_tilt_rad`` latches a stop: the
  safe command from that control step on, until the operator re-arms
  (:meth:`SafetyGuard.clear_stop`, refused while the rover is still tilted).
- **Soft start** (:meth:`SafetyGuard.shape`): after every return to the policy from the
  safe command (activation, re-arming, an episode start after stale input, a skipped
  step, a non-finite effort) the published effort is ``safe + a_k (policy - safe)``,
  ``a_k = min(1, k / N)`` at the k-th computed step (k = 1, 2, ...),
  ``N = round(soft_start_s / control step)``: it rises from the safe command to the
  policy's effort in ``soft_start_s`` (0: no ramp), never by more than ``1 / N`` of the
  difference per step.
- **Limits** (:meth:`SafetyGuard.shape`, :meth:`SafetyGuard.limit`): every effort is
  clipped to ``effort_limit_scale`` x the spec's limits; an effort that is NaN or
  infinite is never published: the step sends the safe command and is counted.
- **Loop timing** (:class:`LoopTiming`): the control loop's periods and the inputs' ages
  over a window, for ``/diagnostics``.

The tilt default, 0.6 rad (34 degrees), is chosen for this rover: a body 1 m tall, 1 m
long and 0.4 m wide whose legs leave the long sides near the corners (shoulders at
x = +-0.4 m), reach 0.8 m out sideways and 0.8 m down. The feet stand about 2 m apart
across the body but only 0.8 m apart along it, with the centre of mass some 0.85-0.95 m
above the soles, so the rover tips over its front or rear feet (pitch) past about
0.45-0.55 rad and over its side feet (roll) only past about 0.85 rad: pitch is the
axis that falls. Measured on the Moon (headless, 72 random SNN, RNN and MLP genomes, 1000
steps; ``|roll|``, ``|pitch|`` from the body quaternion): the episodes that did not fall
reached up to 0.55 rad of pitch and 0.33 rad of roll, and the pitch-overs touched the
ground with the body at 0.70-1.0 rad of pitch (the falls onto the back pass pi/2 and
read as roll ~pi). 0.6 rad sits between the two: above what a rocking gait that still
stands reaches, below the body's touchdown in a fall forward or back, and well inside
the roll margin; one limit for both axes keeps it one parameter. (G-Levine's
neural_controller for the Pupper stops at 0.52 rad.)
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math

import numpy as np

from lowg_rover_sim.spec import ACTUATED_JOINTS, WHEEL_JOINT


@dataclass(frozen=True)
class Setting:
    """One safety setting: the controller node declares it as a read-only double
    parameter with this default, inclusive range and description."""

    name: str
    default: float
    low: float
    high: float
    description: str


SETTINGS = (
    Setting('safe_damping_nms_per_rad', 5.0, 0.0, 100.0,
            'the safe command: leg joint damping, effort = -kd * velocity (N m s/rad, '
            'clipped to the effort limits; the wheel gets 0); 0: zero efforts'),
    Setting('max_tilt_rad', 0.6, 0.05, 3.14,
            'realtime: |roll| or |pitch| of the IMU orientation beyond this (rad) latches a '
            'tilt stop (the safe command until re-armed)'),
    Setting('soft_start_s', 1.5, 0.0, 10.0,
            'realtime: seconds over which the efforts ramp from the safe command to the '
            "policy's after every return from the safe command (0: no ramp)"),
    Setting('effort_limit_scale', 1.0, 0.01, 1.0,
            "every published effort is clipped to this fraction of the rover's effort "
            'limits (1: the limits themselves)'),
    Setting('timing_window_s', 10.0, 1.0, 3600.0,
            'realtime: the window (s) of the loop timing statistics on /diagnostics'),
)
"""The safety settings, in declaration order (the node's parameters of the same names)."""


@dataclass(frozen=True)
class SafetyConfig:
    """The values of :data:`SETTINGS` (defaults there); ValueError, one line, when a value
    is not a finite number within its range."""

    safe_damping_nms_per_rad: float = SETTINGS[0].default
    max_tilt_rad: float = SETTINGS[1].default
    soft_start_s: float = SETTINGS[2].default
    effort_limit_scale: float = SETTINGS[3].default
    timing_window_s: float = SETTINGS[4].default

    def __post_init__(self):
        ranges = {s.name: s for s in SETTINGS}
        for f in fields(self):
            value, setting = getattr(self, f.name), ranges[f.name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or not setting.low <= value <= setting.high:
                raise ValueError(f'{f.name} must be a number in [{setting.low:g}, '
                                 f'{setting.high:g}], got {value!r}')


def roll_pitch(orientation_xyzw) -> tuple[float, float]:
    """(roll, pitch), rad, of a quaternion (x, y, z, w) (ROS order): the roll-pitch-yaw
    (Z-Y-X) angles, roll in [-pi, pi], pitch in [-pi/2, pi/2]; normalised first."""
    x, y, z, w = (float(v) for v in orientation_xyzw)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not norm > 0.0:
        return 0.0, 0.0
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


def tilt_problem(orientation_xyzw, limit_rad: float) -> str | None:
    """Why ``orientation_xyzw`` is tilted past ``limit_rad`` (one line), or None."""
    roll, pitch = roll_pitch(orientation_xyzw)
    beyond = [f'{name} {value:+.3f} rad' for name, value in (('roll', roll), ('pitch', pitch))
              if abs(value) > limit_rad]
    if not beyond:
        return None
    return f'tilted: {" and ".join(beyond)} beyond the limit of {limit_rad:g} rad'


@dataclass
class SafetyCounters:
    """What the guard did so far (reported on ``/diagnostics``)."""

    safe_steps: int = 0          # control steps that sent the safe command
    nonfinite_efforts: int = 0   # steps whose policy efforts held a NaN/inf (never sent)
    clamped_steps: int = 0       # steps with an effort clipped to the limits
    tilt_stops: int = 0          # tilt stops latched
    ramps: int = 0               # soft starts begun


class SafetyGuard:
    """The safe command, the tilt latch, the soft start and the effort limits of one
    rover (see the module docstring).

    ``effort_limits_nm``: (13,) the spec's limits, ``joint_names`` their order;
    ``control_dt_s``: the control step; ``ramp``: apply the soft start (the realtime
    path; exact pairing passes False, see :mod:`lowg_snn_controller.control_loop`).
    """

    def __init__(self, effort_limits_nm, control_dt_s: float,
                 config: SafetyConfig | None = None, *, ramp: bool = True,
                 joint_names: tuple[str, ...] = ACTUATED_JOINTS):
        self.config = config or SafetyConfig()
        limits = np.asarray(effort_limits_nm, dtype=np.float64)
        self.limits = limits * self.config.effort_limit_scale if \
            self.config.effort_limit_scale != 1.0 else limits.copy()
        self._low = -self.limits
        self.damping = np.full(limits.shape, float(self.config.safe_damping_nms_per_rad))
        self.damping[[i for i, name in enumerate(joint_names) if name == WHEEL_JOINT]] = 0.0
        self.ramp_steps = max(1, round(self.config.soft_start_s / control_dt_s)) \
            if ramp and self.config.soft_start_s > 0 else 0
        self._ramp_k = self.ramp_steps  # no ramp under way until one is begun
        self.stop_reason: str | None = None
        self.counters = SafetyCounters()

    @property
    def safe_command_name(self) -> str:
        kd = self.config.safe_damping_nms_per_rad
        return f'leg damping {kd:g} N m s/rad' if kd > 0 else 'zero efforts'

    @property
    def ramp_fraction(self) -> float:
        """The last ramp factor ``a_k`` (1.0: no ramp under way)."""
        return 1.0 if self._ramp_k >= self.ramp_steps else self._ramp_k / self.ramp_steps

    # the safe command
    def safe(self, velocity=None) -> np.ndarray:
        """The safe command for joint ``velocity`` ((13,) rad/s, None: none fresh)."""
        if velocity is None or self.config.safe_damping_nms_per_rad == 0.0:
            return np.zeros(self.limits.shape)
        efforts = -self.damping * np.asarray(velocity, dtype=np.float64)
        efforts = np.clip(efforts, self._low, self.limits, out=efforts)
        efforts[~np.isfinite(efforts)] = 0.0
        return efforts + 0.0  # no -0.0

    def safe_step(self, velocity=None) -> np.ndarray:
        """A control step that sends the safe command: counted, and the next policy
        effort ramps again."""
        self.counters.safe_steps += 1
        self.restart_ramp()
        return self.safe(velocity)

    # the tilt latch
    def watch(self, orientation_xyzw) -> str | None:
        """Check an orientation (x, y, z, w; None: no IMU reading yet) while armed: the
        reason of a stop latched now (None: no new stop)."""
        if self.stop_reason is not None or orientation_xyzw is None:
            return None
        problem = tilt_problem(orientation_xyzw, self.config.max_tilt_rad)
        if problem is not None:
            self.stop_reason = f'tilt stop: {problem}'
            self.counters.tilt_stops += 1
        return None if problem is None else self.stop_reason

    @property
    def stopped(self) -> bool:
        return self.stop_reason is not None

    def clear_stop(self, orientation_xyzw) -> str | None:
        """Re-arm: clear a latched stop and begin a soft start; refused (the reason) while
        ``orientation_xyzw`` is still tilted."""
        if orientation_xyzw is not None:
            problem = tilt_problem(orientation_xyzw, self.config.max_tilt_rad)
            if problem is not None:
                return f'the rover is still {problem}'
        self.stop_reason = None
        self.restart_ramp()
        return None

    # soft start and limits
    def restart_ramp(self) -> None:
        """The next policy effort is the first of a soft start."""
        if self.ramp_steps and self._ramp_k != 0:
            self._ramp_k = 0
            self.counters.ramps += 1

    def limit(self, efforts: np.ndarray, velocity=None) -> tuple[np.ndarray, str | None]:
        """``efforts`` clipped to the limits, or the safe command when they are not all
        finite; (efforts, the reason of a non-finite step or None). Finite efforts within
        the limits come back with the same bits."""
        if not np.isfinite(efforts).all():
            self.counters.nonfinite_efforts += 1
            bad = [ACTUATED_JOINTS[i] for i in np.flatnonzero(~np.isfinite(efforts))]
            return self.safe_step(velocity), \
                f'non-finite policy effort (NaN/inf) for {", ".join(bad)}'
        out = np.clip(efforts, self._low, self.limits)
        if (out != efforts).any():
            self.counters.clamped_steps += 1
        return out, None

    def shape(self, policy_efforts: np.ndarray, velocity=None) -> tuple[np.ndarray, str | None]:
        """The published effort of a computed step: the soft start's blend of the safe
        command and ``policy_efforts``, then :meth:`limit`."""
        if not np.isfinite(policy_efforts).all():
            return self.limit(policy_efforts, velocity)
        if self._ramp_k < self.ramp_steps:
            self._ramp_k += 1
            a = self._ramp_k / self.ramp_steps
            if a < 1.0:
                safe = self.safe(velocity)
                policy_efforts = safe + a * (policy_efforts - safe)
        return self.limit(policy_efforts, velocity)


class _Ring:
    """The last ``size`` (time, value) pairs."""

    def __init__(self, size: int):
        self.times = np.full(size, np.nan)  # never in a window
        self.values = np.zeros(size)
        self.count = 0

    def add(self, time_s: float, value: float) -> None:
        i = self.count % self.values.size
        self.times[i], self.values[i] = time_s, value
        self.count += 1

    def since(self, start_s: float) -> np.ndarray:
        """The values added at or after ``start_s``."""
        return self.values[self.times >= start_s]


def _ms(value: float) -> str:
    return 'none yet' if value is None or not math.isfinite(value) else f'{value * 1e3:.3f}'


class LoopTiming:
    """The control loop's timing over the last ``window_s`` seconds: the period between
    consecutive steps (its mean, median, 99th percentile and worst deviation from
    ``period_s``), missed deadlines (a period of ``p`` nominal periods counts
    ``round(p) - 1``: steps that came more than half a period late or not at all, as a
    timer that keeps to its grid skips them), the inputs' ages at the moment of the step
    and the time a step took. Totals since the start as well. A period belongs to the
    window of the step that ends it."""

    def __init__(self, period_s: float, window_s: float):
        if not period_s > 0 or not window_s >= period_s:
            raise ValueError(f'period {period_s!r} s / window {window_s!r} s')
        self.period_s = float(period_s)
        self.window_s = float(window_s)
        size = int(math.ceil(1.1 * window_s / period_s)) + 2  # steps never come faster
        self._periods = _Ring(size)
        self._ages = {'joint_states': _Ring(size), 'imu': _Ring(size)}
        self._compute = _Ring(size)
        self._last_s: float | None = None
        self.steps = 0
        self.missed_total = 0
        self.worst_deviation_total_s = 0.0

    def tick(self, now_s: float, ages_s: dict[str, float | None] | None = None) -> None:
        """A control step began at ``now_s`` (monotonic s); ``ages_s``: each input's age
        then (None: none yet, not recorded)."""
        if self._last_s is not None:
            period = now_s - self._last_s
            self._periods.add(now_s, period)
            self.missed_total += max(0, round(period / self.period_s) - 1)
            self.worst_deviation_total_s = max(self.worst_deviation_total_s,
                                               abs(period - self.period_s))
        self._last_s = now_s
        self.steps += 1
        for name, age in (ages_s or {}).items():
            if age is not None and name in self._ages:
                self._ages[name].add(now_s, age)

    def computed(self, seconds: float) -> None:
        """The step that began last took ``seconds`` (input to publish)."""
        self._compute.add(self._last_s if self._last_s is not None else 0.0, seconds)

    def summary(self, now_s: float | None = None) -> dict[str, object]:
        """The figures over the window that ends at ``now_s`` (default: the last step),
        as ``/diagnostics`` reports them (ms, counts)."""
        end = self._last_s if now_s is None else now_s
        start = -np.inf if end is None else end - self.window_s
        periods = self._periods.since(start)
        out: dict[str, object] = {'timing_window_s': self.window_s,
                                  'timing_window_periods': periods.size,
                                  'nominal_period_ms': _ms(self.period_s)}
        if periods.size:
            deviation = np.abs(periods - self.period_s)
            missed = np.maximum(np.round(periods / self.period_s) - 1, 0)
            out.update({
                'period_mean_ms': _ms(periods.mean()),
                'period_p50_ms': _ms(np.percentile(periods, 50)),
                'period_p99_ms': _ms(np.percentile(periods, 99)),
                'period_worst_deviation_ms': _ms(deviation.max()),
                'missed_deadlines': int(missed.sum()),
            })
        else:
            out.update(dict.fromkeys(('period_mean_ms', 'period_p50_ms', 'period_p99_ms',
                                      'period_worst_deviation_ms'), 'none yet'))
            out['missed_deadlines'] = 0
        out['missed_deadlines_total'] = self.missed_total
        out['period_worst_deviation_total_ms'] = _ms(self.worst_deviation_total_s) \
            if self.steps > 1 else 'none yet'
        for name, ring in (*self._ages.items(), ('step_compute', self._compute)):
            values = ring.since(start)
            prefix = f'{name}_age' if name != 'step_compute' else name
            if values.size:
                out[f'{prefix}_p50_ms'] = _ms(np.percentile(values, 50))
                out[f'{prefix}_p99_ms'] = _ms(np.percentile(values, 99))
                out[f'{prefix}_max_ms'] = _ms(values.max())
            else:
                for stat in ('p50', 'p99', 'max'):
                    out[f'{prefix}_{stat}_ms'] = 'none yet'
        return out
