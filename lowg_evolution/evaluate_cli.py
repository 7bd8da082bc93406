"""``lowg-evaluate`` / ``ros2 run lowg_evolution evaluate``: test genomes on N episodes.

Every genome runs the same episodes (seeds from ``--seed``). Prints the median, mean and
standard deviation of the returns and, for several genomes, Welch's t-test p-value of
each pair (thesis 4.4) and an optional box plot, one box per genome, labelled by its run
directory (the directory of a ``best.npz``; the file's stem for other names) or by
``--label``. ``--json`` ends with one JSON object holding everything, per-episode
``returns`` and ``episode_lengths`` included; it is printed even when the box plot fails.

Every argument is checked before any episode runs. A genome runs on the task it was
evolved on; ``--task`` names another only with ``--transfer`` (a Moon gait on Mars, say),
and genomes of different tasks are run together only on a ``--task`` given. Likewise a
genome runs under the fitness regime, reward weights and rover physics it was evolved
under (recorded in the genome file; a file from before that record: the default ones),
unless ``--fitness``/``--reward``/``--rover`` say otherwise (then it says so).
``--final-test`` runs the episodes of a run's final test (the run's seed as ``--seed``),
so the returns equal that run's ``final.json``. Each genome's gait metrics
(:mod:`lowg_rover_sim.gait`) are printed and, per episode, in the JSON.
"""
import argparse
from itertools import combinations
import json
import os
from pathlib import Path
import sys

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.warp_check import check_warp
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped, UserError
from lowg_rover_sim.config import PHYSICS
from lowg_rover_sim.gait import summarise
from lowg_rover_sim.tasks import make_task, RoverTask, TASKS
from lowg_snn_controller import load_genome


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='lowg-evaluate', description=__doc__.split('\n\n')[0])
    p.add_argument('--genome', type=Path, nargs='+', required=True, help='genome file(s)')
    p.add_argument('--task', choices=TASKS, help='default: the task the genome was evolved on')
    p.add_argument('--transfer', action='store_true',
                   help='allow --task to differ from the task a genome was evolved on')
    p.add_argument('--episodes', type=int, default=100)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--steps', type=int, help="episode length cap (default: the task's)")
    p.add_argument('--threads', type=int)
    p.add_argument('--boxplot', type=Path, help='write a box plot of the returns (PNG)')
    p.add_argument('--label', action='append',
                   help='box plot label of a genome, once per --genome in their order '
                   '(default: the run directory of best.npz, the stem of other files)')
    p.add_argument('--graph', action='store_true', help='evaluate through the ROS 2 nodes')
    p.add_argument('--graphs', type=int, default=1,
                   help='with --graph: sim + controller pairs sharing the episodes (default 1)')
    p.add_argument('--ray', metavar='local|auto|HOST:PORT',
                   help="evaluate on Ray workers (see lowg-evolve --ray; pip install '.[ray]')")
    p.add_argument('--fitness', metavar='NAME',
                   help='test under this fitness regime (default: the one evolved under)')
    p.add_argument('--reward', metavar='KEY=VALUE', action='append', default=[],
                   help='test with this reward override (replaces the recorded ones)')
    p.add_argument('--rover', metavar='KEY=VALUE', action='append', default=[],
                   help='test with this rover physics override (replaces the recorded ones)')
    p.add_argument('--final-test', action='store_true',
                   help="run the episodes of a run's final test with --seed as the run's "
                   'seed (the returns then equal its final.json)')
    p.add_argument('--physics', choices=PHYSICS, default=PHYSICS[0],
                   help='the physics the episodes run on (default: mujoco, MuJoCo C, the '
                   "reference; warp: MuJoCo Warp, the 'gpu' extra)")
    p.add_argument('--device', help='with --physics warp: cpu (for tests), cuda or cuda:N '
                   '(default: cpu)')
    p.add_argument('--json', action='store_true', help='end with one JSON line')
    return p


