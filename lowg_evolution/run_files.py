"""The files of a run directory, each written atomically (write, fsync, rename).

``history.csv`` (one row per generation), ``best.npz`` (the genome file),
``checkpoint.npz`` (optimizer and run state, no pickles), ``config.yaml`` (the effective
configuration), ``fitness.png`` and ``final.json``.
"""
import csv
import io
import json
import os
from pathlib import Path
import tempfile

import numpy as np
import yaml

HISTORY_COLUMNS = ('generation', 'best', 'mean', 'median', 'std', 'evaluations', 'env_steps',
                   'wall_s', 'retest_best')


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a crash leaves either the old or the new file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    try:
        with os.fdopen(fd, 'wb') as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; results are for sharing
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode('utf-8'))


def save_npz_atomic(path: Path, **arrays) -> None:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def write_history(path: Path, rows: list[dict]) -> None:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=HISTORY_COLUMNS, lineterminator='\n')
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, '') for k in HISTORY_COLUMNS})
    atomic_write_text(path, out.getvalue())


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
