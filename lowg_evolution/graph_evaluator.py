"""Evaluation through the ROS graph: what ``BatchEvaluator`` does, with the sim and the
controller as separate ROS 2 node processes in lockstep.

``GraphEvaluator(task, policy, ...)`` starts ``lowg_rover_sim.sim_node`` (lockstep) and
``lowg_snn_controller.controller_node`` as subprocesses (``lowg_rover_sim.graph.Graph``,
same ``ROS_DOMAIN_ID`` as this process) and an evolution node of its own
(``EvolutionClient``). ``evaluate(genomes (P, G), seeds (E,))`` runs, for each genome,
a genome swap (the genome written to a file, handed over as the controller's
``genome_path`` parameter), then for each seed a sim reset with that ``episode_seed``
and the episode in lockstep, and returns the sim's per-episode results as
``EpisodeResults``: the same returns as ``BatchEvaluator`` to rounding (the physics and
observations are bit-identical; only the energy term sees ``effort / limit`` instead of
the action).

With ``attach=True`` it starts no processes and drives a sim and controller that are
already running (e.g. from ``launch/rover_graph.launch.py evolve:=true``; the sim must be
in lockstep mode, and the controller must run a genome of the evolved architecture).

``python -m lowg_evolution.graph_evaluator --bench`` prints the lockstep throughput.
"""
import argparse
import json
from pathlib import Path
import shutil
import sys
import tempfile
import time

import numpy as np

from lowg_evolution.evaluation import EpisodeResults


