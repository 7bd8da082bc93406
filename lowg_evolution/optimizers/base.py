"""Shared machinery of the evolutionary optimizers (thesis section 3.1, direct encoding).

Every optimizer follows one ask/tell protocol, evosax-style: the hyperparameters live in a
frozen dataclass (``opt.hyper``) apart from the evolving state, and every random draw comes
from one ``np.random.Generator`` that the optimizer owns, built with
``np.random.default_rng(seed)``.

Protocol, the same for ``ga``, ``nes``, ``de`` and ``cmaes``:

* ``ask()`` -> ``(population, dim)`` float64 array, the individuals of this generation.
  Calling it again before ``tell`` returns the same individuals (no new draws).
* ``known_fitness`` -> ``(population,)``: NaN where the individual must be evaluated,
  finite where the optimizer already knows its fitness (GA elites, thesis 3.1.1 and 4.4:
  only new individuals are evaluated).
* ``tell(fitness)``: ``(population,)`` fitness, MAXIMISED. Entries where ``known_fitness``
  is finite are ignored. NaN and -inf rank last everywhere and never reach a genome; +inf
  is refused (ValueError), it can only come from a broken evaluation.
* ``current()`` -> ``(genomes (k, dim), fitness (k,))``: what the algorithm holds as its
  population (GA/DE: the population, NES: the centre, CMA-ES: the mean); NaN fitness where
  unknown. ``set_current_fitness(f)`` replaces those fitnesses (thesis 4.4: the population
  is re-tested every epoch with more episodes, the NES centre every generation).
* ``best`` -> ``(genome (dim,), fitness)``: see each algorithm's docstring.
* ``generation``: number of completed ``tell`` calls.
* ``state_dict()`` / ``load_state_dict(d)``: plain numpy arrays only (``np.savez`` then
  ``np.load(allow_pickle=False)``), restoring exactly: a restored optimizer continues with
  bit-identical asks and bests.
"""
from __future__ import annotations

import dataclasses
import json
import math
import numbers
from typing import Any, ClassVar

import numpy as np

from lowg_rover_sim.base.typed_config import ConfigError

STATE_FORMAT = 1

OptimizerConfigError = ConfigError
"""An optimizer setting is invalid: the project's one configuration error
(:class:`lowg_rover_sim.base.typed_config.ConfigError`, one line saying what is wrong and what
is expected), under the name this package has always given it."""


# --------------------------------------------------------------------------------------------
# validation helpers (used by the hyperparameter dataclasses and by make())

