"""Batched episode evaluation: individuals x episodes in one ``make_vec`` batch (thesis 4.4).

Every individual is run on the same episodes (common random numbers): episode j starts
from the state drawn by ``np.random.default_rng(episode_seeds[j])`` for every individual.
The controllers are computed for a whole batch at once (rows = individual-major: row
``p * E + j`` is individual p on episode j); with two or more individuals the batch is
split into two halves whose steps are pipelined, the controllers of one half running
while the physics threads step the other. Environments run without autoreset; an ended
episode is frozen and costs nothing more.

BLAS runs on one thread while an evaluation runs (``threadpoolctl``): the physics threads
are the parallelism, and OpenBLAS' own threads, which spin while they wait, fight them for
the cores. On 2 cores that made an MLP on Ant 7% slower in one run and 13 times slower
with two runs side by side (``lowg-study run --jobs 2``); the results do not change
(``benchmarks/README.md``).
"""
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from lowg_rover_sim import make_vec
from lowg_rover_sim.gait import GaitRecorder
from lowg_rover_sim.tasks import RoverTask
from lowg_snn_controller.policy import RowController


@dataclass(frozen=True)
class EpisodeResults:
    """Per-episode outcomes, shape (individuals, episodes)."""

    returns: np.ndarray   # float64, sum of rewards (finite)
    lengths: np.ndarray   # int, control steps until the episode ended
    failures: np.ndarray  # bool, ended by a non-finite action or unstable physics
    gait: list | None = None
    """With ``evaluate(..., gait=True)`` on a rover task: per individual, a list of each
    episode's gait metrics (:mod:`lowg_rover_sim.gait`); None otherwise."""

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
    ``reset_noise_scale``: None = the task's default. ``pipelined``: overlap the
    controllers of one half of the individuals with the physics of the other (see
    :meth:`evaluate`; False: one batch, stepped then computed in turn).
    ``env_factory``: builds each vector env, called as ``make_vec`` is (default
    ``make_vec``; a benchmark passes one that wraps the envs it makes to time them).
    ``physics``/``device``: MuJoCo C (None, ``'mujoco'``) or MuJoCo Warp on a device
    (``'warp'``, :mod:`lowg_rover_sim.warp_physics`); Warp steps the whole batch as one,
    not pipelined: a GPU wants one large batch, and Warp's CPU device is for tests.
    """

    def __init__(self, task: str, policy, *, threads: int | None = None,
                 reset_noise_scale: float | None = None, steps: int | None = None,
                 pipelined: bool = True, env_factory=make_vec, physics: str | None = None,
                 device: str | None = None):
        self.task_name = task
        self.policy = policy
        self.threads = threads
        self.reset_noise_scale = reset_noise_scale
        self.steps = steps
        self.on_warp = physics == 'warp'
        self.pipelined = pipelined and not self.on_warp
        self.env_factory = env_factory
        self._physics = {'physics': physics, 'device': device} if self.on_warp else {}
        self._envs = {}
        self._pool = None

    def _env(self, n: int, slot: int = 0):
        """The cached vector env of ``n`` environments; ``slot`` tells apart the two of one
        size that a pipelined evaluation steps at the same time."""
        if (n, slot) not in self._envs:
            self._envs[n, slot] = self.env_factory(self.task_name, n, num_threads=self.threads,
                                                   reset_noise_scale=self.reset_noise_scale,
                                                   autoreset=False, **self._physics)
        return self._envs[n, slot]

    def evaluate(self, genomes: np.ndarray, seeds, *, gait: bool = False) -> EpisodeResults:
        """Run every genome of ``genomes (P, G)`` on the episodes ``seeds (E,)``.

        ``gait``: also record each episode's gait metrics (rover tasks; the returns are
        the same bits either way).

        With two or more individuals the batch is split into two halves of individuals,
        each with its own vector env, and their steps are pipelined: while the physics
        threads step one half, this thread computes the controllers of the other, so no
        core waits for the controllers. Rows are independent, so the results are those of
        one batch, bit for bit (tested).
        """
        with threadpool_limits(limits=1, user_api='blas'):
            return self._evaluate(genomes, seeds, gait)

    def _evaluate(self, genomes, seeds, gait=False) -> EpisodeResults:
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        seeds = np.asarray(seeds, dtype=np.int64).ravel()
        P = genomes.shape[0]
        cuts = [0, P] if P < 2 or not self.pipelined else [0, (P + 1) // 2, P]
        groups = [_Group(self, genomes[a:b], seeds, slot, gait)
                  for slot, (a, b) in enumerate(zip(cuts, cuts[1:]))]
        limit = self.steps or groups[0].env.task.max_episode_steps
        if len(groups) == 1:
            (group,) = groups
            for _ in range(limit):
                group.record(group.env.step(group.act()))
                if group.done:
                    break
        else:
            first, second = groups
            worker = self._worker()
            pending = worker.submit(first.env.step, first.act())
            try:
                for step in range(limit):
                    action = second.act()  # while the physics threads step the first half
                    first.record(pending.result())
                    pending = worker.submit(second.env.step, action)
                    last = step == limit - 1
                    if not last:
                        action = first.act()  # while they step the second half
                    second.record(pending.result())
                    if last or (first.done and second.done):
                        break
                    pending = worker.submit(first.env.step, action)
            finally:  # e.g. Ctrl-C: no step may still run when the caller closes the envs
                wait([pending])
        results = [np.concatenate([getattr(g, k) for g in groups]).reshape(P, -1)
                   for k in ('returns', 'lengths', 'failures')]
        per_episode = None
        if all(g.gait is not None for g in groups):
            rows = [episode for g in groups for episode in g.gait.episodes()]
            E = seeds.size
            per_episode = [rows[p * E:(p + 1) * E] for p in range(P)]
        return EpisodeResults(*results, gait=per_episode)

    def _worker(self):
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix='lowg-eval')
        return self._pool

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for env in self._envs.values():
            env.close()
        self._envs.clear()


class _Group:
    """One batch of individuals x episodes under evaluation: its env, controller state and
    per-episode accumulators (rows individual-major)."""

    def __init__(self, evaluator: BatchEvaluator, genomes: np.ndarray, seeds: np.ndarray,
                 slot: int, gait: bool = False):
        policy = evaluator.policy
        P, E = genomes.shape[0], seeds.size
        self.env = env = evaluator._env(P * E, slot)
        if env.task.obs_dim != policy.obs_dim or env.task.act_dim != policy.act_dim:
            raise ValueError(f'the controller is built for obs {policy.obs_dim} / action '
                             f'{policy.act_dim}, task {evaluator.task_name!r} has '
                             f'{env.task.obs_dim} / {env.task.act_dim}')
        self.obs, _ = env.reset(seed=np.tile(seeds, P).tolist())
        self.controller = RowController(policy, genomes, E)
        self.returns = np.zeros(P * E)
        self.lengths = np.zeros(P * E, dtype=np.int64)
        self.failures = np.zeros(P * E, dtype=bool)
        self.gait = GaitRecorder(env.task, env.buffers, P * E) \
            if gait and isinstance(env.task, RoverTask) else None
        self.actions = None

    def act(self) -> np.ndarray:
        """The controllers' actions for the current observations, (P * E, act_dim)."""
        self.actions = self.controller.act(self.obs)
        return self.actions

    def record(self, step_result) -> None:
        self.obs, reward, terminated, truncated, info = step_result
        self.returns += reward
        self.lengths += info['active']
        self.failures |= info['failure']
        if self.gait is not None:
            self.gait.step(self.env.buffers, self.actions, info['active'], terminated,
                           truncated, info['failure'])

    @property
    def done(self) -> bool:
        return bool(self.env.episode_done.all())
