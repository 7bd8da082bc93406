"""A run's directory: what is refused, what a resume reads, what each generation writes.

:class:`RunDirectory` is the run directory of one :class:`~lowg_evolution.evolution.Evolution`
(the files of :mod:`lowg_evolution.run_files`, each written atomically):

- :meth:`~RunDirectory.prepare` refuses in one line (:class:`RunDirError`) a directory
  that is a file, one that holds files and no run of this tool's (without ``force``), a
  run of another configuration (without ``--resume`` or ``--force``) and a resume with
  nothing to resume or with other settings; with ``force`` the run files go. A resume
  reads ``checkpoint.npz`` (:func:`read_checkpoint`: plain arrays, no pickles) and loads
  the optimizer's state from it.
- :meth:`~RunDirectory.start` writes ``config.yaml`` and ``provenance.json``
  (:mod:`lowg_evolution.provenance`: a resume appends its session to those already there)
  and, for a new run, the checkpoint of generation 0.
- :meth:`~RunDirectory.save_generation` rewrites ``best.npz``, ``history.csv``,
  ``population_fitness.npz`` and ``checkpoint.npz``; :meth:`~RunDirectory.restore`
  rewrites from the checkpoint any of the first three (and ``config.yaml``) that is
  missing or damaged.

The protocol's state between generations is a :class:`RunState`: what the checkpoint
holds beside the optimizer's own state.
"""
from dataclasses import dataclass, field
import json
from pathlib import Path
import zipfile

import numpy as np

from lowg_evolution import provenance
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
from lowg_rover_sim.base.cli import UserError
from lowg_snn_controller import load_genome, save_genome

CHECKPOINT_VERSION = 1
# What a run writes in its directory (config.yaml apart).
RUN_FILES = ('checkpoint.npz', 'best.npz', 'history.csv', 'population_fitness.npz',
             'final.json', 'fitness.png', 'provenance.json')
CHECKPOINT_KEYS = ('version', 'config', 'generation', 'epoch_best', 'evaluations',
                   'env_steps', 'stopped_early',
                   *(f'history/{k}' for k in HISTORY_COLUMNS))


class RunDirError(UserError):
    """A run directory that cannot be used as asked; the message is one line."""


@dataclass
class RunState:
    """Where a run stands after ``generation`` generations: its ``history.csv`` rows, the
    fitness rows of ``population_fitness.npz``, the best re-tested fitness of an epoch so
    far, the evaluations and environment steps so far, and whether it stopped early."""
    generation: int = 0
    rows: list[dict] = field(default_factory=list)
    fitness_rows: list[np.ndarray] = field(default_factory=list)
    epoch_best: float = -np.inf
    evaluations: int = 0
    env_steps: int = 0
    stopped: bool = False

    @classmethod
    def from_checkpoint(cls, data: dict, population: int) -> 'RunState':
        start = int(data['generation'])
        return cls(generation=start, rows=history_from_arrays(data),
                   fitness_rows=list(_saved_fitness_rows(data, start, population)),
                   epoch_best=float(data['epoch_best']),
                   evaluations=int(data['evaluations']), env_steps=int(data['env_steps']),
                   stopped=bool(data['stopped_early']))


def genome_fitness(fitness: float) -> float:
    """The fitness stored in best.npz (a genome file needs a finite one)."""
    return float(fitness) if np.isfinite(fitness) else float(np.finfo(np.float64).min)


def check_usable_dir(out_dir: Path) -> None:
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