class GraphEvaluator:
    """Evaluates (P, G) genomes on E episodes each through the ROS graph.

    ``steps``: episode length cap (None: the task's). ``reset_noise_scale``: None: the
    task's default. ``timeout_s``: the longest any one wait lasts (a service answer, an
    episode from reset to result); a silent controller ends in TimeoutError after it.
    ``startup_timeout_s``: how long the nodes may take to come up.
    """

    def __init__(self, task: str, policy, *, reset_noise_scale: float | None = None,
                 steps: int | None = None, timeout_s: float = 10.0,
                 startup_timeout_s: float = 60.0, attach: bool = False):
        try:
            import rclpy  # noqa: F401
        except ImportError:
            from lowg_rover_sim.cli import UserError

            raise UserError('evaluation through the ROS graph needs rclpy: install the .[ros] '
                            'extra or source a ROS 2 Jazzy install') from None
        from lowg_evolution.evolution_node import EvolutionClient
        from lowg_rover_sim.graph import controller_command, Graph, sim_command
        from lowg_rover_sim.sim_node import ROVER_TASKS
        from lowg_snn_controller.genome_file import save_genome

        if task not in ROVER_TASKS:
            raise ValueError(f'the ROS graph runs the rover tasks ({", ".join(ROVER_TASKS)}),'
                             f' not {task!r}')
        if (policy.obs_dim, policy.act_dim) != (35, 13):
            raise ValueError(f'the controller is built for obs {policy.obs_dim} / action '
                             f'{policy.act_dim}, the rover has 35 / 13')
        if steps is not None and int(steps) < 1:
            raise ValueError(f'steps must be >= 1, got {steps}')
        self.task_name = task
        self.policy = policy
        self.steps = steps
        self.reset_noise_scale = reset_noise_scale
        self.timeout_s = float(timeout_s)
        self._save = save_genome
        self._dir = Path(tempfile.mkdtemp(prefix='lowg-graph-'))
        self._swaps = 0
        self.graph = None
        self.client = None
        if attach:
            self.client = EvolutionClient(timeout_s=timeout_s,
                                          describe=lambda: 'an attached graph')
            self.client.wait_for_graph(startup_timeout_s)
            if steps:
                self.client.set_sim_parameter('max_steps', int(steps))
            return
        first = self._write_genome(np.zeros(policy.genome_size))
        self.graph = Graph({
            'sim': sim_command(task, 'lockstep', max_steps=int(steps or 0),
                               reset_noise_scale=reset_noise_scale, autostart=False),
            'controller': controller_command(first)}, log_dir=self._dir / 'logs')
        try:
            self.graph.start()
            if not self.graph.wait_ready(startup_timeout_s):
                from lowg_rover_sim.cli import GraphError

                raise GraphError(f'the graph did not come up:\n{self.graph.describe()}')
            self.client = EvolutionClient(timeout_s=timeout_s, describe=self.graph.describe)
            self.client.wait_for_graph(startup_timeout_s,
                                       alive=lambda: not self.graph.exited())
        except BaseException:
            self.close()
            raise

    def _write_genome(self, genome) -> Path:
        self._swaps += 1
        path = self._dir / f'genome_{self._swaps % 2}.npz'
        self._save(path, genome, self.policy.description(), self.task_name, 0.0)
        return path

    def evaluate(self, genomes: np.ndarray, seeds) -> EpisodeResults:
        if self.client is None:
            raise RuntimeError('GraphEvaluator is closed')
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        seeds = np.asarray(seeds, dtype=np.int64).ravel()
        if genomes.ndim != 2 or genomes.shape[1] != self.policy.genome_size:
            raise ValueError(f'genomes have shape {genomes.shape}, expected (P, '
                             f'{self.policy.genome_size})')
        P, E = genomes.shape[0], seeds.size
        out = np.zeros((P, E, 3))
        for p in range(P):
            self.client.swap_genome(self._write_genome(genomes[p]))
            out[p] = self.client.run_episodes(seeds)
        return EpisodeResults(out[..., 0].copy(), out[..., 1].astype(np.int64),
                              out[..., 2].astype(bool))

    def close(self) -> dict[str, int]:
        """Stop the nodes; name -> exit status (0: a clean shutdown)."""
        codes = {}
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.graph is not None:
            codes = self.graph.stop()
        shutil.rmtree(self._dir, ignore_errors=True)
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def bench(task: str = 'moon', arch: str = 'snn', steps: int = 1000, episodes: int = 3,
          seed: int = 0) -> dict:
    """Lockstep throughput of the graph (separate processes): control steps per second."""
    from lowg_snn_controller import make_policy

    policy = make_policy(arch, 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)
    seeds = np.arange(episodes) + seed
    with GraphEvaluator(task, policy, steps=steps, reset_noise_scale=0.0) as evaluator:
        evaluator.evaluate(genome, seeds[:1])  # warm up
        start = time.perf_counter()
        results = evaluator.evaluate(genome, seeds)
        elapsed = time.perf_counter() - start
    return {'task': task, 'arch': arch, 'episodes': int(episodes),
            'env_steps': results.env_steps, 'seconds': elapsed,
            'steps_per_s': results.env_steps / elapsed}


def main(argv=None) -> int:
    from lowg_rover_sim.cli import cli_errors

    @cli_errors
    def _main():
        parser = argparse.ArgumentParser(prog='python -m lowg_evolution.graph_evaluator')
        parser.add_argument('--bench', action='store_true', help='measure lockstep steps/s')
        parser.add_argument('--task', default='moon')
        parser.add_argument('--arch', default='snn')
        parser.add_argument('--steps', type=int, default=1000)
        parser.add_argument('--episodes', type=int, default=3)
        parser.add_argument('--json', action='store_true')
        args = parser.parse_args(argv)
        if not args.bench:
            parser.error('nothing to do: pass --bench')
        figures = bench(args.task, args.arch, args.steps, args.episodes)
        if args.json:
            print(json.dumps(figures))
        else:
            print(f'lockstep through the ROS graph ({figures["task"]}, {figures["arch"]}): '
                  f'{figures["steps_per_s"]:.0f} steps/s ({figures["env_steps"]} steps in '
                  f'{figures["seconds"]:.2f} s)')
        return 0

    return _main()


if __name__ == '__main__':
    sys.exit(main())
