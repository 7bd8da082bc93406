"""Batched episode evaluation: individuals x episodes in one ``make_vec`` batch (thesis 4.4).

Every individual is run on the same episodes (common random numbers): episode j starts
from the state drawn by ``np.random.default_rng(episode_seeds[j])`` for every individual.
The controller is computed for the whole batch at once (rows = individual-major: row
``p * E + j`` is individual p on episode j). Environments run without autoreset; an
ended episode is frozen and costs nothing more.
"""
from dataclasses import dataclass

import numpy as np

from lowg_rover_sim import make_vec
from lowg_snn_controller.layers import padded_rows


@dataclass(frozen=True)
class EpisodeResults:
    """Per-episode outcomes, shape (individuals, episodes)."""

    returns: np.ndarray   # float64, sum of rewards (finite)
    lengths: np.ndarray   # int, control steps until the episode ended
    failures: np.ndarray  # bool, ended by a non-finite action or unstable physics

    @property
    def env_steps(self) -> int:
        return int(self.lengths.sum())

    def fitness(self) -> np.ndarray:
        """(individuals,) the mean return over the episodes: the thesis' fitness."""
        return self.returns.mean(axis=1)


def episode_seeds(run_seed: int, generation: int, count: int, purpose: int = 0) -> np.ndarray:
    """``count`` episode seeds shared by a whole generation, from (run seed, generation,
    purpose: 0 = evaluation, 1 = epoch re-test, 2 = final test)."""
    sequence = np.random.SeedSequence([int(run_seed), int(purpose), int(generation)])
    return sequence.generate_state(count, dtype=np.uint32).astype(np.int64)


class BatchEvaluator:
    """Evaluates (P, G) genomes on E episodes each, with a cached vector env per batch size.

    ``steps``: episode length cap (None = the task's, 1000 for the rover).
    ``reset_noise_scale``: None = the task's default.
    """

    def __init__(self, task: str, policy, *, threads: int | None = None,
                 reset_noise_scale: float | None = None, steps: int | None = None):
        self.task_name = task
        self.policy = policy
        self.threads = threads
        self.reset_noise_scale = reset_noise_scale
        self.steps = steps
        self._envs = {}
        self._closed_physics_s = 0.0

    def _env(self, n: int):
        if n not in self._envs:
            self._envs[n] = make_vec(self.task_name, n, num_threads=self.threads,
                                     reset_noise_scale=self.reset_noise_scale,
                                     autoreset=False)
        return self._envs[n]

    def evaluate(self, genomes: np.ndarray, seeds) -> EpisodeResults:
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        seeds = np.asarray(seeds, dtype=np.int64).ravel()
        P, E = genomes.shape[0], seeds.size
        env = self._env(P * E)
        if env.task.obs_dim != self.policy.obs_dim or env.task.act_dim != self.policy.act_dim:
            raise ValueError(f'the controller is built for obs {self.policy.obs_dim} / action '
                             f'{self.policy.act_dim}, task {self.task_name!r} has '
                             f'{env.task.obs_dim} / {env.task.act_dim}')
        obs, _ = env.reset(seed=np.tile(seeds, P).tolist())
        params = self.policy.unpack(genomes)
        # The controllers compute in blocks of GEMM_BLOCK_ROWS episodes (batch-invariant
        # BLAS); keeping the episode axis padded here spares them re-padding every step.
        # Rows are independent, so the padding rows change nothing in the real ones.
        rows = padded_rows(E)
        state = self.policy.initial_state(P, rows)
        policy_obs = np.zeros((P, rows, env.task.obs_dim))
        returns = np.zeros(P * E)
        lengths = np.zeros(P * E, dtype=np.int64)
        failures = np.zeros(P * E, dtype=bool)
        limit = self.steps or env.task.max_episode_steps
        for _ in range(limit):
            policy_obs[:, :E] = obs.reshape(P, E, -1)
            action, state = self.policy.step(params, state, policy_obs)
            obs, reward, terminated, truncated, info = env.step(
                action[:, :E].reshape(P * E, -1))
            returns += reward
            lengths += info['active']
            failures |= info['failure']
            if env.episode_done.all():
                break
        return EpisodeResults(returns.reshape(P, E), lengths.reshape(P, E),
                              failures.reshape(P, E))

    @property
    def physics_seconds(self) -> float:
        """Wall seconds spent inside the physics calls so far (all batch sizes)."""
        return self._closed_physics_s + sum(e.physics_seconds for e in self._envs.values())

    @property
    def mj_steps(self) -> int:
        """``mj_step`` calls made so far by the open environments."""
        return sum(e.mj_steps for e in self._envs.values())

    def close(self):
        self._closed_physics_s = self.physics_seconds
        for env in self._envs.values():
            env.close()
        self._envs.clear()
