"""Evaluation through the ROS graph: what ``BatchEvaluator`` does, with the sim and the
controller as separate ROS 2 node processes in lockstep.

``GraphEvaluator(task, policy, ...)`` starts ``lowg_rover_sim.sim_node`` (lockstep) and
``lowg_snn_controller.controller_node`` as subprocesses
(``lowg_evolution.graph_supervisor.Graph``, same ``ROS_DOMAIN_ID`` as this process) and
an evolution node of its own (``lowg_evolution.graph_client.GraphClient``).
``evaluate(genomes (P, G), seeds (E,))`` runs, for each genome, a genome swap (the
genome written to a file, handed over as the controller's ``genome_path`` parameter),
then for each seed a sim reset with that ``episode_seed`` and the episode in lockstep,
and returns the sim's per-episode results as
``EpisodeResults``: the same returns as ``BatchEvaluator`` to rounding (the physics and
observations are bit-identical; only the energy term sees ``effort / limit`` instead of
the action).

Each evaluator runs its nodes in namespaces of its own (``/lowg_<token>_<g>`` for pair
``g``, ``token`` drawn at random, :func:`lowg_evolution.graph_supervisor.
private_namespaces`), so that it talks only to the nodes it started: a stale sim or
controller on the same ROS domain (an earlier run's, another run's) cannot answer it.
The nodes end when this process ends, however it ends (see ``Graph``).

With ``graphs=N`` it starts N sim + controller pairs and shares the episodes out between
them (a client thread per pair): on two cores two lockstep pairs run about 1.6 times as
many steps per second as one.

With ``attach=True`` it starts no processes and drives a sim and controller that are
already running (e.g. from ``launch/rover_graph.launch.py evolve:=true``; the sim must be
in lockstep mode, and the controller must run a genome of the evolved architecture).

``python -m lowg_evolution.tools.graph_bench [--graphs N]`` measures its lockstep
throughput.
"""
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from pathlib import Path
import shutil
import tempfile

import numpy as np

from lowg_evolution.evaluation import EpisodeResults


