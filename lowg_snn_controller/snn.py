"""Stratified Spiking Neural Network (thesis 2.3.1 "Stratified Networks", 4.1).

Same preprocessor as the RNN (``in -> 2 in (ReLU) -> in (tanh)``), then three layers of
spiking neurons (model from ``snn.neuron_model``, default Berland's Controller Model, 2.3):

* L1, input stratum, ``in`` neurons, fed by the preprocessor;
* L2, context stratum, ``context_factor * in`` (2 in) neurons, fed by L1's spikes of this
  step, by its own previous spikes and by L3's previous spikes;
* L3, output stratum, ``act_dim`` neurons, fed by L2's spikes of this step and by its own
  previous spikes.

Layers are updated one after the other within a step (thesis 2.3.1 "Information Transfer
Time": each layer sees the summed currents of the layers before it). Spikes are punctual
and binary ("Spike shape"); the spiking layers have no bias: their evolved neuron
parameters set the excitability, and no spikes in means no current. Neuron parameters are
evolved per neuron and clipped to the model's bounds (neurons.py).

Output decoding ("Function of the output spikes"): L3 spikes of the last
``spike_train_length`` steps (N) are kept in the state; ``frequency = count / N`` in
``[0, 1]`` and ``action = sin(gain * frequency)`` with an evolved per-output ``gain``
(clipped to ``gain_bounds``). No spikes -> frequency 0 -> action exactly 0. The count
takes only N + 1 values, so the N + 1 actions of each output are computed once per
unpack (``out.sine_table``) and a step looks its action up.

State (leading axes ``(P, E)``): ``l{k}.<neuron state>`` (e.g. ``l1.m``, ``l1.t``),
``l2.spikes``, ``l3.spikes`` (bool, previous step), ``l3.train (P, E, N, act_dim)`` bool,
oldest first, and ``l3.count`` (int64, spikes in the train). All start at rest (no spikes).

Genome blocks, in order: the 4 ``pre.*`` blocks; ``l1.weight (in, in)``;
``l1.<param> (in,)`` for each neuron parameter; ``l2.weight (in + c + a, c)`` (rows: from L1 |
from L2 | from L3); ``l2.<param> (c,)``; ``l3.weight (c + a, a)`` (rows: from L2 | from L3);
``l3.<param> (a,)``; ``out.gain (a,)``. With ``k`` neuron parameters the size is
``4 in^2 + 3 in + in^2 + (in + c + a) c + (c + a) a + k (in + c + a) + a``.
"""
from __future__ import annotations

import numpy as np

from .genome import GeneBlock, weight_block
from .layers import linear, preprocessor
from .network import Network
from .neurons import make_neuron_model
from .rnn import preprocessor_blocks


