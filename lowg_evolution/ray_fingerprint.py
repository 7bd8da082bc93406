"""What must be the same on the Ray driver and on every worker for the same bits (issue 14).

:func:`project_fingerprint` names Python, Ray, NumPy, MuJoCo, Numba, the project's version
and a digest of its source files; :func:`make_probe` is the task that reports a node's
fingerprint (or why the project does not import there), :func:`fingerprint_mismatch` the
one line that names what differs. :class:`lowg_evolution.ray_cluster.RaySession` probes
every node with them before a worker starts.
"""
import hashlib
from importlib import metadata
from pathlib import Path
import sys

PROJECT_PACKAGES = ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution')


def project_fingerprint() -> dict:
    """What must match between the driver and every worker for the same bits: Python,
    Ray, NumPy, MuJoCo, Numba, the project's version and a digest of its source files."""
    import importlib

    info = {'python': '.'.join(map(str, sys.version_info[:3]))}
    for dist in ('ray', 'numpy', 'mujoco', 'numba', 'lowg_rover_sim'):
        try:
            info[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            info[dist] = None
    digest = hashlib.sha256()
    for name in PROJECT_PACKAGES:
        root = Path(importlib.import_module(name).__file__).parent
        for path in sorted(root.rglob('*.py')):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    info['source'] = digest.hexdigest()[:16]
    return info


def fingerprint_mismatch(driver: dict, worker: dict, where: str) -> str | None:
    """One line naming what differs between the driver's and a worker's fingerprint."""
    if 'error' in worker:
        return (f'the Ray worker on {where} cannot import the project ({worker["error"]}); '
                'install it on every node (pip install lowg_rover_sim[ray], same version '
                'as here)')
    diff = [f'{k} {worker.get(k)} there, {v} here' for k, v in driver.items()
            if worker.get(k) != v]
    if not diff:
        return None
    return (f'the Ray worker on {where} runs other versions than this driver ('
            + '; '.join(diff) + '): install the same on every node')


# The probe runs on each node before any worker starts. It is made from source at run time
# so that Ray ships it by value: it reports an import failure instead of dying with it.
_PROBE_SOURCE = """
def probe():
    import socket
    try:
        from lowg_evolution.ray_fingerprint import project_fingerprint
        return socket.gethostname(), project_fingerprint()
    except Exception as error:
        return socket.gethostname(), {'error': f'{type(error).__name__}: {error}'}
"""


def make_probe():
    """The probe (no arguments): ``(hostname, project_fingerprint())``, or the import
    error in place of the fingerprint."""
    namespace = {'__name__': '_lowg_ray_probe'}
    exec(compile(_PROBE_SOURCE, '<lowg ray probe>', 'exec'), namespace)  # noqa: S102
    return namespace['probe']
