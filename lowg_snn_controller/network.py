'''Base class of the controller architectures (thesis 4.1).

A network is pure: ``step(params, state, obs) -> (action, new_state)`` never modifies its
arguments. ``params`` is the dict returned by :meth:`Network.prepare`, ``state`` a dict of
arrays with leading axes ``(P, E)``; ``obs`` is ``(P, E, obs_dim)`` float64 and already
sanitised (finite, clipped) by the policy, with ``E`` a multiple of
``layers.GEMM_BLOCK_ROWS`` (the policy pads it, see layers.py).
'''
from __future__ import annotations

import numpy as np

from .genome import GenomeLayout


class Network:
    '''Common part of MLP, RNN and SNN.'''

    arch = ''

    def __init__(self, obs_dim: int, act_dim: int, config: dict):
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.config = config
        self.layout = GenomeLayout(self.gene_blocks())

    def gene_blocks(self):
        '''Ordered list of GeneBlock (the genome layout).'''
        raise NotImplementedError

    def state_shapes(self) -> dict[str, tuple[int, ...]]:
        '''name -> per-row shape of each state array (without the ``(P, E)`` axes).'''
        raise NotImplementedError

    def initial_state(self, population: int, episodes: int) -> dict[str, np.ndarray]:
        '''Episode-start state: zeros unless a subclass says otherwise.'''
        return {
            name: np.zeros((population, episodes) + shape)
            for name, shape in self.state_shapes().items()
        }

    def prepare(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        '''Turn unpacked gene blocks into step-ready parameters (default: as they are).'''
        return arrays

    def step(self, params, state, obs):
        raise NotImplementedError
