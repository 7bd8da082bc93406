"""Controller settings: the dataclasses below, overridden by ``config/controllers.yaml``.

:class:`ControllerConfig` is the schema and holds every default, one frozen dataclass per
section (``common``, ``mlp``, ``rnn``, ``snn``, ``neurons.<model>``), each field with its
docstring. ``controllers.yaml`` and the ``config`` overrides given to ``make_policy`` (the
same nested layout) hold only what differs; they are read by
:mod:`lowg_rover_sim.typed_config` (a mujoco-free module): an unknown key (the valid ones
listed), a duplicate key or a value of the wrong type or range raises ``ValueError``
(:class:`ConfigError`) with one line naming the dotted key, e.g.
``snn.spike_train_length: expected int, got str ('ten')``. Every integer
setting is a count >= 1, every number finite, every ``[low, high]`` pair finite with
low <= high.

The networks read the configuration as a plain nested dict (:func:`validate`,
:func:`effective_config`, :data:`DEFAULTS`: ``config['snn']['neuron_model']``; pairs are
tuples), which is also what a genome file's description stores (:func:`to_jsonable`).

Values that come from the thesis (section 4.1 and 2.3.1) are marked (thesis): MLP history
of 4 observations, hidden sizes proportional to the input (factor 1 here), preprocessor
``in -> 2 in -> in``, context stratum twice the input size, sine decoding of the output
spike frequency with an evolved gain, Berland neurons. The thesis gives no numbers for the
spike-train length, initialisation scales or neuron-parameter ranges; those defaults are
this package's choices.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
import math
from pathlib import Path
import sys
from typing import Any, get_args, Literal, Mapping

from lowg_rover_sim.typed_config import (
    check_types,
    ConfigError,
    from_mapping,
    invalid,
    load_file,
)

CONFIG_NAME = 'controllers.yaml'
PI = math.pi
Dtype = Literal['float32', 'float64']
DTYPES = get_args(Dtype)
Range = tuple[float, float]
"""A ``[low, high]`` pair of finite numbers, low <= high."""

__all__ = ['BerlandConfig', 'CommonConfig', 'ConfigError', 'ControllerConfig', 'DEFAULTS',
           'DTYPES', 'default_config_path', 'effective_config', 'IzhikevichConfig',
           'LIFConfig', 'load_config', 'MLPConfig', 'NeuronsConfig', 'RNNConfig',
           'SNNConfig', 'to_jsonable', 'validate']


class _Section:
    """Checks shared by every controller section: integers are counts >= 1, numbers are
    finite, pairs are finite with low <= high."""

    def __post_init__(self):
        check_types(self)
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (bool, str)) or value is None:
                continue
            if isinstance(value, int) and value < 1:
                raise invalid(f.name, 'a positive int', value)
            if isinstance(value, float) and not math.isfinite(value):
                raise invalid(f.name, 'a finite number', value)
            if isinstance(value, tuple) and not (
                    all(math.isfinite(v) for v in value) and value[0] <= value[1]):
                raise invalid(f.name, 'a [low, high] pair of finite numbers with '
                              'low <= high', value)


@dataclass(frozen=True)
class CommonConfig(_Section):
    """Settings of every architecture."""

    obs_clip: float = 1000.0
    """Observations: NaN -> 0, +-inf and larger values -> +-obs_clip."""
    weight_init_scale: float = 1.0
    """Initial weights ~ N(0, (scale / sqrt(fan_in))^2)."""
    bias_init_std: float = 0.1
    """Initial biases ~ N(0, std^2)."""
    dtype: Dtype = 'float32'
    """The networks' arithmetic: float32, or float64. The genome stays float64; the SNN step
    is bound by memory traffic (its weights: 6 MB in float32 at 100 individuals, 12 MB in
    float64), so float32 is about 1.5 times faster. Genome files keep the dtype they were
    evolved with (files written before this setting existed: float64)."""


@dataclass(frozen=True)
class MLPConfig(_Section):
    """The MLP (thesis 4.1)."""

    history: int = 4
    """(thesis) Input = the last 4 observations concatenated."""
    hidden_factor: int = 1
    """Hidden size = hidden_factor * history * obs_dim (thesis: proportional)."""
    hidden_layers: int = 3
    """(thesis) Three hidden layers, tanh everywhere."""


@dataclass(frozen=True)
class RNNConfig(_Section):
    """The recurrent network (thesis 4.1)."""

    recurrent_factor: int = 2
    """(thesis) Recurrent layer twice the input size."""


@dataclass(frozen=True)
class SNNConfig(_Section):
    """The stratified spiking network (thesis 2.3, 4.1)."""

    neuron_model: str = 'berland'
    """(thesis) The Controller Model, ``berland``; also ``izhikevich``, ``lif``."""
    context_factor: int = 2
    """(thesis) Context stratum L2 = context_factor * obs_dim neurons."""
    spike_train_length: int = 10
    """N control steps of output spikes whose frequency is decoded (thesis 2.3.1)."""
    input_mapping: Literal['dense', 'one_to_one'] = 'dense'
    """How the preprocessor feeds the input stratum L1: ``dense`` (an evolved in x in
    weight matrix) or ``one_to_one`` (thesis 4.1: the input stratum is "in a 1-1 relation
    to the observed measure": neuron i gets preprocessor output i through one evolved
    weight, ``in`` genes instead of ``in^2``)."""
    gain_bounds: Range = (-4 * PI, 4 * PI)
    """Range of the evolved output gain: action = sin(gain * frequency)."""
    gain_init: Range = (-PI, PI)
    """Range that new genomes draw the gain from, uniformly."""

    def __post_init__(self):
        super().__post_init__()
        from .neurons import NEURON_MODELS  # local import: neurons does not need config

        if self.neuron_model not in NEURON_MODELS:
            raise ConfigError(
                f'neuron_model: unknown model {self.neuron_model!r} (expected one of: '
                f'{", ".join(sorted(NEURON_MODELS))})')


# Per-neuron evolved parameters: genes are clipped to ``bounds`` when a genome is unpacked;
# new genomes draw them uniformly from ``init``.
@dataclass(frozen=True)
class BerlandRanges(_Section):
    """A range per evolved parameter of the Berland neuron."""

    a: Range
    """Membrane decay (m = a m without a spike)."""
    b: Range
    """Threshold adaptation rate (t += b m; t relaxes to c at rate b/2)."""
    c: Range
    """Resting threshold."""


@dataclass(frozen=True)
class BerlandConfig(_Section):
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
class IzhikevichRanges(_Section):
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
class IzhikevichConfig(_Section):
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
class LIFRanges(_Section):
    """A range per evolved parameter of the leaky integrate-and-fire neuron."""

    leak: Range
    """Membrane decay per control step."""
    threshold: Range
    """Spike (and v = 0) when v reaches it."""


@dataclass(frozen=True)
class LIFConfig(_Section):
    """Leaky integrate-and-fire: v = leak * v + I; spike and v = 0 if v >= threshold."""

    bounds: LIFRanges = field(default_factory=lambda: LIFRanges(
        leak=(0.0, 1.0), threshold=(0.05, 4.0)))
    """Genes are clipped to these ranges when a genome is unpacked."""
    init: LIFRanges = field(default_factory=lambda: LIFRanges(
        leak=(0.5, 1.0), threshold=(0.2, 2.0)))
    """New genomes draw their genes uniformly from these ranges."""


@dataclass(frozen=True)
class NeuronsConfig(_Section):
    """The neuron models of the SNN (``snn.neuron_model`` picks one)."""

    berland: BerlandConfig = field(default_factory=BerlandConfig)
    """(thesis) The Controller Model."""
    izhikevich: IzhikevichConfig = field(default_factory=IzhikevichConfig)
    """Izhikevich's model."""
    lif: LIFConfig = field(default_factory=LIFConfig)
    """Leaky integrate-and-fire."""


