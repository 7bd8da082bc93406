"""The files of a run directory, each written atomically (write, fsync, rename).

``history.csv`` (one row per generation), ``best.npz`` (the genome file),
``checkpoint.npz`` (optimizer and run state, no pickles), ``population_fitness.npz``
(every individual's fitness per generation: ``generation`` (G,) int64, ``fitness`` (G, P)
float64; see ``lowg_evolution.evolution``), ``config.yaml`` (the effective
configuration), ``fitness.png`` and ``final.json``.

A write that fails (a full disk, say) raises an OSError whose message names the file
and leaves the previous version of the file as it was.
"""
import csv
import io
import json
from pathlib import Path

import numpy as np
import yaml

from lowg_rover_sim.base.atomic_write import atomic_open

HISTORY_COLUMNS = ('generation', 'best', 'mean', 'median', 'std', 'evaluations', 'env_steps',
                   'wall_s', 'retest_best')


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a crash leaves either the old or the new file
    (:func:`lowg_rover_sim.base.atomic_write.atomic_open`: write, fsync, rename)."""
    path = Path(path)
    try:
        with atomic_open(path) as stream:
            stream.write(data)
    except OSError as error:
        raise OSError(error.errno, f'cannot write {path}: {error.strerror or error}') from None


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode('utf-8'))


def save_npz_atomic(path: Path, **arrays) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def history_text(rows: list[dict]) -> str:
    """The text of ``history.csv`` for ``rows``."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=HISTORY_COLUMNS, lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, '') for k in HISTORY_COLUMNS})
    return out.getvalue()


def write_history(path: Path, rows: list[dict]) -> None:
    atomic_write_text(path, history_text(rows))


def write_population_fitness(path: Path, fitness: np.ndarray) -> None:
    """``population_fitness.npz``: ``generation`` (G,) int64 and ``fitness`` (G, P)."""
    fitness = np.asarray(fitness, dtype=np.float64)
    save_npz_atomic(path, generation=np.arange(fitness.shape[0], dtype=np.int64),
                    fitness=fitness)


def npz_holds(path: Path, arrays: dict) -> bool:
    """Whether ``path`` is a readable npz holding exactly ``arrays`` (bits, dtypes, NaN)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            if sorted(archive.files) != sorted(arrays):
                return False
            return all(archive[k].dtype == np.asarray(v).dtype
                       and archive[k].shape == np.asarray(v).shape
                       and archive[k].tobytes() == np.asarray(v).tobytes()
                       for k, v in arrays.items())
    except Exception:  # noqa: BLE001 - missing, truncated or foreign: not intact
        return False


def write_config(path: Path, config: dict) -> None:
    atomic_write_text(path, yaml.safe_dump(config, sort_keys=False))


def write_json(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(data, indent=2) + '\n')


def history_to_arrays(rows: list[dict]) -> dict:
    """History rows as float arrays for the checkpoint (NaN where empty)."""
    return {f'history/{k}': np.array([float(r[k]) if r.get(k, '') != '' else np.nan
                                      for r in rows], dtype=np.float64)
            for k in HISTORY_COLUMNS}


def history_from_arrays(archive) -> list[dict]:
    columns = {k: archive[f'history/{k}'] for k in HISTORY_COLUMNS}
    rows = []
    for i in range(columns['generation'].size):
        row = {}
        for k in HISTORY_COLUMNS:
            value = float(columns[k][i])
            if np.isnan(value) and k == 'retest_best':
                row[k] = ''
            elif k in ('generation', 'evaluations', 'env_steps'):
                row[k] = int(value)
            else:
                row[k] = value
        rows.append(row)
    return rows
