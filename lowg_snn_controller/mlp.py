'''Multi-Layered Perceptron baseline (thesis 4.1, "Multi-Layered Perceptron").

Input: the last ``history`` (4, thesis) observations concatenated, oldest first, kept in the
state as ``history (P, E, history, obs_dim)`` (zeros before the first observation). Then
``hidden_layers`` (3) hidden layers of ``hidden_factor * history * obs_dim`` neurons
(factor 1: "dimensionality directly proportional to the input size") and an output layer of
``act_dim`` neurons; tanh everywhere, so actions lie in ``[-1, 1]``.

Genome blocks, in order: ``hidden{i}.weight (fan_in, hidden)``, ``hidden{i}.bias`` for
``i = 0..hidden_layers-1``, ``out.weight (hidden, act_dim)``, ``out.bias``.
Size: ``(n h + h) + (layers - 1)(h h + h) + (h a + a)`` with ``n = history obs_dim``,
``h = hidden_factor n``, ``a = act_dim``.
'''
from __future__ import annotations

import numpy as np

from .genome import bias_block, weight_block
from .layers import linear, tanh_
from .network import Network


class MLPNetwork(Network):
    arch = 'mlp'

    @property
    def input_size(self) -> int:
        return self.config.mlp.history * self.obs_dim

    @property
    def hidden_size(self) -> int:
        return self.config.mlp.hidden_factor * self.input_size

    def gene_blocks(self):
        scale = self.config.common.weight_init_scale
        bias_std = self.config.common.bias_init_std
        blocks = []
        fan_in = self.input_size
        for i in range(self.config.mlp.hidden_layers):
            blocks.append(weight_block(f'hidden{i}.weight', fan_in, self.hidden_size, scale))
            blocks.append(bias_block(f'hidden{i}.bias', self.hidden_size, bias_std))
            fan_in = self.hidden_size
        blocks.append(weight_block('out.weight', fan_in, self.act_dim, scale))
        blocks.append(bias_block('out.bias', self.act_dim, bias_std))
        return blocks

    def state_shapes(self):
        return {'history': (self.config.mlp.history, self.obs_dim)}

    def step(self, params, state, obs, in_place=False):
        history = np.concatenate([state['history'][:, :, 1:], obs[:, :, None, :]], axis=2)
        population, episodes = obs.shape[:2]
        x = history.reshape(population, episodes, -1)
        for i in range(self.config.mlp.hidden_layers):
            x = tanh_(linear(x, params[f'hidden{i}.weight'], params[f'hidden{i}.bias']))
        action = tanh_(linear(x, params['out.weight'], params['out.bias']))
        return action, {'history': history}
