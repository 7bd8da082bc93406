"""Counting a vector env's physics calls from outside it (the env itself counts nothing).

:class:`PhysicsTimer` wraps the backend of a
:class:`~lowg_rover_sim.vec_env.BatchedMujocoVecEnv` (its public ``physics``): every
call is forwarded unchanged, so the episodes keep their bits, and two counters grow:

- ``seconds``: the seconds each backend reports for its step, the wall time of the
  parallel step (with one Python thread on the Gymnasium path: only the time inside
  ``mj_step``, the single-thread reference of ``lowg-bench``);
- ``mj_steps``: ``mj_step`` calls, ``frame_skip`` per environment stepped.
"""


class PhysicsTimer:
    """Wraps ``env.physics`` (in place) and counts its calls; :meth:`remove` unwraps it.

    It has the backend's interface (``bind``, ``step``, ``start``, ``data``, ``close``).
    Wrapping one env twice is refused (ValueError). ``env.num_envs`` and
    ``env.task.frame_skip`` are read, nothing else of the env.
    """

    def __init__(self, env):
        if isinstance(env.physics, PhysicsTimer):
            raise ValueError('this vector env is already timed')
        self.env = env
        self.backend = env.physics
        self.frame_skip = int(env.task.frame_skip)
        self.seconds = 0.0
        self.mj_steps = 0
        env.physics = self

    def step(self, efforts, rows, buffers) -> float:
        seconds = self.backend.step(efforts, rows, buffers)
        self.seconds += seconds
        self.mj_steps += (self.env.num_envs if rows is None else len(rows)) * self.frame_skip
        return seconds

    def bind(self, buffers) -> None:
        self.backend.bind(buffers)

    def start(self, i, qpos, qvel, buffers) -> None:
        self.backend.start(i, qpos, qvel, buffers)

    def data(self, i):
        return self.backend.data(i)

    def close(self) -> None:
        self.backend.close()

    def remove(self) -> None:
        """Put the backend back (the counters keep their values)."""
        if self.env.physics is self:
            self.env.physics = self.backend

    @property
    def mj_steps_per_s(self) -> float:
        """``mj_step`` calls per second of counted physics time (0 before any call)."""
        return self.mj_steps / self.seconds if self.seconds else 0.0


class TimedMakeVec:
    """``make_vec`` with a :class:`PhysicsTimer` around each env it makes: pass it where a
    vector env factory is taken (``BatchEvaluator(env_factory=...)``). The counters sum
    over every env made, closed ones included."""

    def __init__(self):
        self.timers: list[PhysicsTimer] = []

    def __call__(self, task: str, num_envs: int, **kwargs):
        from lowg_rover_sim.vec_env import make_vec

        env = make_vec(task, num_envs, **kwargs)
        self.timers.append(PhysicsTimer(env))
        return env

    @property
    def seconds(self) -> float:
        return sum(timer.seconds for timer in self.timers)

    @property
    def env_steps(self) -> int:
        """Environment control steps stepped (``mj_step`` calls / ``frame_skip``)."""
        return sum(timer.mj_steps // timer.frame_skip for timer in self.timers)
