"""The controller's inputs: which joint state and IMU sample make a control step, and when.

ROS-free: readings come in as plain arrays and stamps, decisions go out as plain values;
the controller node only converts messages. Two ways to pair the inputs
(``input_pairing``):

- ``exact`` (:class:`ExactPairing`): a joint state and an IMU sample with the same header
  stamp make one step, the moment the second arrives: lockstep evaluation, where the sim
  stamps both with its own clock and waits for the answer, bit-identical to the headless
  run. A pair stamped at or before the previous one (the sim's clock goes back to 0 at
  each reset) starts a new episode.
- ``realtime`` (:class:`RealtimePairing`): the controller's own clock calls
  :meth:`RealtimePairing.tick` once per control step; each tick uses the latest joint
  state and the latest IMU sample, each no older than its age limit. Ages are measured
  from a message's arrival on the controller's monotonic clock, so the drivers' clocks
  need not agree with the controller's; stamps are not compared. Drivers may publish
  faster, slower, or unevenly.

Readings are checked on arrival (:func:`joint_reading`, :func:`imu_reading`): joints are
put in ``ACTUATED_JOINTS`` order by name (the driver's order is free); a joint missing,
a length that does not match, or a NaN/inf value rejects the message (counted). A step
whose latest message of either input was rejected is skipped (counted): its data never
reaches the network. In real time, an input whose latest good reading is older than its
limit (or that never came) is stale: the step is a stale step, and the node sends the
safe command (:mod:`lowg_snn_controller.safety`); the first step with fresh input again
starts a new episode.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import math

import numpy as np

from lowg_rover_sim.spec import ACTUATED_JOINTS, observation_from_readings

PAIRINGS = ('realtime', 'exact')
"""``input_pairing`` values; the first is the default (a rover's drivers)."""


class BadReadingError(ValueError):
    """A message that cannot be used as a reading; the message says why, in one line."""


@dataclass(frozen=True)
class JointReading:
    """Joint positions and velocities, (13,) float64 each, ``ACTUATED_JOINTS`` order."""

    position: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ImuReading:
    """IMU fields: orientation (x, y, z, w), angular velocity (3,) rad/s, linear
    acceleration (3,) m/s^2, float64."""

    orientation_xyzw: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


def joint_reading(names, position, velocity,
                  joint_order: tuple[str, ...] = ACTUATED_JOINTS) -> JointReading:
    """The reading of a JointState's ``name``/``position``/``velocity`` fields, reordered
    by name into ``joint_order`` (extra joints are ignored). BadReadingError: a joint of
    ``joint_order`` missing, fields of different lengths, a NaN or an infinity."""
    names = list(names)
    try:
        values = np.array((position, velocity), dtype=np.float64)  # (2, joints)
    except ValueError:  # of different lengths
        values = None
    if values is None or values.shape != (2, len(names)):
        raise BadReadingError(f'{len(names)} joint names but {len(position)} positions and '
                              f'{len(velocity)} velocities (expected one of each per name)')
    if names != list(joint_order):
        missing = [name for name in joint_order if name not in names]
        if missing:
            raise BadReadingError(f'joint state lacks {", ".join(missing)} (expected all of '
                                  f'{len(joint_order)} actuated joints, any order)')
        values = values[:, [names.index(name) for name in joint_order]]
    if not np.isfinite(values).all():
        for field_name, row in zip(('position', 'velocity'), values):
            bad = [joint_order[i] for i in np.flatnonzero(~np.isfinite(row))]
            if bad:
                raise BadReadingError(f'non-finite joint {field_name} (NaN/inf) for '
                                      f'{", ".join(bad)}')
    return JointReading(values[0], values[1])


def imu_reading(orientation_xyzw, angular_velocity, linear_acceleration) -> ImuReading:
    """The reading of an Imu's fields. BadReadingError: a NaN or an infinity in any."""
    values = np.array((*orientation_xyzw, *angular_velocity, *linear_acceleration),
                      dtype=np.float64)
    if values.shape != (10,):
        raise BadReadingError(f'{values.size} IMU values, expected 4 + 3 + 3')
    reading = ImuReading(values[0:4], values[4:7], values[7:10])
    if not np.isfinite(values).all():
        for field_name, part in (('orientation', reading.orientation_xyzw),
                                 ('angular_velocity', reading.angular_velocity),
                                 ('linear_acceleration', reading.linear_acceleration)):
            if not np.isfinite(part).all():
                raise BadReadingError(f'non-finite IMU {field_name} (NaN/inf)')
    return reading


def observation(joints: JointReading, imu: ImuReading) -> np.ndarray:
    """The policy's (35,) observation (the spec's layout), bit-identical to the sim's."""
    return observation_from_readings(joints.position, joints.velocity, imu.orientation_xyzw,
                                     imu.angular_velocity, imu.linear_acceleration)


@dataclass
class InputCounters:
    """What happened to the inputs so far (the node reports them on ``/diagnostics``)."""

    joint_states: int = 0          # joint-state messages received
    imu_samples: int = 0           # IMU messages received
    rejected_joint_states: int = 0  # ... of which rejected (missing joint, NaN/inf, sizes)
    rejected_imu_samples: int = 0
    control_steps: int = 0         # steps that computed a command
    skipped_steps: int = 0         # steps skipped: the latest message of an input was bad
    stale_steps: int = 0           # real time: steps with an input stale or missing
    stale_periods: int = 0         # real time: times control stopped for stale input


@dataclass(frozen=True)
class Step:
    """What one control step does.

    ``kind``: ``'control'`` (compute a command from ``observation``, (35,), first
    starting a new episode if ``new_episode``), ``'skip'`` (no command from this data:
    ``reason`` says which message was bad) or ``'stale'`` (real time: an input is stale or
    missing, ``reason`` says which and how old; the node sends the safe command).
    ``stamp``: exact pairing, the pair's header stamp ``(sec, nanosec)``.
    """

    kind: str
    observation: np.ndarray | None = None
    new_episode: bool = False
    reason: str = ''
    stamp: tuple[int, int] | None = None


@dataclass
class _Latest:
    """The latest message of one input: its reading, or why it was rejected."""

    reading: object = None       # JointReading / ImuReading of the latest good message
    received_s: float | None = None  # arrival of that good message (monotonic s)
    problem: str | None = None   # why the latest message was rejected (None: it was good)
    stamp: tuple[int, int] | None = None  # header stamp of the latest message

    def take(self, parse, stamp, now_s, *fields) -> str | None:
        self.stamp = stamp
        try:
            self.reading = parse(*fields)
        except BadReadingError as error:
            self.problem = str(error)
            return self.problem
        self.problem = None
        self.received_s = now_s
        return None


class _Inputs:
    """Both inputs' latest messages and the counters (shared by the two pairings)."""

    def __init__(self, joint_order: tuple[str, ...] = ACTUATED_JOINTS):
        self.joint_order = tuple(joint_order)
        self.counters = InputCounters()
        self.joints = _Latest()
        self.imu = _Latest()

    def _joint_reading(self, names, position, velocity):
        return joint_reading(names, position, velocity, self.joint_order)

    def on_joint_state(self, names, position, velocity, stamp: tuple[int, int],
                       now_s: float) -> str | None:
        """A joint-state message arrived at ``now_s`` (monotonic s); the reason it was
        rejected, or None."""
        self.counters.joint_states += 1
        problem = self.joints.take(self._joint_reading, stamp, now_s, names, position,
                                   velocity)
        self.counters.rejected_joint_states += problem is not None
        return problem

    def on_imu(self, orientation_xyzw, angular_velocity, linear_acceleration,
               stamp: tuple[int, int], now_s: float) -> str | None:
        """An IMU message arrived at ``now_s``; the reason it was rejected, or None."""
        self.counters.imu_samples += 1
        problem = self.imu.take(imu_reading, stamp, now_s, orientation_xyzw,
                                angular_velocity, linear_acceleration)
        self.counters.rejected_imu_samples += problem is not None
        return problem

    def _bad_step(self) -> Step | None:
        problems = [f'{what}: {latest.problem}' for what, latest in
                    (('joint state', self.joints), ('IMU', self.imu))
                    if latest.problem is not None]
        if not problems:
            return None
        self.counters.skipped_steps += 1
        return Step('skip', reason='; '.join(problems))

    def stale_reason(self, now_s: float) -> str | None:
        """Why the inputs are stale at ``now_s`` (None: they are not)."""
        return None

    def health(self, now_s: float, since: InputCounters) -> tuple[bool, str]:
        """(ok, one-line summary) at ``now_s``: not ok while an input is stale, or when
        messages were rejected or steps skipped or stale since the counters ``since``."""
        now, then = asdict(self.counters), asdict(since)
        events = [f'{now[key] - then[key]} {key.replace("_", " ")}' for key in
                  ('rejected_joint_states', 'rejected_imu_samples', 'skipped_steps',
                   'stale_steps') if now[key] > then[key]]
        stale = self.stale_reason(now_s)
        if stale is not None:
            return False, f'stale input, sending the safe command: {stale}'
        if events:
            return False, 'since the last report: ' + ', '.join(events)
        if self.counters.control_steps == then['control_steps']:
            return True, 'waiting for input'
        return True, 'controlling'

    def snapshot(self) -> InputCounters:
        """A copy of the counters as they are now."""
        return replace(self.counters)

    def ages_s(self, now_s: float) -> dict[str, float | None]:
        """Seconds since each input's latest good reading arrived (None: none yet)."""
        return {name: None if latest.received_s is None else now_s - latest.received_s
                for name, latest in (('joint_states', self.joints), ('imu', self.imu))}


class ExactPairing(_Inputs):
    """Pairs by identical header stamps (see the module docstring): :meth:`pair` after
    each message gives the step it completes, or None while its other half is on its
    way."""

    mode = 'exact'

    def __init__(self, joint_order: tuple[str, ...] = ACTUATED_JOINTS):
        super().__init__(joint_order)
        self._last_stamp: tuple[int, int] | None = None
        self._waiting = {'joints': False, 'imu': False}

    def on_joint_state(self, *args, **kwargs):
        self._waiting['joints'] = True
        return super().on_joint_state(*args, **kwargs)

    def on_imu(self, *args, **kwargs):
        self._waiting['imu'] = True
        return super().on_imu(*args, **kwargs)

    def pair(self) -> Step | None:
        """The step made by the latest joint state and IMU sample if both are unused and
        stamped alike (each message is used once); else None."""
        if not (self._waiting['joints'] and self._waiting['imu']):
            return None
        stamp = self.joints.stamp
        if stamp != self.imu.stamp:
            return None  # the other half of this instant is still on its way
        self._waiting = {'joints': False, 'imu': False}
        new_episode = self._last_stamp is None or stamp <= self._last_stamp
        self._last_stamp = stamp
        bad = self._bad_step()
        if bad is not None:
            return Step('skip', reason=bad.reason, stamp=stamp, new_episode=new_episode)
        self.counters.control_steps += 1
        return Step('control', observation(self.joints.reading, self.imu.reading),
                    new_episode=new_episode, stamp=stamp)


MAX_INPUT_AGE_S = 0.1
"""Real time: the default age limit of each input, seconds (the controller node's
``max_joint_state_age_s`` and ``max_imu_age_s`` parameters default to it)."""


@dataclass
class AgeLimits:
    """Real time: the oldest each input's latest good reading may be, seconds (> 0)."""

    joint_states_s: float = MAX_INPUT_AGE_S
    imu_s: float = MAX_INPUT_AGE_S

    def __post_init__(self):
        for name in ('joint_states_s', 'imu_s'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0:
                raise ValueError(f'age limit {name} must be a number of seconds > 0, '
                                 f'got {value!r}')


class RealtimePairing(_Inputs):
    """Latest readings, each within its age limit, once per tick of the controller's
    clock (see the module docstring)."""

    mode = 'realtime'

    def __init__(self, limits: AgeLimits | None = None,
                 joint_order: tuple[str, ...] = ACTUATED_JOINTS):
        super().__init__(joint_order)
        self.limits = limits or AgeLimits()
        self.controlling = False  # the last step computed a command (an episode runs)
        self.restart_requested = False

    def restart(self) -> None:
        """Make the next control step start a new episode (e.g. a new genome)."""
        self.restart_requested = True

    def stale_reason(self, now_s: float) -> str | None:
        """Which inputs are stale or missing at ``now_s`` and how old, or None."""
        ages = self.ages_s(now_s)
        problems = []
        for name, limit in (('joint_states', self.limits.joint_states_s),
                            ('imu', self.limits.imu_s)):
            age = ages[name]
            if age is None:
                problems.append(f'no /{name} yet')
            elif age > limit:
                problems.append(f'/{name} is {age:.3f} s old (limit {limit:g} s)')
        return '; '.join(problems) or None

    def tick(self, now_s: float) -> Step:
        """The control step at ``now_s`` (monotonic s)."""
        stale = self.stale_reason(now_s)
        if stale is not None:
            self.counters.stale_steps += 1
            if self.controlling:
                self.counters.stale_periods += 1
            self.controlling = False
            return Step('stale', reason=stale)
        bad = self._bad_step()
        if bad is not None:
            return bad
        new_episode = not self.controlling or self.restart_requested
        self.controlling, self.restart_requested = True, False
        self.counters.control_steps += 1
        return Step('control', observation(self.joints.reading, self.imu.reading),
                    new_episode=new_episode)


@dataclass
class LoopRate:
    """Steps per second over the last report window (monotonic clock)."""

    window_start_s: float | None = None
    steps_in_window: int = 0
    rate_hz: float = float('nan')

    def step(self) -> None:
        self.steps_in_window += 1

    def report(self, now_s: float) -> float:
        """The rate since the previous report (NaN for the first), and a new window."""
        if self.window_start_s is not None and now_s > self.window_start_s:
            self.rate_hz = self.steps_in_window / (now_s - self.window_start_s)
        self.window_start_s, self.steps_in_window = now_s, 0
        return self.rate_hz
