"""Genome files: one evolved individual in an ``.npz`` archive (format version 1).

Keys (all plain numpy arrays, readable with ``np.load(path, allow_pickle=False)``):

* ``genome``: ``(G,)`` float64, finite, ``G`` = the architecture's genome size;
* ``description``: 0-d unicode array, the JSON of ``policy.description()``;
* ``task``: 0-d unicode array, the task name (e.g. ``'moon'``);
* ``fitness``: 0-d float64, the fitness the genome reached (finite);
* ``format_version``: 0-d int64, 1;
* ``extra.<name>``: optional extra arrays (numeric/bool/unicode, no objects).

:func:`save_genome` writes atomically (:mod:`lowg_rover_sim.base.atomic_write`: a temporary file
in the same directory, fsync, ``os.replace``, the directory flushed), so a reader never
sees a half-written file. :func:`load_genome` validates every field and raises
:class:`GenomeFileError` with a one-line message on any problem.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
from pathlib import Path
from typing import Any, Mapping
import zipfile

import numpy as np

from lowg_rover_sim.base.atomic_write import atomic_open
from lowg_rover_sim.base.cli import UserError

FORMAT_VERSION = 1
REQUIRED_KEYS = ('genome', 'description', 'task', 'fitness', 'format_version')
EXTRA_PREFIX = 'extra.'


class GenomeFileError(UserError):
    """A genome file that cannot be used; the message is one line: what and what is expected."""


@dataclass
class GenomeRecord:
    """Content of a genome file (see the module docstring for the fields)."""

    genome: np.ndarray
    description: dict
    task: str
    fitness: float
    format_version: int = FORMAT_VERSION
    extra: dict = field(default_factory=dict)

    def policy(self):
        """The policy the genome belongs to (``policy_from_description``)."""
        from .policy import policy_from_description

        return policy_from_description(self.description)


def _policy_for(description: Mapping, where: str):
    from .policy import policy_from_description

    try:
        return policy_from_description(description)
    except ValueError as error:
        raise GenomeFileError(f'{where}: invalid architecture description ({error})') from None


def _check_genome(genome: np.ndarray, genome_size: int, where: str) -> np.ndarray:
    if genome.dtype != np.float64 or genome.ndim != 1:
        raise GenomeFileError(
            f'{where}: genome has dtype {genome.dtype} and shape {genome.shape}, expected a '
            f'1-D float64 array of {genome_size} genes')
    if genome.shape[0] != genome_size:
        raise GenomeFileError(
            f'{where}: genome has {genome.shape[0]} genes, expected {genome_size} for its '
            'architecture')
    if not np.isfinite(genome).all():
        raise GenomeFileError(f'{where}: genome holds non-finite values (NaN/inf), expected '
                              'finite numbers')
    return genome


def save_genome(path, genome, description, task: str, fitness: float,
                extra: Mapping[str, Any] | None = None) -> Path:
    """Write a genome file atomically; returns its path.

    Args:
        path: destination (``.npz`` recommended; the name is used as given).
        genome: ``(G,)`` finite genes matching ``description``.
        description: ``policy.description()``.
        task: task name.
        fitness: finite fitness reached.
        extra: optional name -> array-like (no object arrays), stored as ``extra.<name>``.

    Raises GenomeFileError (nothing is written) if an argument is invalid.

    """
    path = Path(path)
    where = f'save_genome {path}'
    policy = _policy_for(description, where)
    genome = _check_genome(np.array(genome, dtype=np.float64), policy.genome_size, where)
    if not isinstance(task, str) or not task:
        raise GenomeFileError(f'{where}: task must be a non-empty str, got {task!r}')
    fitness = float(fitness)
    if not math.isfinite(fitness):
        raise GenomeFileError(f'{where}: fitness must be finite, got {fitness!r}')
    arrays = {
        'genome': genome,
        'description': np.array(json.dumps(policy.description(), sort_keys=True)),
        'task': np.array(task),
        'fitness': np.array(fitness, dtype=np.float64),
        'format_version': np.array(FORMAT_VERSION, dtype=np.int64),
    }
    for name, value in (extra or {}).items():
        value = np.asarray(value)
        if value.dtype.hasobject:
            raise GenomeFileError(f'{where}: extra {name!r} is an object array, expected '
                                  'numbers, bools or strings')
        arrays[EXTRA_PREFIX + str(name)] = value
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, sync_dir=True) as handle:
        np.savez(handle, **arrays)
    return path


def _scalar_str(archive, key: str, where: str) -> str:
    value = archive[key]
    if value.dtype.kind != 'U' or value.shape != ():
        raise GenomeFileError(f'{where}: {key!r} has dtype {value.dtype} and shape '
                              f'{value.shape}, expected a 0-d unicode string')
    return str(value)


def load_genome(path) -> GenomeRecord:
    """Read and validate a genome file written by :func:`save_genome`.

    Raises GenomeFileError (one line) for: a missing path, a file that is not an npz (zip)
    archive, a truncated/corrupt archive, object arrays, missing keys, an unknown
    format_version, a bad description JSON, a genome of the wrong size for its
    architecture, non-finite genome or fitness values.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise GenomeFileError(f'{where}: no such genome file, expected an .npz written by '
                              'save_genome')
    with open(path, 'rb') as handle:
        magic = handle.read(4)
    if not zipfile.is_zipfile(path):
        if magic == b'PK\x03\x04':
            raise GenomeFileError(f'{where}: truncated or corrupt npz archive, expected a '
                                  'complete file written by save_genome')
        raise GenomeFileError(f'{where}: not an npz (zip) archive, expected a genome file '
                              'written by save_genome')
    try:
        with np.load(path, allow_pickle=False) as archive:
            missing = [k for k in REQUIRED_KEYS if k not in archive.files]
            if missing:
                raise GenomeFileError(
                    f'{where}: missing keys {missing}, expected {list(REQUIRED_KEYS)}')
            version = archive['format_version']
            if version.dtype.kind not in 'iu' or version.shape != ():
                raise GenomeFileError(f'{where}: format_version is not a 0-d integer, '
                                      f'expected {FORMAT_VERSION}')
            if int(version) != FORMAT_VERSION:
                raise GenomeFileError(f'{where}: unknown format_version {int(version)}, '
                                      f'expected {FORMAT_VERSION}')
            text = _scalar_str(archive, 'description', where)
            task = _scalar_str(archive, 'task', where)
            fitness = archive['fitness']
            genome = archive['genome']
            extra = {k[len(EXTRA_PREFIX):]: archive[k] for k in archive.files
                     if k.startswith(EXTRA_PREFIX)}
    except GenomeFileError:
        raise
    except ValueError as error:  # np.load refuses object (pickled) arrays
        if 'allow_pickle' in str(error) or 'Object arrays' in str(error):
            raise GenomeFileError(f'{where}: holds object (pickled) arrays, expected plain '
                                  'numeric/unicode arrays') from None
        raise GenomeFileError(f'{where}: unreadable npz member ({error})') from None
    except (zipfile.BadZipFile, EOFError, OSError) as error:
        message = str(error).replace('\n', ' ')
        raise GenomeFileError(f'{where}: truncated or corrupt npz archive ({message}), '
                              'expected a complete file written by save_genome') from None
    try:
        description = json.loads(text)
    except json.JSONDecodeError as error:
        raise GenomeFileError(f'{where}: description is not valid JSON ({error.msg}), '
                              'expected policy.description() as JSON') from None
    if not task:
        raise GenomeFileError(f'{where}: task is empty, expected a task name')
    if fitness.dtype.kind != 'f' or fitness.shape != ():
        raise GenomeFileError(f'{where}: fitness has dtype {fitness.dtype} and shape '
                              f'{fitness.shape}, expected a 0-d float')
    if not math.isfinite(float(fitness)):
        raise GenomeFileError(f'{where}: fitness is non-finite ({float(fitness)}), expected '
                              'a finite number')
    policy = _policy_for(description, where)
    genome = _check_genome(genome, policy.genome_size, where)
    return GenomeRecord(genome=genome, description=description, task=task,
                        fitness=float(fitness), format_version=FORMAT_VERSION, extra=extra)
