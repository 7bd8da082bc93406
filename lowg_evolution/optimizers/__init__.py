"""Evolutionary optimizers of the direct encoding (thesis section 3.1), one per module.

``make(name, dim, population, *, seed, initial_population=None, **hyper)`` builds one:

* ``'ga'``: Genetic Algorithm, Algorithm 1 (``ga.GA``, hyper ``ga.GAHyper``).
* ``'nes'``: Natural Evolution Strategy / OpenAI-ES, Algorithm 2 (``nes.NES``).
* ``'de'``: Differential Evolution, Algorithm 3 (``de.DE``).
* ``'cmaes'``: pycma CMA-ES, not in the thesis (``cmaes.CMAES``).

The registry is one table (``_OPTIMIZERS``: (optimizer class, hyperparameter dataclass)
pairs, keyed in ``_REGISTRY`` by the class's ``name``); a new optimizer is one module
(an :class:`Optimizer` subclass and its frozen hyperparameter dataclass, each field with
its default and docstring) plus one entry there, or :func:`register` from outside the
package. Every list of optimizer names (the run config's ``algo``, ``lowg-evolve --algo``,
the studies) reads :func:`names`.

Defaults are the thesis' choices (section 4.3, appendix A). The protocol (ask / tell /
known_fitness / current / set_current_fitness / best / state_dict) is described in
``base``. Every setting is checked here, before any work: a bad one raises
``OptimizerConfigError`` (the project's ``ConfigError``, a ValueError) with one line
saying what is wrong and what is expected.
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np

from .base import (
    build_hyper,
    check_initial_population,
    check_int,
    check_seed,
    Optimizer,
    OptimizerConfigError,
)
from .cmaes import CMAES, CMAESHyper
from .de import DE, DEHyper
from .ga import GA, GAHyper
from .nes import NES, NESHyper

#: each optimizer class and its hyperparameter dataclass; the class's ``name`` is its key
_OPTIMIZERS: tuple[tuple[type[Optimizer], type], ...] = (
    (GA, GAHyper),
    (NES, NESHyper),
    (DE, DEHyper),
    (CMAES, CMAESHyper),
)
_REGISTRY: dict[str, tuple[type[Optimizer], type]] = {
    cls.name: (cls, hyper) for cls, hyper in _OPTIMIZERS}

DEFAULT_OPTIMIZER = 'de'
"""The optimizer of a run that names none (thesis 4.4's best on the low-g worlds)."""


def names() -> tuple[str, ...]:
    """The registered optimizers, in registration order."""
    return tuple(_REGISTRY)


def hyper_class(name: str) -> type:
    """The hyperparameter dataclass of optimizer ``name`` (ConfigError if unknown)."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise OptimizerConfigError(
            f'unknown optimizer {name!r}; expected one of {", ".join(names())}')
    return _REGISTRY[name][1]


def optimizer_class(name: str) -> type[Optimizer]:
    """The :class:`Optimizer` subclass of optimizer ``name`` (ConfigError if unknown)."""
    hyper_class(name)
    return _REGISTRY[name][0]


def register(cls: type[Optimizer], hyper_cls: type) -> None:
    """Add an :class:`Optimizer` subclass, under its ``name`` attribute, with its frozen
    hyperparameter dataclass (``check(dim, population)`` method). What an entry of
    ``_OPTIMIZERS`` does, for optimizers that live outside this package."""
    name = cls.name
    if name in _REGISTRY and _REGISTRY[name] != (cls, hyper_cls):
        raise ValueError(f'optimizer {name!r} is registered already')
    _REGISTRY[name] = (cls, hyper_cls)


def __getattr__(attr: str):
    """``OPTIMIZERS``: :func:`names` at the time of use."""
    if attr == 'OPTIMIZERS':
        return names()
    raise AttributeError(f'module {__name__!r} has no attribute {attr!r}')


def make(name: str, dim: int, population: int, *, seed: int | None,
         initial_population: Any = None, **hyper: Any) -> Optimizer:
    """Build optimizer ``name`` for ``(population, dim)`` genomes.

    seed: None or a non-negative int for ``np.random.default_rng``; the optimizer owns that
        Generator and draws everything from it.
    initial_population: optional finite ``(population, dim)`` array (e.g. from the
        controllers' own initialisation). Default: standard normal draws from the
        optimizer's Generator (``cmaes``: x0 = its mean, default zeros).
    hyper: the fields of the algorithm's hyperparameter dataclass.
    """
    hyper_cls = hyper_class(name)
    dim = check_int('dim', dim, 1)
    population = check_int('population', population, 2)
    seed = check_seed(seed)
    cls = _REGISTRY[name][0]
    try:
        h = build_hyper(hyper_cls, name, hyper)
    except TypeError as exc:  # e.g. a dataclass field given twice; should not happen
        raise OptimizerConfigError(f'{name}: bad hyperparameters: {exc}') from None
    h.check(dim, population)
    initial = check_initial_population(initial_population, population, dim)
    return cls(dim, population, h, seed, initial)


def from_state_dict(d: dict[str, np.ndarray]) -> Optimizer:
    """Rebuild an optimizer from ``state_dict()`` alone (name, sizes, hyper, seed inside)."""
    name = str(np.asarray(d['name']).item())
    seed = int(np.asarray(d['seed']))
    hyper = json.loads(str(np.asarray(d['hyper']).item()))
    opt = make(name, int(np.asarray(d['dim'])), int(np.asarray(d['population'])),
               seed=None if seed < 0 else seed, **hyper)
    opt.load_state_dict(d)
    return opt


__all__ = [
    'CMAES', 'CMAESHyper', 'DE', 'DEHyper', 'DEFAULT_OPTIMIZER', 'GA', 'GAHyper', 'NES',
    'NESHyper', 'OPTIMIZERS', 'Optimizer', 'OptimizerConfigError', 'build_hyper',
    'from_state_dict', 'hyper_class', 'make', 'names', 'register',
]
