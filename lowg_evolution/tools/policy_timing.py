"""Timing of policy steps, alone and driving a vector env (``lowg-bench --controller``).

Through public APIs only: a policy's ``init_genomes``, ``unpack``, ``initial_state`` and
``step``, :class:`~lowg_snn_controller.policy.RowController`, and the vector envs'
``reset``/``step``. ``python -m lowg_evolution.tools.policy_timing`` prints the policy
step of each architecture at the thesis' batch (100 individuals x 15 episodes).
"""
from __future__ import annotations

from dataclasses import dataclass
import time

import numpy as np

from lowg_snn_controller.policy import ARCHITECTURES, make_policy, RowController


class PolicyStepTimer:
    """Steps ``policy`` for ``P`` individuals x ``E`` episodes, one timed step a call.

    Genomes come from ``policy.init_genomes`` and observations are standard normal, both
    drawn from ``np.random.default_rng(seed)``; ``unpack`` and three warm-up steps are not
    timed, and the state is carried from step to step as in an episode, in the same arrays
    (``reuse_state``, as the evaluator steps it). A caller can interleave the calls with
    other work it times, so that both see the same machine.
    """

    def __init__(self, policy, P: int, E: int, seed: int = 0):
        self.policy = policy
        self._rng = np.random.default_rng(seed)
        self._params = policy.unpack(policy.init_genomes(self._rng, P))
        self._state = policy.initial_state(P, E)
        self._shape = (P, E, policy.obs_dim)
        for _ in range(3):
            self()

    def __call__(self) -> float:
        """Run one step; return its wall time in seconds."""
        obs = self._rng.standard_normal(self._shape)
        start = time.perf_counter()
        _, self._state = self.policy.step(self._params, self._state, obs, reuse_state=True)
        return time.perf_counter() - start


def time_policy_step(policy, P: int, E: int, steps: int = 50, seed: int = 0) -> float:
    """Median wall time in seconds of ``policy.step`` for ``P`` individuals x ``E`` episodes
    (see :class:`PolicyStepTimer`)."""
    timer = PolicyStepTimer(policy, P, E, seed)
    return float(np.median([timer() for _ in range(steps)]))


@dataclass(frozen=True)
class ClosedLoopRound:
    """Medians over the steps of one :func:`closed_loop_round`, in seconds."""

    policy_step_s: float      # the batched policy step, each right after physics steps
    physics_step_s: float     # the control step of the threaded env that the policy drives
    one_thread_step_s: float  # the same control step on the one-thread env

    @property
    def policy_to_physics(self) -> float:
        return self.policy_step_s / self.physics_step_s


def closed_loop_round(multi, single, policy, steps: int, seed: int = 0,
                      individuals: int = 100) -> ClosedLoopRound:
    """Drive the vector env ``multi`` with ``policy`` for ``steps`` control steps, as an
    evaluation does: ``individuals`` genomes from ``policy.init_genomes``
    (``np.random.default_rng(seed)``), each on ``multi.num_envs / individuals`` of the
    environments (rows individual-major, the episode axis padded to whole gemm blocks),
    the state carried in place; each step the policy acts on the last observations, then
    the physics steps. The physics cost depends on the gait, so the yardstick is the
    physics of the episodes that this policy drives, not of an open-loop one.

    ``single``, a one-thread env of the same task, size and seed, takes the same actions
    right after ``multi`` (the physics is bit-identical across thread counts, so its
    states are ``multi``'s): its step is the same physics on one core, to set the policy
    step (one thread) against in core time. Both envs are reset with ``seed``.
    """
    n = multi.num_envs
    if n % individuals:
        raise ValueError(f'{n} environments do not split into {individuals} individuals')
    controller = RowController(
        policy, policy.init_genomes(np.random.default_rng(seed), individuals),
        n // individuals)
    obs, _ = multi.reset(seed=seed)
    single.reset(seed=seed)
    times = np.empty((steps, 3))
    for k in range(steps):
        t0 = time.perf_counter()
        action = controller.act(obs)
        t1 = time.perf_counter()
        obs = multi.step(action)[0]
        t2 = time.perf_counter()
        single.step(action)
        times[k] = t1 - t0, t2 - t1, time.perf_counter() - t2
    return ClosedLoopRound(*(float(x) for x in np.median(times[1:], axis=0)))


def main():  # pragma: no cover - manual use: python -m lowg_evolution.tools.policy_timing
    for arch in ARCHITECTURES:
        policy = make_policy(arch, 35, 13)
        seconds = time_policy_step(policy, 100, 15)
        print(f'{arch}: genome {policy.genome_size}, step P=100 E=15: {seconds * 1e3:.3f} ms')


if __name__ == '__main__':  # pragma: no cover
    main()
