"""``python -m lowg_evolution.tools.graph_bench``: lockstep throughput through the ROS graph.

One or ``--graphs N`` sim + controller pairs, separate node processes started by
:class:`lowg_evolution.graph_evaluator.GraphEvaluator`, run ``--episodes`` episodes each of
a random genome after one warm-up episode per pair; the figure is the control steps per
second of all pairs together (``--json``: one JSON line). Figures in
``benchmarks/README.md``.
"""
import argparse
import json
import sys
import time

import numpy as np

from lowg_evolution.graph_evaluator import GraphEvaluator
from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_snn_controller.policy import DEFAULT_ARCHITECTURE


def bench(task: str = DEFAULT_TASK, arch: str = DEFAULT_ARCHITECTURE,
          steps: int = DEFAULT_EPISODE_STEPS, episodes: int = 3,
          seed: int = 0, graphs: int = 1) -> dict:
    """Lockstep throughput through the graph (separate processes): control steps per
    second of all ``graphs`` pairs together, each running ``episodes`` episodes."""
    from lowg_snn_controller import make_policy

    policy = make_policy(arch, 35, 13)
    genome = policy.init_genomes(np.random.default_rng(seed), 1)
    seeds = np.arange(episodes * graphs) + seed
    with GraphEvaluator(task, policy, steps=steps, reset_noise_scale=0.0,
                        graphs=graphs) as evaluator:
        evaluator.evaluate(genome, seeds[:graphs])  # warm up every pair
        start = time.perf_counter()
        results = evaluator.evaluate(genome, seeds)
        elapsed = time.perf_counter() - start
    return {'task': task, 'arch': arch, 'graphs': int(graphs), 'episodes': int(seeds.size),
            'env_steps': results.env_steps, 'seconds': elapsed,
            'steps_per_s': results.env_steps / elapsed}


def main(argv=None) -> int:
    from lowg_rover_sim.base.cli import cli_errors, UserError

    @cli_errors
    def _main():
        parser = argparse.ArgumentParser(prog='python -m lowg_evolution.tools.graph_bench')
        parser.add_argument('--task', default=DEFAULT_TASK)
        parser.add_argument('--arch', default=DEFAULT_ARCHITECTURE)
        parser.add_argument('--steps', type=int, default=DEFAULT_EPISODE_STEPS)
        parser.add_argument('--episodes', type=int, default=3, help='episodes per graph')
        parser.add_argument('--graphs', type=int, default=1,
                            help='sim + controller pairs side by side (default 1)')
        parser.add_argument('--json', action='store_true')
        args = parser.parse_args(argv)
        if args.episodes < 1 or args.steps < 1:
            raise UserError('--episodes and --steps must be >= 1')
        figures = bench(args.task, args.arch, args.steps, args.episodes, graphs=args.graphs)
        if args.json:
            print(json.dumps(figures))
        else:
            pairs = 'one graph' if args.graphs == 1 else f'{args.graphs} graphs together'
            print(f'lockstep through the ROS graph ({figures["task"]}, {figures["arch"]}, '
                  f'{pairs}): {figures["steps_per_s"]:.0f} steps/s ({figures["env_steps"]} '
                  f'steps in {figures["seconds"]:.2f} s)')
        return 0

    return _main()


if __name__ == '__main__':
    sys.exit(main())
