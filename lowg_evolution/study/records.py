"""What a study reads back from its run directories (each an ordinary lowg-evolve run).

``DIR/study.json`` (the manifest ``lowg-study run`` writes: the study, the preset, every
run's name, labels and settings), ``DIR/runs/<name>/`` (config.yaml, history.csv,
final.json, population_fitness.npz, checkpoint.npz, provenance.json) and
``DIR/failures.json`` (the error of each run that failed last time).
"""
import csv
import fcntl
import json
from pathlib import Path

import numpy as np
import yaml

from lowg_evolution.provenance import sessions_of
from lowg_evolution.run_files import write_json
from lowg_evolution.study.worker import LOCK_NAME

MANIFEST = 'study.json'
FAILURES = 'failures.json'


def run_dir(out: Path, name: str) -> Path:
    return Path(out) / 'runs' / name


def read_manifest(out: Path) -> dict:
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f'{out} holds no study ({MANIFEST} missing); start one with '
                                'lowg-study run STUDY.yaml --preset P --out DIR')
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


def read_failures(out: Path) -> dict:
    path = Path(out) / FAILURES
    if not path.is_file():
        return {}
    with open(path, encoding='utf-8') as stream:
        return json.load(stream)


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
    path = Path(directory) / 'final.json'
    if not path.is_file():
        return None
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except (OSError, ValueError):
        return None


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
    """Finished with exactly ``config``: final.json present and config.yaml matching."""
    return final_result(directory) is not None and saved_config(directory) == config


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
    """history.csv as a list of float rows ('' -> NaN); [] when absent."""
    path = Path(directory) / 'history.csv'
    if not path.is_file():
        return []
    rows = []
    with open(path, encoding='utf-8', newline='') as stream:
        for row in csv.DictReader(stream):
            rows.append({k: float(v) if v not in ('', None) else float('nan')
                         for k, v in row.items()})
    return rows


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
