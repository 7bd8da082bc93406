"""Spiking neuron models (thesis section 2.3).

Three models share one interface, :class:`NeuronModel`, selected by name with
:func:`make_neuron_model` (``snn.neuron_model`` in ``config/controllers.yaml``) from the
registry (:mod:`.neuron_registry`; a new model is one file, a :class:`NeuronModel`
subclass and its settings dataclass, plus one entry there):

* ``berland``    -- the Controller Model of Berland [2], the thesis default (2.3):
  memory ``m`` and adaptive threshold ``t``, only linear operations and a branch.
  The rule is :func:`berland_step` (the definition); its compiled form is
  ``berland_kernels.update``, which the SNN's fused pass runs (the same bits, tested).
* ``izhikevich`` -- Izhikevich's Simple Model [17] (2.3), explicit Euler integration.
* ``lif``        -- a discrete leaky integrate-and-fire neuron (the "integrate and fire"
  behaviour of 2.3 without the adaptive threshold).

Every model evolves its parameters per neuron. A parameter gene is used as is inside the
model's documented bounds and clipped to them when a genome is unpacked
(:meth:`NeuronModel.clip_params`); new genomes draw it uniformly from the narrower
initialisation range. Spikes are punctual and binary (thesis 2.3.1, "Spike shape").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from lowg_rover_sim.base.typed_config import from_mapping

from .layers import spike_linear
from .sections import Range, Section

State = dict[str, np.ndarray]
Params = Mapping[str, np.ndarray]


def berland_step(m, t, current, a, b, c):
    """One step of Berland's Controller Model (thesis 2.3), elementwise.

    All arguments broadcast against each other (any shapes numpy can broadcast); the
    result has the broadcast shape. Exactly::

        m = m + current
        where m >= t (spike):  t = t + b * m;  m = 0
        elsewhere:             m = a * m;      t = t + b * m
        everywhere:            t = t + (c - t) * b / 2

    ``a`` is the memory decay, ``b`` the threshold adaptation rate, ``c`` the resting
    threshold. The inputs are not modified. The arithmetic is in the inputs' common float
    dtype (``np.result_type(..., np.float32)``: float32 arrays give float32 results,
    float64 or integer ones float64).

    Returns:
        ``(m, t, spikes)`` -- new memory, new threshold and the bool spike mask (the
        first branch).

    """
    dtype = np.result_type(m, t, current, a, b, c, np.float32)
    m, t, current, a, b, c = (np.asarray(x, dtype) for x in (m, t, current, a, b, c))
    m = m + current
    spikes = m >= t
    memory = a * m
    t = t + b * np.where(spikes, m, memory)
    m = np.where(spikes, dtype.type(0), memory)
    t = t + (c - t) * b / 2
    return m, t, spikes


# -- the models' settings (``neurons.<name>`` of controllers.yaml) ---------------------
@dataclass(frozen=True)
class BerlandRanges(Section):
    """A range per evolved parameter of the Berland neuron."""

    a: Range
    """Membrane decay (m = a m without a spike)."""
    b: Range
    """Threshold adaptation rate (t += b m; t relaxes to c at rate b/2)."""
    c: Range
    """Resting threshold."""


@dataclass(frozen=True)
class BerlandConfig(Section):
    """The thesis' Controller Model (2.3): m = m + I; spike if m >= t; t relaxes to c at
    rate b/2."""

    initial_threshold: float = 1.0
    """t at episode start (m starts at 0)."""
    bounds: BerlandRanges = field(default_factory=lambda: BerlandRanges(
        a=(0.0, 1.0), b=(0.0, 1.0), c=(0.05, 4.0)))
    """Genes are clipped to these ranges when a genome is unpacked."""
    init: BerlandRanges = field(default_factory=lambda: BerlandRanges(
        a=(0.5, 1.0), b=(0.0, 0.5), c=(0.2, 2.0)))
    """New genomes draw their genes uniformly from these ranges."""


@dataclass(frozen=True)
class IzhikevichRanges(Section):
    """A range per evolved parameter of the Izhikevich neuron."""

    k1: Range
    """Quadratic term of v' (Izhikevich: 0.04)."""
    k2: Range
    """Linear term of v' (Izhikevich: 5)."""
    k3: Range
    """Constant term of v' (Izhikevich: 140)."""
    a: Range
    """Recovery rate of u."""
    b: Range
    """Sensitivity of u to v."""
    c: Range
    """v after a spike."""
    d: Range
    """u increment after a spike."""
    threshold: Range
    """Spike when v exceeds it."""


