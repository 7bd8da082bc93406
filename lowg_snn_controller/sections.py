"""The base of every controller settings section (``config/controllers.yaml``): the checks
every section shares, and the range type. Imported by :mod:`.config` and by every neuron
model's file (its settings dataclass), which :mod:`.config` gathers from the registry
(:mod:`.neuron_registry`): this module imports neither.
"""
from __future__ import annotations

from dataclasses import fields
import math

from lowg_rover_sim.base.typed_config import check_types, invalid

PI = math.pi
Range = tuple[float, float]
"""A ``[low, high]`` pair of finite numbers, low <= high."""


class Section:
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
