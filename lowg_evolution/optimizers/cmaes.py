"""CMA-ES through pycma (``cma.CMAEvolutionStrategy``), an addition to the thesis methods.

The thesis (section 3.1) compares GA, NES and DE only; CMA-ES is offered with the same
ask/tell protocol as a self-adaptive baseline. Nothing here is hand-written CMA-ES: pycma
does every update; this wrapper only feeds it, keeps it quiet and makes it resumable.
"""
from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np

from lowg_rover_sim.base.typed_config import check_types

from .base import check_real, load_array, Optimizer, OptimizerConfigError

DIAGONAL_ABOVE_DIM = 1000


@dataclasses.dataclass(frozen=True)
class CMAESHyper:
    """CMA-ES hyperparameters (none in the thesis; choices documented here).

    sigma0: initial step size, > 0. Default 0.05, the mutation scale the thesis chose for GA
        and NES (4.3), so that all methods start exploring at the same scale around the
        controllers' initial weights; CMA-ES adapts it from there.
    diagonal: pycma option ``CMA_diagonal`` (sep-CMA-ES, linear cost per sample). None (the
        default) chooses it for genomes of more than ``DIAGONAL_ABOVE_DIM`` genes, where the
        full covariance (dim x dim, eigendecomposition) is too slow and too big: the
        controllers' genomes have 10^4 - 10^5 genes.
    """

    sigma0: float = 0.05
    """Initial step size, > 0."""
    diagonal: bool | None = None
    """pycma's ``CMA_diagonal``; null: chosen by the genome's size."""

    def __post_init__(self) -> None:
        if isinstance(self.diagonal, np.bool_):
            object.__setattr__(self, 'diagonal', bool(self.diagonal))
        check_types(self)
        object.__setattr__(self, 'sigma0', check_real(
            'cmaes: sigma0', self.sigma0, positive=True))
        if self.diagonal is None:
            return
        if not isinstance(self.diagonal, (bool, np.bool_)):
            raise OptimizerConfigError(
                f'cmaes: diagonal must be True, False or None, got {self.diagonal!r}')
        object.__setattr__(self, 'diagonal', bool(self.diagonal))

    def check(self, dim: int, population: int) -> None:
        pass


def to_minimise(fitness: np.ndarray) -> np.ndarray:
    '''Maximised fitness -> pycma's minimised values, NaN/-inf strictly last.

    Non-finite entries get ``worst + 1 + |worst|`` where ``worst`` is the largest finite
    negated value (pycma cannot take NaN, and the CMA update only uses the ranking, so this
    only says "worse than every finite one"). If none is finite, all values are 0.
    '''
    neg = -fitness
    finite = np.isfinite(neg)
    if not finite.any():
        return np.zeros_like(neg)
    worst = neg[finite].max()
    return np.where(finite, neg, worst + 1.0 + abs(worst))


