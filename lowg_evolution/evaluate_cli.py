"""``lowg-evaluate`` / ``ros2 run lowg_evolution evaluate``: test genomes on N episodes.

Every genome runs the same episodes (seeds from ``--seed``). Prints the median, mean and
standard deviation of the returns and, for several genomes, Welch's t-test p-value of
each pair (thesis 4.4) and an optional box plot. ``--json`` ends with one JSON object
holding everything, per-episode ``returns`` and ``episode_lengths`` included.
"""
import argparse
from itertools import combinations
import json
from pathlib import Path
import sys

import numpy as np
from scipy import stats

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_rover_sim.cli import cli_errors, ros_args_stripped
from lowg_rover_sim.tasks import make_task, TASKS
from lowg_snn_controller import load_genome


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='lowg-evaluate', description=__doc__.split('\n\n')[0])
    p.add_argument('--genome', type=Path, nargs='+', required=True, help='genome file(s)')
    p.add_argument('--task', choices=TASKS, help='default: the task the genome was evolved on')
    p.add_argument('--episodes', type=int, default=100)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--steps', type=int, help="episode length cap (default: the task's)")
    p.add_argument('--threads', type=int)
    p.add_argument('--boxplot', type=Path, help='write a box plot of the returns (PNG)')
    p.add_argument('--graph', action='store_true', help='evaluate through the ROS 2 nodes')
    p.add_argument('--graphs', type=int, default=1,
                   help='with --graph: sim + controller pairs sharing the episodes (default 1)')
    p.add_argument('--ray', metavar='local|auto|HOST:PORT',
                   help="evaluate on Ray workers (see lowg-evolve --ray; pip install '.[ray]')")
    p.add_argument('--json', action='store_true', help='end with one JSON line')
    return p


def evaluate_genomes(paths, task, episodes, seed, steps=None, threads=None, graph=False,
                     graphs=1, ray=None):
    """Return {label: {median, mean, std, returns, episode_lengths, failures}}."""
    records = [load_genome(p) for p in paths]
    task = task or records[0].task
    spec = make_task(task)
    seeds = episode_seeds(seed, 0, episodes, purpose=3)
    results = {}
    for path, record in zip(paths, records):
        policy = record.policy()
        if (policy.obs_dim, policy.act_dim) != (spec.obs_dim, spec.act_dim):
            raise ValueError(f'{path}: the genome was built for observations of '
                             f'{policy.obs_dim} and actions of {policy.act_dim}; task {task!r} '
                             f'has {spec.obs_dim} and {spec.act_dim}')
        if graph:
            from lowg_evolution.graph_evaluator import GraphEvaluator
            evaluator = GraphEvaluator(task, policy, steps=steps, graphs=graphs)
        elif ray:  # Ray is imported only here
            from lowg_evolution.ray_evaluation import make_ray_evaluator
            evaluator = make_ray_evaluator(ray, task, policy, threads=threads, steps=steps)
        else:
            evaluator = BatchEvaluator(task, policy, threads=threads, steps=steps)
        try:
            outcome = evaluator.evaluate(record.genome[None], seeds)
        finally:
            evaluator.close()
        returns = outcome.returns[0]
        label = str(path)
        results[label] = {'task': task, 'episodes': episodes, 'seed': seed,
                          'median': float(np.median(returns)), 'mean': float(returns.mean()),
                          'std': float(returns.std()), 'returns': returns.tolist(),
                          'episode_lengths': outcome.lengths[0].tolist(),
                          'failures': int(outcome.failures[0].sum())}
    return results


def welch_pvalues(results: dict) -> dict:
    """Welch's t-test p-value between each pair of genomes' returns."""
    out = {}
    for a, b in combinations(results, 2):
        ra, rb = np.array(results[a]['returns']), np.array(results[b]['returns'])
        if ra.std() == 0 and rb.std() == 0:
            p = 1.0 if ra.mean() == rb.mean() else 0.0
        else:
            p = float(stats.ttest_ind(ra, rb, equal_var=False).pvalue)
        out[f'{a} vs {b}'] = p
    return out


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    if args.episodes < 1:
        raise ValueError(f'--episodes must be >= 1, got {args.episodes}')
    if args.graphs != 1 and not args.graph:
        raise ValueError('--graphs needs --graph')
    if args.ray and args.graph:
        raise ValueError('--ray and --graph exclude each other')
    if not 1 <= args.graphs <= 64:
        raise ValueError(f'--graphs must be in [1, 64], got {args.graphs}')
    results = evaluate_genomes(args.genome, args.task, args.episodes, args.seed, args.steps,
                               args.threads, args.graph, args.graphs, args.ray)
    print(f'{"genome":40s} {"median":>10s} {"mean":>10s} {"std":>9s} {"mean length":>12s}')
    for label, r in results.items():
        print(f'{label[-40:]:40s} {r["median"]:10.2f} {r["mean"]:10.2f} {r["std"]:9.2f} '
              f'{np.mean(r["episode_lengths"]):12.1f}')
    summary = {'genomes': results}
    if len(results) > 1:
        pvalues = welch_pvalues(results)
        summary['welch_p'] = pvalues
        for pair, p in pvalues.items():
            print(f'Welch t-test {pair}: p = {p:.3g}')
    if args.boxplot:
        from lowg_evolution.plots import plot_boxes

        plot_boxes({Path(k).stem: v['returns'] for k, v in results.items()}, args.boxplot,
                   f'{args.episodes} episodes, seed {args.seed}')
        print(f'box plot: {args.boxplot}')
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == '__main__':
    sys.exit(main())