@dataclass(frozen=True)
class IzhikevichConfig(Section):
    """Izhikevich's neuron: v' = k1 v^2 + k2 v + k3 - u + I; u' = a (b v - u)."""

    dt: float = 1.0
    """One control step, integrated in ``substeps`` Euler steps."""
    substeps: int = 2
    """Euler steps per control step."""
    v_init: float = -65.0
    """v at episode start."""
    u_init: float = -13.0
    """u at episode start."""
    v_limit: float = 1000.0
    """v is clipped to +-v_limit after each Euler step."""
    bounds: IzhikevichRanges = field(default_factory=lambda: IzhikevichRanges(
        k1=(0.0, 0.1), k2=(0.0, 10.0), k3=(50.0, 200.0), a=(0.001, 0.2), b=(0.0, 0.5),
        c=(-80.0, -40.0), d=(0.0, 10.0), threshold=(10.0, 50.0)))
    """Genes are clipped to these ranges when a genome is unpacked."""
    init: IzhikevichRanges = field(default_factory=lambda: IzhikevichRanges(
        k1=(0.0395, 0.04), k2=(5.0, 5.05), k3=(139.0, 140.0), a=(0.01, 0.05),
        b=(0.2, 0.25), c=(-70.0, -50.0), d=(2.0, 8.0), threshold=(28.0, 32.0)))
    """New genomes draw their genes uniformly from these ranges: near Izhikevich's 0.04, 5,
    140, since wider spreads can lose the resting state ((k2 - b)^2 < 4 k1 k3) and the
    neuron then fires without input."""


@dataclass(frozen=True)
class LIFRanges(Section):
    """A range per evolved parameter of the leaky integrate-and-fire neuron."""

    leak: Range
    """Membrane decay per control step."""
    threshold: Range
    """Spike (and v = 0) when v reaches it."""


@dataclass(frozen=True)
class LIFConfig(Section):
    """Leaky integrate-and-fire: v = leak * v + I; spike and v = 0 if v >= threshold."""

    bounds: LIFRanges = field(default_factory=lambda: LIFRanges(
        leak=(0.0, 1.0), threshold=(0.05, 4.0)))
    """Genes are clipped to these ranges when a genome is unpacked."""
    init: LIFRanges = field(default_factory=lambda: LIFRanges(
        leak=(0.5, 1.0), threshold=(0.2, 2.0)))
    """New genomes draw their genes uniformly from these ranges."""


class NeuronModel:
    """Common interface of the spiking neuron models.

    Attributes:
        name: registry name (``snn.neuron_model``).
        param_names: evolved per-neuron parameters, in genome order.
        state_names: per-neuron state variables.
        param_bounds: name -> (low, high); genes are clipped to it on unpack.
        param_init_ranges: name -> (low, high); uniform initialisation range.

    ``settings`` (the class attribute) is the model's settings dataclass, the
    ``neurons.<name>`` section of controllers.yaml (a frozen dataclass on
    :class:`~.sections.Section`); an instance holds one such settings object, checked
    (``self.settings.<field>``).

    """

    name = ''
    param_names: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ()

    settings: type[Section] = Section

    def __init__(self, settings: Section):
        cls = type(self).settings
        if not isinstance(settings, cls):
            raise TypeError(f'{self.name} neuron settings: expected a {cls.__name__}, got '
                            f'{type(settings).__name__} (make_neuron_model takes a mapping)')
        self.settings = settings
        self.param_bounds = {p: getattr(settings.bounds, p) for p in self.param_names}
        self.param_init_ranges = {p: getattr(settings.init, p) for p in self.param_names}

    def initial_state(self, shape, dtype=np.float64) -> State:
        """Resting state, one array of ``shape`` and ``dtype`` per state variable."""
        raise NotImplementedError

    def step(self, state: State, current: np.ndarray, params: Params):
        """Advance one control step.

        Args:
            state: arrays of the shape of ``current`` (not modified).
            current: input current, any shape (e.g. ``(P, E, n)``).
            params: name -> array broadcastable to ``current`` (e.g. ``(P, 1, n)``).

        Returns:
            ``(new_state, spikes)``, ``spikes`` a bool array shaped like ``current``.

        """
        raise NotImplementedError

    def step_from_spikes(self, state: State, spikes: list[np.ndarray], weight: np.ndarray,
                         params: Params):
        """:meth:`step` with ``current = concat(spikes) @ weight``: ``spikes`` bool
        ``(P, E, K_i)`` arrays, ``weight (P, sum K_i, N)`` (see
        :func:`layers.spike_linear`)."""
        return self.step(state, spike_linear(spikes, weight), params)

    def clip_params(self, name: str, values: np.ndarray) -> np.ndarray:
        """Map raw genes of parameter ``name`` into its bounds (clip)."""
        low, high = self.param_bounds[name]
        return np.clip(values, low, high)