class CMAES(Optimizer):
    '''pycma CMA-ES with ``popsize = population``.

    * x0 is the mean of ``initial_population`` if given, else zeros (no draw); sigma0 from
      the hyperparameters. There is no separate "initial generation": the first ``ask()``
      already returns pycma's samples, all unknown.
    * ``tell`` hands pycma the negated fitness (see ``to_minimise``).
    * pycma draws its normals through its ``randn`` option from this optimizer's
      ``np.random.Generator``; its ``seed`` option is NaN ("do nothing"), so numpy's global
      random state is neither used nor touched. Options: ``verbose=-9``, ``verb_log=0``,
      ``verb_disp=0`` (silent, no data files). pycma's termination criteria are ignored:
      ``ask`` keeps working after them.

    ``current()`` is the distribution mean, k = 1, with the fitness given through
    ``set_current_fitness`` (NaN until then; reset to NaN by every ``tell``, the mean moves).
    ``best`` is the best of the mean (only if its fitness is known) and the samples told in
    the last generation, by their latest fitness; NaN last; the mean wins ties.

    Resume: pycma's own state cannot be stored without pickle, so ``state_dict`` stores
    x0, the Generator's state before any draw and every generation's told fitness;
    ``load_state_dict`` rebuilds pycma from x0 and replays ask/tell with the stored fitness
    (same draws, same arithmetic: bit-identical), then checks that the Generator state, the
    mean, sigma and last samples equal the stored ones (ValueError if not, e.g. another
    pycma version). Cost: one pycma ask/tell per stored generation.
    '''

    name = 'cmaes'
    holds_population = False

    def __init__(self, dim, population, hyper: CMAESHyper, seed, initial_population=None):
        super().__init__(dim, population, hyper, seed)
        if initial_population is None:
            self._x0 = np.zeros(dim)
        else:
            self._x0 = np.asarray(initial_population, dtype=np.float64).mean(axis=0)
        self._history: list[np.ndarray] = []
        self._mean_fitness = np.nan
        self._samples = np.zeros((0, dim))
        self._sample_fitness = np.zeros(0)
        self._asked: list[np.ndarray] | None = None
        self._es = self._new_es()

    def _randn(self, lam: int, n: int) -> np.ndarray:
        return self._rng.standard_normal((lam, n))

    def _new_es(self):
        """A new ``cma.CMAEvolutionStrategy`` (pycma is imported here: it brings scipy.stats,
        a second of every process's start that runs no CMA-ES)."""
        import cma

        options = {
            'popsize': self.population,
            'seed': np.nan,
            'randn': self._randn,
            'CMA_diagonal': (self.dim > DIAGONAL_ABOVE_DIM if self.hyper.diagonal is None
                             else self.hyper.diagonal),
            'verbose': -9,
            'verb_log': 0,
            'verb_disp': 0,
        }
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            return cma.CMAEvolutionStrategy(self._x0.copy(), self.hyper.sigma0, options)

    def _ask(self):
        self._asked = self._es.ask()
        genomes = np.array(self._asked, dtype=np.float64).reshape(self.population, self.dim)
        return genomes, np.full(self.population, np.nan)

    def _tell(self, fitness):
        self._tell_es(fitness)
        self._history.append(fitness.copy())
        self._samples = self._pending.copy()
        self._sample_fitness = fitness.copy()
        self._mean_fitness = np.nan

    def _tell_es(self, fitness: np.ndarray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            self._es.tell(self._asked, to_minimise(fitness).tolist())
        self._asked = None

    def current(self):
        mean = np.array(self._es.mean, dtype=np.float64).reshape(1, self.dim)
        return mean, np.array([self._mean_fitness])

    def _set_current_fitness(self, fitness):
        self._mean_fitness = float(fitness[0])

    @property
    def best(self):
        """Best of the mean (if its fitness is known) and the last told samples."""
        if self.generation == 0:
            raise RuntimeError('cmaes: best is defined after the first tell()')
        genomes = np.concatenate([self.current()[0], self._samples])
        fitness = np.concatenate([[self._mean_fitness], self._sample_fitness])
        return self._best_of(genomes, fitness)

    def _state(self):
        history = (np.stack(self._history) if self._history
                   else np.zeros((0, self.population)))
        return {
            'x0': self._x0.copy(),
            'fitness_history': history,
            'mean_fitness': np.array(self._mean_fitness),
            # not needed to resume, only to check that the replay reproduced the run
            'check_mean': np.array(self._es.mean, dtype=np.float64),
            'check_sigma': np.array(float(self._es.sigma)),
            'check_samples': self._samples.copy(),
        }

    def _load_state(self, d):
        history = load_array(d, 'fitness_history').reshape(-1, self.population)
        if history.shape[0] != self.generation:
            raise ValueError(f'cmaes state_dict: {history.shape[0]} told generations stored, '
                             f'generation is {self.generation}')
        self._x0 = load_array(d, 'x0').reshape(self.dim)
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = json.loads(self._rng_initial_state)
        self._es = self._new_es()
        self._history = []
        self._samples = np.zeros((0, self.dim))
        self._sample_fitness = np.zeros(0)
        for fitness in history:
            genomes, _ = self._ask()
            self._tell_es(fitness)
            self._history.append(fitness.copy())
            self._samples = genomes
            self._sample_fitness = fitness.copy()
        if bool(np.asarray(d['pending'])):
            genomes, _ = self._ask()
            if not np.array_equal(genomes, load_array(d, 'pending_genomes')):
                raise ValueError('cmaes state_dict: replay did not reproduce the pending '
                                 'ask (different pycma or numpy version?)')
        else:
            self._asked = None
        reproduced = (
            json.dumps(self._rng.bit_generator.state) == str(np.asarray(d['rng_state']).item())
            and np.array_equal(np.asarray(self._es.mean, dtype=np.float64),
                               load_array(d, 'check_mean'))
            and float(self._es.sigma) == float(load_array(d, 'check_sigma'))
            and np.array_equal(self._samples, load_array(d, 'check_samples')))
        if not reproduced:
            raise ValueError('cmaes state_dict: replay did not reproduce the stored run '
                             '(different pycma or numpy version, or edited fitness history?)')
        self._mean_fitness = float(load_array(d, 'mean_fitness'))