class RunDirectory:
    """The directory ``path`` of a run of ``config`` with ``policy`` (see the module doc);
    ``task_record``: the task definition kept in ``best.npz``."""

    def __init__(self, path: Path | str, config: RunConfig, policy, task_record: dict):
        self.path = Path(path)
        self.config, self.policy, self.task_record = config, policy, task_record

    @property
    def checkpoint_path(self) -> Path:
        return self.path / 'checkpoint.npz'

    # -- before the run ------------------------------------------------------------------
    def prepare(self, resume: bool, force: bool, optimizer) -> dict | None:
        """Make the directory ready, or refuse it (RunDirError); the checkpoint's arrays
        to resume from (``optimizer``'s state loaded from them), or None to start."""
        check_usable_dir(self.path)
        present = [name for name in ('config.yaml', *RUN_FILES)
                   if (self.path / name).exists()]
        if resume:
            if self.checkpoint_path.is_file():
                return self._load_checkpoint(optimizer)
            if 'config.yaml' in present and set(present) <= {'config.yaml', 'provenance.json'}:
                return None  # stopped before its first checkpoint: nothing done, start again
            if not present:
                raise RunDirError(f'nothing to resume: {self.path} holds no run')
            raise RunDirError(f'cannot resume {self.path}: its checkpoint.npz is missing '
                              '(the run state); start the run again in another --out')
        if present and not force:
            raise RunDirError(self._occupied_message(present))
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise RunDirError(f'cannot create run directory {self.path}: '
                              f'{error.strerror}') from None
        for name in RUN_FILES:  # only with force (or when there is none)
            (self.path / name).unlink(missing_ok=True)
        return None

    def _occupied_message(self, present: list[str]) -> str:
        """Why the directory (holding ``present``) is not started over without --force."""
        out = self.path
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

    def _load_checkpoint(self, optimizer) -> dict:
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
                          if k not in ('threads', 'generations', 'device')}
        if saved_identity != identity:
            diff = sorted(k for k in set(identity) | set(saved_identity)
                          if identity.get(k) != saved_identity.get(k))
            raise RunDirError(f'cannot resume {self.path}: its configuration differs in '
                              f'{", ".join(diff)}; resume without the settings that differ, '
                              'or start a new run in another --out')
        try:
            optimizer.load_state_dict({k[4:]: v for k, v in data.items()
                                       if k.startswith('opt/')})
        except (ValueError, KeyError) as error:
            raise RunDirError(f'{path}: the optimizer state does not load: {error}') from None
        return data

    def start(self, optimizer, state: RunState, resumed: bool) -> None:
        """``config.yaml``, ``provenance.json`` and, unless ``resumed``, the checkpoint of
        generation 0 (a Ctrl-C from there resumes)."""
        write_config(self.path / 'config.yaml', self.config.to_dict())
        self._write_provenance(resumed)
        if not resumed:
            self.write_checkpoint(optimizer, state)

    def _write_provenance(self, resumed: bool) -> None:
        """provenance.json: this session (lowg_evolution.provenance.collect) appended to
        the sessions already there when resuming, the only one otherwise."""
        path = self.path / 'provenance.json'
        sessions, unrecorded = [], False
        if resumed:
            try:
                sessions = provenance.sessions_of(
                    json.loads(path.read_text(encoding='utf-8'))) or []
            except (OSError, ValueError):
                sessions = []
            unrecorded = not sessions  # resumed a run whose earlier sessions left none
        write_json(path, provenance.record([*sessions, provenance.collect()],
                                           unrecorded=unrecorded))

    # -- each generation -----------------------------------------------------------------
    def save_generation(self, optimizer, state: RunState, best_genome: np.ndarray,
                        best_fitness: float) -> None:
        """``best.npz``, ``history.csv``, ``population_fitness.npz``, then the checkpoint
        of ``state`` (in that order: the checkpoint last)."""
        self.save_best(best_genome, best_fitness)
        write_history(self.path / 'history.csv', state.rows)
        write_population_fitness(self.path / 'population_fitness.npz',
                                 self.fitness_table(state.fitness_rows))
        self.write_checkpoint(optimizer, state)

    def write_checkpoint(self, optimizer, state: RunState) -> None:
        opt = {f'opt/{k}': v for k, v in optimizer.state_dict().items()}
        save_npz_atomic(self.checkpoint_path, version=np.array(CHECKPOINT_VERSION),
                        config=np.array(json.dumps(self.config.to_dict())),
                        generation=np.array(state.generation),
                        epoch_best=np.array(state.epoch_best),
                        evaluations=np.array(state.evaluations),
                        env_steps=np.array(state.env_steps),
                        stopped_early=np.array(state.stopped),
                        **{'population/fitness': self.fitness_table(state.fitness_rows)},
                        **history_to_arrays(state.rows), **opt)

    def fitness_table(self, fitness_rows: list[np.ndarray]) -> np.ndarray:
        width = self.config.population
        if not fitness_rows:
            return np.zeros((0, width), dtype=np.float64)
        return np.array(fitness_rows, dtype=np.float64).reshape(len(fitness_rows), width)

    def save_best(self, genome: np.ndarray, fitness: float) -> None:
        path = self.path / 'best.npz'
        try:
            save_genome(path, genome, self.policy.description(), self.config.task,
                        genome_fitness(fitness),
                        extra={'task_definition': json.dumps(self.task_record)})
        except OSError as error:
            raise OSError(error.errno, f'cannot write {path}: {error.strerror or error}') \
                from None

    def plot(self, rows: list[dict]) -> None:
        cfg = self.config
        plot_fitness(rows, self.path / 'fitness.png',
                     f'{cfg.arch.upper()} + {cfg.algo.upper()} on {cfg.task} '
                     f'(population {cfg.population}, {cfg.episodes} episodes)')

    def write_final(self, final: dict) -> None:
        write_json(self.path / 'final.json', final)

    # -- a resume ------------------------------------------------------------------------
    def restore(self, optimizer, state: RunState) -> list[str]:
        """Rewrite what the checkpoint rebuilds and the directory lacks or holds damaged;
        return the names rewritten."""
        repaired = []
        history = self.path / 'history.csv'
        try:
            intact = history.read_text(encoding='utf-8') == history_text(state.rows)
        except (OSError, UnicodeDecodeError):
            intact = False
        if not intact:
            write_history(history, state.rows)
            repaired.append('history.csv')
        table = self.fitness_table(state.fitness_rows)
        if not npz_holds(self.path / 'population_fitness.npz',
                         {'generation': np.arange(len(table), dtype=np.int64),
                          'fitness': table}):
            write_population_fitness(self.path / 'population_fitness.npz', table)
            repaired.append('population_fitness.npz')
        if optimizer.generation > 0:
            genome, fitness = optimizer.best
            try:
                record = load_genome(self.path / 'best.npz')
                intact = (np.array_equal(record.genome, genome)
                          and record.fitness == genome_fitness(fitness)
                          and record.task == self.config.task)
            except ValueError:
                intact = False
            if not intact:
                self.save_best(genome, fitness)
                repaired.append('best.npz')
        if not (self.path / 'config.yaml').is_file():
            repaired.append('config.yaml')  # written by start() in any case
        if repaired and state.rows:
            self.plot(state.rows)
        return repaired
