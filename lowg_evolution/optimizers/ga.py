"""Genetic Algorithm, thesis section 3.1.1 (Algorithm 1), defaults from section 4.3 / A.1."""
from __future__ import annotations

import dataclasses

import numpy as np

from lowg_rover_sim.base.typed_config import check_types

from .base import (
    check_choice,
    check_int,
    check_real,
    load_array,
    Optimizer,
    OptimizerConfigError,
    order_best_first,
)

SELECTIONS = ('fitness', 'rank', 'uniform')


@dataclasses.dataclass(frozen=True)
class GAHyper:
    """GA hyperparameters (thesis Table 2 and Appendix A.1).

    sigma: mutation scale, std of the Gaussian noise added to a parent (0.05).
    elites: individuals passed on unchanged, with their fitness (1, as in [39]).
    selection: how parents are sampled, with replacement (thesis 3.1.1, "Sample type"):
        'fitness' (default): in proportion to fitness, smoothed (:func:`fitness_weights`);
        the thesis' choice ("the fitness proportional was considered, albeit smoothed to
        still allow for exploratory behaviour", 3.1.1; Table 2's "fitness proportional";
        A.1: "little doubt about the effectiveness of sampling with probability
        proportional to the individual fitness over a uniform sampling").
        'rank': in proportion to rank (:func:`rank_weights`), the thesis' "ledger ranking",
        "almost surely the worse way of weighting the parents" (A.1).
        'uniform': every individual alike, as in the original paper [39].
    selection_smoothing: the weight ``s`` of the uniform share mixed into the
        fitness-proportional weights, in [0, 1] (0: purely proportional; 1: uniform). The
        thesis smooths without giving its function or value; 0.1 is ours. Unused by 'rank'
        and 'uniform'.
    """

    sigma: float = 0.05
    """Mutation scale: the std of the Gaussian noise added to a parent, > 0."""
    elites: int = 1
    """Individuals passed on unchanged, with their fitness, >= 0 and < population."""
    selection: str = 'fitness'
    """How parents are sampled: 'fitness', 'rank' or 'uniform'."""
    selection_smoothing: float = 0.1
    """Uniform share mixed into the fitness-proportional weights, in [0, 1]."""

    def __post_init__(self) -> None:
        check_types(self)
        object.__setattr__(self, 'sigma', check_real('ga: sigma', self.sigma, positive=True))
        object.__setattr__(self, 'elites', check_int('ga: elites', self.elites, 0))
        check_choice('ga: selection', self.selection, SELECTIONS)
        object.__setattr__(self, 'selection_smoothing', check_real(
            'ga: selection_smoothing', self.selection_smoothing, low=0.0, high=1.0))

    def check(self, dim: int, population: int) -> None:
        if self.elites >= population:
            raise OptimizerConfigError(
                f'ga: elites must be < population ({population}), got {self.elites}')


def fitness_weights(fitness: np.ndarray, smoothing: float) -> np.ndarray:
    """Smoothed fitness-proportional sampling weights (thesis 3.1.1), summing to 1.

    The thesis' ``w_i = fitness(i) / sum_j fitness(j)`` needs positive fitness; the rover's
    and the benchmarks' returns can be negative, so the fitness is first shifted by the
    population's minimum, then mixed with the uniform distribution by ``s = smoothing``::

        w_i = (1 - s) * (f_i - f_min) / sum_j (f_j - f_min) + s / N

    ``f_min`` is the lowest finite fitness; NaN and -inf count as ``f_min`` (they rank last
    and keep only the uniform share ``s / N``). With no spread (all equal, or none finite)
    the proportional part is uniform. The shift is computed halved (``f/2 - f_min/2``), so
    it cannot overflow; halving does not change the ratios.
    """
    n = fitness.shape[0]
    finite = np.isfinite(fitness)
    if not finite.any():
        return np.full(n, 1.0 / n)
    f_min = fitness[finite].min()
    shifted = np.where(finite, 0.5 * fitness - 0.5 * f_min, 0.0)
    total = shifted.sum()
    proportional = shifted / total if total > 0 else np.full(n, 1.0 / n)
    weights = (1.0 - smoothing) * proportional + smoothing / n
    return weights / weights.sum()


def rank_weights(fitness: np.ndarray) -> np.ndarray:
    """Sampling weights ``w_i = rank_i / sum_j rank_j`` (thesis 3.1.1, "ledger ranking").

    Ranks run from 1 (worst) to N (best); NaN/-inf rank lowest; ties are broken by index
    (the earlier index gets the higher rank), so the weights are a deterministic function
    of the fitness.
    """
    n = fitness.shape[0]
    ranks = np.empty(n)
    ranks[order_best_first(fitness)] = np.arange(n, 0, -1, dtype=np.float64)
    return ranks / ranks.sum()


