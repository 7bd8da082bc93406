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

A checkpoint of generation 0 is written before the first evaluation; after every
generation ``best.npz``, ``history.csv``, ``population_fitness.npz`` and
``checkpoint.npz`` are rewritten atomically. ``resume`` continues from the checkpoint
(after an interrupt at any moment, generation 0 included) and ends with the same files,
bit for bit, as an uninterrupted run (every random draw comes from the run seed); it
first rewrites from the checkpoint any of ``best.npz``, ``history.csv``,
``population_fitness.npz`` and ``config.yaml`` that is missing or damaged.

``provenance.json`` (:mod:`lowg_evolution.provenance`) records after ``config.yaml`` what
produced the run: commit, uncommitted changes, Python and package versions, machine; a
resume appends its session to those already there.

A directory that holds files and no run of this tool's is never touched without
``force``.
"""
from dataclasses import dataclass
import json
from pathlib import Path
import time
import zipfile

import numpy as np

from lowg_evolution import optimizers, provenance
from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.run_config import RunConfig
from lowg_evolution.run_files import (
    HISTORY_COLUMNS,
    history_from_arrays,
    history_text,
    history_to_arrays,
    npz_holds,
    save_npz_atomic,
    write_config,
    write_history,
    write_json,
    write_population_fitness,
)
from lowg_evolution.study.figures import plot_fitness
from lowg_rover_sim.cli import UserError
from lowg_rover_sim.gait import summarise
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import load_genome, make_policy, save_genome

CHECKPOINT_VERSION = 1
PURPOSE_EVALUATION, PURPOSE_RETEST, PURPOSE_FINAL = 0, 1, 2
# What a run writes in its directory (config.yaml apart).
RUN_FILES = ('checkpoint.npz', 'best.npz', 'history.csv', 'population_fitness.npz',
             'final.json', 'fitness.png', 'provenance.json')
CHECKPOINT_KEYS = ('version', 'config', 'generation', 'epoch_best', 'evaluations',
                   'env_steps', 'stopped_early',
                   *(f'history/{k}' for k in HISTORY_COLUMNS))


class RunDirError(UserError):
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


def _genome_fitness(fitness: float) -> float:
    """The fitness stored in best.npz (a genome file needs a finite one)."""
    return float(fitness) if np.isfinite(fitness) else float(np.finfo(np.float64).min)


def _check_usable_dir(out_dir: Path) -> None:
    """Refuse an ``out_dir`` that is a file or lies below one, in one line."""
    for path in (out_dir, *out_dir.parents):
        if path.exists():
            if not path.is_dir():
                what = 'is' if path == out_dir else f'lies below {path}, which is'
                raise RunDirError(f'--out {out_dir} {what} a file, not a directory')
            return


def _read_mapping(path: Path) -> dict | None:
    """A YAML file's mapping, or None when it is unreadable or holds something else."""
    import yaml

    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    return data if isinstance(data, dict) else None


