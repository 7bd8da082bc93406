"""Natural Evolution Strategy (OpenAI-ES), thesis section 3.1.2 (Algorithm 2).

Defaults from section 4.3 / A.2; start-up protocol from section 4.4.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from lowg_rover_sim.base.typed_config import check_types

from .base import (
    argbest,
    check_choice,
    check_real,
    load_array,
    Optimizer,
    OptimizerConfigError,
    order_best_first,
)

FITNESS_SHAPINGS = ('none', 'centered_ranks')


@dataclasses.dataclass(frozen=True)
class NESHyper:
    """NES hyperparameters (thesis Table 3).

    sigma: mutation scale, the std of the perturbations (0.05).
    learning_rate: gamma of Algorithm 2 (0.01).
    fitness_shaping: 'none' (default: the thesis uses the raw fitness F_i in Algorithm 2) or
        'centered_ranks' (Salimans et al. 2017: F_i replaced by its rank mapped to
        [-0.5, 0.5], best = +0.5).
    The number of samples is the optimizer's population (thesis 4.3: 100 samples = 50
    antithetic pairs); it must be even.
    """

    sigma: float = 0.05
    """Mutation scale: the std of the perturbations, > 0."""
    learning_rate: float = 0.01
    """Gamma of Algorithm 2, > 0."""
    fitness_shaping: str = 'none'
    """'none' (the raw fitness) or 'centered_ranks'."""

    def __post_init__(self) -> None:
        check_types(self)
        object.__setattr__(self, 'sigma', check_real('nes: sigma', self.sigma, positive=True))
        object.__setattr__(self, 'learning_rate', check_real(
            'nes: learning_rate', self.learning_rate, positive=True))
        check_choice('nes: fitness_shaping', self.fitness_shaping, FITNESS_SHAPINGS)

    def check(self, dim: int, population: int) -> None:
        if population % 2:
            raise OptimizerConfigError(
                f'nes: population must be even (population/2 antithetic pairs), '
                f'got {population}')


def centered_ranks(fitness: np.ndarray) -> np.ndarray:
    """Ranks mapped linearly to [-0.5, 0.5] (best +0.5), NaN/-inf lowest, ties by index."""
    n = fitness.shape[0]
    ranks = np.empty(n)
    ranks[order_best_first(fitness)] = np.arange(n - 1, -1, -1, dtype=np.float64)
    return ranks / (n - 1) - 0.5


def raw_fitness(fitness: np.ndarray) -> np.ndarray:
    '''Raw fitness with NaN/-inf replaced by the worst finite fitness of the generation.

    With antithetic pairs the update only sees ``F(X + eps) - F(X - eps)``, so a failed
    evaluation counts as "as bad as the worst one". If no fitness is finite the update is 0.
    '''
    finite = np.isfinite(fitness)
    if not finite.any():
        return np.zeros_like(fitness)
    return np.where(finite, fitness, fitness[finite].min())


class NES(Optimizer):
    """OpenAI-ES with antithetic sampling, thesis Algorithm 2.

    Generation 0 (thesis 4.4): ``ask()`` returns the random initial population; ``tell``
    makes its best individual (NaN last) the first centre X, with its told fitness.

    Every later generation, with ``P = population`` and ``N = P/2`` pairs:

    * ``ask()`` draws ``z_1..z_N ~ N(0, I)``, ``eps_i = sigma * z_i`` (Algorithm 2 scales
      the noise before adding it) and returns ``X + eps_1 .. X + eps_N`` in rows ``0..N-1``
      and ``X - eps_1 .. X - eps_N`` in rows ``N..P-1`` (row ``N + i`` mirrors row ``i``,
      ``j = N + i`` in Algorithm 2). All of them are unknown.
    * ``tell(F)`` updates ``X <- X + learning_rate / (P * sigma) * sum_{i=1}^{P} eps_i F_i``
      (the ``gamma / (2N sigma)`` factor of Algorithm 2, 2N = P samples). Note that with
      ``eps_i = sigma * z_i`` this is ``learning_rate / P * sum z_i F_i``: following
      Algorithm 2 literally, the step is ``sigma`` times the one in Salimans et al. (2017),
      whose ``eps`` is unscaled. F is the raw fitness by default (thesis), NaN/-inf
      replaced by the worst finite fitness of the generation (see ``raw_fitness``), or the
      centered ranks with ``fitness_shaping='centered_ranks'``. No weight decay, no
      optimizer (plain gradient ascent as in Algorithm 2).
    * The new centre's fitness is unknown (NaN) until ``set_current_fitness`` gives it
      (thesis 4.4: the centre is re-tested with 30 episodes every generation).

    ``current()`` is the centre, k = 1 (before the first ``tell`` there is no centre:
    RuntimeError). ``best`` is the best of the centre (only if its fitness is known) and the
    samples told in the last generation (after generation 0: the initial population), by
    their latest fitness; NaN last; the centre wins ties.
    """

    name = 'nes'
    holds_population = False

    def __init__(self, dim, population, hyper: NESHyper, seed, initial_population=None):
        super().__init__(dim, population, hyper, seed)
        if initial_population is None:
            initial_population = self._rng.standard_normal((population, dim))
        self._initial = np.array(initial_population, dtype=np.float64)
        self._centre = np.zeros(dim)
        self._centre_fitness = np.nan
        self._samples = np.zeros((0, dim))        # last told generation
        self._sample_fitness = np.zeros(0)
        self._noise = np.zeros((0, dim))          # z of the pending ask

    def _ask(self):
        if self.generation == 0:
            return self._initial.copy(), np.full(self.population, np.nan)
        half = self.population // 2
        self._noise = self._rng.standard_normal((half, self.dim))
        eps = self.hyper.sigma * self._noise
        genomes = np.concatenate([self._centre + eps, self._centre - eps])
        return genomes, np.full(self.population, np.nan)

    def _tell(self, fitness):
        self._samples = self._pending.copy()
        self._sample_fitness = fitness.copy()
        if self.generation == 0:
            i = argbest(fitness)
            self._centre = self._pending[i].copy()
            self._centre_fitness = float(fitness[i])
            self._initial = np.zeros((0, self.dim))
            return
        h = self.hyper
        if h.fitness_shaping == 'centered_ranks':
            shaped = centered_ranks(fitness)
        else:
            shaped = raw_fitness(fitness)
        half = self.population // 2
        eps = h.sigma * self._noise
        weighted = eps.T @ shaped[:half] + (-eps).T @ shaped[half:]
        self._centre = self._centre + h.learning_rate / (self.population * h.sigma) * weighted
        self._centre_fitness = np.nan
        self._noise = np.zeros((0, self.dim))

    def current(self):
        if self.generation == 0:
            raise RuntimeError('nes: there is no centre before the first tell()')
        return self._centre[None, :].copy(), np.array([self._centre_fitness])

    def _set_current_fitness(self, fitness):
        self._centre_fitness = float(fitness[0])

    @property
    def best(self):
        """Best of the centre (if its fitness is known) and the last told samples."""
        if self.generation == 0:
            raise RuntimeError('nes: best is defined after the first tell()')
        genomes = np.concatenate([self._centre[None, :], self._samples])
        fitness = np.concatenate([[self._centre_fitness], self._sample_fitness])
        return self._best_of(genomes, fitness)

    def _state(self):
        return {
            'initial': self._initial.copy(),
            'centre': self._centre.copy(),
            'centre_fitness': np.array(self._centre_fitness),
            'samples': self._samples.copy(),
            'sample_fitness': self._sample_fitness.copy(),
            'noise': self._noise.copy(),
        }

    def _load_state(self, d):
        self._initial = load_array(d, 'initial').reshape(-1, self.dim)
        self._centre = load_array(d, 'centre').reshape(self.dim)
        self._centre_fitness = float(load_array(d, 'centre_fitness'))
        self._samples = load_array(d, 'samples').reshape(-1, self.dim)
        self._sample_fitness = load_array(d, 'sample_fitness').reshape(-1)
        self._noise = load_array(d, 'noise').reshape(-1, self.dim)


__all__ = ['NES', 'NESHyper', 'centered_ranks', 'raw_fitness']
