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

After every generation ``best.npz``, ``history.csv`` and ``checkpoint.npz`` are rewritten
atomically; ``resume`` continues from the checkpoint and ends with the same best genome,
bit for bit, as an uninterrupted run (every random draw comes from the run seed).
"""
from dataclasses import dataclass
import json
from pathlib import Path
import time

import numpy as np

from lowg_evolution import optimizers
from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.plots import plot_fitness
from lowg_evolution.run_config import RunConfig
from lowg_evolution.run_files import (
    history_from_arrays,
    history_to_arrays,
    save_npz_atomic,
    write_config,
    write_history,
    write_json,
)
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy, save_genome

CHECKPOINT_VERSION = 1
PURPOSE_EVALUATION, PURPOSE_RETEST, PURPOSE_FINAL = 0, 1, 2


class RunDirError(ValueError):
    """A run directory that cannot be used as asked; the message is one line."""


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
    """

    def __init__(self, config: RunConfig, out_dir: Path | str, *, resume: bool = False,
                 force: bool = False, evaluator_factory=None):
        self.config = config
        self.out_dir = Path(out_dir)
        task = make_task(config.task)
        self.policy = make_policy(config.arch, task.obs_dim, task.act_dim, config.controller)
        self.evaluator_factory = evaluator_factory or (
            lambda task_name, policy, cfg: BatchEvaluator(
                task_name, policy, threads=cfg.threads, reset_noise_scale=cfg.reset_noise_scale,
                steps=cfg.steps))
        self.optimizer = self._make_optimizer()  # refuses bad hyperparameters before any work
        self._prepare_dir(resume, force)

    # -- the run directory -----------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out_dir / 'checkpoint.npz'

    def _prepare_dir(self, resume: bool, force: bool) -> None:
        self.resume_from = None
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise RunDirError(f'{self.out_dir} exists and is not a directory')
        existing = self.out_dir / 'config.yaml'
        if resume:
            if not self.checkpoint_path.is_file():
                raise RunDirError(f'nothing to resume: {self.checkpoint_path} does not exist')
            self.resume_from = self._load_checkpoint()
            return
        if existing.exists() and not force:
            import yaml

            with open(existing, encoding='utf-8') as stream:
                previous = yaml.safe_load(stream) or {}
            same = {k: v for k, v in previous.items() if k != 'threads'} == \
                {k: v for k, v in self.config.to_dict().items() if k != 'threads'}
            what = 'the same configuration' if same else 'a different configuration'
            raise RunDirError(f'{self.out_dir} already holds a run with {what}; '
                              'use --resume to continue it or --force to overwrite it')
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for name in ('checkpoint.npz', 'best.npz', 'history.csv', 'final.json', 'fitness.png'):
            (self.out_dir / name).unlink(missing_ok=True)

    def _load_checkpoint(self) -> dict:
        try:
            with np.load(self.checkpoint_path, allow_pickle=False) as archive:
                data = {k: archive[k] for k in archive.files}
        except Exception as error:  # noqa: BLE001 - any unreadable file is refused the same
            raise RunDirError(f'cannot read checkpoint {self.checkpoint_path}: {error}') from None
        if int(data.get('version', -1)) != CHECKPOINT_VERSION:
            raise RunDirError(f'{self.checkpoint_path}: unknown checkpoint version')
        saved = json.loads(str(data['config']))
        identity = self.config.identity()
        saved_identity = {k: v for k, v in saved.items() if k not in ('threads', 'generations')}
        if saved_identity != identity:
            diff = sorted(k for k in identity if identity.get(k) != saved_identity.get(k))
            raise RunDirError(f'cannot resume {self.out_dir}: its configuration differs in '
                              f'{", ".join(diff)}; use --force to start over')
        return data

    def _write_checkpoint(self, optimizer, generation: int, rows: list[dict],
                          epoch_best: float, evaluations: int, env_steps: int,
                          stopped: bool) -> None:
        state = {f'opt/{k}': v for k, v in optimizer.state_dict().items()}
        save_npz_atomic(self.checkpoint_path, version=np.array(CHECKPOINT_VERSION),
                        config=np.array(json.dumps(self.config.to_dict())),
                        generation=np.array(generation), epoch_best=np.array(epoch_best),
                        evaluations=np.array(evaluations), env_steps=np.array(env_steps),
                        stopped_early=np.array(stopped), **history_to_arrays(rows), **state)

    # -- the protocol --------------------------------------------------------------------
    def _make_optimizer(self):
        cfg = self.config
        init = self.policy.init_genomes(np.random.default_rng([cfg.seed, 7]), cfg.population)
        return optimizers.make(cfg.algo, self.policy.genome_size, cfg.population,
                               seed=cfg.seed, initial_population=init, **cfg.hyper)

    def run(self, progress: bool = True) -> RunResult:
        cfg = self.config
        optimizer = self.optimizer
        rows, start, epoch_best = [], 0, -np.inf
        evaluations = env_steps = 0
        stopped = False
        if self.resume_from is not None:
            data = self.resume_from
            optimizer.load_state_dict({k[4:]: v for k, v in data.items()
                                       if k.startswith('opt/')})
            rows = history_from_arrays(data)
            start = int(data['generation'])
            epoch_best = float(data['epoch_best'])
            evaluations, env_steps = int(data['evaluations']), int(data['env_steps'])
            stopped = bool(data['stopped_early'])
        write_config(self.out_dir / 'config.yaml', cfg.to_dict())
        evaluator = self.evaluator_factory(cfg.task, self.policy, cfg)
        self.evaluator = evaluator
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=cfg.generations, initial=min(start, cfg.generations),
                       desc=f'{cfg.algo}/{cfg.arch} on {cfg.task}', unit='gen',
                       dynamic_ncols=True)
        t_start = time.perf_counter() - (rows[-1]['wall_s'] if rows else 0.0)
        try:
            generation = start
            while generation < cfg.generations and not stopped:
                population = optimizer.ask()
                fitness = np.array(optimizer.known_fitness, dtype=np.float64)
                new = np.isnan(fitness)
                seeds = episode_seeds(cfg.seed, generation, cfg.episodes, PURPOSE_EVALUATION)
                if new.any():
                    result = evaluator.evaluate(population[new], seeds)
                    fitness[new] = result.fitness()
                    evaluations += int(new.sum())
                    env_steps += result.env_steps
                optimizer.tell(fitness)
                genomes, current = optimizer.current()
                retest_seeds = episode_seeds(cfg.seed, generation, cfg.retest_episodes,
                                             PURPOSE_RETEST)
                unknown = np.isnan(current)
                retest_best = ''
                if (generation + 1) % cfg.epoch == 0:
                    unknown[:] = True
                if unknown.any():
                    result = evaluator.evaluate(genomes[unknown], retest_seeds)
                    current = np.array(current, dtype=np.float64)
                    current[unknown] = result.fitness()
                    optimizer.set_current_fitness(current)
                    evaluations += int(unknown.sum())
                    env_steps += result.env_steps
                if (generation + 1) % cfg.epoch == 0:
                    retest_best = float(np.nanmax(current)) if np.isfinite(current).any() \
                        else float('nan')
                    if cfg.early_stop and not retest_best > epoch_best:
                        stopped = True
                    epoch_best = max(epoch_best, retest_best) if np.isfinite(retest_best) \
                        else epoch_best
                best_genome, best_fitness = optimizer.best
                # GA, DE: the statistics of the population after selection; NES, CMA-ES
                # (whose population is one centre): of the generation's samples.
                population_fitness = current if len(current) == cfg.population else fitness
                row = {'generation': generation, **_finite_stats(np.asarray(population_fitness)),
                       'evaluations': evaluations, 'env_steps': env_steps,
                       'wall_s': round(time.perf_counter() - t_start, 3),
                       'retest_best': retest_best}
                rows.append(row)
                self._save_best(best_genome, best_fitness)
                write_history(self.out_dir / 'history.csv', rows)
                self._write_checkpoint(optimizer, generation + 1, rows, epoch_best,
                                       evaluations, env_steps, stopped)
                if retest_best != '' or generation + 1 == cfg.generations or generation % 10 == 0:
                    self._plot(rows)
                generation += 1
                if bar is not None:
                    bar.set_postfix(best=f'{row["best"]:.1f}', mean=f'{row["mean"]:.1f}',
                                    leader=f'{best_fitness:.1f}')
                    bar.update(1)
            if bar is not None:
                bar.close()
            best_genome, best_fitness = optimizer.best
            self._plot(rows)
            final = self.final_test(evaluator, best_genome)
        finally:
            evaluator.close()
        return RunResult(self.out_dir, len(rows), float(best_fitness), final, stopped)

    def _save_best(self, genome: np.ndarray, fitness: float) -> None:
        save_genome(self.out_dir / 'best.npz', genome, self.policy.description(),
                    self.config.task, float(fitness) if np.isfinite(fitness) else float('-inf'))

    def _plot(self, rows: list[dict]) -> None:
        cfg = self.config
        plot_fitness(rows, self.out_dir / 'fitness.png',
                     f'{cfg.arch.upper()} + {cfg.algo.upper()} on {cfg.task} '
                     f'(population {cfg.population}, {cfg.episodes} episodes)')

    def final_test(self, evaluator, genome: np.ndarray) -> dict:
        """Test ``genome`` on ``final_episodes`` episodes; write and return final.json."""
        cfg = self.config
        seeds = episode_seeds(cfg.seed, 0, cfg.final_episodes, PURPOSE_FINAL)
        result = evaluator.evaluate(genome[None], seeds)
        returns = result.returns[0]
        final = {'task': cfg.task, 'arch': cfg.arch, 'algo': cfg.algo,
                 'episodes': cfg.final_episodes, 'median': float(np.median(returns)),
                 'mean': float(returns.mean()), 'std': float(returns.std()),
                 'returns': returns.tolist(), 'episode_lengths': result.lengths[0].tolist(),
                 'failures': int(result.failures[0].sum())}
        write_json(self.out_dir / 'final.json', final)
        return final
