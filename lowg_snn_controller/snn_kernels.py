"""Compiled (numba) spiking part of the SNN step with Berland neurons, in one pass.

:meth:`.snn.SNNNetwork.step` hands this kernel L1's input current (the dense
preprocessor and ``l1.weight`` stay NumPy/BLAS products, see layers.py) and gets back the
new state of the three spiking layers and the decoded action. It performs, row by row,
exactly the operations of the composed definition (:meth:`.snn.SNNNetwork.reference_step`):
Berland's rule for each layer (:func:`.berland_kernels.update_row`), the spike-driven
currents of :func:`.layers.spike_linear` (the weight rows of the inputs that spiked,
added in input order) and :meth:`.snn.SNNNetwork.decode`; so its results are the same
bits (tested).

Why one pass: the composed path walks the whole batch once per layer and once more to
decode, with a fresh intermediate array each time; here a row's neurons, spikes and
currents stay in the L1 cache from layer to layer, and each individual's spiking weights
are read while they are hot. Module level, so that numba's on-disk cache finds it in the
next process.
"""
import numba
import numpy as np

from .berland_kernels import update_row
from .dense_kernels import list_spikes, spike_current


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def _store(row_m, row_t, m, t):
    for j in range(m.shape[0]):
        m[j] = row_m[j]
        t[j] = row_t[j]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def spiking_step(current, state, params, weights, previous, train, cursor, count, sine_table,
                 gain, new_state, new_spikes, new_train, new_cursor, new_count, action):
    """The spiking layers and the output decoding of one SNN step (see :mod:`.snn`).

    Args (leading axes ``(P, E)``; ``n``, ``c``, ``a`` = sizes of L1, L2, L3; float arrays
    all float32 or all float64):
        current: ``(P, E, n)`` L1's input current.
        state: ``(m1, t1, m2, t2, m3, t3)``, each ``(P, E, size)``.
        params: ``(a1, b1, c1, a2, b2, c2, a3, b3, c3)``, each ``(P, 1, size)``.
        weights: ``(l2.weight (P, n + c + a, c), l3.weight (P, c + a, a))``.
        previous: ``(l2.spikes (P, E, c), l3.spikes (P, E, a))`` bool, last step's.
        train: ``(P, E, N, a)`` bool ring of the last N steps' L3 spikes, ``cursor (P, E)``
            int64 its oldest step; count: ``(P, E, a)`` int64, spikes in the train.
        sine_table: ``(P, N + 1, a)``; gain: ``(P, 1, a)``.

    Writes ``new_state`` (as ``state``), ``new_spikes`` (as ``previous``), ``new_train``,
    ``new_cursor``, ``new_count`` and ``action (P, E, a)``. Each output may be its input
    itself (an update in place: every row is read before it is written) or an array that
    overlaps no input.
    """
    m1, t1, m2, t2, m3, t3 = state
    a1, b1, c1, a2, b2, c2, a3, b3, c3 = params
    w2, w3 = weights
    spikes2, spikes3 = previous
    new_m1, new_t1, new_m2, new_t2, new_m3, new_t3 = new_state
    out2, out3 = new_spikes
    population, episodes, n = m1.shape
    c, a = m2.shape[2], m3.shape[2]
    length = train.shape[2]
    spikes1 = np.empty(n, dtype=np.bool_)
    row2, row3 = np.empty(c, dtype=np.bool_), np.empty(a, dtype=np.bool_)
    fired = np.empty(n + c + a + 1, dtype=np.int64)
    row_m, row_t = np.empty(n + c + a, dtype=m1.dtype), np.empty(n + c + a, dtype=m1.dtype)
    total2 = np.empty(c, dtype=m1.dtype)
    total3 = np.empty(a, dtype=m1.dtype)
    half = np.full(1, 0.5, m1.dtype)[0]  # 0.5 in the arrays' dtype (see update)
    for p in range(population):
        for e in range(episodes):
            update_row(m1[p, e], t1[p, e], current[p, e], a1[p, 0], b1[p, 0], c1[p, 0], half,
                       row_m[:n], row_t[:n], spikes1)
            # L2: this step's L1 spikes | its own last spikes | L3's last spikes
            fired_count = list_spikes(spikes1, 0, fired, 0)
            fired_count = list_spikes(spikes2[p, e], n, fired, fired_count)
            fired_count = list_spikes(spikes3[p, e], n + c, fired, fired_count)
            spike_current(w2[p], fired, fired_count, total2)
            update_row(m2[p, e], t2[p, e], total2, a2[p, 0], b2[p, 0], c2[p, 0], half,
                       row_m[n:n + c], row_t[n:n + c], row2)
            # L3: this step's L2 spikes | its own last spikes
            fired_count = list_spikes(row2, 0, fired, 0)
            fired_count = list_spikes(spikes3[p, e], c, fired, fired_count)
            spike_current(w3[p], fired, fired_count, total3)
            update_row(m3[p, e], t3[p, e], total3, a3[p, 0], b3[p, 0], c3[p, 0], half,
                       row_m[n + c:], row_t[n + c:], row3)
            _store(row_m[:n], row_t[:n], new_m1[p, e], new_t1[p, e])
            _store(row_m[n:n + c], row_t[n:n + c], new_m2[p, e], new_t2[p, e])
            _store(row_m[n + c:], row_t[n + c:], new_m3[p, e], new_t3[p, e])
            for j in range(c):
                out2[p, e, j] = row2[j]
            # decoding: this step's spikes replace the oldest step of the ring
            oldest = cursor[p, e]
            if oldest < 0 or oldest >= length:  # only a state built by hand holds one
                oldest = 0
            for j in range(a):
                spike = row3[j]
                out3[p, e, j] = spike
                k = count[p, e, j] + spike - train[p, e, oldest, j]
                new_train[p, e, oldest, j] = spike
                new_count[p, e, j] = k
                if 0 <= k <= length:
                    action[p, e, j] = sine_table[p, k, j]
                else:
                    action[p, e, j] = np.sin(gain[p, 0, j] * (k / length))
            new_cursor[p, e] = oldest + 1 if oldest + 1 < length else 0
