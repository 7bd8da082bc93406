"""Compiled (numba) output decoding of the SNN, see :meth:`.snn.SNNNetwork.decode`.

Imported on first use (``snn.decoding_kernel()``), so that the package imports without
numba; module level, so that numba's on-disk cache finds the kernel in the next process.
"""
import numba
import numpy as np


@numba.njit(cache=True, nogil=True, boundscheck=False)
def decode(train, spikes, count, sine_table, gain, new_train, new_count, action):
    """One step of the output spike trains and their decoding, in one pass.

    ``train (P, E, N, A)`` bool, oldest first; ``spikes (P, E, A)`` bool, this step's;
    ``count (P, E, A)`` int64, spikes in ``train``; ``sine_table (P, N + 1, A)``,
    ``sin(gain * (k / N))`` for k spikes. Writes ``spikes`` as the newest step of
    ``new_train`` (the caller has shifted the older steps in: numpy copies bools many
    times faster than a compiled loop), the count (``count + spikes - oldest``, exact
    integers) and ``action = sine_table[p, new_count, j]``. A count outside ``[0, N]``
    (only a state built by hand can hold one) takes ``sin(gain * (count / N))`` with
    ``gain (P, 1, A)``, the rule itself, instead of reading outside the table.
    """
    population, episodes, length, size = train.shape
    for p in range(population):
        for e in range(episodes):
            for j in range(size):
                fired = spikes[p, e, j]
                new_train[p, e, length - 1, j] = fired
                k = count[p, e, j] + fired - train[p, e, 0, j]
                new_count[p, e, j] = k
                if 0 <= k <= length:
                    action[p, e, j] = sine_table[p, k, j]
                else:
                    action[p, e, j] = np.sin(gain[p, 0, j] * (k / length))