def check_int(name: str, value: Any, minimum: int) -> int:
    """Return ``value`` as int, refusing bools, non-integers and values below ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise OptimizerConfigError(
            f'{name} must be an integer >= {minimum}, got {value!r}')
    if value < minimum:
        raise OptimizerConfigError(f'{name} must be an integer >= {minimum}, got {value}')
    return int(value)


def check_real(name: str, value: Any, *, positive: bool = False,
               low: float | None = None, high: float | None = None) -> float:
    """Return ``value`` as a finite float, optionally > 0 or inside ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise OptimizerConfigError(f'{name} must be a finite real number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise OptimizerConfigError(f'{name} must be a finite real number, got {value}')
    if positive and value <= 0:
        raise OptimizerConfigError(f'{name} must be > 0, got {value}')
    if low is not None and high is not None and not low <= value <= high:
        raise OptimizerConfigError(f'{name} must lie in [{low}, {high}], got {value}')
    return value


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise OptimizerConfigError(
            f'{name} must be one of {", ".join(repr(c) for c in choices)}, got {value!r}')
    return value


def check_seed(seed: Any) -> int | None:
    """Seeds are None (fresh OS entropy) or a non-negative integer."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise OptimizerConfigError(
            f'seed must be None or a non-negative integer, got {seed!r}')
    return int(seed)


def check_initial_population(initial: Any, population: int, dim: int) -> np.ndarray | None:
    """A finite ``(population, dim)`` float64 copy of ``initial``, or None."""
    if initial is None:
        return None
    try:
        arr = np.array(initial, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OptimizerConfigError(
            f'initial_population must be a numeric array of shape ({population}, {dim}): '
            f'{exc}') from None
    if arr.shape != (population, dim):
        raise OptimizerConfigError(
            f'initial_population must have shape ({population}, {dim}) '
            f'(population, dim), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise OptimizerConfigError(
            f'initial_population must be finite, {int(np.sum(~np.isfinite(arr)))} entries '
            'are NaN or infinite')
    return arr


def build_hyper(cls: type, name: str, hyper: dict[str, Any]):
    """The hyperparameter dataclass ``cls`` of optimizer ``name`` from ``hyper`` (its
    fields' overrides), every value checked by the loader's rules
    (:func:`~lowg_rover_sim.base.typed_config.check_types`) and the class' ranges; unknown keys
    named. ConfigError, one line starting with ``name``, otherwise."""
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(hyper) - set(valid))
    if unknown:
        raise OptimizerConfigError(
            f'unknown hyperparameter(s) for {name!r}: {", ".join(unknown)}; '
            f'valid: {", ".join(valid)}')
    try:
        return cls(**hyper)
    except ConfigError as error:
        message = str(error)
        raise ConfigError(message if message.startswith(f'{name}: ')
                          else f'{name}: {message}') from None


# --------------------------------------------------------------------------------------------
# fitness helpers

def rank_key(fitness: np.ndarray) -> np.ndarray:
    """Fitness with NaN mapped to -inf, so that NaN ranks last in every comparison."""
    return np.where(np.isnan(fitness), -np.inf, fitness)


def order_best_first(fitness: np.ndarray) -> np.ndarray:
    """Indices sorted best first; NaN/-inf last; ties keep index order (stable)."""
    return np.argsort(-rank_key(fitness), kind='stable')


def argbest(fitness: np.ndarray) -> int:
    """Index of the best fitness (NaN last, first index on ties)."""
    return int(order_best_first(fitness)[0])


def _array(d: dict[str, np.ndarray], key: str) -> np.ndarray:
    if key not in d:
        raise ValueError(f'state_dict is missing key {key!r}')
    return np.asarray(d[key])


def _text(d: dict[str, np.ndarray], key: str) -> str:
    return str(_array(d, key).item())


def text_array(text: str) -> np.ndarray:
    """A 0-d numpy unicode array (survives ``np.load(allow_pickle=False)``)."""
    return np.array(text, dtype=np.str_)


# --------------------------------------------------------------------------------------------

class Optimizer:
    """Base of the four optimizers: argument checks, pending ask, common state.

    Subclasses implement ``_ask() -> (genomes, known)``, ``_tell(fitness)`` (fitness has the
    known entries already merged in, NaN/-inf untouched), ``current()``,
    ``_set_current_fitness(f)``, ``best`` and ``_state()`` / ``_load_state(d)``.
    """

    name: ClassVar[str] = ''
    holds_population: ClassVar[bool] = True
    """True: ``current()`` is the population, re-tested at each epoch's end (GA, DE);
    False: it is a centre the generation's samples never evaluate, re-tested every
    generation (NES, CMA-ES). What a study's time estimate counts."""

    @classmethod
    def new_per_generation(cls, population: int, hyper: Any) -> int:
        """How many of a generation's ``population`` individuals are evaluated anew (the
        rest carry their fitness over); ``hyper`` the checked hyperparameters."""
        return population

    def __init__(self, dim: int, population: int, hyper: Any, seed: int | None) -> None:
        self.dim = int(dim)
        self.population = int(population)
        self.hyper = hyper
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        # The Generator's state before any draw: enough to replay a run (CMA-ES resume),
        # even when seed is None.
        self._rng_initial_state = json.dumps(self._rng.bit_generator.state)
        self.generation = 0
        self._pending: np.ndarray | None = None
        self._pending_known: np.ndarray | None = None

    # ---- protocol -------------------------------------------------------------------------

    def ask(self) -> np.ndarray:
        """The ``(population, dim)`` individuals of this generation (a copy)."""
        if self._pending is None:
            genomes, known = self._ask()
            self._pending = np.ascontiguousarray(genomes, dtype=np.float64)
            self._pending_known = np.asarray(known, dtype=np.float64)
        return self._pending.copy()

    @property
    def known_fitness(self) -> np.ndarray:
        """After ``ask()``: NaN where the individual needs evaluating, else its fitness."""
        if self._pending_known is None:
            raise RuntimeError(f'{self.name}: known_fitness is defined only after ask()')
        return self._pending_known.copy()

    def tell(self, fitness: Any) -> None:
        """Report the fitness (maximised) of the individuals returned by ``ask()``."""
        if self._pending is None:
            raise RuntimeError(f'{self.name}: tell() called before ask(); call ask() first')
        f = self._fitness_array(fitness, self.population, 'tell')
        known = self._pending_known
        use_known = np.isfinite(known)
        f = np.where(use_known, known, f)
        told = ~use_known
        if np.any(np.isposinf(f[told])):
            bad = np.flatnonzero(told & np.isposinf(f))
            raise ValueError(f'{self.name}: tell() got +inf fitness at indices {bad.tolist()}')
        self._tell(f)
        self.generation += 1
        self._pending = None
        self._pending_known = None

    def set_current_fitness(self, fitness: Any) -> None:
        """Replace the fitness of the individuals returned by ``current()``.

        NaN marks a fitness as unknown. Allowed at any time after the first ``tell``, also
        between ``ask`` and ``tell``.
        """
        if self.generation == 0:
            raise RuntimeError(
                f'{self.name}: set_current_fitness() needs at least one completed tell()')
        k = self.current()[0].shape[0]
        f = self._fitness_array(fitness, k, 'set_current_fitness')
        if np.any(np.isposinf(f)):
            raise ValueError(f'{self.name}: set_current_fitness() got +inf fitness')
        self._set_current_fitness(f)

    def current(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def best(self) -> tuple[np.ndarray, float]:
        raise NotImplementedError

    # ---- state ---------------------------------------------------------------------------

    def state_dict(self) -> dict[str, np.ndarray]:
        """The whole state as numpy arrays (no object arrays; ``np.savez``-able)."""
        pending = self._pending is not None
        d = {
            'format': np.array(STATE_FORMAT, dtype=np.int64),
            'name': text_array(self.name),
            'dim': np.array(self.dim, dtype=np.int64),
            'population': np.array(self.population, dtype=np.int64),
            'hyper': text_array(json.dumps(dataclasses.asdict(self.hyper), sort_keys=True)),
            'seed': np.array(-1 if self.seed is None else self.seed, dtype=np.int64),
            'generation': np.array(self.generation, dtype=np.int64),
            'rng_state': text_array(json.dumps(self._rng.bit_generator.state)),
            'rng_initial_state': text_array(self._rng_initial_state),
            'pending': np.array(pending),
            'pending_genomes': (self._pending.copy() if pending
                                else np.zeros((0, self.dim))),
            'pending_known': (self._pending_known.copy() if pending else np.zeros(0)),
        }
        d.update(self._state())
        return d

    def load_state_dict(self, d: dict[str, np.ndarray]) -> None:
        """Restore a ``state_dict()`` of an optimizer made with the same name, dim,
        population and hyperparameters (ValueError otherwise)."""
        fmt = int(_array(d, 'format'))
        if fmt != STATE_FORMAT:
            raise ValueError(f'state_dict format {fmt}, expected {STATE_FORMAT}')
        expected = {
            'name': self.name,
            'dim': self.dim,
            'population': self.population,
            'hyper': json.dumps(dataclasses.asdict(self.hyper), sort_keys=True),
        }
        got = {
            'name': _text(d, 'name'),
            'dim': int(_array(d, 'dim')),
            'population': int(_array(d, 'population')),
            'hyper': _text(d, 'hyper'),
        }
        for key, value in expected.items():
            if got[key] != value:
                raise ValueError(
                    f'state_dict does not match this optimizer: {key} is {got[key]!r} there, '
                    f'{value!r} here')
        seed = int(_array(d, 'seed'))
        self.seed = None if seed < 0 else seed
        self._rng_initial_state = _text(d, 'rng_initial_state')
        self.generation = int(_array(d, 'generation'))
        self._load_state(d)
        # After _load_state: CMA-ES replays its run with the Generator, then checks it.
        self._rng.bit_generator.state = json.loads(_text(d, 'rng_state'))
        if bool(_array(d, 'pending')):
            self._pending = np.array(_array(d, 'pending_genomes'), dtype=np.float64)
            self._pending_known = np.array(_array(d, 'pending_known'), dtype=np.float64)
        else:
            self._pending = None
            self._pending_known = None

    def _state(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _load_state(self, d: dict[str, np.ndarray]) -> None:
        raise NotImplementedError

    # ---- helpers -------------------------------------------------------------------------

    def _ask(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _tell(self, fitness: np.ndarray) -> None:
        raise NotImplementedError

    def _set_current_fitness(self, fitness: np.ndarray) -> None:
        raise NotImplementedError

    def _fitness_array(self, fitness: Any, n: int, where: str) -> np.ndarray:
        try:
            f = np.array(fitness, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{self.name}: {where}() expects a numeric array of shape '
                             f'({n},): {exc}') from None
        if f.shape != (n,):
            raise ValueError(
                f'{self.name}: {where}() expects fitness of shape ({n},), got {f.shape}')
        return f

    @staticmethod
    def _best_of(genomes: np.ndarray, fitness: np.ndarray) -> tuple[np.ndarray, float]:
        i = argbest(fitness)
        return genomes[i].copy(), float(fitness[i])

    def __repr__(self) -> str:
        return (f'{type(self).__name__}(dim={self.dim}, population={self.population}, '
                f'generation={self.generation}, hyper={self.hyper})')


def load_array(d: dict[str, np.ndarray], key: str) -> np.ndarray:
    """``d[key]`` as a float64 array copy, with a clear error when missing."""
    return np.array(_array(d, key), dtype=np.float64)
