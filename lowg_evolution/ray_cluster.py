"""A connection to Ray, on loopback when the cluster is this machine (issue 14).

:class:`RaySession` starts a private local instance (``'local'``), joins the cluster that
``ray start`` left on this host or ``RAY_ADDRESS`` (``'auto'``), or a head's ``HOST:PORT``,
and checks that every node runs this driver's project
(:mod:`lowg_evolution.ray_fingerprint`). :func:`preflight` refuses, before any work, an
address that cannot be joined. Every refusal is a :class:`RayClusterError`, one line.

Ray is imported only when a session is made, never by ``import lowg_evolution``. A local
instance listens on loopback only: Ray rewrites a loopback node address to the machine's
external one (ray-project/ray#26293, ``services.resolve_ip_for_localhost``) unless
``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, which makes ``get_node_ip_address`` answer
127.0.0.1; with it every Ray process binds 127.0.0.1 (tested by listing their sockets).
No dashboard, no usage statistics. ``'auto'`` is resolved here as Ray resolves it
(``RAY_ADDRESS``, else the file the last ``ray start`` wrote): Ray reads that setting at
import, so a cluster on loopback must be known before Ray is imported, or its driver
dials the machine's external address and waits for ever.
"""
import ipaddress
import os
from pathlib import Path
import socket

from lowg_evolution.ray_fingerprint import fingerprint_mismatch, make_probe, project_fingerprint
from lowg_rover_sim.base.cli import UserError

#: Environment a Ray driver here always runs with; LOOPBACK_ENV too for a loopback cluster.
QUIET_ENV = {'RAY_USAGE_STATS_ENABLED': '0'}
LOOPBACK_ENV = {'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER': '0'}
CONNECT_TIMEOUT_S = 10.0
START_TIMEOUT_S = 180.0


class RayClusterError(UserError):
    """The cluster cannot be used as asked; the message is one line."""


def set_loopback_environment() -> None:
    """Make every Ray process started from here bind 127.0.0.1 (see the module doc)."""
    os.environ.update(QUIET_ENV)
    os.environ.update(LOOPBACK_ENV)


def parse_address(address: str) -> tuple[str, int] | str:
    """``'local'``, ``'auto'`` or ``(host, port)`` from ``HOST:PORT``; ValueError else."""
    if address in ('local', 'auto'):
        return address
    host, sep, port = str(address).rpartition(':')
    host = host.strip('[]')
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise RayClusterError(f'--ray: expected local, auto or HOST:PORT (e.g. '
                              f'10.0.0.5:6379), got {address!r}')
    return host, int(port)


def ray_temp_dir() -> Path:
    """Ray's default temporary directory on Linux (``ray._common.utils``'s rule)."""
    return Path(os.environ.get('RAY_TMPDIR') or os.environ.get('TMPDIR') or '/tmp') / 'ray'


def auto_address() -> tuple[str, str] | None:
    """Where ``--ray auto`` goes, and where that was found: ``RAY_ADDRESS``, else the
    address the last ``ray start`` on this host wrote (``<ray temp dir>/ray_current_cluster``);
    None when there is neither."""
    given = os.environ.get('RAY_ADDRESS', '').strip()
    if given and given != 'auto':
        return given, 'RAY_ADDRESS'
    path = ray_temp_dir() / 'ray_current_cluster'
    try:
        found = path.read_text(encoding='utf-8').strip()
    except (OSError, UnicodeDecodeError):
        return None
    return (found, str(path)) if found else None


def resolve_address(address: str) -> tuple:
    """``(target, address, found_in)``: ``target`` is ``'local'``, ``(host, port)`` or
    None (a Ray Client ``ray://`` address, passed on as it is); ``'auto'`` is replaced by
    what :func:`auto_address` finds, ``found_in`` naming where (else None). RayClusterError
    (one line) for a malformed address or an ``auto`` that finds none."""
    target = parse_address(address)
    if target != 'auto':
        return target, address, None
    found = auto_address()
    if found is None:
        raise RayClusterError('--ray auto: no Ray cluster on this host (no RAY_ADDRESS, '
                              f'no {ray_temp_dir() / "ray_current_cluster"}): start '
                              'one with `ray start --head`, or use --ray local')
    address, found_in = found
    if address.startswith('ray://'):
        return None, address, found_in
    try:
        return parse_address(address), address, found_in
    except RayClusterError:
        raise RayClusterError(f'--ray auto: {found_in} holds {address!r}, '
                              'expected HOST:PORT') from None


