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
a ring of the last N steps' L3 spikes whose oldest step is ``l3.cursor (P, E)`` (int64),
and ``l3.count`` (int64, spikes in the train). All start at rest (no spikes).

Two paths, one definition. :meth:`SNNNetwork.reference_step` composes the layers from
the neuron model's NumPy step (:meth:`.neurons.NeuronModel.step_from_spikes`) and
:meth:`SNNNetwork.decode`: it is the definition, and the path of the Izhikevich and LIF
models. With Berland neurons, :meth:`SNNNetwork.step` runs the spiking layers and the
decoding as one compiled pass over the rows (``snn_kernels.spiking_step``), which can
also update a state in place; both give the same bits (tested).

Genome blocks, in order: the 4 ``pre.*`` blocks; ``l1.weight (in, in)``;
``l1.<param> (in,)`` for each neuron parameter (``l1.weight (in,)`` with
``snn.input_mapping: one_to_one``, the diagonal of the matrix);
``l2.weight (in + c + a, c)`` (rows: from L1 |
from L2 | from L3); ``l2.<param> (c,)``; ``l3.weight (c + a, a)`` (rows: from L2 | from L3);
``l3.<param> (a,)``; ``out.gain (a,)``. With ``k`` neuron parameters the size is
``4 in^2 + 3 in + in^2 + (in + c + a) c + (c + a) a + k (in + c + a) + a``.
"""
from __future__ import annotations

import numpy as np

from . import snn_kernels
from .config import ControllerConfig
from .genome import GeneBlock, weight_block
from .layers import linear, preprocessor
from .network import Network
from .neurons import make_neuron_model
from .rnn import preprocessor_blocks


class SNNNetwork(Network):
    arch = 'snn'

    def __init__(self, obs_dim: int, act_dim: int, config: ControllerConfig):
        self.neuron = make_neuron_model(config.snn.neuron_model, config.neuron_settings)
        super().__init__(obs_dim, act_dim, config)
        if self.compiled:  # the compiled pass reads the (P, 1, n) neuron parameters in place
            self.row_vectors = self.row_vectors - {
                f'{layer}.{name}' for layer in self.layer_sizes
                for name in self.neuron.param_names}

    @property
    def compiled(self) -> bool:
        """Whether :meth:`step` runs the compiled pass (Berland neurons) rather than
        :meth:`reference_step`."""
        return self.neuron.name == 'berland'

    @property
    def context_size(self) -> int:
        return self.config.snn.context_factor * self.obs_dim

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
        scale = self.config.common.weight_init_scale
        n, c, a = self.obs_dim, self.context_size, self.act_dim
        snn = self.config.snn
        return (
            preprocessor_blocks(n, self.config.common)
            + [self._input_block(n, scale)] + self._neuron_blocks('l1', n)
            + [weight_block('l2.weight', n + c + a, c, scale)] + self._neuron_blocks('l2', c)
            + [weight_block('l3.weight', c + a, a, scale)] + self._neuron_blocks('l3', a)
            + [GeneBlock('out.gain', (a,), ('uniform',) + snn.gain_init,
                         snn.gain_bounds)]
        )

    def _input_block(self, n: int, scale: float) -> GeneBlock:
        """L1's input weights: dense (in, in), or one weight per input (``one_to_one``,
        fan-in 1: init N(0, scale^2))."""
        if self.config.snn.input_mapping == 'one_to_one':
            return GeneBlock('l1.weight', (n,), ('normal', scale))
        return weight_block('l1.weight', n, n, scale)

    def state_shapes(self):
        shapes = {}
        for layer, size in self.layer_sizes.items():
            for name in self.neuron.state_names:
                shapes[f'{layer}.{name}'] = (size,)
        shapes['l2.spikes'] = (self.context_size,)
        shapes['l3.spikes'] = (self.act_dim,)
        shapes['l3.train'] = (self.config.snn.spike_train_length, self.act_dim)
        shapes['l3.cursor'] = ()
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
            (population, episodes, self.config.snn.spike_train_length, self.act_dim),
            dtype=bool)
        state['l3.cursor'] = np.zeros((population, episodes), dtype=np.int64)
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

    def step(self, params, state, obs, in_place=False):
        if not self.compiled:
            return self.reference_step(params, state, obs)
        current = linear(preprocessor(obs, params), params['l1.weight'])
        return self._compiled_spiking_step(params, state, current, in_place)

    def reference_step(self, params, state, obs, in_place=False):
        """:meth:`step` composed from the neuron model's NumPy step and :meth:`decode`, layer
        by layer (the definition; never in place)."""
        current = linear(preprocessor(obs, params), params['l1.weight'])
        new_state = {}
        spikes1 = self._spiking_layer('l1', params, state, new_state, current=current)
        spikes2 = self._spiking_layer('l2', params, state, new_state,
                                      spikes=[spikes1, state['l2.spikes'], state['l3.spikes']])
        spikes3 = self._spiking_layer('l3', params, state, new_state,
                                      spikes=[spikes2, state['l3.spikes']])
        new_state['l2.spikes'] = spikes2
        new_state['l3.spikes'] = spikes3
        action, new_state['l3.train'], new_state['l3.cursor'], new_state['l3.count'] = \
            self.decode(state['l3.train'], state['l3.cursor'], spikes3, state['l3.count'],
                        params['out.sine_table'], params['out.gain'])
        return action, new_state

    _STATE_NAMES = ('l1.m', 'l1.t', 'l2.m', 'l2.t', 'l3.m', 'l3.t')
    _PARAM_NAMES = ('l1.a', 'l1.b', 'l1.c', 'l2.a', 'l2.b', 'l2.c', 'l3.a', 'l3.b', 'l3.c')

    def _compiled_spiking_step(self, params, state, current, in_place):
        """The spiking layers and decoding of Berland neurons in one compiled pass
        (``snn_kernels.spiking_step``), into ``state``'s own arrays if ``in_place``. The
        arrays are those :meth:`prepare` and :meth:`initial_state` make (checked: the
        kernel reads without bounds checks)."""
        dtype = current.dtype
        neuron_state = tuple(state[k] for k in self._STATE_NAMES)
        neuron_params = tuple(params[k] for k in self._PARAM_NAMES)
        typed = [(x, dtype) for x in neuron_state + neuron_params + (
            current, params['l2.weight'], params['l3.weight'], params['out.sine_table'],
            params['out.gain'])]
        typed += [(state[k], bool) for k in ('l2.spikes', 'l3.spikes', 'l3.train')]
        typed += [(state[k], np.int64) for k in ('l3.cursor', 'l3.count')]
        if not (all(isinstance(x, np.ndarray) and x.dtype == want and x.flags.c_contiguous
                    for x, want in typed)
                and all(x.shape[1] == 1 for x in neuron_params)):
            raise ValueError('snn step: state and parameters must be the C-contiguous '
                             f'{dtype} arrays of initial_state() and prepare()')
        if in_place:
            new_state = dict(state)
        else:
            new_state = {k: np.empty_like(state[k]) for k in self._STATE_NAMES
                         + ('l2.spikes', 'l3.spikes', 'l3.cursor', 'l3.count')}
            new_state['l3.train'] = state['l3.train'].copy()  # the kernel writes one step
        action = np.empty(state['l3.count'].shape, dtype=dtype)
        snn_kernels.spiking_step(
            current, neuron_state, neuron_params, (params['l2.weight'], params['l3.weight']),
            (state['l2.spikes'], state['l3.spikes']), state['l3.train'], state['l3.cursor'],
            state['l3.count'], params['out.sine_table'], params['out.gain'],
            tuple(new_state[k] for k in self._STATE_NAMES),
            (new_state['l2.spikes'], new_state['l3.spikes']), new_state['l3.train'],
            new_state['l3.cursor'], new_state['l3.count'], action)
        return action, new_state

    def prepare(self, arrays):
        """Step-ready parameters, plus ``out.sine_table (P, N + 1, A)``: the action
        ``sin(gain * (k / N))`` of each spike count k, made once per unpack (the same
        operations as decoding each step, so the same bits)."""
        if self.config.snn.input_mapping == 'one_to_one':
            weights = arrays['l1.weight']  # (P, in): the diagonal of L1's input matrix
            arrays = {**arrays, 'l1.weight': weights[:, :, None] * np.eye(weights.shape[1])}
        params = super().prepare(arrays)
        length = self.config.snn.spike_train_length
        frequencies = (np.arange(length + 1) / length)[None, :, None]
        params['out.sine_table'] = np.sin(params['out.gain'] * frequencies.astype(self.dtype))
        return params

    @staticmethod
    def decode(train, cursor, spikes, count, sine_table, gain):
        """Output decoding ("Function of the output spikes"): this step's spikes replace
        the oldest step of the trains of the last N steps (``train (P, E, N, A)``, a ring
        whose oldest step is ``cursor (P, E)``), the running ``count`` follows, and the
        action is ``sine_table[count]`` = ``sin(gain * (count / N))``.

        Returns ``(action (P, E, A), new train, new cursor, new count)``; the inputs are
        not written. A count outside ``[0, N]`` (only a state built by hand holds one)
        takes ``sin(gain * (count / N))``, the rule itself, and a cursor outside the ring
        counts as 0, as the compiled kernel does.
        """
        length = train.shape[2]
        oldest = np.where((cursor >= 0) & (cursor < length), cursor, 0)[:, :, None, None]
        new_count = count + spikes
        new_count -= np.take_along_axis(train, oldest, axis=2)[:, :, 0]
        new_train = train.copy()
        np.put_along_axis(new_train, oldest, spikes[:, :, None, :], axis=2)
        new_cursor = np.where(oldest[:, :, 0, 0] + 1 < length, oldest[:, :, 0, 0] + 1, 0)
        if new_count.min(initial=0) < 0 or new_count.max(initial=0) > length:
            action = np.sin(gain * (new_count / length))  # the rule, as the kernel computes it
            return action.astype(sine_table.dtype), new_train, new_cursor, new_count
        action = np.take_along_axis(sine_table, new_count, axis=1)
        return action, new_train, new_cursor, new_count

