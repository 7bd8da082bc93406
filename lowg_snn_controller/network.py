"""Base class of the controller architectures (thesis 4.1).

A network is pure: ``step(params, state, obs) -> (action, new_state)`` never modifies its
arguments, unless ``in_place=True`` allows it to write the new state into ``state``'s own
arrays (the SNN does; the caller has given them up). ``params`` is the dict returned by
:meth:`Network.prepare`, ``state`` a dict of arrays with leading axes ``(P, E)``; ``obs`` is
``(P, E, obs_dim)`` of the network's ``dtype`` (``common.dtype``) and already sanitised
(finite, clipped) by the policy, with ``E`` a multiple of ``layers.GEMM_BLOCK_ROWS`` (the
policy pads it, see layers.py).
"""
from __future__ import annotations

import numpy as np

from .config import ControllerConfig
from .genome import GenomeLayout


class Network:
    """Common part of MLP, RNN and SNN."""

    arch = ''

    def __init__(self, obs_dim: int, act_dim: int, config: ControllerConfig):
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        #: the settings (each network reads ``common`` and its own section)
        self.config = config
        #: the arithmetic of the network (``common.dtype``): parameters and float states
        self.dtype = np.dtype(config.common.dtype)
        self.layout = GenomeLayout(self.gene_blocks())
        #: 1-D blocks that :meth:`expand` materialises per episode row for NumPy's sake (the
        #: compiled bias pass of layers.linear reads biases as they are)
        self.row_vectors = frozenset(
            b.name for b in self.layout.blocks
            if len(b.shape) == 1 and not b.name.endswith('.bias'))

    def gene_blocks(self):
        """Ordered list of GeneBlock (the genome layout)."""
        raise NotImplementedError

    def state_shapes(self) -> dict[str, tuple[int, ...]]:
        """name -> per-row shape of each state array (without the ``(P, E)`` axes)."""
        raise NotImplementedError

    def initial_state(self, population: int, episodes: int) -> dict[str, np.ndarray]:
        """Episode-start state: zeros unless a subclass says otherwise."""
        return {
            name: np.zeros((population, episodes) + shape, dtype=self.dtype)
            for name, shape in self.state_shapes().items()
        }

    def prepare(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Step-ready parameters from unpacked gene blocks.

        1-D blocks (biases, neuron parameters, gains: one value per neuron) become
        ``(P, 1, n)`` so that they broadcast over episodes; matrices stay ``(P, K, N)``.
        All are cast to the network's ``dtype``.
        """
        return {
            name: np.ascontiguousarray(value[:, None, :] if value.ndim == 2 else value,
                                       dtype=self.dtype)
            for name, value in arrays.items()
        }

    def expand(self, params: dict[str, np.ndarray], rows: int, cache: dict) -> dict:
        """``params`` with every ``(P, 1, n)`` array materialised as ``(P, rows, n)``.

        Elementwise numpy operations against a broadcast ``(P, 1, n)`` operand are several
        times slower than against a contiguous array of the full shape, so the copies are
        made once per episode-row count and kept in ``cache`` (owned by the PolicyParams).
        """
        if rows not in cache:
            cache[rows] = {
                name: (np.ascontiguousarray(
                    np.broadcast_to(value, (value.shape[0], rows, value.shape[2])))
                    if value.ndim == 3 and value.shape[1] == 1 and name in self.row_vectors
                    else value)
                for name, value in params.items()
            }
        return cache[rows]

    def step(self, params, state, obs, in_place=False):
        raise NotImplementedError
