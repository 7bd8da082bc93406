"""Berland's Controller Model (thesis 2.3), compiled: the one numba form of the rule whose
NumPy definition is :func:`.neurons.berland_step` (the same operations in the same order,
so the same bits; tested). The fused SNN pass (:mod:`.snn_kernels`) steps its layers
with :func:`update_row`.

Module level, so that numba's on-disk cache finds the kernels again in the next process.
"""
import numba


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def update(m, t, current, a, b, c, half):
    """One neuron: ``(new m, new t, spike)`` of :func:`.neurons.berland_step`.

    ``half`` is 0.5 in the arrays' dtype (a literal would make numba compute in float64 on
    float32 arrays); ``x * half`` is ``x / 2`` bit for bit. Selects instead of a branch
    (both sides are cheap), so that the neuron loops vectorise and a spike costs no
    mispredicted branch.
    """
    feed = m + current
    spike = feed >= t
    memory = a * feed
    threshold = t + b * (feed if spike else memory)
    zero = half - half  # 0 in the arrays' dtype: a literal 0.0 would make it float64
    return (zero if spike else memory), threshold + (c - threshold) * b * half, spike


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def update_row(m, t, current, a, b, c, half, new_m, new_t, spikes):
    """:func:`update` over 1-D arrays of one length, into ``new_m``, ``new_t`` and the bool
    ``spikes``. The outputs must not overlap the inputs (the loop vectorises only then;
    the SNN pass writes to scratch rows and copies them into its state)."""
    for j in range(m.shape[0]):
        new_m[j], new_t[j], spikes[j] = update(m[j], t[j], current[j], a[j], b[j], c[j], half)
