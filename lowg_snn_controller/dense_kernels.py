"""Compiled (numba) passes of the layers and of the policy's input, see
:func:`.layers.linear`, :func:`.layers.spike_linear` and :meth:`.policy.Policy.step`.

Each is one pass doing what NumPy would do in two or three (and with a ``(P, 1, N)``
bias read in place, where NumPy's broadcast add is slow), with the same IEEE operations
as the NumPy expression in its docstring, so the same bits (tested against it). Module
level, so that numba's on-disk cache finds them again in the next process.
"""
import numba
import numpy as np


@numba.njit(cache=True, nogil=True, boundscheck=False)
def add_bias(out, bias, relu):
    """``out += bias``, then ``out = np.maximum(out, 0)`` if ``relu``, in place.

    ``out (P, E, N)``; ``bias (P, 1, N)`` or ``(P, E, N)`` of ``out``'s dtype. The maximum
    is NumPy's: NaN stays NaN and -0.0 becomes 0.0.
    """
    population, episodes, size = out.shape
    per_row = bias.shape[1] > 1
    zero = np.zeros(1, out.dtype)[0]  # a literal 0.0 would make it float64
    for p in range(population):
        for e in range(episodes):
            row, b = out[p, e], bias[p, e if per_row else 0]
            if relu:
                for j in range(size):
                    v = row[j] + b[j]
                    row[j] = v if (v > zero or v != v) else zero
            else:
                for j in range(size):
                    row[j] += b[j]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def sanitize(obs, clip, out):
    """``out = where(isnan(obs), 0, minimum(maximum(obs, -clip), clip))`` cast to ``out``'s
    dtype: NaN -> 0, +-inf and larger values -> +-clip. ``obs`` float64 and ``out``, 1-D
    (the caller flattens C-ordered arrays)."""
    for i in range(obs.shape[0]):
        v = obs[i]
        out[i] = 0.0 if v != v else min(max(v, -clip), clip)


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def list_spikes(spikes, offset, fired, count):
    """Append ``offset + k`` to ``fired[count:]`` for every k where ``spikes[k]``; returns the
    new count (the index is written everywhere and kept only where the input spiked: no
    branch)."""
    for k in range(spikes.shape[0]):
        fired[count] = offset + k
        count += spikes[k]
    return count


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def spike_current(weight, fired, count, total):
    """``total = sum of weight[fired[i]] for i < count``, rows added in list order."""
    for j in range(total.shape[0]):
        total[j] = 0.0
    for i in range(count):
        row = weight[fired[i]]
        for j in range(total.shape[0]):
            total[j] += row[j]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def spike_sum(spikes, weight, out):
    """``out = spikes @ weight`` for bool ``spikes (P, E, K)``, ``weight (P, K, N)``: the
    weight rows of the inputs that spiked, added in input order (see
    :func:`.layers.spike_linear`)."""
    population, episodes, fan_in = spikes.shape
    fired = np.empty(fan_in + 1, dtype=np.int64)
    for p in range(population):
        for e in range(episodes):
            count = list_spikes(spikes[p, e], 0, fired, 0)
            spike_current(weight[p], fired, count, out[p, e])
