"""What a study reads back from its run directories (each an ordinary lowg-evolve run).

``DIR/study.json`` (the manifest ``lowg-study run`` writes: the study, the preset, every
run's name, labels and settings), ``DIR/runs/<name>/`` (config.yaml, history.csv,
final.json, population_fitness.npz, checkpoint.npz, provenance.json) and
``DIR/failures.json`` (the error of each run that failed last time).

A damaged file (not JSON, not CSV, cut short, not of the expected shape) is named in the
message and blocks only what it must: a damaged ``study.json`` stops ``status`` and
``report`` (:class:`DamagedFileError`, one line; ``lowg-study run`` writes it again from the
study file), a damaged ``failures.json`` only loses the errors of the failed runs (a
warning), and a run whose ``history.csv`` or ``final.json`` is damaged is that run's
problem alone (:func:`damage`): it is shown as damaged, and ``lowg-study run`` repairs it
from its checkpoint (lowg-evolve's ``--resume`` rewrites both) or runs it again.
"""
import csv
import fcntl
import json
from pathlib import Path
import sys

import numpy as np
import yaml

from lowg_evolution.provenance import sessions_of
from lowg_evolution.run_files import write_json
from lowg_evolution.study.spec import RunSpec
from lowg_evolution.study.worker import LOCK_NAME
from lowg_rover_sim.base.cli import UserError

MANIFEST = 'study.json'
FAILURES = 'failures.json'


def run_dir(out: Path, name: str) -> Path:
    return Path(out) / 'runs' / name


class StudyError(UserError):
    """A study directory or a ``lowg-study`` command that cannot go on (another run working
    in it, another study's directory, a bad ``--jobs``); the message is one line. A study
    file's mistakes are :class:`~lowg_rover_sim.base.typed_config.ConfigError`."""


MANIFEST_RUN_KEYS = ('name', 'task', 'arch', 'algo', 'seed', 'point', 'config')


def spec_from_manifest(entry: dict) -> RunSpec:
    """The :class:`RunSpec` of one entry of study.json's ``runs``."""
    return RunSpec(entry['name'], entry['task'], entry['arch'], entry['algo'], entry['seed'],
                   tuple((k, v) for k, v in entry['point']), entry['config'])


def manifest_entry(spec: RunSpec) -> dict:
    """The entry of study.json's ``runs`` for ``spec`` (:func:`spec_from_manifest` reads it)."""
    return {'name': spec.name, 'task': spec.task, 'arch': spec.arch, 'algo': spec.algo,
            'seed': spec.seed, 'point': [list(p) for p in spec.point], 'config': spec.config}


class DamagedFileError(StudyError):
    """A bookkeeping file of a study that cannot be read; the message names it (one line)."""

    def __init__(self, path: Path, reason: str, remedy: str = ''):
        self.path, self.reason = Path(path), ' '.join(str(reason).split())
        super().__init__(f'{path} is damaged ({self.reason})' + (f'; {remedy}' if remedy
                                                                 else ''))


def warn(text: str) -> None:
    print(f'lowg-study: warning: {text}', file=sys.stderr, flush=True)


def _read_json(path: Path):
    """The JSON in ``path``; DamagedFileError when it is not JSON (or not UTF-8 text)."""
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except UnicodeDecodeError:
        raise DamagedFileError(path, 'not UTF-8 text') from None
    except ValueError as error:
        raise DamagedFileError(path, f'not JSON: {error}') from None


def read_manifest(out: Path) -> dict:
    """DIR/study.json; FileNotFoundError when absent, :class:`DamagedFileError` when it cannot be
    read or is not a study's manifest (``lowg-study run`` writes it again)."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f'{out} holds no study ({MANIFEST} missing); start one with '
                                'lowg-study run STUDY.yaml --preset P --out DIR')
    remedy = (f'lowg-study run STUDY.yaml --preset P --out {out} writes it again from the '
              'study file (finished runs are kept)')
    try:
        data = _read_json(path)
    except DamagedFileError as error:
        raise DamagedFileError(path, error.reason, remedy) from None
    problem = None
    if not isinstance(data, dict):
        problem = 'not a mapping'
    elif not isinstance(data.get('runs'), list):
        problem = 'no list of runs'
    elif 'study' not in data or 'preset' not in data:
        problem = 'no study or preset'
    else:
        for index, entry in enumerate(data['runs']):
            missing = [k for k in MANIFEST_RUN_KEYS if not isinstance(entry, dict)
                       or k not in entry]
            if missing or not isinstance(entry['config'], dict) \
                    or not isinstance(entry['point'], list):
                problem = f'runs[{index}] is not a run entry'
                break
    if problem:
        raise DamagedFileError(path, problem, remedy)
    return data


def read_failures(out: Path) -> dict:
    """DIR/failures.json (run name -> error); {} with a warning when it is damaged: only
    the errors of the runs that failed are lost (they show as not finished)."""
    path = Path(out) / FAILURES
    if not path.is_file():
        return {}
    try:
        data = _read_json(path)
        if not isinstance(data, dict):
            raise DamagedFileError(path, 'not a mapping of run names to errors')
    except DamagedFileError as error:
        warn(f'{error}; the errors of failed runs are unknown (they show as not finished); '
             'lowg-study run writes it again')
        return {}
    return {str(k): str(v) for k, v in data.items()}


def write_failures(out: Path, failures: dict) -> None:
    write_json(Path(out) / FAILURES, dict(sorted(failures.items())))


def saved_config(directory: Path) -> dict | None:
    """The run's config.yaml without threads (None when absent or unreadable)."""
    path = Path(directory) / 'config.yaml'
    if not path.is_file():
        return None
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError):
        return None
    data.pop('threads', None)
    return data


