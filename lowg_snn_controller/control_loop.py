"""The controller's control loops, armed on purpose: which command each step sends.

ROS-free: the controller node (:mod:`lowg_snn_controller.controller_node`) feeds them
its messages' readings (through :mod:`lowg_snn_controller.input_monitor`) and its clock,
and publishes what they return; the policy is :class:`~.rover_controller.RoverController`
and the safety logic :class:`~.safety.SafetyGuard`.

:class:`RealtimeLoop` (``input_pairing realtime``, a rover's drivers): one
:meth:`~RealtimeLoop.tick` per control step, always answered with a command:

==========================  ==========================================================
the loop is                 the step sends
==========================  ==========================================================
not armed                   the safe command
armed, tilt stop latched    the safe command (until re-armed; ERROR on /diagnostics)
armed, input stale          the safe command; fresh input again starts a new episode
armed, a bad message        the safe command (the episode goes on)
armed, non-finite effort    the safe command; the next step starts a new episode
armed, controlling          the policy's efforts, soft-started after each of the
                            above and at every episode start, clipped to the limits
==========================  ==========================================================

:class:`ExactLoop` (``input_pairing exact``, the lockstep sim): one command per joint
state + IMU pair of equal stamp, only while armed (not armed: no command, and the
lockstep sim waits, as for any controller that is not there). It applies the effort
limits and the non-finite guard (the safe command instead, counted) but neither the soft
start nor the tilt stop: lockstep evaluation must give the headless run's efforts bit for
bit (``lowg-evolve --graph``), the headless episodes have neither (they end when the body
or the wheel touches the ground, and the sim resets them), and a latched stop would hold
every later episode of the evaluation at the safe command. The clipping changes no bit
of a policy's efforts, which lie within the limits by construction (actions in [-1, 1]
times the limits, ``effort_limit_scale`` 1 by default).
"""
from __future__ import annotations

from dataclasses import dataclass
import time

import numpy as np

from .input_monitor import ExactPairing, RealtimePairing, Step
from .rover_controller import RoverController
from .safety import LoopTiming, SafetyConfig, SafetyGuard


@dataclass(frozen=True)
class Tick:
    """What one control step sends and why.

    ``kind``: ``'control'`` (the policy's efforts, maybe ramped), ``'unarmed'``,
    ``'stopped'`` (a latched tilt stop), ``'stale'``, ``'skip'`` or ``'nonfinite'`` (the
    safe command). ``reason``: why not the policy's (empty for ``'control'``).
    ``new_stop``: this step latched the stop. ``new_episode``: this step began an
    episode; ``genome_taken``: the genome path that took over then, if one did.
    """

    efforts: np.ndarray
    kind: str
    reason: str = ''
    new_stop: bool = False
    new_episode: bool = False
    genome_taken: str | None = None


class _Loop:
    def __init__(self, core: RoverController, config: SafetyConfig | None, *, ramp: bool):
        self.core = core
        self.config = config or SafetyConfig()
        self.guard = SafetyGuard(core.spec.effort_limits_nm, core.spec.control_dt_s,
                                 self.config, ramp=ramp, joint_names=core.spec.joint_names)
        self.armed = False

    def orientation(self):
        """The latest good IMU orientation (x, y, z, w), or None."""
        reading = self.inputs.imu.reading
        return None if reading is None else reading.orientation_xyzw


