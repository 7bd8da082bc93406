"""Evaluate generations on a Ray cluster, with the local evaluator's bits (issue 14).

:class:`RayEvaluator` has :class:`~lowg_evolution.evaluation.BatchEvaluator`'s interface
(``evaluate(genomes (P, G), seeds (E,)) -> EpisodeResults``, ``close()``). It splits the
P x E episode rows into contiguous blocks ("slices": ranges of individuals, or of one
individual's episodes when P is small), several per worker, and hands each to the next
free worker: an actor that keeps a warm ``BatchEvaluator`` (envs built, kernels compiled)
between generations, on the threads it was given. Results are put back by slice index,
never by completion order. Rows are independent (each episode is drawn from its own seed),
so the outcome equals one local batch bit for bit whatever the number of nodes, slices or
retries (tested). A slice whose worker dies (process killed, node removed) is handed to
another worker and a replacement worker is asked for.

Ray is imported only here and only when an evaluator or session is made, never by
``import lowg_evolution``. A local instance (``address='local'``) listens on loopback only:
Ray rewrites a loopback node address to the machine's external one
(ray-project/ray#26293, ``services.resolve_ip_for_localhost``) unless
``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, which makes ``get_node_ip_address`` answer
127.0.0.1; with it every Ray process binds 127.0.0.1 (tested by listing their sockets).
No dashboard, no usage statistics. ``'auto'`` is resolved here as Ray resolves it
(``RAY_ADDRESS``, else the file the last ``ray start`` wrote): Ray reads that setting at
import, so a cluster on loopback must be known before Ray is imported, or its driver
dials the machine's external address and waits for ever.
"""
from collections import deque
import hashlib
from importlib import metadata
import ipaddress
import os
from pathlib import Path
import socket
import sys
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, EpisodeResults
from lowg_rover_sim.cli import UserError

#: Environment a Ray driver here always runs with; LOOPBACK_ENV too for a loopback cluster.
QUIET_ENV = {'RAY_USAGE_STATS_ENABLED': '0'}
LOOPBACK_ENV = {'RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER': '0'}
PROJECT_PACKAGES = ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution')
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
        from lowg_evolution.ray_evaluation import project_fingerprint
        return socket.gethostname(), project_fingerprint()
    except Exception as error:
        return socket.gethostname(), {'error': f'{type(error).__name__}: {error}'}