def final_result(directory: Path) -> dict | None:
    """The run's final.json; None when absent or damaged (see :func:`damage`)."""
    try:
        return read_final(directory)
    except (OSError, DamagedFileError):
        return None


def read_final(directory: Path) -> dict | None:
    """The run's final.json (None when absent); :class:`DamagedFileError` when it is not the
    record of a final test (not JSON, no list of returns, no median)."""
    path = Path(directory) / 'final.json'
    if not path.is_file():
        return None
    data = _read_json(path)
    if not isinstance(data, dict) or not isinstance(data.get('returns'), list) \
            or not isinstance(data.get('median'), (int, float)):
        raise DamagedFileError(path, 'not the record of a final test (returns, median)')
    try:
        np.asarray(data['returns'], dtype=np.float64)
    except (TypeError, ValueError):
        raise DamagedFileError(path, 'its returns are not numbers') from None
    return data


def provenance(directory: Path) -> dict | None:
    """The run's provenance.json (:mod:`lowg_evolution.provenance`), or None when it is
    absent (a run made before provenance existed) or not a provenance record."""
    path = Path(directory) / 'provenance.json'
    try:
        with open(path, encoding='utf-8') as stream:
            data = json.load(stream)
    except (OSError, ValueError):
        return None
    return data if sessions_of(data) is not None else None


def is_done(directory: Path, config: dict) -> bool:
    """Finished with exactly ``config``: final.json present and config.yaml matching, and
    none of its records damaged (a damaged run is repaired by running it again)."""
    return final_result(directory) is not None and saved_config(directory) == config \
        and not damage(directory)


def damage(directory: Path) -> list[str]:
    """What is damaged among the run's history.csv and final.json, one text per file
    ('history.csv: row 3: ...'); [] when both are intact or absent."""
    found = []
    for read in (history, read_final):
        try:
            read(directory)
        except DamagedFileError as error:
            found.append(f'{error.path.name} {error.reason}')
        except OSError as error:
            found.append(f'{read.__name__}: {error.strerror or error}')
    return found


def is_running(directory: Path) -> bool:
    """A worker holds the run directory's lock right now."""
    path = Path(directory) / LOCK_NAME
    if not path.is_file():
        return False
    with open(path, 'a') as stream:
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(stream, fcntl.LOCK_UN)
    return False


def history(directory: Path) -> list[dict]:
    """history.csv as a list of float rows ('' -> NaN); [] when absent;
    :class:`DamagedFileError` when a row is not a row of numbers under the header's columns."""
    path = Path(directory) / 'history.csv'
    if not path.is_file():
        return []
    rows = []
    try:
        with open(path, encoding='utf-8', newline='') as stream:
            reader = csv.DictReader(stream)
            for row in reader:
                if None in row or None in row.values() \
                        or not {'generation', 'best', 'wall_s', 'env_steps'} <= set(row):
                    raise DamagedFileError(path, f'row {len(rows) + 1} does not fit the header')
                try:
                    rows.append({k: float(v) if v != '' else float('nan')
                                 for k, v in row.items()})
                except ValueError as error:
                    raise DamagedFileError(path, f'row {len(rows) + 1}: {error}') from None
    except UnicodeDecodeError:
        raise DamagedFileError(path, 'not UTF-8 text') from None
    except csv.Error as error:
        raise DamagedFileError(path, f'not CSV: {error}') from None
    return rows


def history_or_empty(directory: Path) -> list[dict]:
    """:func:`history`, [] when damaged (for estimates; :func:`damage` says what is)."""
    try:
        return history(directory)
    except (DamagedFileError, OSError):
        return []


def population_fitness(directory: Path) -> dict | None:
    """population_fitness.npz: ``generation (G,)`` and ``fitness (G, P)``, or None."""
    path = Path(directory) / 'population_fitness.npz'
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {'generation': np.asarray(archive['generation']),
                    'fitness': np.asarray(archive['fitness'], dtype=np.float64)}
    except (OSError, KeyError, ValueError):
        return None