class SNNNetwork(Network):
    arch = 'snn'

    def __init__(self, obs_dim: int, act_dim: int, config: dict):
        model_name = config['snn']['neuron_model']
        self.neuron = make_neuron_model(model_name, config['neurons'][model_name])
        super().__init__(obs_dim, act_dim, config)
        if self.neuron.reads_params_unexpanded:
            self.row_vectors = self.row_vectors - {
                f'{layer}.{name}' for layer in self.layer_sizes
                for name in self.neuron.param_names}

    @property
    def context_size(self) -> int:
        return self.config['snn']['context_factor'] * self.obs_dim

    @property
    def layer_sizes(self) -> dict[str, int]:
        return {'l1': self.obs_dim, 'l2': self.context_size, 'l3': self.act_dim}

    def _neuron_blocks(self, layer: str, size: int):
        return [
            GeneBlock(f'{layer}.{name}', (size,),
                      ('uniform',) + self.neuron.param_init_ranges[name],
                      self.neuron.param_bounds[name])
            for name in self.neuron.param_names
        ]

    def gene_blocks(self):
        scale = self.config['common']['weight_init_scale']
        n, c, a = self.obs_dim, self.context_size, self.act_dim
        snn = self.config['snn']
        return (
            preprocessor_blocks(n, self.config)
            + [weight_block('l1.weight', n, n, scale)] + self._neuron_blocks('l1', n)
            + [weight_block('l2.weight', n + c + a, c, scale)] + self._neuron_blocks('l2', c)
            + [weight_block('l3.weight', c + a, a, scale)] + self._neuron_blocks('l3', a)
            + [GeneBlock('out.gain', (a,), ('uniform',) + tuple(snn['gain_init']),
                         tuple(snn['gain_bounds']))]
        )

    def state_shapes(self):
        shapes = {}
        for layer, size in self.layer_sizes.items():
            for name in self.neuron.state_names:
                shapes[f'{layer}.{name}'] = (size,)
        shapes['l2.spikes'] = (self.context_size,)
        shapes['l3.spikes'] = (self.act_dim,)
        shapes['l3.train'] = (self.config['snn']['spike_train_length'], self.act_dim)
        shapes['l3.count'] = (self.act_dim,)
        return shapes

    def initial_state(self, population, episodes):
        state = {}
        for layer, size in self.layer_sizes.items():
            for name, value in self.neuron.initial_state((population, episodes, size),
                                                         self.dtype).items():
                state[f'{layer}.{name}'] = value
        state['l2.spikes'] = np.zeros((population, episodes, self.context_size), dtype=bool)
        state['l3.spikes'] = np.zeros((population, episodes, self.act_dim), dtype=bool)
        state['l3.train'] = np.zeros(
            (population, episodes, self.config['snn']['spike_train_length'], self.act_dim),
            dtype=bool)
        state['l3.count'] = np.zeros((population, episodes, self.act_dim), dtype=np.int64)
        return state

    def _spiking_layer(self, layer, params, state, new_state, *, current=None, spikes=None):
        """Step the neurons of ``layer`` with a dense ``current`` or with binary input
        ``spikes`` through ``params[layer.weight]``; returns the layer's spikes."""
        neuron_state = {name: state[f'{layer}.{name}'] for name in self.neuron.state_names}
        neuron_params = {name: params[f'{layer}.{name}'] for name in self.neuron.param_names}
        if current is not None:
            neuron_state, fired = self.neuron.step(neuron_state, current, neuron_params)
        else:
            neuron_state, fired = self.neuron.step_from_spikes(
                neuron_state, spikes, params[f'{layer}.weight'], neuron_params)
        for name, value in neuron_state.items():
            new_state[f'{layer}.{name}'] = value
        return fired

    def step(self, params, state, obs):
        new_state = {}
        pre = preprocessor(obs, params)
        spikes1 = self._spiking_layer('l1', params, state, new_state,
                                      current=linear(pre, params['l1.weight']))
        spikes2 = self._spiking_layer('l2', params, state, new_state,
                                      spikes=[spikes1, state['l2.spikes'], state['l3.spikes']])
        spikes3 = self._spiking_layer('l3', params, state, new_state,
                                      spikes=[spikes2, state['l3.spikes']])
        new_state['l2.spikes'] = spikes2
        new_state['l3.spikes'] = spikes3
        action, new_state['l3.train'], new_state['l3.count'] = self.decode(
            state['l3.train'], spikes3, state['l3.count'], params['out.sine_table'],
            params['out.gain'])
        return action, new_state

    def prepare(self, arrays):
        """Step-ready parameters, plus ``out.sine_table (P, N + 1, A)``: the action
        ``sin(gain * (k / N))`` of each spike count k, made once per unpack (the same
        operations as decoding each step, so the same bits)."""
        params = super().prepare(arrays)
        length = self.config['snn']['spike_train_length']
        frequencies = (np.arange(length + 1) / length)[None, :, None]
        params['out.sine_table'] = np.sin(params['out.gain'] * frequencies.astype(self.dtype))
        return params

    @staticmethod
    def decode(train, spikes, count, sine_table, gain):
        """Output decoding ("Function of the output spikes"): shift this step's spikes
        into the trains of the last N steps (oldest first) and keep their running count;
        the action is ``sine_table[count]`` = ``sin(gain * (count / N))``.

        Returns ``(action (P, E, A), new train, new count)``; the inputs are not written.
        """
        kernel = decoding_kernel()
        if kernel is not None and train.flags.c_contiguous and count.dtype == np.int64:
            new_train, new_count = np.empty_like(train), np.empty_like(count)
            new_train[:, :, :-1] = train[:, :, 1:]
            action = np.empty(count.shape, dtype=sine_table.dtype)
            kernel(train, np.ascontiguousarray(spikes), np.ascontiguousarray(count),
                   sine_table, np.ascontiguousarray(gain), new_train, new_count, action)
            return action, new_train, new_count
        new_count = count + spikes
        new_count -= train[:, :, 0]
        new_train = np.concatenate([train[:, :, 1:], spikes[:, :, None, :]], axis=2)
        length = train.shape[2]
        if new_count.min(initial=0) < 0 or new_count.max(initial=0) > length:
            action = np.sin(gain * (new_count / length).astype(sine_table.dtype))  # the rule
            return action, new_train, new_count
        return np.take_along_axis(sine_table, new_count, axis=1), new_train, new_count


_DECODING_KERNEL = []


def decoding_kernel():
    """The compiled decoding kernel, or None without numba (numpy then, same results)."""
    if not _DECODING_KERNEL:
        try:
            from .decoding_kernels import decode
        except ImportError:
            decode = None
        _DECODING_KERNEL.append(decode)
    return _DECODING_KERNEL[0]
