"""Controller settings: the dataclasses below, overridden by ``config/controllers.yaml``.

:class:`ControllerConfig` is the schema and holds every default, one frozen dataclass per
section (``common``, ``mlp``, ``rnn``, ``snn``, ``neurons.<model>``), each field with its
docstring. ``controllers.yaml`` and the ``config`` overrides given to ``make_policy`` (the
same nested layout) hold only what differs; they are read by
:mod:`lowg_rover_sim.base.typed_config` (a mujoco-free module): an unknown key (the valid ones
listed), a duplicate key or a value of the wrong type or range raises ``ValueError``
(:class:`ConfigError`) with one line naming the dotted key, e.g.
``snn.spike_train_length: expected int, got str ('ten')``. Every integer
setting is a count >= 1, every number finite, every ``[low, high]`` pair finite with
low <= high.

The networks and the policy read a :class:`ControllerConfig` (attribute access:
``config.snn.spike_train_length``; pairs are tuples), built by :func:`effective_config`
(controllers.yaml and overrides), :func:`load_config` or :func:`validate`. Plain dicts
exist only at the boundary: a genome file's description stores :func:`to_dict` of the
sections its policy uses, and :func:`validate` reads such a dict back over the defaults
(a key it lacks, e.g. ``snn.input_mapping`` in a file older than that setting, takes its
default).

Values that come from the thesis (section 4.1 and 2.3.1) are marked (thesis): MLP history
of 4 observations, hidden sizes proportional to the input (factor 1 here), preprocessor
``in -> 2 in -> in``, context stratum twice the input size, sine decoding of the output
spike frequency with an evolved gain, Berland neurons. The thesis gives no numbers for the
spike-train length, initialisation scales or neuron-parameter ranges; those defaults are
this package's choices.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, make_dataclass
from pathlib import Path
import sys
from typing import Any, get_args, Literal, Mapping

from lowg_rover_sim.base.typed_config import ConfigError, from_mapping, invalid, load_file

from .neuron_registry import neuron_model_classes
from .neurons import BerlandConfig, IzhikevichConfig, LIFConfig  # their old import path
from .sections import PI, Range, Section

CONFIG_NAME = 'controllers.yaml'
Dtype = Literal['float32', 'float64']
DTYPES = get_args(Dtype)
__all__ = ['BerlandConfig', 'CommonConfig', 'ConfigError', 'ControllerConfig', 'DTYPES',
           'default_config_path', 'effective_config', 'IzhikevichConfig', 'LIFConfig',
           'load_config', 'MLPConfig', 'NeuronsConfig', 'RNNConfig', 'SNNConfig', 'to_dict',
           'to_jsonable', 'validate']


_Section = Section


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
        models = neuron_model_classes()
        if self.neuron_model not in models:
            raise ConfigError(
                f'neuron_model: unknown model {self.neuron_model!r} (expected one of: '
                f'{", ".join(sorted(models))})')


# Per-neuron evolved parameters: genes are clipped to ``bounds`` when a genome is unpacked;
# new genomes draw them uniformly from ``init``.
NeuronsConfig = make_dataclass(
    'NeuronsConfig',
    [(name, cls.settings, field(default_factory=cls.settings))
     for name, cls in neuron_model_classes().items()],
    bases=(Section,), frozen=True)
NeuronsConfig.__module__ = __name__
NeuronsConfig.__doc__ = """The neuron models of the SNN (``snn.neuron_model`` picks one): one
section per entry of the registry (:mod:`.neuron_registry`), each the model's own settings
dataclass (``settings`` of its class): berland (the thesis' Controller Model), izhikevich,
lif."""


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

    @property
    def neuron_settings(self) -> Section:
        """The settings of the neuron model ``snn.neuron_model`` picks
        (``neurons.<snn.neuron_model>``)."""
        return getattr(self.neurons, self.snn.neuron_model)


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
             key: str = '') -> ControllerConfig:
    """Merge ``overrides`` (a nested mapping, the layout of ``controllers.yaml``) over
    ``base`` (default: the dataclass defaults), checking every key.

    ``key``: the dotted key of ``overrides`` in its file, for the messages (e.g.
    ``controller`` in a run preset). Returns the config; raises ValueError
    (:class:`ConfigError`, one line) on bad input.
    """
    base = ControllerConfig() if base is None else _as_config(base)
    if overrides is None:
        return base
    if not isinstance(overrides, Mapping):
        raise invalid(key or 'controller config', 'a mapping of ControllerConfig settings',
                      overrides)
    return from_mapping(ControllerConfig, overrides, base=base, key=key)


def load_config(path: str | Path | None = None) -> ControllerConfig:
    """``controllers.yaml`` (``path`` or :func:`default_config_path`) over the defaults.

    A missing default file means the defaults. Raises ValueError (one line) if the file is
    not valid YAML or fails validation.
    """
    path = default_config_path() if path is None else Path(path)
    if path is None:
        return ControllerConfig()
    return load_file(ControllerConfig, path)


def effective_config(overrides: Mapping | None = None, *, key: str = '') -> ControllerConfig:
    """controllers.yaml with ``overrides`` (same layout as the file) merged on top."""
    return validate(overrides, base=load_config(), key=key)


def to_dict(section: Section) -> dict:
    """A config or one of its sections as plain JSON data (nested dicts, pairs as lists),
    what a genome file's description stores; :func:`validate` reads it back."""
    return to_jsonable(asdict(section))


def to_jsonable(value: Any) -> Any:
    """Tuples -> lists, recursively (for descriptions)."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value
