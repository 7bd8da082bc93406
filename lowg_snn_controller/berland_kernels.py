"""Compiled (numba) kernels of Berland's Controller Model, see :mod:`.neurons`.

Imported only when a network first steps (``neurons.berland_kernels()``), so that the
package imports without numba. The kernels live at module level so that numba's on-disk
cache finds them again in the next process (kernels that close over other kernels are
recompiled every time).
"""
import numba
import numpy as np

from .dense_kernels import list_spikes, spike_current


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def update(m, t, current, a, b, c, half):
    """berland_step for one neuron: (new m, new t, spike); the same operations. Written
    with selects instead of a branch (both sides are cheap), so that the neuron loops
    vectorise and a spike costs no mispredicted branch. ``x * half`` is ``x / 2`` bit for
    bit (a power of two scales exactly), and a product vectorises where a division would
    not."""
    feed = m + current
    spike = feed >= t
    memory = a * feed
    threshold = t + b * (feed if spike else memory)
    zero = half - half  # 0 in the arrays' dtype: a literal 0.0 would make it float64
    return (zero if spike else memory), threshold + (c - threshold) * b * half, spike


@numba.njit(cache=True, nogil=True, boundscheck=False)
def neurons(m, t, current, a, b, c, half, new_m, new_t, spikes):
    """(P, E, N) state and current; (P, 1 or E, N) parameters; ``half``: ``[0.5]`` in the
    arrays' dtype (float32 or float64: the arithmetic stays in it)."""
    population, episodes, size = m.shape
    per_row = a.shape[1] > 1
    for p in range(population):
        for e in range(episodes):
            r = e if per_row else 0
            for j in range(size):
                new_m[p, e, j], new_t[p, e, j], spikes[p, e, j] = update(
                    m[p, e, j], t[p, e, j], current[p, e, j], a[p, r, j], b[p, r, j],
                    c[p, r, j], half[0])


@numba.njit(cache=True, nogil=True, boundscheck=False)
def layer(sa, sb, sc, weight, m, t, a, b, c, half, new_m, new_t, spikes, total):
    """Neurons fed by binary spikes: current = concat(sa, sb, sc) @ weight, summed row
    by row in input order (as spike_linear), then the update. ``total``: (N,) scratch
    for one episode's current. The inputs that spiked are listed first, so the row adds
    run without a branch per input."""
    population, episodes, size = m.shape
    ka, kb = sa.shape[2], sb.shape[2]
    per_row = a.shape[1] > 1
    fired = np.empty(ka + kb + sc.shape[2] + 1, dtype=np.int64)
    for p in range(population):
        for e in range(episodes):
            count = list_spikes(sa[p, e], 0, fired, 0)
            count = list_spikes(sb[p, e], ka, fired, count)
            count = list_spikes(sc[p, e], ka + kb, fired, count)
            spike_current(weight[p], fired, count, total)
            r = e if per_row else 0
            for j in range(size):
                new_m[p, e, j], new_t[p, e, j], spikes[p, e, j] = update(
                    m[p, e, j], t[p, e, j], total[j], a[p, r, j], b[p, r, j], c[p, r, j],
                    half[0])
