"""The sim node's episode logic, lockstep and real time, as a plain class (no ROS).

:class:`SimLoop` owns one rover env (``make_vec(task, 1, autoreset=False)``) and decides,
for each event the node receives, whether the sim steps and what the node publishes:

- events in: :meth:`SimLoop.start` (autostart), :meth:`SimLoop.command` (efforts, N m,
  already checked: (act_dim,) finite float64), :meth:`SimLoop.reset` (``~/reset``),
  :meth:`SimLoop.pause` / :meth:`SimLoop.step` (``~/pause``, ``~/step``) and
  :meth:`SimLoop.tick` (the node's timer: every 0.05 s in lockstep, every control step
  in real time). Times are the node's clock in integer nanoseconds (``now_ns``).
- out: each event returns a :class:`Publish`: ``state`` (publish the env's state as it
  is now, the observation stamped :attr:`SimLoop.observation_ns`, joint efforts
  :attr:`SimLoop.efforts`), then ``result`` (an ended episode's :class:`EpisodeResult`).

Lockstep (``mode='lockstep'``): an observation is offered, then exactly one command steps
the sim, and the next observation is offered. No observation is published to nobody:
while ``listening()`` is false the offer is deferred and retried at each tick. A command
that answers another observation (its stamp, if it has one, differs from the last
observation's) or arrives when none awaits one is ignored and counted
(:attr:`SimLoop.ignored_commands`). Paused, a command is held until ``step`` allows a
step (``step_count`` per call) or ``pause(False)`` resumes; each allowed step still waits
for its command. A reset while an observation awaits its command first takes (and drops)
that command, so no command of the old episode reaches the new one; it gives up waiting
``command_timeout_s`` later (at a tick). An ended episode waits for a reset.

Real time (``mode='realtime'``): each tick steps the sim with the last command; after
``command_timeout_s`` without one (or before the first) the efforts are zero, the
watchdog (:attr:`SimLoop.watchdog_tripped`, set once a command had come) as
ros2_control's command timeouts. An ended episode is reset at the next tick. Paused, a
tick steps only within the budget ``step`` gave.

Settings the node may change at any time (its parameters): ``episode_seed`` (the seed
of the next episode), ``max_steps`` (episode cap in control steps; 0: the task's),
``step_count`` and ``command_timeout_s``.
"""
from dataclasses import dataclass

import numpy as np

from lowg_rover_sim.spec import stamp_text

LOCKSTEP = 'lockstep'
REALTIME = 'realtime'
MODES = (LOCKSTEP, REALTIME)
COMMAND_TIMEOUT_S = 0.5
"""Default: real time, zero efforts after this long without a command (s); lockstep, a
reset stops waiting for the command of the old episode's observation after it."""


@dataclass(frozen=True)
class EpisodeResult:
    """An ended episode: the numbers ``BatchEvaluator`` gives for the same genome and seed."""

    episode_return: float
    length: int         # active control steps
    failure: bool       # ended by a fall (body or wheel on the ground)
    seed: int
    episode_id: int     # 1 for the sim's first episode, then one more per episode

    def as_list(self) -> list[float]:
        """``[return, length, failure (0/1), episode_seed, episode_id]`` (the
        ``~/episode_result`` message's data)."""
        return [self.episode_return, float(self.length), float(self.failure),
                float(self.seed), float(self.episode_id)]


@dataclass(frozen=True)
class Publish:
    """What one event asks the node to publish, in this order: the state, the result."""

    state: bool = False
    result: EpisodeResult | None = None


def stamp_label(nanoseconds: int) -> str:
    """:func:`lowg_rover_sim.spec.stamp_text` of a time in ns: how a command names the
    observation it answers."""
    return stamp_text(nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000)


