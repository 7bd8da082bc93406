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

The connection (addresses, loopback, the nodes' check) is :mod:`lowg_evolution.ray_cluster`
(:class:`RaySession`, :func:`preflight`, :class:`RayClusterError`, also importable from
here); what every node must share with the driver, :mod:`lowg_evolution.ray_fingerprint`.
"""
from collections import deque
import os
import sys
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, EpisodeResults
from lowg_evolution.ray_cluster import preflight, RayClusterError, RaySession, START_TIMEOUT_S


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