class GraphEvaluator:
    """Evaluates (P, G) genomes on E episodes each through the ROS graph.

    ``steps``: episode length cap (None: the task's). ``reset_noise_scale``: None: the
    task's default. ``timeout_s``: the longest any one wait lasts (a service answer, an
    episode from reset to result); a silent controller ends in TimeoutError after it.
    ``startup_timeout_s``: how long the nodes may take to come up.

    ``graphs``: how many sim + controller pairs run side by side. Pair ``g`` runs in
    namespace ``/lowg_<token>_<g>`` (``/lowg_<token>_0/joint_states``,
    ``/lowg_<token>_0/lowg_sim``, ...; ``token`` is this evaluator's own) and has a
    client (and with ``graphs > 1`` a thread) of its own; the episodes are shared out
    between the pairs. A lockstep pair keeps about one core
    busy (its sim and its controller take turns), so two pairs use two cores. Each
    episode's result depends only on its genome and seed, so the results do not depend
    on ``graphs``.
    """

    def __init__(self, task: str, policy, *, reset_noise_scale: float | None = None,
                 steps: int | None = None, timeout_s: float = 10.0,
                 startup_timeout_s: float = 60.0, attach: bool = False, graphs: int = 1):
        try:
            import rclpy  # noqa: F401
        except ImportError:
            from lowg_rover_sim.base.cli import UserError

            raise UserError('evaluation through the ROS graph needs rclpy: install the .[ros] '
                            'extra or source a ROS 2 Jazzy install') from None
        from lowg_evolution.graph_client import GraphClient
        from lowg_evolution.graph_supervisor import (
            controller_command,
            Graph,
            private_namespaces,
            sim_command,
        )
        from lowg_rover_sim.spec import ALL_ROVER_TASKS as ROVER_TASKS
        from lowg_snn_controller.genome_file import save_genome

        if task not in ROVER_TASKS:
            raise ValueError(f'the ROS graph runs the rover tasks ({", ".join(ROVER_TASKS)}),'
                             f' not {task!r}')
        if (policy.obs_dim, policy.act_dim) != (35, 13):
            raise ValueError(f'the controller is built for obs {policy.obs_dim} / action '
                             f'{policy.act_dim}, the rover has 35 / 13')
        if steps is not None and int(steps) < 1:
            raise ValueError(f'steps must be >= 1, got {steps}')
        if not isinstance(graphs, (int, np.integer)) or isinstance(graphs, bool) \
                or not 1 <= graphs <= 64:
            raise ValueError(f'graphs must be an integer in [1, 64], got {graphs!r}')
        graphs = int(graphs)
        if attach and graphs != 1:
            raise ValueError('attach drives one running graph: graphs must be 1')
        self.task_name = task
        self.policy = policy
        self.steps = steps
        self.reset_noise_scale = reset_noise_scale
        self.timeout_s = float(timeout_s)
        self._save = save_genome
        self._dir = Path(tempfile.mkdtemp(prefix='lowg-graph-'))
        self._swaps = [0] * graphs
        self.graph = None
        self.clients = []
        if attach:
            self.clients = [GraphClient(timeout_s=timeout_s,
                                            describe=lambda: 'an attached graph')]
            self.clients[0].wait_for_graph(startup_timeout_s)
            if steps:
                self.clients[0].set_sim_parameter('max_steps', int(steps))
            return
        namespaces = private_namespaces(graphs)
        commands = {}
        for g, namespace in enumerate(namespaces):
            suffix = f'_{g}' if g else ''
            commands[f'sim{suffix}'] = sim_command(
                task, 'lockstep', max_steps=int(steps or 0),
                reset_noise_scale=reset_noise_scale, autostart=False, namespace=namespace)
            commands[f'controller{suffix}'] = controller_command(
                self._write_genome(g, np.zeros(policy.genome_size)), namespace)
        self.graph = Graph(commands, log_dir=self._dir / 'logs')
        try:
            self.graph.start()
            if not self.graph.wait_ready(startup_timeout_s):
                from lowg_rover_sim.base.cli import GraphError

                raise GraphError(f'the graph did not come up:\n{self.graph.describe()}')
            for namespace in namespaces:
                client = GraphClient(timeout_s=timeout_s, describe=self.graph.describe,
                                         namespace=namespace)  # /<namespace>/lowg_evolution
                self.clients.append(client)
                client.wait_for_graph(startup_timeout_s, alive=lambda: not self.graph.exited())
        except BaseException:
            self.close()
            raise

    @property
    def client(self):
        """The client of the first (with ``graphs=1`` the only) graph, or None once closed."""
        return self.clients[0] if self.clients else None

    def _write_genome(self, g: int, genome) -> Path:
        """The genome file handed to graph ``g``'s controller (two per graph, alternated,
        so that the file a swap names is never the one being replaced)."""
        self._swaps[g] += 1
        path = self._dir / f'genome_{g}_{self._swaps[g] % 2}.npz'
        self._save(path, genome, self.policy.description(), self.task_name, 0.0)
        return path

    def evaluate(self, genomes: np.ndarray, seeds) -> EpisodeResults:
        if not self.clients:
            raise RuntimeError('GraphEvaluator is closed')
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        seeds = np.asarray(seeds, dtype=np.int64).ravel()
        if genomes.ndim != 2 or genomes.shape[1] != self.policy.genome_size:
            raise ValueError(f'genomes have shape {genomes.shape}, expected (P, '
                             f'{self.policy.genome_size})')
        P, E = genomes.shape[0], seeds.size
        out = np.zeros((P, E, 3))
        jobs = self._jobs(P, E) if P else []
        if len(self.clients) == 1:
            self._work(0, genomes, seeds, out, jobs, [])
        else:
            self._run_in_parallel(genomes, seeds, out, jobs)
        return EpisodeResults(out[..., 0].copy(), out[..., 1].astype(np.int64),
                              out[..., 2].astype(bool))

    def _jobs(self, P: int, E: int) -> list[tuple[int, slice]]:
        """(genome, slice of the seeds) work units, genome-major: each graph swaps genomes
        rarely; a genome's seeds are split only where there are fewer genomes than graphs
        (e.g. ``lowg-evaluate`` of one genome)."""
        parts = max(1, min(E, -(-len(self.clients) // P)))
        bounds = np.linspace(0, E, parts + 1).round().astype(int)
        return [(p, slice(a, b)) for p in range(P) for a, b in zip(bounds[:-1], bounds[1:])]

    def _work(self, g: int, genomes, seeds, out, jobs: list, stop: list) -> None:
        """Graph ``g`` takes jobs off the shared list until it is empty or ``stop`` is
        set; a failure sets ``stop`` at once, so that the other graphs end after their
        current episode."""
        client, current = self.clients[g], None
        try:
            while jobs and not stop:
                try:
                    p, rows = jobs.pop(0)
                except IndexError:  # another graph took the last one
                    return
                if current != p:
                    client.swap_genome(self._write_genome(g, genomes[p]))
                    current = p
                for e in range(rows.start, rows.stop):
                    if stop:
                        return
                    out[p, e] = client.run_episode(int(seeds[e]))
        except BaseException:
            stop.append(g)
            raise

    def _run_in_parallel(self, genomes, seeds, out, jobs) -> None:
        """One thread per graph; the first failure (or Ctrl-C here) stops the others
        after their current episode and is raised once they have."""
        stop = []
        with ThreadPoolExecutor(len(self.clients), thread_name_prefix='lowg-graph') as pool:
            futures = [pool.submit(self._work, g, genomes, seeds, out, jobs, stop)
                       for g in range(len(self.clients))]
            try:
                wait(futures, return_when=FIRST_EXCEPTION)
            except BaseException:
                stop.append(-1)
                raise
            for future in futures:
                future.result()  # the first graph's error, if any (the pool has joined)

    def close(self) -> dict[str, int]:
        """Stop the nodes; name -> exit status (0: a clean shutdown)."""
        codes = {}
        clients, self.clients = self.clients, []
        try:
            for client in clients:
                try:
                    client.close()
                except Exception:  # noqa: BLE001 - the nodes must be stopped all the same
                    pass
        finally:
            if self.graph is not None:
                codes = self.graph.stop()
            shutil.rmtree(self._dir, ignore_errors=True)
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
