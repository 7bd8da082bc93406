"""The evolution protocol of thesis 4.4-4.5, headless or through the ROS graph.

Per generation g: the optimizer asks for its individuals; the new ones (those whose
fitness it does not know) are evaluated on ``episodes`` episodes shared by the whole
generation (common random numbers, seeds from (run seed, g)); it is told their mean
returns. A centre individual (NES, CMA-ES) is evaluated on ``retest_episodes``. Every
``epoch`` generations the whole population is re-tested on ``retest_episodes`` and those
fitnesses replace the old ones; with ``early_stop`` the run ends when an epoch does not
raise the re-tested best. Finally the best individual is tested on ``final_episodes``.

``history.csv`` holds per generation the best, mean, median and std fitness of the
population after selection (GA, DE) or of the generation's samples (NES, CMA-ES, whose
population is a single centre), the evaluations and environment steps so far, the wall
time and, at epoch ends, the re-tested best.

``population_fitness.npz`` holds the fitness of every individual of every generation
(thesis Figs 26, 31, 35: the initial populations' distributions): ``generation`` (G,)
int64, the generation numbers 0 .. G-1, and ``fitness`` (G, P) float64, row g the fitness
the optimizer was told for the P individuals it asked in generation g (row 0: the initial
population; GA: the elites with their known fitness, then the new mutants; DE: the trial
vectors; NES, CMA-ES: the generation's samples), NaN where an individual failed (an
episode of its evaluation ended by a non-finite action or unstable physics, or it got
no fitness; the optimizer was told the mean return of what it ran). Read it with
``np.load(path, allow_pickle=False)``.

``fitness.png`` is redrawn at the end of an epoch and every tenth generation, at most
every :data:`PLOT_INTERVAL_S` seconds, and always after the last generation (drawing it
costs about half a second: most of a run of a few seconds, nothing in a real one).

A checkpoint of generation 0 is written before the first evaluation; after every
generation ``best.npz``, ``history.csv``, ``population_fitness.npz`` and
``checkpoint.npz`` are rewritten atomically. ``resume`` continues from the checkpoint
(after an interrupt at any moment, generation 0 included) and ends with the same files,
bit for bit, as an uninterrupted run (every random draw comes from the run seed). What
the directory may hold, what a resume reads and repairs, and ``provenance.json``:
:mod:`lowg_evolution.run_dir`.
"""
from dataclasses import dataclass
import gc
from pathlib import Path
import time

import numpy as np

from lowg_evolution import optimizers
from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.run_config import RunConfig
from lowg_evolution.run_dir import (
    read_checkpoint,
    RunDirectory,
    RunDirError,
    RunState,
    saved_config,
)
from lowg_rover_sim.gait import summarise
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy

__all__ = ['Evolution', 'RunResult', 'PURPOSE_EVALUATION', 'PURPOSE_RETEST', 'PURPOSE_FINAL',
           # the run directory's, importable from here as before
           'read_checkpoint', 'RunDirError', 'saved_config']

PURPOSE_EVALUATION, PURPOSE_RETEST, PURPOSE_FINAL = 0, 1, 2
PLOT_INTERVAL_S = 30.0
"""Least wall time between two redrawings of ``fitness.png`` during a run."""


@dataclass
class RunResult:
    out_dir: Path
    generations_done: int
    best_fitness: float
    final: dict | None
    stopped_early: bool