class RealtimeLoop(_Loop):
    """The realtime control loop (see the module docstring). ``inputs``: the
    :class:`~.input_monitor.RealtimePairing` the node feeds."""

    def __init__(self, core: RoverController, inputs: RealtimePairing,
                 config: SafetyConfig | None = None):
        super().__init__(core, config, ramp=True)
        self.inputs = inputs
        self.timing = LoopTiming(core.spec.control_dt_s, self.config.timing_window_s)
        self._nonfinite_restart = False

    def fresh_velocity(self, now_s: float):
        """The latest joint velocities if the joint state is within its age limit."""
        joints = self.inputs.joints
        if joints.reading is None or joints.received_s is None or \
                now_s - joints.received_s > self.inputs.limits.joint_states_s:
            return None
        return joints.reading.velocity

    def arm(self) -> str | None:
        """Arm (activate): the reason it is refused (the rover tilted past the limit), or
        None; the next step starts a new episode, soft-started."""
        problem = self.guard.clear_stop(self.orientation())
        if problem is not None:
            return problem
        self.armed = True
        self.inputs.restart()
        return None

    def rearm(self) -> str | None:
        """Clear a latched tilt stop while armed (the ``~/rearm`` service): the reason it
        is refused, or None; the next step starts a new episode, soft-started."""
        if not self.armed:
            return 'not armed: activate the node instead'
        if not self.guard.stopped:
            return 'no stop latched'
        problem = self.guard.clear_stop(self.orientation())
        if problem is None:
            self.inputs.restart()
        return problem

    def disarm(self) -> None:
        """Disarm (deactivate): the safe command from the next step on. A latched stop
        stays latched (and reported) until the next arming."""
        self.armed = False

    def tick(self, now_s: float) -> Tick:
        """The control step at ``now_s`` (monotonic s)."""
        self.timing.tick(now_s, self.inputs.ages_s(now_s))
        velocity = self.fresh_velocity(now_s)
        if not self.armed:
            return Tick(self.guard.safe_step(velocity), 'unarmed', 'not armed')
        new_stop = self.guard.watch(self.orientation())
        if self.guard.stopped:
            return Tick(self.guard.safe_step(velocity), 'stopped', self.guard.stop_reason,
                        new_stop=new_stop is not None)
        if self._nonfinite_restart:
            self.inputs.restart()
            self._nonfinite_restart = False
        step: Step = self.inputs.tick(now_s)
        if step.kind != 'control':
            return Tick(self.guard.safe_step(velocity), step.kind, step.reason)
        taken = self.core.start_episode() if step.new_episode else None
        if step.new_episode:
            self.guard.restart_ramp()
        efforts, problem = self.guard.shape(self.core.efforts(step.observation), velocity)
        if problem is not None:
            self._nonfinite_restart = True
            return Tick(efforts, 'nonfinite', problem, new_episode=step.new_episode,
                        genome_taken=taken)
        return Tick(efforts, 'control', new_episode=step.new_episode, genome_taken=taken)

    def computed(self, started_s: float) -> None:
        """The step that began at ``started_s`` is published (for the timing figures)."""
        self.timing.computed(time.monotonic() - started_s)


class ExactLoop(_Loop):
    """The lockstep loop (see the module docstring). ``inputs``: the
    :class:`~.input_monitor.ExactPairing` the node feeds."""

    def __init__(self, core: RoverController, inputs: ExactPairing,
                 config: SafetyConfig | None = None):
        super().__init__(core, config, ramp=False)
        self.inputs = inputs
        self._restart = False

    def arm(self) -> str | None:
        """Arm: commands from the next pair on, which starts a new episode."""
        self.armed, self._restart = True, True
        return None

    def disarm(self) -> None:
        self.armed = False

    def step(self, step: Step) -> Tick | None:
        """The command of a completed pair (None: none to send: not armed, or a skipped
        pair)."""
        taken, new_episode = None, False
        if self.armed and (step.new_episode or self._restart):
            taken, new_episode, self._restart = self.core.start_episode(), True, False
        if not self.armed or step.kind != 'control':
            return None
        efforts, problem = self.guard.limit(self.core.efforts(step.observation),
                                            self.inputs.joints.reading.velocity)
        if problem is not None:
            return Tick(efforts, 'nonfinite', problem, new_episode=new_episode,
                        genome_taken=taken)
        return Tick(efforts, 'control', new_episode=new_episode, genome_taken=taken)
