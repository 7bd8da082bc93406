"""Differential Evolution, thesis section 3.1.3 (Algorithm 3), defaults from 4.3 / A.3."""
from __future__ import annotations

import dataclasses

import numpy as np

from lowg_rover_sim.base.typed_config import check_types

from .base import (
    argbest,
    check_choice,
    check_int,
    check_real,
    load_array,
    Optimizer,
    OptimizerConfigError,
    rank_key,
)

BASES = ('best', 'random')


@dataclasses.dataclass(frozen=True)
class DEHyper:
    '''DE hyperparameters (thesis Table 4).

    F: scaling factor of the differential mutation, > 0 (0.1).
    Cr: crossover probability in [0, 1], the share of genes taken from the MUTANT (0.9;
        A.3: "keeping on average 90% of the mutant genome").
    couples: number of parent pairs whose differences are summed, >= 1 (5).
    base: 'best' (the best individual of the population, chosen) or 'random'.
    '''

    F: float = 0.1
    """Scaling factor of the differential mutation, > 0."""
    Cr: float = 0.9
    """Crossover probability in [0, 1]: the share of genes taken from the mutant."""
    couples: int = 5
    """Parent pairs whose differences are summed, >= 1."""
    base: str = 'best'
    """The mutant's base: 'best' or 'random'."""

    def __post_init__(self) -> None:
        check_types(self)
        object.__setattr__(self, 'F', check_real('de: F', self.F, positive=True))
        object.__setattr__(self, 'Cr', check_real('de: Cr', self.Cr, low=0.0, high=1.0))
        object.__setattr__(self, 'couples', check_int('de: couples', self.couples, 1))
        check_choice('de: base', self.base, BASES)

    def check(self, dim: int, population: int) -> None:
        # the target plus 2*couples distinct parents (plus a distinct random base)
        need = 2 * self.couples + 1 + (self.base == 'random')
        if population < need:
            raise OptimizerConfigError(
                f'de: population must be >= {need} (target + 2*couples parents'
                f'{" + random base" if self.base == "random" else ""}, couples='
                f'{self.couples}), got {population}')


class DE(Optimizer):
    '''Differential Evolution (Storn & Price [38]) as in thesis Algorithm 3.

    Generation 0: ``ask()`` returns the initial population itself (all unknown); ``tell``
    stores its fitness. Every later generation, for each target ``X_j`` (all trials are
    built from the population as it was at ``ask()``, synchronous generations):

    * parents: ``2*couples`` distinct individuals drawn without replacement from the
      population without the target; ``delta = sum_{i<=couples} (P_i - P_{couples+i})``.
    * ``mutant = base + F * delta``; base is the best current individual (NaN last, one per
      generation as in Algorithm 3's ``Base = Elite(Population, 1)``) or, with
      ``base='random'``, one more individual drawn per target, distinct from the target and
      its parents (classic DE/rand).
    * uniform crossover: each gene comes from the MUTANT with probability ``Cr`` and from
      the target otherwise, following the text of 3.1.3 and A.3 ("keeping on average 90%
      of the mutant genome"). The pseudocode line ``if Uniform(0,1) < Cr then m_i = x_i``
      would take genes from the target with probability Cr, the inverse; it is read as a
      slip. As in standard DE one gene index ``j_rand`` per trial is always taken from the
      mutant, so a trial never equals its target: the expected mutant share is
      ``Cr + (1 - Cr) / dim``.
    * ``tell``: tournament of 2, the trial replaces its target only if its fitness is
      strictly greater (ties keep the parent). NaN counts as -inf: a NaN trial never
      replaces a target, a finite trial always replaces a NaN target.

    ``current()`` is the population with its latest fitness; ``best`` the individual of the
    current population with the highest current fitness (NaN last, first index on ties).
    '''

    name = 'de'

    def __init__(self, dim, population, hyper: DEHyper, seed, initial_population=None):
        super().__init__(dim, population, hyper, seed)
        if initial_population is None:
            initial_population = self._rng.standard_normal((population, dim))
        self._genomes = np.array(initial_population, dtype=np.float64)
        self._fitness = np.full(population, np.nan)

    def _ask(self):
        if self.generation == 0:
            return self._genomes.copy(), np.full(self.population, np.nan)
        h = self.hyper
        n, c = self.population, h.couples
        pop = self._genomes
        draws = 2 * c + (h.base == 'random')
        best = pop[argbest(self._fitness)]
        mutants = np.empty_like(pop)
        for j in range(n):
            idx = self._rng.choice(n - 1, size=draws, replace=False)
            idx = idx + (idx >= j)            # skip the target
            delta = pop[idx[:c]].sum(axis=0) - pop[idx[c:2 * c]].sum(axis=0)
            base = pop[idx[2 * c]] if h.base == 'random' else best
            mutants[j] = base + h.F * delta
        from_mutant = self._rng.random((n, self.dim)) < h.Cr
        j_rand = self._rng.integers(0, self.dim, size=n)
        from_mutant[np.arange(n), j_rand] = True
        trials = np.where(from_mutant, mutants, pop)
        return trials, np.full(n, np.nan)

    def _tell(self, fitness):
        if self.generation == 0:
            self._fitness = fitness.copy()
            return
        wins = rank_key(fitness) > rank_key(self._fitness)
        self._genomes = np.where(wins[:, None], self._pending, self._genomes)
        self._fitness = np.where(wins, fitness, self._fitness)

    def current(self):
        return self._genomes.copy(), self._fitness.copy()

    def _set_current_fitness(self, fitness):
        self._fitness = fitness.copy()

    @property
    def best(self):
        """``(genome, fitness)`` of the best current individual by its latest fitness."""
        if self.generation == 0:
            raise RuntimeError('de: best is defined after the first tell()')
        return self._best_of(self._genomes, self._fitness)

    def _state(self):
        return {'genomes': self._genomes.copy(), 'fitness': self._fitness.copy()}

    def _load_state(self, d):
        self._genomes = load_array(d, 'genomes').reshape(self.population, self.dim)
        self._fitness = load_array(d, 'fitness').reshape(self.population)


__all__ = ['DE', 'DEHyper']
