"""The controller node's state without ROS: lifecycle, arming, its log lines, /diagnostics.

:class:`ControllerState` is what :class:`lowg_snn_controller.controller_node.
ControllerNode` keeps between callbacks: the lifecycle state (``unconfigured``,
``inactive``, ``active``, ``finalized``) and why the last configure or activate was
refused; once configured, the policy (:class:`lowg_snn_controller.rover_controller.
RoverController`), the input pairing (:mod:`lowg_snn_controller.input_monitor`) and the
control loop (:mod:`lowg_snn_controller.control_loop`); the genome swap and the re-arm
decisions; when a stale spell began; and the status ``/diagnostics`` reports about once a
second (:meth:`ControllerState.health`: level, message and values, the events counted
since the last report). The node turns messages, timer ticks, transitions and service
calls into these calls, and what they return into messages and log lines; which it does
is in its module docstring. No rclpy, no mujoco here (``test/test_layers.py``).
"""
from lowg_rover_sim.spec import RoverSpec
from lowg_snn_controller.control_loop import ExactLoop, RealtimeLoop, Tick
from lowg_snn_controller.genome_file import GenomeFileError, load_genome
from lowg_snn_controller.input_monitor import (
    AgeLimits,
    ExactPairing,
    LoopRate,
    RealtimePairing,
)
from lowg_snn_controller.rover_controller import RoverController
from lowg_snn_controller.safety import roll_pitch, SafetyConfig, tilt_problem

__all__ = ['ControllerState', 'ERROR', 'OK', 'WARN']

OK, WARN, ERROR = 0, 1, 2
"""The levels of a /diagnostics status (diagnostic_msgs/DiagnosticStatus's)."""


