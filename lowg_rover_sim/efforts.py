"""The one rule for motor commands beyond the rover's limits, shared by the headless env
(:class:`lowg_rover_sim.vec_env.BatchedMujocoVecEnv`) and the sim node.

A finite command beyond its limit is clamped to ``+-limit`` (the sign kept) and counted;
a command within ``[-limit, limit]`` is left untouched, bit for bit (no copy is made when
nothing is clamped); a non-finite value (NaN, +-inf) is left as it is, for the caller's
own rule (the env ends that episode as a failure, the node drops the command). What is
clamped is what MuJoCo applies anyway (the rover's actuators are ``ctrllimited``); the
rule makes the reported effort (``/joint_states``, bags) and the energy term agree with
it, where they used to see the command as given (a 1e300 command cost -inf).
"""
import numpy as np


def clamp_to_limits(values: np.ndarray, limits) -> tuple[np.ndarray, int]:
    """``(values clamped to [-limits, limits], how many were clamped)``.

    ``values``: float64 array (..., n); ``limits``: positive (n,) array or scalar. Only
    finite values beyond their limit change; when none does, ``values`` itself comes
    back (same object, same bits)."""
    beyond = np.abs(values) > limits  # False for NaN; True for +-inf, excluded below
    if not beyond.any():
        return values, 0
    beyond &= np.isfinite(values)
    count = int(beyond.sum())
    if not count:
        return values, 0
    bound = np.broadcast_to(np.asarray(limits, dtype=np.float64), values.shape)
    clamped = values.copy()
    clamped[beyond] = np.copysign(bound[beyond], values[beyond])
    return clamped, count
