"""Optional compiled kernels and the constants they take.

The kernels (``*_kernels.py``) are numba modules imported on first use, so that the
package imports fast and works without numba (its NumPy definitions then run, with the
same bits). Their float constants come as one-element arrays of the arrays' dtype: a
literal would make numba compute in float64 even on float32 arrays.
"""
from __future__ import annotations

import importlib
from types import ModuleType

import numpy as np

_MODULES: dict[str, ModuleType | None] = {}
_CONSTANTS: dict[tuple[float, str], np.ndarray] = {}


def kernels(name: str) -> ModuleType | None:
    """The kernel module ``lowg_snn_controller.<name>``, or None without numba."""
    if name not in _MODULES:
        try:
            _MODULES[name] = importlib.import_module(f'{__package__}.{name}')
        except ImportError:
            _MODULES[name] = None
    return _MODULES[name]


def constant(value: float, dtype) -> np.ndarray:
    """``[value]`` in ``dtype`` (cached; only ever read)."""
    key = (value, np.dtype(dtype).str)
    if key not in _CONSTANTS:
        _CONSTANTS[key] = np.full(1, value, dtype)
    return _CONSTANTS[key]