class ControllerState:
    """A controller's state from start to shutdown (see the module docstring).

    ``pairing``: ``realtime`` or ``exact``; ``limits`` and ``settings``: the input age
    limits and the safety settings (the node's parameters); ``autostart``: the node's
    parameter, reported on /diagnostics; ``spec``: the rover's."""

    def __init__(self, pairing: str, limits: AgeLimits, settings: SafetyConfig,
                 spec: RoverSpec, autostart: bool = False):
        self.pairing, self.limits, self.settings = pairing, limits, settings
        self.spec, self.autostart = spec, autostart
        self.state = 'unconfigured'
        self.problem = None  # why the last configure or activate failed
        self.core = self.inputs = self.loop = None
        self.rate = LoopRate()
        self._reported = None  # (inputs, counters) at the last report
        self._stale_since_s = None  # real time: when the current stale spell began

    @property
    def realtime(self) -> bool:
        return self.pairing == 'realtime'

    # lifecycle
    def configure(self, path: str) -> str | None:
        """Load the genome file ``path`` and build the loop (inactive: not armed); the
        refusal (:attr:`problem`) if the genome cannot be used, else None."""
        try:
            core = RoverController.from_file(path, self.spec)
        except (GenomeFileError, ValueError, OSError) as error:
            return self.refuse('configure', str(error))
        if self.pairing == 'exact':
            inputs = ExactPairing(core.spec.joint_names)
            self.loop = ExactLoop(core, inputs, self.settings)
        else:
            inputs = RealtimePairing(self.limits, core.spec.joint_names)
            self.loop = RealtimeLoop(core, inputs, self.settings)
        self.core, self.inputs = core, inputs
        self._stale_since_s = None
        self._reported = (inputs.snapshot(), vars(self.loop.guard.counters).copy())
        self.state, self.problem = 'inactive', None
        return None

    def ready_message(self, path: str) -> str:
        """The log line of a configure that succeeded."""
        core, inputs, settings = self.core, self.inputs, self.settings
        rate = ('every joint state + IMU pair of equal stamp (no soft start, no tilt '
                'stop)' if self.pairing == 'exact' else
                f'{1 / core.spec.control_dt_s:g} Hz, inputs at most '
                f'{inputs.limits.joint_states_s:g} s (joint states) / '
                f'{inputs.limits.imu_s:g} s (IMU) old, tilt stop past '
                f'{settings.max_tilt_rad:g} rad, soft start '
                f'{settings.soft_start_s:g} s')
        return (f'{core.policy.arch} controller ready: {path} '
                f'({core.policy.genome_size} genes, task {core.task}); '
                f'input_pairing {self.pairing}: {rate}; safe command: '
                f'{self.loop.guard.safe_command_name}; efforts within '
                f'{settings.effort_limit_scale:g} x the limits; inactive (not armed)')

    def activate(self) -> str | None:
        """Arm the loop; the refusal (:attr:`problem`) if the rover is tilted, else None."""
        problem = self.loop.arm()
        if problem is not None:
            return self.refuse('activate', problem)
        self.problem = None
        self.state = 'active'
        return None

    def armed_message(self) -> str:
        return 'armed: the policy drives' + (
            f' (soft start over {self.settings.soft_start_s:g} s)'
            if self.realtime and self.loop.guard.ramp_steps else '')

    def deactivate(self) -> None:
        self.loop.disarm()
        self.state = 'inactive'

    def refuse(self, transition: str, problem: str) -> str:
        """Record that ``transition`` was refused for ``problem``; the line to log."""
        self.problem = f'{transition} refused: {problem}'
        return self.problem

    def released(self) -> None:
        """The loop is gone (cleanup, shutdown, an error, the node's end)."""
        self.loop = None

    # the genome swap and re-arming
    def offer_genome(self, path: str) -> str | None:
        """A new ``genome_path``: why it is refused, or None (unconfigured: a readable
        file, which configure loads; configured: the same architecture, taken at the next
        episode start)."""
        if self.loop is None:
            try:
                load_genome(path)
            except GenomeFileError as error:
                return str(error)
            return None
        problem = self.core.offer_genome(path)
        if problem is None and self.realtime:
            self.inputs.restart()
        return problem

    def rearm(self) -> tuple[bool, str]:
        """``~/rearm``: (success, the reply's message)."""
        if self.state != 'active' or not self.realtime:
            return False, (f'{self.state}: nothing to re-arm (activate instead)'
                           if self.realtime else 'exact pairing has no tilt stop')
        problem = self.loop.rearm()
        return problem is None, problem or 're-armed: the policy drives again (soft start)'

    # real time: stale spells
    def fresh_message(self, tick: Tick, now: float) -> str | None:
        """After a real-time control tick: the log line when control starts or resumes
        after a stale spell, else None (a stale tick while armed starts a spell)."""
        if tick.kind in ('stale', 'skip') and self.loop.armed:
            if tick.kind == 'stale' and self._stale_since_s is None:
                self._stale_since_s = now
        elif tick.kind in ('control', 'nonfinite') and self._stale_since_s is not None:
            waited = now - self._stale_since_s
            self._stale_since_s = None
            return (f'inputs fresh after {waited:.2f} s: control starts' if
                    self.core.episodes == 1 and not self.inputs.counters.stale_periods
                    else f'fresh input after {waited:.2f} s without: control resumes '
                    'with a new episode')
        return None

    # /diagnostics
    def health(self, now: float) -> tuple[int, str, dict]:
        """(level, message, values) of the control loop now: the node's /diagnostics
        status. The values: the lifecycle state, the stop and its reason, loop rate and
        timing figures (period mean, p50, p99, worst deviation, missed deadlines, input
        ages at the step, step compute time), rejected messages, skipped, stale, safe,
        clamped and non-finite steps, the genome in use. Level :data:`ERROR` while a tilt
        stop is latched or the last configure or activate failed; :data:`WARN` while
        inputs are stale or bad messages, skipped or non-finite steps happened since the
        last call (or, inactive in real time, while activation would be refused for the
        tilt); else :data:`OK`."""
        values = {'lifecycle_state': self.state, 'input_pairing': self.pairing,
                  'autostart': self.autostart}
        if self.loop is None:
            level = ERROR if self.problem else OK
            return level, f'{self.state}: ' + (self.problem or 'configure to load the '
                                               'genome'), values
        guard, inputs = self.loop.guard, self.inputs
        ok, summary = inputs.health(now, self._reported[0])
        safety_events = [f'{vars(guard.counters)[key] - self._reported[1][key]} '
                         f'{key.replace("_", " ")}' for key in ('nonfinite_efforts',)
                         if vars(guard.counters)[key] > self._reported[1][key]]
        self._reported = (inputs.snapshot(), vars(guard.counters).copy())
        level = OK if ok and not safety_events else WARN
        if safety_events:
            summary = '; '.join([summary] + safety_events)
        orientation = self.loop.orientation()
        tilted = None if orientation is None else \
            tilt_problem(orientation, self.settings.max_tilt_rad)
        if guard.stopped:
            level, summary = ERROR, f'{guard.stop_reason}; re-arm to ' \
                'drive again (deactivate + activate, or ~/rearm)'
        elif self.problem:
            level, summary = ERROR, self.problem
        elif self.state != 'active':
            summary = 'not armed, ' + ('sending the safe command' if self.realtime
                                       else 'no commands') + '; ' + (
                summary if not ok else 'inputs fresh' if self.realtime else summary)
            if tilted and self.realtime:
                level = max(level, WARN)
                summary += f'; {tilted}: activation would be refused'
        values.update({
            'genome': self.core.genome_path,
            'genome_pending': self.core.genome_pending,
            'task': self.core.task,
            'architecture': self.core.policy.arch,
            'loop_rate_hz': f'{self.rate.report(now):.2f}',
            'episodes': self.core.episodes,
            'armed': self.loop.armed,
            'stop': guard.stop_reason or 'none',
            'safe_command': guard.safe_command_name,
            'effort_limit_scale': self.settings.effort_limit_scale,
        })
        if orientation is not None:
            roll, pitch = roll_pitch(orientation)
            values['roll_rad'], values['pitch_rad'] = f'{roll:.4f}', f'{pitch:.4f}'
        if self.realtime:
            values['max_tilt_rad'] = self.settings.max_tilt_rad
            values['soft_start_s'] = self.settings.soft_start_s
            values['soft_start_fraction'] = f'{guard.ramp_fraction:.3f}'
            values['control_period_s'] = self.core.spec.control_dt_s
            for name, age in inputs.ages_s(now).items():
                values[f'{name}_age_s'] = 'none yet' if age is None else f'{age:.4f}'
            values['max_joint_state_age_s'] = inputs.limits.joint_states_s
            values['max_imu_age_s'] = inputs.limits.imu_s
            values.update(self.loop.timing.summary(now))
        else:
            values['tilt_stop'] = values['soft_start'] = 'off (exact pairing)'
        values.update(vars(inputs.counters))
        values.update(vars(guard.counters))
        return level, f'{self.state}: {summary}', values
