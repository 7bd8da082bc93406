"""Recurrent network of stratified perceptrons (thesis 4.1, "Recurrent Neural Network").

The Stratified Network shape (thesis 2.3.1) with perceptrons: an MLP preprocessor
``in -> 2 in (ReLU) -> in (tanh)``; a recurrent layer of ``recurrent_factor * in`` (2 in)
tanh neurons fed by the preprocessor, by its own previous output and by the output layer's
previous output; an output layer of ``act_dim`` tanh neurons fed by the recurrent layer (of
this step: layers are computed one after the other, thesis 2.3.1 "Information Transfer
Time") and by its own previous output. Actions = output layer, in ``[-1, 1]``.

State: ``recurrent (P, E, r)``, ``output (P, E, act_dim)``, zeros at episode start.

Genome blocks, in order: ``pre.hidden.weight (in, 2 in)``, ``pre.hidden.bias``,
``pre.out.weight (2 in, in)``, ``pre.out.bias``, ``recurrent.weight (in + r + a, r)`` (rows:
from preprocessor | from recurrent | from output), ``recurrent.bias``,
``out.weight (r + a, a)`` (rows: from recurrent | from output), ``out.bias``.
Size: ``4 in^2 + 3 in + (in + r + a) r + r + (r + a) a + a``.
"""
from __future__ import annotations

import numpy as np

from .config import CommonConfig
from .genome import bias_block, weight_block
from .layers import linear, preprocessor, tanh_
from .network import Network


def preprocessor_blocks(obs_dim: int, common: CommonConfig, prefix: str = 'pre'):
    """Gene blocks of the ``in -> 2 in -> in`` preprocessor (thesis 4.1); ``common``: the
    initialisation scales."""
    scale = common.weight_init_scale
    bias_std = common.bias_init_std
    return [
        weight_block(f'{prefix}.hidden.weight', obs_dim, 2 * obs_dim, scale),
        bias_block(f'{prefix}.hidden.bias', 2 * obs_dim, bias_std),
        weight_block(f'{prefix}.out.weight', 2 * obs_dim, obs_dim, scale),
        bias_block(f'{prefix}.out.bias', obs_dim, bias_std),
    ]


class RNNNetwork(Network):
    arch = 'rnn'

    @property
    def recurrent_size(self) -> int:
        return self.config.rnn.recurrent_factor * self.obs_dim

    def gene_blocks(self):
        scale = self.config.common.weight_init_scale
        bias_std = self.config.common.bias_init_std
        r, a = self.recurrent_size, self.act_dim
        return preprocessor_blocks(self.obs_dim, self.config.common) + [
            weight_block('recurrent.weight', self.obs_dim + r + a, r, scale),
            bias_block('recurrent.bias', r, bias_std),
            weight_block('out.weight', r + a, a, scale),
            bias_block('out.bias', a, bias_std),
        ]

    def state_shapes(self):
        return {'recurrent': (self.recurrent_size,), 'output': (self.act_dim,)}

    def step(self, params, state, obs, in_place=False):
        pre = preprocessor(obs, params)
        recurrent_in = np.concatenate([pre, state['recurrent'], state['output']], axis=2)
        recurrent = tanh_(
            linear(recurrent_in, params['recurrent.weight'], params['recurrent.bias']))
        output_in = np.concatenate([recurrent, state['output']], axis=2)
        output = tanh_(linear(output_in, params['out.weight'], params['out.bias']))
        return output, {'recurrent': recurrent, 'output': output}