def check_reachable(target: tuple[str, int], found_in: str | None = None) -> None:
    """RayClusterError (one line) unless a TCP connection to the head opens within
    ``CONNECT_TIMEOUT_S``: an unreachable cluster is an error, not a hang."""
    host, port = target
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:
        where = f', found in {found_in}' if found_in else ''
        raise RayClusterError(f'cannot reach the Ray cluster at {host}:{port} '
                              f'({error}{where}); start its head with `ray start '
                              '--head` or check the address') from None


def preflight(address: str) -> None:
    """Refuse, before any work is written, what cannot be joined: a malformed address, an
    ``auto`` that finds no cluster, an unreachable head (RayClusterError, one line)."""
    target, _, found_in = resolve_address(address)
    if isinstance(target, tuple):
        check_reachable(target, found_in)


def is_loopback(host: str) -> bool:
    if host == 'localhost':
        return True
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return False
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


def _keep_loopback_after_import() -> None:
    """Ray reads ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER`` once, at import: if this process
    imported Ray before :func:`set_loopback_environment` (a notebook, a script of the
    user's), the setting is applied where Ray keeps it, or the instance would bind every
    interface (tested)."""
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False


class RaySession:
    """A connection to Ray: a private loopback instance (``'local'``), the cluster that
    ``ray start`` left on this host or ``RAY_ADDRESS`` (``'auto'``), or a head's
    ``HOST:PORT``. ``cpus``: the CPUs of a local instance (default: all cores).
    ``close()`` shuts down what it started and disconnects from what it joined."""

    def __init__(self, address: str = 'local', *, cpus: int | None = None):
        target, address, found_in = resolve_address(address)
        self.address = address
        os.environ.update(QUIET_ENV)
        loopback = target == 'local' or (isinstance(target, tuple) and is_loopback(target[0]))
        if loopback:
            set_loopback_environment()
        try:
            import ray
        except ImportError:
            raise RayClusterError("--ray needs Ray: pip install -e '.[ray]'") from None
        self.ray = ray
        if loopback:
            _keep_loopback_after_import()
        if isinstance(target, tuple):
            check_reachable(target, found_in)
        if ray.is_initialized():
            raise RayClusterError('Ray is already initialised in this process')
        kwargs = dict(log_to_driver=False, configure_logging=True, logging_level='warning')
        try:
            if target == 'local':
                ray.init(address='local', num_cpus=cpus or os.cpu_count(),
                         include_dashboard=False, _node_ip_address='127.0.0.1',
                         object_store_memory=200 * 1024 * 1024, **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except ConnectionError as error:
            raise RayClusterError(f'cannot join the Ray cluster {address!r}: '
                                  f'{str(error).splitlines()[0]}') from None
        except (RuntimeError, ray.exceptions.RayError) as error:
            raise RayClusterError(f'Ray could not start or join {address!r}: '
                                  f'{str(error).splitlines()[0]}') from None

    def check_nodes(self, timeout_s: float = START_TIMEOUT_S) -> list[dict]:
        """Probe every alive node: the project imports there and has this driver's
        fingerprint (RayClusterError otherwise). Returns the alive nodes."""
        ray = self.ray
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        nodes = [n for n in ray.nodes() if n.get('Alive')]
        probe = ray.remote(num_cpus=0, max_retries=0)(make_probe())
        refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
            n['NodeID'], soft=False)).remote() for n in nodes]
        try:
            answers = ray.get(refs, timeout=timeout_s)
        except ray.exceptions.GetTimeoutError:
            raise RayClusterError(f'the Ray workers did not answer within {timeout_s:.0f} s '
                                  '(are the nodes overloaded or unreachable?)') from None
        except ray.exceptions.RayError as error:
            raise RayClusterError('a Ray worker could not run the project check: '
                                  f'{str(error).splitlines()[0]}') from None
        here = project_fingerprint()
        for node, (host, fingerprint) in zip(nodes, answers):
            problem = fingerprint_mismatch(here, fingerprint,
                                           f'{host} ({node["NodeManagerAddress"]})')
            if problem:
                raise RayClusterError(problem)
        return nodes

    def cpus(self) -> int:
        return int(self.ray.cluster_resources().get('CPU', 0))

    def close(self) -> None:
        if self.ray.is_initialized():
            self.ray.shutdown()
