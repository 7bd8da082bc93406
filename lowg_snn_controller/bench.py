"""Timing of one policy step (used by the project's benchmark command)."""
from __future__ import annotations

import time

import numpy as np


def time_policy_step(policy, P: int, E: int, steps: int = 50, seed: int = 0) -> float:
    """Median wall time in seconds of ``policy.step`` for ``P`` individuals x ``E`` episodes.

    Genomes come from ``policy.init_genomes`` and observations are standard normal, both
    drawn from ``np.random.default_rng(seed)``; ``unpack`` and three warm-up steps are not
    timed, the state is carried from step to step as in an episode.
    """
    rng = np.random.default_rng(seed)
    params = policy.unpack(policy.init_genomes(rng, P))
    state = policy.initial_state(P, E)
    observations = rng.standard_normal((steps + 3, P, E, policy.obs_dim))
    for obs in observations[:3]:
        _, state = policy.step(params, state, obs)
    times = []
    for obs in observations[3:]:
        start = time.perf_counter()
        _, state = policy.step(params, state, obs)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main():  # pragma: no cover - manual use: python -m lowg_snn_controller.bench
    from .policy import make_policy

    for arch in ('snn', 'rnn', 'mlp'):
        policy = make_policy(arch, 35, 13)
        seconds = time_policy_step(policy, 100, 15)
        print(f'{arch}: genome {policy.genome_size}, step P=100 E=15: {seconds * 1e3:.3f} ms')


if __name__ == '__main__':  # pragma: no cover
    main()