def recorded_definition(record, task: str):
    """(TaskDefinition, reset_noise_scale) a genome was evolved under, on ``task``; a
    file without the record: the default definition."""
    from lowg_rover_sim.task_definition import TaskDefinition

    raw = record.extra.get('task_definition')
    if raw is None:
        return TaskDefinition(task), None
    try:
        saved = json.loads(str(raw))
        definition = TaskDefinition(task, str(saved.get('fitness', 'default')),
                                    dict(saved.get('reward') or {}),
                                    dict(saved.get('rover') or {}))
        noise = saved.get('reset_noise_scale')
        return definition, (None if noise is None else float(noise))
    except (ValueError, TypeError, AttributeError):
        raise UserError('its task_definition record is not the JSON lowg-evolve writes') \
            from None


def default_labels(paths) -> list[str]:
    """One label per genome: a ``best.npz``'s run directory name, another file's stem;
    where two would be equal, as many more parent directories as it takes."""
    def parts(path: Path) -> list[str]:
        path = Path(os.path.abspath(path))
        run = list(path.parent.parts) if path.name == 'best.npz' else \
            [*path.parent.parts, path.stem]
        return [p for p in run if p != os.sep] or [path.stem]

    runs = [parts(p) for p in paths]
    depth = [1] * len(runs)
    while True:
        labels = ['/'.join(r[-d:]) for r, d in zip(runs, depth)]
        clashing = [i for i, label in enumerate(labels) if labels.count(label) > 1
                    and depth[i] < len(runs[i])]
        if not clashing:
            return labels
        for i in clashing:
            depth[i] += 1


def check_arguments(args) -> None:
    """Refuse any bad argument in one line (ValueError), before any work."""
    if args.episodes < 1:
        raise UserError(f'--episodes must be >= 1, got {args.episodes}')
    if args.steps is not None and args.steps < 1:
        raise UserError(f"--steps must be >= 1 (or left out for the task's length), "
                        f'got {args.steps}')
    if args.threads is not None and args.threads < 1:
        raise UserError(f'--threads must be >= 1, got {args.threads}')
    if args.seed < 0:
        raise UserError(f'--seed must be >= 0, got {args.seed}')
    if args.graphs != 1 and not args.graph:
        raise UserError('--graphs needs --graph')
    if args.ray and args.graph:
        raise UserError('--ray and --graph exclude each other')
    if args.ray:
        from lowg_evolution.ray_cluster import parse_address
        parse_address(args.ray)
    if not 1 <= args.graphs <= 64:
        raise UserError(f'--graphs must be in [1, 64], got {args.graphs}')
    if args.transfer and args.task is None:
        raise UserError('--transfer needs --task (the task to test the genomes on)')
    args.device = check_warp(args.physics, args.device, 'lowg-evaluate',
                             {'--graph': args.graph, '--ray': bool(args.ray)})
    seen = set()
    for path in args.genome:
        key = os.path.abspath(path)
        if key in seen:
            raise UserError(f'--genome {path} is given twice')
        seen.add(key)
    if args.label is not None and len(args.label) != len(args.genome):
        raise UserError(f'--label is given {len(args.label)} times for '
                        f'{len(args.genome)} genomes; give one per --genome, in order')
    if args.boxplot is not None:
        box = args.boxplot
        parent = box.parent if str(box.parent) else Path('.')
        if box.is_dir():
            raise UserError(f'--boxplot {box} is a directory, expected a PNG file name')
        if not parent.is_dir():
            what = 'is not a directory' if parent.exists() else 'does not exist'
            raise UserError(f'--boxplot {box}: the directory {parent} {what}')
        if not os.access(parent, os.W_OK):
            raise UserError(f'--boxplot {box}: the directory {parent} is not writable')


def _resolve_task(paths, records, task: str | None, transfer: bool) -> str:
    """The one task every genome runs on, refusing a mismatch in one line."""
    evolved = {str(p): r.task for p, r in zip(paths, records)}
    if task is None:
        if len(set(evolved.values())) > 1:
            listed = ', '.join(f'{p}: {t}' for p, t in evolved.items())
            raise UserError(f'the genomes were evolved on different tasks ({listed}); give '
                            '--task and --transfer to test them all on one')
        return records[0].task
    if not transfer:
        for path, own in evolved.items():
            if own != task:
                raise UserError(f'{path} was evolved on {own}, not {task}; add --transfer '
                                f'to test it on {task} anyway')
    return task


