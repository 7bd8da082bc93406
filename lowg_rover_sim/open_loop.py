"""Smooth open-loop controls: a gait-like pattern that drives a vector env without a
controller (``lowg-bench``'s load, and the tests' batches)."""
import numpy as np


def open_loop_controls(rng: np.random.Generator, steps: int, n: int, act_dim: int,
                       dt_s: float) -> np.ndarray:
    """(steps, n, act_dim) smooth controls in [-0.6, 0.6]: sinusoids of 0.5-2 Hz, one
    random frequency and phase per environment and actuator, sampled every ``dt_s``
    seconds (the task's control period)."""
    freq = rng.uniform(0.5, 2.0, (1, n, act_dim))
    phase = rng.uniform(0, 2 * np.pi, (1, n, act_dim))
    t = np.arange(steps)[:, None, None] * dt_s
    return 0.6 * np.sin(2 * np.pi * freq * t + phase)