class BerlandNeuron(NeuronModel):
    """Berland's Controller Model (thesis 2.3), the default; update = :func:`berland_step`.

    State: memory ``m`` (starts at 0) and threshold ``t`` (starts at
    ``initial_threshold``, then relaxes towards the evolved resting value ``c``). With
    ``t > 0`` and no input the neuron never spikes.
    """

    name = 'berland'
    settings = BerlandConfig
    param_names = ('a', 'b', 'c')
    state_names = ('m', 't')

    def initial_state(self, shape, dtype=np.float64) -> State:
        return {
            'm': np.zeros(shape, dtype),
            't': np.full(shape, self.settings.initial_threshold, dtype),
        }

    def step(self, state, current, params):
        m, t, spikes = berland_step(state['m'], state['t'], current, params['a'],
                                    params['b'], params['c'])
        return {'m': m, 't': t}, spikes


class IzhikevichNeuron(NeuronModel):
    """Izhikevich's Simple Model (thesis 2.3), integrated with explicit Euler.

    ``v' = k1 v^2 + k2 v + k3 - u + I``, ``u' = a (b v - u)``; if ``v > threshold``:
    ``v = c``, ``u = u + d`` (a spike). One control step is ``substeps`` Euler steps of
    ``dt / substeps`` (settings); a spike in any substep counts as the step's spike. ``v``
    is clipped to ``[-v_limit, v_limit]`` after each substep so that evolved parameters
    cannot make it overflow. State starts at ``v_init``, ``u_init``.
    """

    name = 'izhikevich'
    settings = IzhikevichConfig
    param_names = ('k1', 'k2', 'k3', 'a', 'b', 'c', 'd', 'threshold')
    state_names = ('v', 'u')

    def initial_state(self, shape, dtype=np.float64) -> State:
        return {
            'v': np.full(shape, self.settings.v_init, dtype),
            'u': np.full(shape, self.settings.u_init, dtype),
        }

    def step(self, state, current, params):
        substeps = self.settings.substeps
        h = self.settings.dt / substeps
        limit = self.settings.v_limit
        v, u = state['v'], state['u']
        spikes = np.zeros(np.broadcast_shapes(np.shape(v), np.shape(current)), dtype=bool)
        for _ in range(substeps):
            dv = (params['k1'] * v + params['k2']) * v + params['k3'] - u + current
            du = params['a'] * (params['b'] * v - u)
            v = np.clip(v + h * dv, -limit, limit)
            u = u + h * du
            fired = v > params['threshold']
            v = np.where(fired, params['c'], v)
            u = np.where(fired, u + params['d'], u)
            spikes |= fired
        return {'v': v, 'u': u}, spikes


class LeakyIntegrateFireNeuron(NeuronModel):
    '''Discrete leaky integrate-and-fire neuron (thesis 2.3, "integrate and fire").

    ``v = leak * v + I``; if ``v >= threshold``: spike and ``v = 0``. State ``v`` starts
    at 0, so with no input it never spikes (``threshold > 0``).
    '''

    name = 'lif'
    settings = LIFConfig
    param_names = ('leak', 'threshold')
    state_names = ('v',)

    def initial_state(self, shape, dtype=np.float64) -> State:
        return {'v': np.zeros(shape, dtype)}

    def step(self, state, current, params):
        v = params['leak'] * state['v'] + current
        spikes = v >= params['threshold']
        return {'v': np.where(spikes, 0.0, v)}, spikes


def make_neuron_model(name: str, settings: Section | Mapping | None = None) -> NeuronModel:
    """Build the neuron model registered as ``name`` with its ``neurons.<name>`` settings:
    an instance of the model's ``settings`` dataclass, or a mapping of overrides of its
    defaults (checked: ConfigError naming ``neurons.<name>.<key>``), or None (the
    defaults)."""
    from .neuron_registry import neuron_model_classes  # the registry imports this module

    models = neuron_model_classes()
    try:
        cls = models[name]
    except KeyError:
        raise ValueError(
            f'unknown neuron model {name!r} (expected one of {sorted(models)})') from None
    if not isinstance(settings, cls.settings):
        settings = from_mapping(cls.settings, settings, key=f'neurons.{name}')
    return cls(settings)


def __getattr__(name: str):
    """``NEURON_MODELS``: name -> class, the registry's (:mod:`.neuron_registry`)."""
    if name == 'NEURON_MODELS':
        from .neuron_registry import neuron_model_classes
        return neuron_model_classes()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
