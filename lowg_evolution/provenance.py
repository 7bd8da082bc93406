"""What produced a run: the source tree, the packages that decide the bits, the machine.

:func:`collect` describes the process that calls it: the git commit of the source tree
the ``lowg_evolution`` package is imported from (its parent directory; ``'unknown'`` when
that is no git checkout or git is missing), whether that tree differs from the commit
(``dirty``: uncommitted changes to tracked files, or untracked files that git does not
ignore) with a sha256 ``dirty_digest`` of the differences (null when clean), the Python
and package versions (:data:`PACKAGES`, ``'not installed'`` when absent), the machine and
a UTC timestamp. It never raises for a missing or broken git.

A run directory's ``provenance.json`` (written by :class:`lowg_evolution.evolution.Evolution`)
is :func:`record`'s mapping: ``sessions`` (one :func:`collect` per start or resume of the
run, oldest first) and a summary of them: ``commit`` (the sessions' one commit, or the
commits joined by ``+`` when they differ), ``dirty`` (any session dirty; null when
no session knew), ``consistent``
(one commit, one environment, no dirty session, every session recorded) and ``problems``
(why not, one phrase each). ROS-free, and cheap: a few git calls with a timeout.
"""
from datetime import datetime, timezone
import hashlib
from importlib import metadata
import os
from pathlib import Path
import platform
import socket
import subprocess
import sys

PROVENANCE_VERSION = 1
# The distributions whose versions decide a run's bits (the project's own: setup.py's name).
PACKAGES = ('numpy', 'mujoco', 'numba', 'gymnasium', 'scipy', 'threadpoolctl', 'cma',
            'lowg_rover_sim')
GIT_TIMEOUT_S = 20.0
UNKNOWN = 'unknown'


def source_root() -> Path:
    """The directory holding the ``lowg_evolution`` package imported here (the repo root
    in a checkout)."""
    return Path(__file__).resolve().parents[1]


def _git(root: Path, *args: str) -> bytes | None:
    """The stdout of ``git args`` in ``root``, or None when git fails, is missing or hangs."""
    try:
        result = subprocess.run(['git', *args], cwd=root, capture_output=True,
                                timeout=GIT_TIMEOUT_S, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout if result.returncode == 0 else None


def git_state(root: Path | None = None) -> dict:
    """``commit``, ``dirty`` and ``dirty_digest`` of the git checkout ``root`` (default:
    :func:`source_root`); ``commit`` ``'unknown'`` and ``dirty`` None when it is none."""
    root = Path(root) if root is not None else source_root()
    unknown = {'commit': UNKNOWN, 'dirty': None, 'dirty_digest': None}
    head = _git(root, 'rev-parse', '--verify', 'HEAD')
    top = _git(root, 'rev-parse', '--show-toplevel')
    if not head or not top:
        return unknown
    top_dir = Path(os.fsdecode(top.strip()))
    diff = _git(top_dir, 'diff', 'HEAD', '--binary', '--no-ext-diff', '--no-color')
    untracked = _git(top_dir, 'ls-files', '--others', '--exclude-standard', '-z')
    if diff is None or untracked is None:
        return {**unknown, 'commit': head.decode().strip()}
    names = sorted(n for n in untracked.split(b'\0') if n)
    dirty = bool(diff) or bool(names)
    digest = None
    if dirty:
        sha = hashlib.sha256()
        sha.update(b'git diff HEAD\0' + diff)
        for name in names:
            sha.update(b'\0untracked\0' + name + b'\0')
            try:
                with open(top_dir / os.fsdecode(name), 'rb') as stream:
                    for block in iter(lambda: stream.read(1 << 20), b''):
                        sha.update(block)
            except OSError:  # vanished or unreadable meanwhile: its name is hashed
                sha.update(b'\0unreadable')
        digest = sha.hexdigest()
    return {'commit': head.decode().strip(), 'dirty': dirty, 'dirty_digest': digest}


def package_versions() -> dict:
    """``{distribution: version}`` for :data:`PACKAGES` (``'not installed'`` when absent)."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = 'not installed'
    return versions


def _processor() -> str:
    try:
        with open('/proc/cpuinfo', encoding='utf-8', errors='replace') as stream:
            for line in stream:
                if line.lower().startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or UNKNOWN


def machine() -> dict:
    return {'machine': platform.machine(), 'processor': _processor(),
            'cpus': os.cpu_count(), 'hostname': socket.gethostname(),
            'platform': platform.platform()}


def collect(root: Path | None = None) -> dict:
    """This process's provenance (a JSON-able dict; see the module docstring)."""
    return {'version': PROVENANCE_VERSION, **git_state(root),
            'source': str(Path(root) if root is not None else source_root()),
            'python': platform.python_version(),
            'python_implementation': platform.python_implementation(),
            'executable': sys.executable, 'packages': package_versions(),
            'machine': machine(),
            'time': datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')}


def environment(session: dict) -> dict:
    """What of a session decides the bits apart from the source: Python and packages."""
    return {'python': session.get('python'), 'packages': session.get('packages') or {}}


def record(sessions: list[dict], *, unrecorded: bool = False) -> dict:
    """provenance.json's mapping for ``sessions`` (oldest first); ``unrecorded``: the run
    had sessions before these that left no provenance (it predates provenance.json)."""
    commits = list(dict.fromkeys(str(s.get('commit', UNKNOWN)) for s in sessions))
    environments = []
    for session in sessions:
        if environment(session) not in environments:
            environments.append(environment(session))
    flags = [s.get('dirty') for s in sessions]
    dirty = True if True in flags else (None if None in flags else False)
    problems = []
    if len(commits) > 1:
        problems.append(f'sessions at {len(commits)} commits')
    if UNKNOWN in commits:
        problems.append('a session not from a git checkout')
    if dirty is True:
        problems.append('a session from a tree with uncommitted changes')
    if len(environments) > 1:
        problems.append(f'sessions in {len(environments)} environments (Python, packages)')
    if unrecorded:
        problems.append('sessions before provenance.json existed are unrecorded')
    return {'version': PROVENANCE_VERSION, 'commit': '+'.join(commits), 'dirty': dirty,
            'consistent': not problems, 'problems': problems, 'sessions': list(sessions)}


def sessions_of(data) -> list[dict] | None:
    """The sessions of a provenance.json mapping, or None when it is not one."""
    if not isinstance(data, dict) or not isinstance(data.get('sessions'), list):
        return None
    sessions = data['sessions']
    return sessions if sessions and all(isinstance(s, dict) for s in sessions) else None
