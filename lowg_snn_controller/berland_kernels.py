"""Compiled (numba) kernels of Berland's Controller Model, see :mod:`.neurons`.

Imported only when a network first steps (``neurons.berland_kernels()``), so that the
package imports without numba. The kernels live at module level so that numba's on-disk
cache finds them again in the next process (kernels that close over other kernels are
recompiled every time).
"""
import numba


@numba.njit(cache=True, nogil=True, boundscheck=False, inline='always')
def update(m, t, current, a, b, c):
    """berland_step for one neuron: (new m, new t, spike); the same operations."""
    feed = m + current
    if feed >= t:
        threshold = t + b * feed
        return 0.0, threshold + (c - threshold) * b / 2, True
    memory = a * feed
    threshold = t + b * memory
    return memory, threshold + (c - threshold) * b / 2, False


@numba.njit(cache=True, nogil=True, boundscheck=False)
def neurons(m, t, current, a, b, c, new_m, new_t, spikes):
    """(P, E, N) state and current; (P, 1 or E, N) parameters."""
    population, episodes, size = m.shape
    per_row = a.shape[1] > 1
    for p in range(population):
        for e in range(episodes):
            r = e if per_row else 0
            for j in range(size):
                new_m[p, e, j], new_t[p, e, j], spikes[p, e, j] = update(
                    m[p, e, j], t[p, e, j], current[p, e, j], a[p, r, j], b[p, r, j],
                    c[p, r, j])


@numba.njit(cache=True, nogil=True, boundscheck=False)
def layer(sa, sb, sc, weight, m, t, a, b, c, new_m, new_t, spikes, current):
    """Neurons fed by binary spikes: current = concat(sa, sb, sc) @ weight, summed row
    by row in input order (as spike_linear), then the update. ``current``: (E, N)
    scratch. The weight row of an input is read once per individual, for all its
    episodes."""
    population, episodes, size = m.shape
    ka, kb, kc = sa.shape[2], sb.shape[2], sc.shape[2]
    per_row = a.shape[1] > 1
    for p in range(population):
        current[:, :] = 0.0
        for k in range(ka):
            for e in range(episodes):
                if sa[p, e, k]:
                    for j in range(size):
                        current[e, j] += weight[p, k, j]
        for k in range(kb):
            for e in range(episodes):
                if sb[p, e, k]:
                    for j in range(size):
                        current[e, j] += weight[p, ka + k, j]
        for k in range(kc):
            for e in range(episodes):
                if sc[p, e, k]:
                    for j in range(size):
                        current[e, j] += weight[p, ka + kb + k, j]
        for e in range(episodes):
            r = e if per_row else 0
            for j in range(size):
                new_m[p, e, j], new_t[p, e, j], spikes[p, e, j] = update(
                    m[p, e, j], t[p, e, j], current[e, j], a[p, r, j], b[p, r, j],
                    c[p, r, j])
