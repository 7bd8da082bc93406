"""Timing of one policy step (used by the project's benchmark command)."""
from __future__ import annotations

import time

import numpy as np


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


def main():  # pragma: no cover - manual use: python -m lowg_snn_controller.bench
    from .policy import make_policy

    for arch in ('snn', 'rnn', 'mlp'):
        policy = make_policy(arch, 35, 13)
        seconds = time_policy_step(policy, 100, 15)
        print(f'{arch}: genome {policy.genome_size}, step P=100 E=15: {seconds * 1e3:.3f} ms')


if __name__ == '__main__':  # pragma: no cover
    main()