def _finite_stats(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {'best': float('nan'), 'mean': float('nan'), 'median': float('nan'),
                'std': float('nan')}
    return {'best': float(finite.max()), 'mean': float(finite.mean()),
            'median': float(np.median(finite)), 'std': float(finite.std())}


class Evolution:
    """One run: ``Evolution(config, out_dir).run(progress=True)``.

    ``evaluator_factory(task, policy, config)`` builds the evaluator (default: the batched
    headless :class:`BatchEvaluator`; ``--graph`` passes the ROS graph evaluator).
    The directory is prepared, or refused in one line (RunDirError), here, before any
    evaluation: :class:`~lowg_evolution.run_dir.RunDirectory`.
    """

    def __init__(self, config: RunConfig, out_dir: Path | str, *, resume: bool = False,
                 force: bool = False, evaluator_factory=None):
        self.config = config
        self.out_dir = Path(out_dir)
        self.task_definition = config.task_definition()
        self.task_record = config.task_record()
        task = make_task(self.task_definition)
        self.policy = make_policy(config.arch, task.obs_dim, task.act_dim, config.controller)
        self.evaluator_factory = evaluator_factory or (
            lambda task_name, policy, cfg: BatchEvaluator(
                task_name, policy, threads=cfg.threads, reset_noise_scale=cfg.reset_noise_scale,
                steps=cfg.steps, physics=cfg.physics, device=cfg.device))
        self.optimizer = self._make_optimizer()  # refuses bad hyperparameters before any work
        self.saving = False  # True while a generation's files are written: see run()
        self._plotted = -1  # how many history rows fitness.png shows
        self._plotted_at = -float('inf')  # time.perf_counter() of the last redrawing
        self.run_dir = RunDirectory(self.out_dir, config, self.policy, self.task_record)
        self.resume_from = self.run_dir.prepare(resume, force, self.optimizer)

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir.checkpoint_path

    def _make_optimizer(self):
        cfg = self.config
        init = self.policy.init_genomes(np.random.default_rng([cfg.seed, 7]), cfg.population)
        return optimizers.make(cfg.algo, self.policy.genome_size, cfg.population,
                               seed=cfg.seed, initial_population=init, **cfg.hyper)

    def run(self, progress: bool = True, should_stop=None) -> RunResult:
        """Run (or continue) the protocol; ``should_stop()`` is asked after every
        checkpointed generation and True raises KeyboardInterrupt there.

        While a generation's files are written ``self.saving`` is True: a SIGINT handler
        that defers its KeyboardInterrupt then (to ``should_stop``) keeps ``history.csv``,
        ``best.npz`` and ``checkpoint.npz`` at the same generation."""
        cfg = self.config
        state = self._starting_state()
        self.run_dir.start(self.optimizer, state, resumed=self.resume_from is not None)
        evaluator = self.evaluator = self._make_evaluator()
        bar = self._progress_bar(state.generation) if progress else None
        t_start = time.perf_counter() - (state.rows[-1]['wall_s'] if state.rows else 0.0)
        self._plotted_at = time.perf_counter()
        try:
            while state.generation < cfg.generations and not state.stopped:
                generation = state.generation
                fitness = self._evaluate_generation(evaluator, state)
                current, retest_best = self._retest(evaluator, state)
                best_genome, best_fitness = self.optimizer.best
                row = self._history_row(state, fitness, current, retest_best, t_start)
                state.generation += 1
                self._save_generation(state, best_genome, best_fitness)
                due = (retest_best != '' or generation % 10 == 0) and \
                    time.perf_counter() - self._plotted_at >= PLOT_INTERVAL_S
                if due or generation + 1 == cfg.generations:
                    self._plot(state.rows)
                if should_stop is not None and should_stop():
                    raise KeyboardInterrupt
                if bar is not None:
                    bar.set_postfix(best=f'{row["best"]:.1f}', mean=f'{row["mean"]:.1f}',
                                    leader=f'{best_fitness:.1f}')
                    bar.update(1)
            if bar is not None:
                bar.close()
            best_genome, best_fitness = self.optimizer.best
            if self._plotted != len(state.rows):  # the loop's last generation plotted it
                self._plot(state.rows)
            final = self.final_test(evaluator, best_genome)
        finally:
            evaluator.close()
        return RunResult(self.out_dir, len(state.rows), float(best_fitness), final,
                         state.stopped)

    # -- the steps of run() ----------------------------------------------------------------
    def _plot(self, rows: list[dict]) -> None:
        """fitness.png, as a stretch where a SIGINT handler defers (``saving``): matplotlib
        leaves weakref callbacks and finalizers, and a KeyboardInterrupt raised in one of
        them is printed ("Exception ignored in ...") instead of stopping the run. Its
        garbage is collected here, inside the stretch, not later at a random moment."""
        self.saving = True
        try:
            self.run_dir.plot(rows)
            self._plotted, self._plotted_at = len(rows), time.perf_counter()
            gc.collect()
        finally:
            self.saving = False

    def _starting_state(self) -> RunState:
        """A new run's state, or the checkpoint's (the optimizer's state is loaded
        already); a resume first repairs the files the checkpoint rebuilds."""
        self.repaired = []
        if self.resume_from is None:
            return RunState()
        state = RunState.from_checkpoint(self.resume_from, self.config.population)
        if state.generation > 0:  # a checkpoint of generation 0 has nothing to rebuild
            self.repaired = self.run_dir.restore(self.optimizer, state)
        return state

    def _make_evaluator(self):
        cfg = self.config
        return self.evaluator_factory(
            cfg.task if self.task_definition.is_default else self.task_definition,
            self.policy, cfg)

    def _progress_bar(self, start: int):
        from tqdm import tqdm

        cfg = self.config
        return tqdm(total=cfg.generations, initial=min(start, cfg.generations),
                    desc=f'{cfg.algo}/{cfg.arch} on {cfg.task}', unit='gen',
                    dynamic_ncols=True)

    def _evaluate_generation(self, evaluator, state: RunState) -> np.ndarray:
        """Ask, evaluate the new individuals on the generation's ``episodes`` episodes,
        tell; the fitness told (the row of population_fitness.npz: NaN where an
        individual failed)."""
        cfg, optimizer = self.config, self.optimizer
        population = optimizer.ask()
        fitness = np.array(optimizer.known_fitness, dtype=np.float64)
        new = np.isnan(fitness)
        seeds = episode_seeds(cfg.seed, state.generation, cfg.episodes, PURPOSE_EVALUATION)
        saved_row = fitness.copy()
        if new.any():
            result = evaluator.evaluate(population[new], seeds)
            fitness[new] = result.fitness()
            saved_row[new] = np.where(result.failures.any(axis=1), np.nan, fitness[new])
            state.evaluations += int(new.sum())
            state.env_steps += result.env_steps
        optimizer.tell(fitness)
        state.fitness_rows.append(saved_row)
        return fitness

    def _retest(self, evaluator, state: RunState):
        """Re-test on ``retest_episodes`` what has no fitness (a centre individual), or
        the whole population at an epoch's end; ``(current fitness, retest_best)``,
        ``retest_best`` the epoch's re-tested best ('' between epochs). An epoch that does
        not raise the best stops the run with ``early_stop``."""
        cfg, optimizer, generation = self.config, self.optimizer, state.generation
        genomes, current = optimizer.current()
        retest_seeds = episode_seeds(cfg.seed, generation, cfg.retest_episodes, PURPOSE_RETEST)
        unknown = np.isnan(current)
        retest_best = ''
        epoch_end = (generation + 1) % cfg.epoch == 0
        if epoch_end:
            unknown[:] = True
        if unknown.any():
            result = evaluator.evaluate(genomes[unknown], retest_seeds)
            current = np.array(current, dtype=np.float64)
            current[unknown] = result.fitness()
            optimizer.set_current_fitness(current)
            state.evaluations += int(unknown.sum())
            state.env_steps += result.env_steps
        if epoch_end:
            retest_best = float(np.nanmax(current)) if np.isfinite(current).any() \
                else float('nan')
            if cfg.early_stop and not retest_best > state.epoch_best:
                state.stopped = True
            state.epoch_best = max(state.epoch_best, retest_best) \
                if np.isfinite(retest_best) else state.epoch_best
        return current, retest_best

    def _history_row(self, state: RunState, fitness, current, retest_best, t_start) -> dict:
        """The generation's row of history.csv, appended to ``state.rows``."""
        # GA, DE: the statistics of the population after selection; NES, CMA-ES
        # (whose population is one centre): of the generation's samples.
        population_fitness = current if len(current) == self.config.population else fitness
        row = {'generation': state.generation,
               **_finite_stats(np.asarray(population_fitness)),
               'evaluations': state.evaluations, 'env_steps': state.env_steps,
               'wall_s': round(time.perf_counter() - t_start, 3),
               'retest_best': retest_best}
        state.rows.append(row)
        return row

    def _save_generation(self, state: RunState, best_genome, best_fitness) -> None:
        self.saving = True
        try:
            self.run_dir.save_generation(self.optimizer, state, best_genome, best_fitness)
        finally:
            self.saving = False

    def final_test(self, evaluator, genome: np.ndarray) -> dict:
        """Test ``genome`` on ``final_episodes`` episodes; write and return final.json."""
        cfg = self.config
        seeds = episode_seeds(cfg.seed, 0, cfg.final_episodes, PURPOSE_FINAL)
        if isinstance(evaluator, BatchEvaluator) and not evaluator.on_warp:
            result = evaluator.evaluate(genome[None], seeds, gait=True)
            gait = result.gait
        elif isinstance(evaluator, BatchEvaluator):  # Warp: the final test is MuJoCo C's
            result = self._headless_test(genome, seeds)
            gait = result.gait
        else:  # Ray, the ROS graph: the same returns; the gait from the headless reference
            result = evaluator.evaluate(genome[None], seeds)
            gait = self._headless_test(genome, seeds).gait
        returns = result.returns[0]
        final = {'task': cfg.task, 'arch': cfg.arch, 'algo': cfg.algo,
                 'fitness': cfg.fitness,
                 'episodes': cfg.final_episodes, 'median': float(np.median(returns)),
                 'mean': float(returns.mean()), 'std': float(returns.std()),
                 'returns': returns.tolist(), 'episode_lengths': result.lengths[0].tolist(),
                 'failures': int(result.failures[0].sum())}
        if gait is not None:
            final['gait'] = {'summary': summarise(gait[0]), 'episodes': gait[0]}
        final['task_definition'] = self.task_record
        if cfg.physics == 'warp':
            final['evolved_on'] = {'physics': cfg.physics, 'device': cfg.device or 'cpu',
                                   'final_test_on': 'mujoco'}
        self.run_dir.write_final(final)
        return final

    def _headless_test(self, genome: np.ndarray, seeds: np.ndarray):
        """``genome`` on ``seeds`` with its gait, headless on MuJoCo C: the reference."""
        cfg = self.config
        evaluator = BatchEvaluator(
            cfg.task if self.task_definition.is_default else self.task_definition,
            self.policy, threads=cfg.threads, reset_noise_scale=cfg.reset_noise_scale,
            steps=cfg.steps)
        try:
            return evaluator.evaluate(genome[None], seeds, gait=True)
        finally:
            evaluator.close()