@dataclass(frozen=True)
class ControllerConfig(_Section):
    """Every controller setting (the layout of ``controllers.yaml``)."""

    common: CommonConfig = field(default_factory=CommonConfig)
    """Settings of every architecture."""
    mlp: MLPConfig = field(default_factory=MLPConfig)
    """The MLP."""
    rnn: RNNConfig = field(default_factory=RNNConfig)
    """The recurrent network."""
    snn: SNNConfig = field(default_factory=SNNConfig)
    """The spiking network."""
    neurons: NeuronsConfig = field(default_factory=NeuronsConfig)
    """The SNN's neuron models."""


#: every default, as the nested dict the networks read (pairs are tuples)
DEFAULTS: dict[str, Any] = asdict(ControllerConfig())


def default_config_path() -> Path | None:
    """``config/controllers.yaml`` next to the package, else the installed share copy."""
    candidates = (
        Path(__file__).resolve().parents[1] / 'config' / CONFIG_NAME,
        Path(sys.prefix) / 'share' / 'lowg_rover_sim' / 'config' / CONFIG_NAME,
    )
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    return None


def _as_config(config: ControllerConfig | Mapping) -> ControllerConfig:
    if isinstance(config, ControllerConfig):
        return config
    return from_mapping(ControllerConfig, config, where='controller config')


def validate(overrides: Mapping | None, base: ControllerConfig | Mapping | None = None, *,
             key: str = '') -> dict:
    """Merge ``overrides`` over ``base`` (default: the defaults), checking every key.

    ``key``: the dotted key of ``overrides`` in its file, for the messages (e.g.
    ``controller`` in a run preset). Returns a new fully populated config dict; raises
    ValueError (one line) on bad input.
    """
    base = ControllerConfig() if base is None else _as_config(base)
    if overrides is None:
        return asdict(base)
    if not isinstance(overrides, Mapping):
        raise invalid(key or 'controller config', 'a mapping of ControllerConfig settings',
                      overrides)
    return asdict(from_mapping(ControllerConfig, overrides, base=base, key=key))


def _file_config(path: str | Path | None = None) -> ControllerConfig:
    path = default_config_path() if path is None else Path(path)
    if path is None:
        return ControllerConfig()
    return load_file(ControllerConfig, path)


def load_config(path: str | Path | None = None) -> dict:
    """``controllers.yaml`` (``path`` or :func:`default_config_path`) over the defaults.

    A missing default file means the defaults. Raises ValueError (one line) if the file is
    not valid YAML or fails validation.
    """
    return asdict(_file_config(path))


def effective_config(overrides: Mapping | None = None, *, key: str = '') -> dict:
    """controllers.yaml with ``overrides`` (same layout as the file) merged on top."""
    return validate(overrides, base=_file_config(), key=key)


def to_jsonable(value: Any) -> Any:
    """Tuples -> lists, recursively (for descriptions)."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value