class SimLoop:
    """One rover episode after another, in lockstep or real time (see the module
    docstring). ``env``: a one-row rover vec env without autoreset. ``listening()``:
    whether an offered observation has its subscribers (lockstep)."""

    def __init__(self, env, mode: str = LOCKSTEP, *, listening=None, episode_seed: int = 0,
                 max_steps: int = 0, step_count: int = 1,
                 command_timeout_s: float = COMMAND_TIMEOUT_S):
        if mode not in MODES:
            raise ValueError(f'mode {mode!r}: expected lockstep or realtime')
        self.env = env
        self.mode = mode
        self.act_dim = int(env.task.act_dim)
        self._listening = listening if listening is not None else (lambda: True)
        self.episode_seed = int(episode_seed)
        self.max_steps = int(max_steps)
        self.step_count = int(step_count)
        self.command_timeout_s = float(command_timeout_s)
        self.ignored_commands = 0
        self.episode_id = 0
        self.observation_ns = 0      # sim time of the last state published
        self.efforts = np.zeros(self.act_dim)  # the command applied (or held, real time)
        self._paused = False
        self._step_budget = 0        # steps allowed while paused (step)
        self._pending = None         # lockstep: a command held while paused
        self._awaiting = False       # lockstep: an observation awaits its command
        self._deferred = False       # lockstep: the observation waits for subscribers
        self._running = False        # an episode is in progress
        self._reset_due_ns = None    # lockstep: a reset waits for the in-flight command
        self._last_command_ns = None  # real time: when the last command came
        self._watchdog_tripped = False
        self._out_state, self._out_result = False, None

    # -- what the node may read ----------------------------------------------------------
    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def running(self) -> bool:
        """An episode is in progress (not ended, no reset waiting)."""
        return self._running

    @property
    def awaiting_command(self) -> bool:
        """Lockstep: the last observation published awaits its command."""
        return self._awaiting

    @property
    def watchdog_tripped(self) -> bool:
        """Real time: commands had come, then none for ``command_timeout_s``."""
        return self._watchdog_tripped

    @property
    def step_budget(self) -> int:
        """Control steps still allowed while paused."""
        return self._step_budget

    @property
    def requested_episode_id(self) -> int:
        """The id of the episode the last reset starts (it may still wait for the
        command in flight)."""
        return self.episode_id + (self._reset_due_ns is not None)

    @property
    def observation_stamp(self) -> str:
        """:func:`stamp_label` of the last state published."""
        return stamp_label(self.observation_ns)

    # -- events in -----------------------------------------------------------------------
    def start(self) -> Publish:
        """Start the first episode (the node's ``autostart``)."""
        self._start_episode()
        return self._published()

    def command(self, efforts: np.ndarray, answers: str | None = None,
                now_ns: int = 0) -> Publish:
        """A checked command: (act_dim,) finite efforts in N m. ``answers``: the
        :func:`stamp_label` of the observation it answers, None if its sender did not say
        (then it answers the current one)."""
        if self.mode == REALTIME:
            self.efforts = efforts
            self._last_command_ns = now_ns
            self._watchdog_tripped = False
            return self._published()
        if self._reset_due_ns is not None:  # the answer to the last observation
            self.ignored_commands += 1
            self._start_episode()
        elif answers is not None and answers != self.observation_stamp:
            # a late answer to an observation of an episode that has ended: never let it
            # drive the new episode
            self.ignored_commands += 1
        elif not self._awaiting:
            self.ignored_commands += 1
        elif self._paused and self._step_budget == 0:
            self._pending = efforts
        else:
            self._lockstep_step(efforts)
        return self._published()

    def reset(self, now_ns: int = 0) -> Publish:
        """A new episode with seed ``episode_seed``: now, or (lockstep, a command in
        flight) once that command came or ``command_timeout_s`` passed."""
        if self._reset_due_ns is not None:
            pass  # already waiting for the in-flight command; the reset stays due
        elif self.mode == LOCKSTEP and self._awaiting:
            # The command for the current observation may be on its way: a reset now would
            # apply it to the new episode's first step. Take it (and drop it) first.
            self._awaiting = False
            self._reset_due_ns = now_ns + int(self.command_timeout_s * 1e9)
            self._running = False
        else:
            self._start_episode()
        return self._published()

    def pause(self, paused: bool) -> Publish:
        """Pause (True) or resume (False); either clears the step budget. Resuming
        applies a command held while paused."""
        self._paused = bool(paused)
        self._step_budget = 0
        if not self._paused and self._pending is not None:
            pending, self._pending = self._pending, None
            self._lockstep_step(pending)
        return self._published()

    def step(self) -> Publish:
        """While paused: allow ``step_count`` more control steps (a command held for the
        awaiting observation is applied at once). ValueError when not paused."""
        if not self._paused:
            raise ValueError('the sim is running; pause it (~/pause true) to step')
        self._step_budget += self.step_count
        if self._pending is not None and self._awaiting:
            pending, self._pending = self._pending, None
            self._lockstep_step(pending)
        return self._published()

    def tick(self, now_ns: int) -> Publish:
        """The node's timer. Lockstep: a reset whose command never came starts its
        episode; a deferred observation is offered again. Real time: one control step."""
        if self.mode == LOCKSTEP:
            if self._reset_due_ns is not None and now_ns >= self._reset_due_ns:
                self._start_episode()  # the awaited command never came
            if self._deferred and self._running:
                self._offer_observation()
            return self._published()
        if self._paused and self._step_budget == 0:
            return self._published()
        if not self._running:
            self._start_episode()
            return self._published()
        if self._paused:
            self._step_budget -= 1
        timeout_ns = self.command_timeout_s * 1e9
        if self._last_command_ns is None or now_ns - self._last_command_ns > timeout_ns:
            self._watchdog_tripped = self._last_command_ns is not None
            self.efforts = np.zeros(self.act_dim)
        if self._apply(self.efforts):
            self._publish_state()
        return self._published()

    # -- the episode ---------------------------------------------------------------------
    def _published(self) -> Publish:
        out = Publish(self._out_state, self._out_result)
        self._out_state, self._out_result = False, None
        return out

    def _publish_state(self) -> None:
        if self._out_state:  # never: each event publishes at most one state
            raise AssertionError('two states in one event')
        self._out_state = True
        self.observation_ns = int(round(float(self.env.buffers.time_s[0]) * 1e9))

    def _start_episode(self) -> None:
        seed = self.episode_seed
        self.env.reset(seed=[seed])
        self.episode_id += 1
        self._seed = seed
        self._return = 0.0
        self._length = 0
        self._failure = False
        self._steps = 0
        self._running = True
        self._pending = None
        self._reset_due_ns = None
        self.efforts = np.zeros(self.act_dim)
        if self.mode == LOCKSTEP:
            self._offer_observation()
        else:
            self._publish_state()

    def _offer_observation(self) -> None:
        """Lockstep: publish the observation now, or once somebody listens."""
        if self._listening():
            self._deferred = False
            self._awaiting = True
            self._publish_state()
        else:
            self._deferred = True
            self._awaiting = False

    def _lockstep_step(self, efforts: np.ndarray) -> None:
        self._awaiting = False
        if self._paused:
            self._step_budget -= 1
        if self._apply(efforts):
            self._awaiting = True
            self._publish_state()

    def _apply(self, efforts: np.ndarray) -> bool:
        """One control step with ``efforts`` (N m); False when it ended the episode."""
        self.efforts = efforts
        _, reward, _, _, info = self.env.step_efforts(efforts[None, :])
        self._return += float(reward[0])
        self._length += int(info['active'][0])
        self._failure |= bool(info['failure'][0])
        self._steps += 1
        cap = self.max_steps or self.env.task.max_episode_steps
        if self.env.episode_done[0] or self._steps >= cap:
            self._running = False
            self._awaiting = False
            self._publish_state()
            self._out_result = EpisodeResult(self._return, self._length, self._failure,
                                             self._seed, self.episode_id)
            return False
        return True