class GA(Optimizer):
    """Genetic Algorithm of Such et al. [39] as in thesis Algorithm 1.

    Generation 0: ``ask()`` returns the initial population (all unknown); ``tell`` stores
    its fitness. Every later generation:

    * the ``elites`` best individuals (NaN fitness ranks last) are copied unchanged to the
      top rows of the new population; their ``known_fitness`` is their current fitness, so
      only the new individuals are evaluated (thesis 4.4). An elite whose fitness is NaN is
      unknown and is evaluated again.
    * the other ``population - elites`` rows are mutants ``parent + sigma * N(0, I)`` of
      parents drawn WITH replacement from the whole current population: by default in
      proportion to their shifted, smoothed fitness (``selection='fitness'``,
      :func:`fitness_weights`), or with probability ``rank_i / sum(ranks)`` ('rank', best
      has rank N), or uniformly ('uniform').
    * ``tell`` makes the new population the current one (generational replacement, no
      comparison with the old population: Algorithm 1).

    ``current()`` is the population with its latest fitness (``set_current_fitness``
    replaces it, e.g. after the epoch re-test). ``best`` is the individual of the current
    population with the highest current fitness (NaN last, first index on ties); it is the
    first elite of the next generation.
    """

    name = 'ga'

    @classmethod
    def new_per_generation(cls, population: int, hyper: GAHyper) -> int:
        return max(1, population - hyper.elites)

    def __init__(self, dim, population, hyper: GAHyper, seed, initial_population=None):
        super().__init__(dim, population, hyper, seed)
        if initial_population is None:
            initial_population = self._rng.standard_normal((population, dim))
        self._genomes = np.array(initial_population, dtype=np.float64)
        self._fitness = np.full(population, np.nan)
        self._elite_idx = np.zeros(0, dtype=np.int64)  # rows of current used as elites

    def _ask(self):
        if self.generation == 0:
            self._elite_idx = np.zeros(0, dtype=np.int64)
            return self._genomes.copy(), np.full(self.population, np.nan)
        h = self.hyper
        n_new = self.population - h.elites
        elite_idx = order_best_first(self._fitness)[:h.elites]
        if h.selection == 'fitness':
            parents = self._rng.choice(self.population, size=n_new, replace=True,
                                       p=fitness_weights(self._fitness,
                                                         h.selection_smoothing))
        elif h.selection == 'rank':
            parents = self._rng.choice(self.population, size=n_new, replace=True,
                                       p=rank_weights(self._fitness))
        else:
            parents = self._rng.integers(0, self.population, size=n_new)
        noise = self._rng.standard_normal((n_new, self.dim))
        mutants = self._genomes[parents] + h.sigma * noise
        genomes = np.concatenate([self._genomes[elite_idx], mutants])
        known = np.concatenate([self._fitness[elite_idx], np.full(n_new, np.nan)])
        self._elite_idx = elite_idx
        return genomes, known

    def _tell(self, fitness):
        self._genomes = self._pending.copy()
        self._fitness = fitness.copy()
        self._elite_idx = np.zeros(0, dtype=np.int64)

    def current(self):
        return self._genomes.copy(), self._fitness.copy()

    def _set_current_fitness(self, fitness):
        self._fitness = fitness.copy()
        if self._pending is not None and self._elite_idx.size:
            # the elites asked for are current individuals: their known fitness follows
            self._pending_known[:self._elite_idx.size] = fitness[self._elite_idx]

    @property
    def best(self):
        """``(genome, fitness)`` of the best current individual by its latest fitness."""
        if self.generation == 0:
            raise RuntimeError('ga: best is defined after the first tell()')
        return self._best_of(self._genomes, self._fitness)

    def _state(self):
        return {
            'genomes': self._genomes.copy(),
            'fitness': self._fitness.copy(),
            'elite_idx': self._elite_idx.copy(),
        }

    def _load_state(self, d):
        self._genomes = load_array(d, 'genomes').reshape(self.population, self.dim)
        self._fitness = load_array(d, 'fitness').reshape(self.population)
        self._elite_idx = np.asarray(d['elite_idx'], dtype=np.int64).copy()


__all__ = ['GA', 'GAHyper', 'SELECTIONS', 'fitness_weights', 'rank_weights']