def _definitions(paths, records, task: str, override):
    """Each genome's (definition, reset noise) on ``task``: the override when given, else
    the recorded one; refuses genomes evolved under different definitions."""
    from lowg_rover_sim.task_definition import TaskDefinition

    out = []
    for path, record in zip(paths, records):
        try:
            definition, noise = recorded_definition(record, task)
        except ValueError as error:
            raise UserError(f'{path}: {error}') from None
        if override is not None:
            if definition.to_dict() != TaskDefinition(task, *override).to_dict():
                print(f'note: {path} (evolved under {definition}) is tested under '
                      f'{TaskDefinition(task, *override)}', file=sys.stderr)
            definition = TaskDefinition(task, *override)
        out.append((definition, noise))
    if len({json.dumps(d.to_dict(), sort_keys=True) for d, _ in out}) > 1:
        listed = ', '.join(f'{p}: {d}' for p, (d, _) in zip(paths, out))
        raise UserError(f'the genomes were evolved under different fitness definitions '
                        f'({listed}); give --fitness (and --reward/--rover) to test them '
                        'all under one')
    return out


def evaluate_genomes(paths, task, episodes, seed, steps=None, threads=None, graph=False,
                     graphs=1, transfer=False, labels=None, ray=None, override=None,
                     final_test=False, physics=None, device=None):
    """Return {path: {label, task, evolved_on, definition, median, mean, std, returns,
    episode_lengths, failures, gait, physics}}; every genome is checked before the first
    episode.

    ``override``: (fitness, reward, rover) to test under instead of the recorded ones.
    ``physics``/``device``: as :class:`BatchEvaluator`'s (default: MuJoCo C)."""
    records = [load_genome(p) for p in paths]
    task = _resolve_task(paths, records, task, transfer)
    definitions = _definitions(paths, records, task, override)
    definition = definitions[0][0]
    if graph and not definition.is_default:
        raise UserError(f'--graph runs the default fitness only; these genomes run under '
                        f'{definition}: evaluate them headless (without --graph)')
    target = task if definition.is_default else definition
    spec = make_task(target)
    policies = []
    for path, record in zip(paths, records):
        policy = record.policy()
        if (policy.obs_dim, policy.act_dim) != (spec.obs_dim, spec.act_dim):
            raise UserError(f'{path}: the genome was built for observations of '
                            f'{policy.obs_dim} and actions of {policy.act_dim}; task {task!r} '
                            f'has {spec.obs_dim} and {spec.act_dim}')
        policies.append(policy)
    labels = list(labels) if labels is not None else default_labels(paths)
    seeds = episode_seeds(seed, 0, episodes, purpose=2 if final_test else 3)
    results = {}
    for path, record, policy, label, (_, noise) in zip(paths, records, policies, labels,
                                                        definitions):
        if record.task != task:
            print(f'note: {path} (evolved on {record.task}) is tested on {task}',
                  file=sys.stderr)
        if graph:
            from lowg_evolution.graph_evaluator import GraphEvaluator
            evaluator = GraphEvaluator(task, policy, reset_noise_scale=noise, steps=steps,
                                       graphs=graphs)
        elif ray:  # Ray is imported only here
            from lowg_evolution.ray_evaluation import make_ray_evaluator
            evaluator = make_ray_evaluator(ray, target, policy, threads=threads, steps=steps,
                                           reset_noise_scale=noise)
        else:
            evaluator = BatchEvaluator(target, policy, threads=threads, steps=steps,
                                       reset_noise_scale=noise, physics=physics,
                                       device=device)
        try:
            if isinstance(evaluator, BatchEvaluator):
                outcome = evaluator.evaluate(record.genome[None], seeds, gait=True)
            else:
                outcome = evaluator.evaluate(record.genome[None], seeds)
        finally:
            evaluator.close()
        gait = outcome.gait[0] if outcome.gait is not None else None
        if gait is None and isinstance(spec, RoverTask):  # Ray, the graph: the same returns
            reference = BatchEvaluator(target, policy, threads=threads, steps=steps,
                                       reset_noise_scale=noise)
            try:
                gait = reference.evaluate(record.genome[None], seeds, gait=True).gait[0]
            finally:
                reference.close()
        returns = outcome.returns[0]
        results[str(path)] = {'label': label, 'task': task, 'evolved_on': record.task,
                              'episodes': episodes, 'seed': seed,
                              'median': float(np.median(returns)),
                              'mean': float(returns.mean()), 'std': float(returns.std()),
                              'returns': returns.tolist(),
                              'episode_lengths': outcome.lengths[0].tolist(),
                              'failures': int(outcome.failures[0].sum()),
                              'definition': definitions[0][0].to_dict(),
                              'physics': physics or PHYSICS[0]}
        if physics == 'warp':
            results[str(path)]['device'] = device
        if gait is not None:
            results[str(path)]['gait'] = {'summary': summarise(gait), 'episodes': gait}
    return results