"""


def _make_probe():
    namespace = {'__name__': '_lowg_ray_probe'}
    exec(compile(_PROBE_SOURCE, '<lowg ray probe>', 'exec'), namespace)  # noqa: S102
    return namespace['probe']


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
        probe = ray.remote(num_cpus=0, max_retries=0)(_make_probe())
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


class SliceWorker:
    """The remote side: one warm BatchEvaluator, built once, evaluating slices."""

    def __init__(self, task: str, description: dict, threads: int, reset_noise_scale,
                 steps, pipelined: bool):
        from lowg_snn_controller import policy_from_description

        self.evaluator = BatchEvaluator(task, policy_from_description(description),
                                        threads=threads, reset_noise_scale=reset_noise_scale,
                                        steps=steps, pipelined=pipelined)

    def ready(self) -> tuple[int, str]:
        import ray

        return os.getpid(), ray.get_runtime_context().get_node_id()

    def evaluate(self, genomes: np.ndarray, seeds: np.ndarray):
        result = self.evaluator.evaluate(genomes, seeds)
        return result.returns, result.lengths, result.failures


def plan_slices(individuals: int, episodes: int, count: int) -> list[tuple[slice, slice]]:
    """About ``count`` contiguous blocks of the (individuals, episodes) rows, in row order:
    ranges of whole individuals, or, with fewer individuals than ``count``, ranges of
    each individual's episodes."""
    count = max(1, int(count))
    if individuals >= count:
        edges = np.linspace(0, individuals, count + 1).round().astype(int)
        return [(slice(a, b), slice(0, episodes)) for a, b in zip(edges, edges[1:])]
    per = min(episodes, -(-count // individuals))
    edges = np.linspace(0, episodes, per + 1).round().astype(int)
    return [(slice(p, p + 1), slice(a, b)) for p in range(individuals)
            for a, b in zip(edges, edges[1:])]


class RayEvaluator:
    """BatchEvaluator's interface, evaluated by ``workers`` Ray actors.

    ``session``: a :class:`RaySession` (closed with the evaluator when ``own_session``).
    ``threads_per_worker``: physics threads of each worker, and the CPUs it reserves.
    ``workers``: default, as many as the cluster's CPUs allow. ``slices_per_worker``:
    blocks per worker and evaluation (more balance faster and slower nodes, and lose less
    to a fault; fewer make bigger batches). ``max_slice_retries``: how often one slice may
    lose its worker before the evaluation fails. ``on_submit(evaluator, slice_index,
    worker_pid, worker_node_id)``: called after each slice is handed out (fault tests).
    Counters: ``evaluations`` (calls of evaluate), ``retried_slices``, ``bytes_shipped``
    (genomes, seeds and results).
    """

    def __init__(self, task: str, policy, session: RaySession, *, own_session: bool = False,
                 threads_per_worker: int = 1, workers: int | None = None,
                 slices_per_worker: int = 2, reset_noise_scale: float | None = None,
                 steps: int | None = None, pipelined: bool = True, max_slice_retries: int = 3,
                 slice_timeout_s: float = 3600.0, on_submit=None, progress=None):
        ray = session.ray
        self.ray, self.session, self.own_session = ray, session, own_session
        self.task_name, self.policy = task, policy
        self.threads_per_worker = int(threads_per_worker)
        self.slices_per_worker = int(slices_per_worker)
        self.max_slice_retries = int(max_slice_retries)
        self.slice_timeout_s = float(slice_timeout_s)
        self.on_submit = on_submit
        self.progress = progress
        self.evaluations = self.retried_slices = self.bytes_shipped = 0
        self._workers = {}    # actor -> (pid, node id), those ready
        self._starting = {}   # ready ref -> actor, asked for and not yet ready
        self._closed = False
        try:
            nodes = session.check_nodes()
            cpus = session.cpus()
            target = workers or max(1, cpus // self.threads_per_worker)
            if cpus < self.threads_per_worker:
                raise RayClusterError(f'the Ray cluster has {cpus} CPUs, a worker needs '
                                      f'{self.threads_per_worker}')
            self._actor_class = ray.remote(
                num_cpus=self.threads_per_worker, max_restarts=0, max_task_retries=0,
            )(SliceWorker)
            self._args = (task, policy.description(), self.threads_per_worker,
                          reset_noise_scale, steps, pipelined)
            for _ in range(target):
                self._start_worker()
            self._await_workers(target)
            self._note(f'ray: {len(self._workers)} workers x {self.threads_per_worker} '
                       f'thread(s) on {len(nodes)} node(s)')
        except BaseException:
            self.close()
            raise

    # -- workers -----------------------------------------------------------------------
    def _start_worker(self) -> None:
        actor = self._actor_class.remote(*self._args)
        self._starting[actor.ready.remote()] = actor

    def _await_workers(self, count: int) -> None:
        """Wait until ``count`` workers are ready (RayClusterError after START_TIMEOUT_S)."""
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(self._workers) < count and self._starting:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            ready, _ = self.ray.wait(list(self._starting), num_returns=1, timeout=left)
            for ref in ready:
                self._worker_started(ref)
        if not self._workers:
            raise RayClusterError(f'no Ray worker started within {START_TIMEOUT_S:.0f} s '
                                  f'(each needs {self.threads_per_worker} free CPU(s))')

    def _worker_started(self, ref):
        """Take in a worker whose ready call returned: the actor, or None if it died."""
        actor = self._starting.pop(ref)
        try:
            self._workers[actor] = self.ray.get(ref)
            return actor
        except self.ray.exceptions.RayError as error:
            cause = getattr(error, 'cause', None) or error
            if isinstance(error, self.ray.exceptions.RayTaskError) or \
                    'ModuleNotFoundError' in str(error):
                raise RayClusterError('a Ray worker could not build the evaluator: '
                                      f'{str(cause).splitlines()[0]}') from None
            self._note(f'ray: a worker failed to start ({type(error).__name__})')
            return None

    def _drop_worker(self, actor) -> None:
        self._workers.pop(actor, None)
        try:
            self.ray.kill(actor, no_restart=True)
        except Exception:  # noqa: BLE001 - already dead is fine
            pass

    @property
    def worker_pids(self) -> list[int]:
        return [pid for pid, _ in self._workers.values()]

    @property
    def worker_nodes(self) -> list[str]:
        return [node for _, node in self._workers.values()]

    def _note(self, text: str) -> None:
        if self.progress is not None:
            self.progress(text)

    # -- evaluation --------------------------------------------------------------------
    def evaluate(self, genomes: np.ndarray, seeds) -> EpisodeResults:
        """Every genome of ``genomes (P, G)`` on the episodes ``seeds (E,)``: the same
        EpisodeResults, bit for bit, as ``BatchEvaluator.evaluate``."""
        ray = self.ray
        self.evaluations += 1
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        seeds = np.asarray(seeds, dtype=np.int64).ravel()
        P, E = genomes.shape[0], seeds.size
        plan = plan_slices(P, E, max(1, len(self._workers)) * self.slices_per_worker)
        returns = np.zeros((P, E))
        lengths = np.zeros((P, E), dtype=np.int64)
        failures = np.zeros((P, E), dtype=bool)
        queue = deque(range(len(plan)))
        losses = [0] * len(plan)
        idle = deque(self._workers)
        in_flight = {}  # result ref -> (slice index, actor)
        lost_workers = 0
        while queue or in_flight:
            while queue and idle:
                index, actor = queue.popleft(), idle.popleft()
                rows, cols = plan[index]
                block_genomes, block_seeds = genomes[rows], seeds[cols]
                self.bytes_shipped += block_genomes.nbytes + block_seeds.nbytes
                in_flight[actor.evaluate.remote(block_genomes, block_seeds)] = index, actor
                if self.on_submit is not None:
                    self.on_submit(self, index, *self._workers[actor])
            if not in_flight and not self._starting:
                raise RayClusterError('no Ray worker is left and none can be started '
                                      f'({lost_workers} lost in this evaluation)')
            # with no slice running, only replacement workers can come: wait as for a start
            timeout = self.slice_timeout_s if in_flight else START_TIMEOUT_S
            ready, _ = ray.wait(list(in_flight) + list(self._starting), num_returns=1,
                                timeout=timeout)
            if not ready:
                raise RayClusterError(
                    f'no slice finished within {timeout:.0f} s (is the cluster still up?)'
                    if in_flight else f'no Ray worker is left ({lost_workers} lost in this '
                    f'evaluation) and no replacement started within {timeout:.0f} s')
            for ref in ready:
                if ref in self._starting:
                    actor = self._worker_started(ref)
                    if actor is not None:
                        idle.append(actor)
                    continue
                index, actor = in_flight.pop(ref)
                try:
                    block = ray.get(ref)
                except ray.exceptions.RayTaskError as error:  # the evaluator's own error
                    raise (error.cause or error.as_instanceof_cause()) from None
                except ray.exceptions.RayError as error:
                    losses[index] += 1
                    self.retried_slices += 1
                    lost_workers += 1
                    self._drop_worker(actor)
                    self._start_worker()  # a replacement, wherever the cluster has room
                    self._note(f'ray: slice {index} lost its worker ({type(error).__name__});'
                               f' retrying ({len(self._workers)} workers left)')
                    if losses[index] > self.max_slice_retries:
                        raise RayClusterError(f'slice {index} lost its worker '
                                              f'{losses[index]} times; giving up') from None
                    queue.appendleft(index)
                    continue
                rows, cols = plan[index]
                returns[rows, cols], lengths[rows, cols], failures[rows, cols] = block
                self.bytes_shipped += sum(part.nbytes for part in block)
                idle.append(actor)
        return EpisodeResults(returns, lengths, failures)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for actor in list(self._workers) + list(self._starting.values()):
            try:
                self.ray.kill(actor, no_restart=True)
            except Exception:  # noqa: BLE001 - a dead actor or a gone cluster is fine
                pass
        self._workers.clear()
        self._starting.clear()
        if self.own_session:
            self.session.close()


def ray_evaluator_factory(address: str, *, progress=None):
    """An ``evaluator_factory`` for :class:`~lowg_evolution.evolution.Evolution`: the run's
    evaluator on Ray at ``address``; a local instance takes ``cfg.threads`` CPUs (default
    all). The evaluator owns its session and shuts it down on close. A malformed address,
    an ``auto`` that finds no cluster and an unreachable head are refused at once, before
    a run directory is touched."""
    preflight(address)

    def factory(task, policy, cfg):
        return make_ray_evaluator(address, task, policy, threads=cfg.threads, steps=cfg.steps,
                                  reset_noise_scale=cfg.reset_noise_scale, progress=progress)
    return factory


def make_ray_evaluator(address: str, task: str, policy, *, threads: int | None = None,
                       steps: int | None = None, reset_noise_scale: float | None = None,
                       progress=None) -> RayEvaluator:
    """A RayEvaluator with a session of its own at ``address`` (``threads``: the CPUs of a
    local instance), shut down when the evaluator is closed."""
    session = RaySession(address, cpus=threads)
    try:
        return RayEvaluator(task, policy, session, own_session=True, steps=steps,
                            reset_noise_scale=reset_noise_scale, progress=progress)
    except BaseException:
        session.close()
        raise


def stderr_note(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
