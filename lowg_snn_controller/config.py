"""Controller settings: ``config/controllers.yaml`` validated against typed defaults.

:data:`DEFAULTS` is the schema: every key the file may hold, with the type its value must
have (an int is accepted where a float is expected; a ``[low, high]`` pair of numbers
where a pair is expected). The file and the ``config`` overrides given to ``make_policy``
may omit keys (the defaults apply) but an unknown key or a value of the wrong type raises
``ValueError`` with one line naming the dotted key, e.g. ``snn.spike_train_length:
expected int, got str``.

Values that come from the thesis (section 4.1 and 2.3.1): MLP history of 4 observations,
hidden sizes proportional to the input (factor 1 here), preprocessor ``in -> 2 in -> in``,
context stratum twice the input size, sine decoding of the output spike frequency with an
evolved gain, Berland neurons. The thesis gives no numbers for the spike-train length,
initialisation scales or neuron-parameter ranges; the defaults below are this package's
choices (documented in controllers.yaml).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
import sys
from typing import Any, Mapping

import yaml

CONFIG_NAME = 'controllers.yaml'
DTYPES = ('float32', 'float64')
PI = math.pi


def _pair(low: float, high: float) -> tuple[float, float]:
    return (float(low), float(high))


#: schema and default values; tuples are ``[low, high]`` pairs
DEFAULTS: dict[str, Any] = {
    'common': {
        'obs_clip': 1000.0,  # observations: NaN -> 0, +-inf and beyond -> +-obs_clip
        'weight_init_scale': 1.0,  # weights ~ N(0, (scale / sqrt(fan_in))^2)
        'bias_init_std': 0.1,  # biases ~ N(0, std^2)
        'dtype': 'float32',  # the networks' arithmetic: float32, or float64 (see the yaml)
    },
    'mlp': {
        'history': 4,  # thesis 4.1: last 4 observations concatenated
        'hidden_factor': 1,  # hidden size = hidden_factor * (history * obs_dim)
        'hidden_layers': 3,  # thesis 4.1: three hidden layers, tanh
    },
    'rnn': {
        'recurrent_factor': 2,  # thesis 4.1: recurrent layer twice the input size
    },
    'snn': {
        'neuron_model': 'berland',  # thesis 2.3: the Controller Model
        'context_factor': 2,  # L2 size = context_factor * obs_dim (thesis 4.1)
        'spike_train_length': 10,  # N of thesis 2.3.1 "Function of the output spikes"
        'gain_bounds': _pair(-4 * PI, 4 * PI),  # action = sin(gain * frequency)
        'gain_init': _pair(-PI, PI),
    },
    'neurons': {
        'berland': {
            'initial_threshold': 1.0,
            'bounds': {'a': _pair(0.0, 1.0), 'b': _pair(0.0, 1.0), 'c': _pair(0.05, 4.0)},
            'init': {'a': _pair(0.5, 1.0), 'b': _pair(0.0, 0.5), 'c': _pair(0.2, 2.0)},
        },
        'izhikevich': {
            'dt': 1.0,
            'substeps': 2,
            'v_init': -65.0,
            'u_init': -13.0,
            'v_limit': 1000.0,
            'bounds': {
                'k1': _pair(0.0, 0.1), 'k2': _pair(0.0, 10.0), 'k3': _pair(50.0, 200.0),
                'a': _pair(0.001, 0.2), 'b': _pair(0.0, 0.5), 'c': _pair(-80.0, -40.0),
                'd': _pair(0.0, 10.0), 'threshold': _pair(10.0, 50.0),
            },
            'init': {
                # near Izhikevich's 0.04, 5, 140: wider spreads lose the resting state
                # ((k2 - b)^2 < 4 k1 k3) and the neuron fires without input
                'k1': _pair(0.0395, 0.04), 'k2': _pair(5.0, 5.05), 'k3': _pair(139.0, 140.0),
                'a': _pair(0.01, 0.05), 'b': _pair(0.2, 0.25), 'c': _pair(-70.0, -50.0),
                'd': _pair(2.0, 8.0), 'threshold': _pair(28.0, 32.0),
            },
        },
        'lif': {
            'bounds': {'leak': _pair(0.0, 1.0), 'threshold': _pair(0.05, 4.0)},
            'init': {'leak': _pair(0.5, 1.0), 'threshold': _pair(0.2, 2.0)},
        },
    },
}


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


def _type_name(value: Any) -> str:
    return type(value).__name__


def _coerce(key: str, default: Any, value: Any) -> Any:
    """Check ``value`` against the type of ``default``; return the normalised value."""
    if isinstance(default, dict):
        if not isinstance(value, Mapping):
            raise ValueError(f'{key}: expected a mapping, got {_type_name(value)}')
        return _merge(key, default, value)
    if isinstance(default, tuple):
        if (not isinstance(value, (list, tuple)) or len(value) != 2
                or not all(_is_number(v) for v in value)):
            raise ValueError(f'{key}: expected a [low, high] pair of numbers, got {value!r}')
        low, high = float(value[0]), float(value[1])
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f'{key}: expected finite low <= high, got {value!r}')
        return (low, high)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f'{key}: expected bool, got {_type_name(value)}')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{key}: expected int, got {_type_name(value)}')
        if value < 1:
            raise ValueError(f'{key}: expected a positive int, got {value}')
        return value
    if isinstance(default, float):
        if not _is_number(value):
            raise ValueError(f'{key}: expected float, got {_type_name(value)}')
        if not math.isfinite(float(value)):
            raise ValueError(f'{key}: expected a finite float, got {value!r}')
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError(f'{key}: expected str, got {_type_name(value)}')
        return value
    raise TypeError(f'{key}: unsupported default {default!r}')  # schema bug


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _merge(prefix: str, defaults: Mapping, overrides: Mapping) -> dict:
    merged = copy.deepcopy(dict(defaults))
    for name, value in overrides.items():
        key = f'{prefix}.{name}' if prefix else str(name)
        if name not in defaults:
            raise ValueError(
                f'unknown key {key!r} (expected one of: {", ".join(sorted(defaults))})')
        merged[name] = _coerce(key, defaults[name], value)
    return merged


def validate(overrides: Mapping | None, base: Mapping | None = None) -> dict:
    """Merge ``overrides`` over ``base`` (default :data:`DEFAULTS`), type-checking each key.

    Returns a new fully populated config; raises ValueError (one line) on bad input.
    """
    base = DEFAULTS if base is None else base
    if overrides is None:
        return copy.deepcopy(dict(base))
    if not isinstance(overrides, Mapping):
        raise ValueError(f'controller config: expected a mapping, got {_type_name(overrides)}')
    config = _merge('', base, overrides)
    from .neurons import NEURON_MODELS  # local import: neurons does not need config

    if config['common']['dtype'] not in DTYPES:
        raise ValueError(f'common.dtype: expected one of {", ".join(DTYPES)}, got '
                         f'{config["common"]["dtype"]!r}')
    model = config['snn']['neuron_model']
    if model not in NEURON_MODELS:
        raise ValueError(
            f'snn.neuron_model: unknown model {model!r} (expected one of: '
            f'{", ".join(sorted(NEURON_MODELS))})')
    return config


def load_config(path: str | Path | None = None) -> dict:
    """Read ``controllers.yaml`` (``path`` or :func:`default_config_path`) with safe_load.

    A missing default file means the built-in :data:`DEFAULTS`. Raises ValueError (one
    line) if the file is not valid YAML or fails validation.
    """
    path = default_config_path() if path is None else Path(path)
    if path is None:
        return validate(None)
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as error:
        message = str(error).replace('\n', ' ')
        raise ValueError(f'{path}: not valid YAML ({message})') from None
    try:
        return validate(data or {})
    except ValueError as error:
        raise ValueError(f'{path}: {error}') from None


def effective_config(overrides: Mapping | None = None) -> dict:
    """controllers.yaml with ``overrides`` (same layout as the file) merged on top."""
    return validate(overrides, base=load_config())


def to_jsonable(value: Any) -> Any:
    """Tuples -> lists, recursively (for descriptions)."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value