def welch_pvalues(results: dict) -> dict:
    """Welch's t-test p-value between each pair of genomes' returns."""
    from scipy import stats  # here: scipy.stats costs a second at every command's start

    out = {}
    for a, b in combinations(results, 2):
        ra, rb = np.array(results[a]['returns']), np.array(results[b]['returns'])
        if ra.std() == 0 and rb.std() == 0:
            p = 1.0 if ra.mean() == rb.mean() else 0.0
        else:
            p = float(stats.ttest_ind(ra, rb, equal_var=False).pvalue)
        out[f'{a} vs {b}'] = p
    return out


def _override(args):
    if args.fitness is None and not args.reward and not args.rover:
        return None
    from lowg_evolution.evolve_cli import key_values

    return (args.fitness or 'default', key_values(args.reward, '--reward'),
            key_values(args.rover, '--rover'))


def gait_line(summary: dict) -> str:
    """One line of a gait summary: median speed, cost of transport, verdicts."""
    def median(name, fmt):
        value = summary.get(name)
        return 'n/a' if value is None else format(value['median'], fmt)
    verdicts = ', '.join(f'{k} {v}' for k, v in summary['verdicts'].items() if v)
    return (f'median {median("speed_mps", ".3f")} m/s ({median("speed_body_lengths_ps", ".3f")}'
            f' body lengths/s), {median("distance_m", ".2f")} m, cost of transport '
            f'{median("cost_of_transport", ".2f")}; {verdicts}')


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    check_arguments(args)
    results = evaluate_genomes(args.genome, args.task, args.episodes, args.seed, args.steps,
                               args.threads, args.graph, args.graphs, args.transfer,
                               args.label, args.ray, _override(args), args.final_test,
                               args.physics, args.device)
    print(f'{"genome":40s} {"median":>10s} {"mean":>10s} {"std":>9s} {"mean length":>12s}')
    for label, r in results.items():
        print(f'{label[-40:]:40s} {r["median"]:10.2f} {r["mean"]:10.2f} {r["std"]:9.2f} '
              f'{np.mean(r["episode_lengths"]):12.1f}')
        if 'gait' in r:
            print(f'{"":40s} gait: {gait_line(r["gait"]["summary"])}')
    summary = {'genomes': results}
    if len(results) > 1:
        pvalues = welch_pvalues(results)
        summary['welch_p'] = pvalues
        for pair, p in pvalues.items():
            print(f'Welch t-test {pair}: p = {p:.3g}')
    failed = None
    if args.boxplot:
        from lowg_evolution.study import figures

        try:
            figures.plot_boxes({r['label']: r['returns'] for r in results.values()},
                               args.boxplot, f'{args.episodes} episodes, seed {args.seed}')
            print(f'box plot: {args.boxplot}')
        except (OSError, ValueError) as error:  # the results are still written below
            failed = f'cannot write the box plot {args.boxplot}: {error}'
    if args.json:
        print(json.dumps(summary))
    if failed:
        print(f'lowg-evaluate: error: {failed}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