def read_checkpoint(path: Path) -> dict:
    """The arrays of a checkpoint, refusing anything else with one line (RunDirError)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise RunDirError(f'{path} is not a checkpoint: not an npz (zip) archive (a '
                          'truncated file, or not written by lowg-evolve)')
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {k: archive[k] for k in archive.files}
    except ValueError as error:
        if 'allow_pickle' in str(error) or 'Object arrays' in str(error):
            raise RunDirError(f'{path}: holds object (pickled) arrays, expected plain '
                              'arrays written by lowg-evolve') from None
        raise RunDirError(f'cannot read checkpoint {path}: {error}') from None
    except Exception as error:  # noqa: BLE001 - a damaged archive fails in many ways
        message = str(error).replace('\n', ' ')
        raise RunDirError(f'cannot read checkpoint {path}: {message}') from None
    missing = [k for k in CHECKPOINT_KEYS if k not in data]
    if missing:
        raise RunDirError(f'{path} is missing {", ".join(missing)}: not a complete '
                          'checkpoint of lowg-evolve')
    if not any(k.startswith('opt/') for k in data):
        raise RunDirError(f'{path} holds no optimizer state: not a checkpoint of lowg-evolve')
    if data['version'].shape != () or int(data['version']) != CHECKPOINT_VERSION:
        raise RunDirError(f'{path}: unknown checkpoint version, expected {CHECKPOINT_VERSION}')
    return data


def saved_config(path: Path) -> dict | None:
    """The run settings stored in a checkpoint, or None if it is not a readable one."""
    try:
        saved = json.loads(str(read_checkpoint(path)['config']))
    except (RunDirError, ValueError):
        return None
    return saved if isinstance(saved, dict) else None


def _saved_fitness_rows(data: dict, generations: int, width: int):
    """The per-individual fitness rows of a checkpoint (NaN rows for a checkpoint written
    before they were saved)."""
    table = data.get('population/fitness')
    if table is None or table.shape != (generations, width):
        table = np.full((generations, width), np.nan)
    return [np.array(row, dtype=np.float64) for row in table]


class Evolution:
    """One run: ``Evolution(config, out_dir).run(progress=True)``.

    ``evaluator_factory(task, policy, config)`` builds the evaluator (default: the batched
    headless :class:`BatchEvaluator`; ``--graph`` passes the ROS graph evaluator).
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
                steps=cfg.steps))
        self.optimizer = self._make_optimizer()  # refuses bad hyperparameters before any work
        self.saving = False  # True while a generation's files are written: see run()
        self._prepare_dir(resume, force)

    # -- the run directory -----------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out_dir / 'checkpoint.npz'

    def _prepare_dir(self, resume: bool, force: bool) -> None:
        self.resume_from = None
        _check_usable_dir(self.out_dir)
        present = [name for name in ('config.yaml', *RUN_FILES)
                   if (self.out_dir / name).exists()]
        if resume:
            if self.checkpoint_path.is_file():
                self.resume_from = self._load_checkpoint()
                return
            if 'config.yaml' in present and set(present) <= {'config.yaml', 'provenance.json'}:
                return  # stopped before its first checkpoint: nothing done, start it again
            if not present:
                raise RunDirError(f'nothing to resume: {self.out_dir} holds no run')
            raise RunDirError(f'cannot resume {self.out_dir}: its checkpoint.npz is missing '
                              '(the run state); start the run again in another --out')
        if present and not force:
            raise RunDirError(self._occupied_message(present))
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise RunDirError(f'cannot create run directory {self.out_dir}: '
                              f'{error.strerror}') from None
        for name in RUN_FILES:  # only with force (or when there is none)
            (self.out_dir / name).unlink(missing_ok=True)

    def _occupied_message(self, present: list[str]) -> str:
        """Why ``out_dir`` (holding ``present``) is not started over without --force."""
        out = self.out_dir
        if 'config.yaml' in present:
            previous = _read_mapping(out / 'config.yaml')
            if previous is None:
                return (f'{out} holds a config.yaml that is not a run configuration; '
                        'choose another --out, or --force to replace it')
            same = ({k: v for k, v in previous.items() if k != 'threads'}
                    == {k: v for k, v in self.config.to_dict().items() if k != 'threads'})
            what = 'the same configuration' if same else 'a different configuration'
            return (f'{out} already holds a run with {what}; '
                    'use --resume to continue it or --force to overwrite it')
        if 'checkpoint.npz' in present and saved_config(self.checkpoint_path) is not None:
            return (f'{out} holds a lowg-evolve run (checkpoint.npz) without its '
                    'config.yaml; use --resume to continue it or --force to overwrite it')
        return (f'{out} holds {", ".join(present)}, not written by a lowg-evolve run here '
                '(no config.yaml, no checkpoint of a run); choose another --out, or --force '
                'to replace them')

    def _load_checkpoint(self) -> dict:
        path = self.checkpoint_path
        data = read_checkpoint(path)
        try:
            saved = json.loads(str(data['config']))
            if not isinstance(saved, dict):
                raise ValueError('not a mapping')
        except ValueError as error:
            raise RunDirError(f'{path}: its config entry is not a run configuration '
                              f'({error})') from None
        identity = self.config.identity()
        # a checkpoint from before a setting existed holds that setting's default
        defaults = RunConfig().identity()
        saved_identity = {k: v for k, v in {**defaults, **saved}.items()
                          if k not in ('threads', 'generations')}
        if saved_identity != identity:
            diff = sorted(k for k in set(identity) | set(saved_identity)
                          if identity.get(k) != saved_identity.get(k))
            raise RunDirError(f'cannot resume {self.out_dir}: its configuration differs in '
                              f'{", ".join(diff)}; resume without the settings that differ, '
                              'or start a new run in another --out')
        try:
            self.optimizer.load_state_dict({k[4:]: v for k, v in data.items()
                                            if k.startswith('opt/')})
        except (ValueError, KeyError) as error:
            raise RunDirError(f'{path}: the optimizer state does not load: {error}') from None
        return data

    def _write_checkpoint(self, optimizer, generation: int, rows: list[dict],
                          epoch_best: float, evaluations: int, env_steps: int,
                          stopped: bool, fitness_rows: list[np.ndarray]) -> None:
        state = {f'opt/{k}': v for k, v in optimizer.state_dict().items()}
        save_npz_atomic(self.checkpoint_path, version=np.array(CHECKPOINT_VERSION),
                        config=np.array(json.dumps(self.config.to_dict())),
                        generation=np.array(generation), epoch_best=np.array(epoch_best),
                        evaluations=np.array(evaluations), env_steps=np.array(env_steps),
                        stopped_early=np.array(stopped),
                        **{'population/fitness': self._fitness_table(fitness_rows)},
                        **history_to_arrays(rows), **state)

    def _fitness_table(self, fitness_rows: list[np.ndarray]) -> np.ndarray:
        width = self.config.population
        if not fitness_rows:
            return np.zeros((0, width), dtype=np.float64)
        return np.array(fitness_rows, dtype=np.float64).reshape(len(fitness_rows), width)

    def _write_population_fitness(self, fitness_rows: list[np.ndarray]) -> None:
        write_population_fitness(self.out_dir / 'population_fitness.npz',
                                 self._fitness_table(fitness_rows))

    def _restore_files(self, rows: list[dict], fitness_rows: list[np.ndarray]) -> list[str]:
        """Rewrite what the checkpoint rebuilds and the directory lacks or holds damaged;
        return the names rewritten."""
        repaired = []
        history = self.out_dir / 'history.csv'
        try:
            intact = history.read_text(encoding='utf-8') == history_text(rows)
        except (OSError, UnicodeDecodeError):
            intact = False
        if not intact:
            write_history(history, rows)
            repaired.append('history.csv')
        table = self._fitness_table(fitness_rows)
        if not npz_holds(self.out_dir / 'population_fitness.npz',
                         {'generation': np.arange(len(table), dtype=np.int64),
                          'fitness': table}):
            write_population_fitness(self.out_dir / 'population_fitness.npz', table)
            repaired.append('population_fitness.npz')
        if self.optimizer.generation > 0:
            genome, fitness = self.optimizer.best
            try:
                record = load_genome(self.out_dir / 'best.npz')
                intact = (np.array_equal(record.genome, genome)
                          and record.fitness == _genome_fitness(fitness)
                          and record.task == self.config.task)
            except ValueError:
                intact = False
            if not intact:
                self._save_best(genome, fitness)
                repaired.append('best.npz')
        if not (self.out_dir / 'config.yaml').is_file():
            repaired.append('config.yaml')  # written by run() in any case
        if repaired and rows:
            self._plot(rows)
        return repaired

    # -- the protocol --------------------------------------------------------------------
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
        optimizer = self.optimizer
        rows, fitness_rows, start, epoch_best = [], [], 0, -np.inf
        evaluations = env_steps = 0
        stopped = False
        self.repaired = []
        if self.resume_from is not None:  # the optimizer state is loaded already
            data = self.resume_from
            rows = history_from_arrays(data)
            start = int(data['generation'])
            epoch_best = float(data['epoch_best'])
            evaluations, env_steps = int(data['evaluations']), int(data['env_steps'])
            stopped = bool(data['stopped_early'])
            fitness_rows = list(_saved_fitness_rows(data, start, cfg.population))
            if start > 0:  # a checkpoint of generation 0 has nothing to rebuild
                self.repaired = self._restore_files(rows, fitness_rows)
        write_config(self.out_dir / 'config.yaml', cfg.to_dict())
        self._write_provenance()
        if self.resume_from is None:  # generation 0's state: a Ctrl-C from here resumes
            self._write_checkpoint(optimizer, 0, rows, epoch_best, evaluations, env_steps,
                                   stopped, fitness_rows)
        evaluator = self.evaluator_factory(
            cfg.task if self.task_definition.is_default else self.task_definition,
            self.policy, cfg)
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
                saved_row = fitness.copy()
                if new.any():
                    result = evaluator.evaluate(population[new], seeds)
                    fitness[new] = result.fitness()
                    saved_row[new] = np.where(result.failures.any(axis=1), np.nan,
                                              fitness[new])
                    evaluations += int(new.sum())
                    env_steps += result.env_steps
                optimizer.tell(fitness)
                fitness_rows.append(saved_row)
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
                self.saving = True
                try:
                    self._save_best(best_genome, best_fitness)
                    write_history(self.out_dir / 'history.csv', rows)
                    self._write_population_fitness(fitness_rows)
                    self._write_checkpoint(optimizer, generation + 1, rows, epoch_best,
                                           evaluations, env_steps, stopped, fitness_rows)
                finally:
                    self.saving = False
                if retest_best != '' or generation + 1 == cfg.generations or generation % 10 == 0:
                    self._plot(rows)
                generation += 1
                if should_stop is not None and should_stop():
                    raise KeyboardInterrupt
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

    def _write_provenance(self) -> None:
        """provenance.json: this session (lowg_evolution.provenance.collect) appended to
        the sessions already there when resuming, the only one otherwise."""
        path = self.out_dir / 'provenance.json'
        sessions, unrecorded = [], False
        if self.resume_from is not None:
            try:
                sessions = provenance.sessions_of(
                    json.loads(path.read_text(encoding='utf-8'))) or []
            except (OSError, ValueError):
                sessions = []
            unrecorded = not sessions  # resumed a run whose earlier sessions left none
        write_json(path, provenance.record([*sessions, provenance.collect()],
                                           unrecorded=unrecorded))

    def _save_best(self, genome: np.ndarray, fitness: float) -> None:
        path = self.out_dir / 'best.npz'
        try:
            save_genome(path, genome, self.policy.description(), self.config.task,
                        _genome_fitness(fitness),
                        extra={'task_definition': json.dumps(self.task_record)})
        except OSError as error:
            raise OSError(error.errno, f'cannot write {path}: {error.strerror or error}') \
                from None

    def _plot(self, rows: list[dict]) -> None:
        cfg = self.config
        plot_fitness(rows, self.out_dir / 'fitness.png',
                     f'{cfg.arch.upper()} + {cfg.algo.upper()} on {cfg.task} '
                     f'(population {cfg.population}, {cfg.episodes} episodes)')

    def final_test(self, evaluator, genome: np.ndarray) -> dict:
        """Test ``genome`` on ``final_episodes`` episodes; write and return final.json."""
        cfg = self.config
        seeds = episode_seeds(cfg.seed, 0, cfg.final_episodes, PURPOSE_FINAL)
        if isinstance(evaluator, BatchEvaluator):
            result = evaluator.evaluate(genome[None], seeds, gait=True)
            gait = result.gait
        else:  # Ray, the ROS graph: the same returns; the gait from the headless reference
            result = evaluator.evaluate(genome[None], seeds)
            gait = self._headless_gait(genome, seeds)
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
        write_json(self.out_dir / 'final.json', final)
        return final

    def _headless_gait(self, genome: np.ndarray, seeds: np.ndarray):
        cfg = self.config
        evaluator = BatchEvaluator(
            cfg.task if self.task_definition.is_default else self.task_definition,
            self.policy, threads=cfg.threads, reset_noise_scale=cfg.reset_noise_scale,
            steps=cfg.steps)
        try:
            return evaluator.evaluate(genome[None], seeds, gait=True).gait
        finally:
            evaluator.close()
