"""Measure a fitness regime: the landscape the random initial populations see.

``python -m lowg_evolution.tools.calibrate --fitness thesis [--tasks mars moon ceres]
[--archs snn rnn mlp] [--genomes 24] [--episodes 2] [--controller KEY=VALUE] [--json]``

The thesis describes its landscape, not its constants (4.5.2, Figs 26 and 31): the random
initial populations of every architecture score negative on Mars, the Moon and Ceres,
"the Spiking Neural Networks having an edge over the others with a few individuals
already scoring in positives", and its evolved RNNs and MLPs stay negative (Tables 6, 8,
10). This command draws ``--genomes`` random genomes per architecture exactly as a run's
initial population is drawn (``policy.init_genomes(default_rng([seed, 7]), n)``), tests
each on the same ``--episodes`` episodes as generation 0 of a run with ``--seed``, and
prints per world and architecture the median fitness, its quartiles, how many genomes
score positive, and the gait verdict most of their episodes got; then, per world, the
return of a zero command (every effort 0) on the same episodes: what standing still
scores, and how many control steps it lasts; then whether the three points of the thesis'
landscape hold there, and whether the SNN is ahead of the others
(:func:`thesis_landscape`). The last line is JSON with ``--json``.

Beside each architecture it says when its random controllers first act
(:func:`first_actions`): in how many episodes the controller sent a nonzero effort before
the episode ended, and the median control step of that first effort. A random SNN starts
at rest and its three spiking strata integrate before its first output spike (thesis
2.3.1), so on a world where a rover that does nothing falls within a few dozen steps it
can be silent for its whole episode, and then it scores exactly what the zero command
scores.
"""
import argparse
import json
import sys

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.evolve_cli import key_values
from lowg_rover_sim.base.cli import cli_errors, UserError
from lowg_rover_sim.config import (
    EARTH_GRAVITY_MPS2,
    load_fitness_regimes,
    load_worlds,
    world_names,
)
from lowg_rover_sim.gait import summarise
from lowg_rover_sim.spec import rover_task_names
from lowg_rover_sim.task_definition import check, TaskDefinition
from lowg_rover_sim.tasks import make_task
from lowg_rover_sim.vec_env import make_vec
from lowg_snn_controller import make_policy
from lowg_snn_controller.config import effective_config
from lowg_snn_controller.policy import ARCHITECTURES, RowController

ARCHS = tuple(ARCHITECTURES)


def low_gravity_worlds() -> list[str]:
    """The worlds of ``config/worlds.yaml`` with less gravity than Earth's (thesis 4.5)."""
    worlds = load_worlds()
    return [name for name in world_names() if worlds[name].gravity_mps2 < EARTH_GRAVITY_MPS2]


def zero_command(definition, seeds: np.ndarray, steps: int | None) -> dict:
    """Return and gait of every effort 0 on the episodes ``seeds``."""
    env = make_vec(definition, seeds.size, num_threads=1, autoreset=False)
    try:
        env.reset(seed=seeds.tolist())
        from lowg_rover_sim.gait import GaitRecorder

        gait = GaitRecorder(env.task, env.buffers, seeds.size)
        zeros = np.zeros((seeds.size, env.task.act_dim))
        returns = np.zeros(seeds.size)
        for _ in range(steps or env.task.max_episode_steps):
            _, reward, terminated, truncated, info = env.step(zeros)
            returns += reward
            gait.step(env.buffers, zeros, info['active'], terminated, truncated,
                      info['failure'])
            if env.episode_done.all():
                break
        episodes = gait.episodes()
        summary = summarise(episodes)
        return {'median': float(np.median(returns)), 'verdict': summary['verdict'],
                'distance_m': summary['distance_m']['median'],
                'steps': float(np.median([e['steps'] for e in episodes]))}
    finally:
        env.close()


def first_actions(definition, policy, population: np.ndarray, seeds: np.ndarray,
                  steps: int | None, threads: int | None) -> dict:
    """When the controllers of ``population (P, G)`` first act on the episodes ``seeds``
    (the rows laid out as the evaluator lays them: ``P`` x ``E``, individual-major).

    Returns ``acted`` (episodes with a nonzero effort before the episode ended),
    ``episodes`` (``P * E``) and ``median_step`` (the median 0-based control step of the
    first nonzero effort over the episodes that acted; None if none did).
    """
    rows = population.shape[0] * seeds.size
    env = make_vec(definition, rows, num_threads=threads, autoreset=False)
    try:
        obs, _ = env.reset(seed=np.tile(seeds, population.shape[0]).tolist())
        controller = RowController(policy, population, seeds.size)
        first = np.full(rows, -1)
        for step in range(steps or env.task.max_episode_steps):
            actions = controller.act(obs)
            live = ~env.episode_done
            first[live & (first < 0) & np.any(actions != 0, axis=1)] = step
            obs, *_ = env.step(actions)
            if env.episode_done.all() or (first >= 0).all():
                break
    finally:
        env.close()
    acted = first[first >= 0]
    return {'acted': int(acted.size), 'episodes': rows,
            'median_step': float(np.median(acted)) if acted.size else None}


def random_population(definition, arch: str, genomes: int, seeds: np.ndarray, seed: int,
                      steps: int | None, threads: int | None,
                      controller: dict | None = None) -> dict:
    task = make_task(definition)
    policy = make_policy(arch, task.obs_dim, task.act_dim, controller or {})
    population = policy.init_genomes(np.random.default_rng([seed, 7]), genomes)
    evaluator = BatchEvaluator(definition, policy, threads=threads, steps=steps)
    try:
        result = evaluator.evaluate(population, seeds, gait=True)
    finally:
        evaluator.close()
    fitness = result.fitness()
    episodes = [e for individual in result.gait for e in individual]
    summary = summarise(episodes)
    acts = first_actions(definition, policy, population, seeds, steps, threads)
    return {'median': float(np.median(fitness)), 'q25': float(np.quantile(fitness, 0.25)),
            'q75': float(np.quantile(fitness, 0.75)), 'best': float(fitness.max()),
            'positive': int((fitness > 0).sum()), 'genomes': genomes,
            'verdicts': summary['verdicts'],
            'mean_action_sq': summary['mean_action_sq']['median'], 'first_action': acts}


def thesis_landscape(row: dict, archs) -> dict:
    """The three points of the thesis' landscape (4.5.2, Figs 26 and 31) for one world's
    ``row``: every measured architecture's random median below 0; "a few" spiking
    individuals positive, read as at least one and at most a quarter of the SNN genomes
    (None when no SNN was measured); a zero command below 0 (standing is not free). And
    the spiking networks' "edge over the others": the SNN's median the highest, and no
    other architecture with more genomes positive (None without an SNN and another)."""
    snn = row.get('snn')
    others = [row[arch] for arch in archs if arch != 'snn']
    return {
        'medians_negative': all(row[arch]['median'] < 0 for arch in archs),
        'few_snn_positive': None if snn is None else
        1 <= snn['positive'] <= snn['genomes'] / 4,
        'zero_command_negative': row['zero_command']['median'] < 0,
        'snn_edge': None if snn is None or not others else
        all(snn['median'] > o['median'] and snn['positive'] >= o['positive'] for o in others),
    }


def _yes(value) -> str:
    return 'not measured' if value is None else ('yes' if value else 'no')


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m lowg_evolution.tools.calibrate',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--fitness', default='default', help='the regime (config/worlds.yaml)')
    p.add_argument('--reward', metavar='KEY=VALUE', action='append', default=[],
                   help='reward override over the regime; repeatable')
    p.add_argument('--rover', metavar='KEY=VALUE', action='append', default=[],
                   help='rover physics override over the regime; repeatable')
    p.add_argument('--controller', metavar='KEY=VALUE', action='append', default=[],
                   help='controller override (config/controllers.yaml layout, dotted: '
                   'common.weight_init_scale=3); repeatable')
    p.add_argument('--tasks', nargs='+', default=low_gravity_worlds(),
                   choices=rover_task_names())
    p.add_argument('--archs', nargs='+', default=list(ARCHS), choices=ARCHS)
    p.add_argument('--genomes', type=int, default=24, help='random genomes per architecture')
    p.add_argument('--episodes', type=int, default=2, help='episodes per genome')
    p.add_argument('--seed', type=int, default=0, help='the run seed whose generation 0 '
                   'is drawn')
    p.add_argument('--steps', type=int, help="episode length cap (default: the task's)")
    p.add_argument('--threads', type=int, help='physics threads (default: all cores)')
    p.add_argument('--json', action='store_true', help='also print the figures as JSON')
    return p


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    for name in ('genomes', 'episodes'):
        if getattr(args, name) < 1:
            raise UserError(f'--{name} must be >= 1, got {getattr(args, name)}')
    regimes = load_fitness_regimes()
    if args.fitness not in regimes:
        raise UserError(f'--fitness {args.fitness!r}: expected one of {", ".join(regimes)}')
    controller = key_values(args.controller, '--controller')
    try:
        effective_config(controller)
    except ValueError as error:
        raise UserError(f'--controller: {error}') from None
    seeds = episode_seeds(args.seed, 0, args.episodes, 0)
    figures = {'fitness': args.fitness, 'genomes': args.genomes, 'episodes': args.episodes,
               'seed': args.seed, 'controller': controller, 'tasks': {}}
    print(f'fitness regime {args.fitness!r}: {args.genomes} random genomes per architecture, '
          f'{args.episodes} episodes each (seed {args.seed})')
    print(f'{"task":<24} {"arch":<5} {"median":>9} {"q25":>9} {"q75":>9} {"best":>9} '
          f'{"positive":>9}  verdicts (episodes)')
    for task in args.tasks:
        definition = TaskDefinition(task, args.fitness, key_values(args.reward, '--reward'),
                                    key_values(args.rover, '--rover'))
        check(definition, rover_task=True)
        row = figures['tasks'][task] = {}
        for arch in args.archs:
            r = row[arch] = random_population(definition, arch, args.genomes, seeds,
                                              args.seed, args.steps, args.threads,
                                              controller)
            verdicts = ', '.join(f'{k} {v}' for k, v in r['verdicts'].items() if v)
            acts = r['first_action']
            when = '' if acts['median_step'] is None else \
                f', the first at step {acts["median_step"]:.0f} (median)'
            print(f'{task:<24} {arch:<5} {r["median"]:>9.1f} {r["q25"]:>9.1f} '
                  f'{r["q75"]:>9.1f} {r["best"]:>9.1f} {r["positive"]:>4}/{r["genomes"]:<4}  '
                  f'{verdicts}; acts in {acts["acted"]}/{acts["episodes"]} episodes{when}',
                  flush=True)
        z = row['zero_command'] = zero_command(definition, seeds, args.steps)
        print(f'{task:<24} {"zero":<5} {z["median"]:>9.1f}  (every effort 0: '
              f'{z["verdict"]}, {z["distance_m"]:.2f} m, {z["steps"]:.0f} steps)', flush=True)
        met = row['thesis_landscape'] = thesis_landscape(row, args.archs)
        snn = f' ({row["snn"]["positive"]}/{args.genomes})' if 'snn' in row else ''
        print(f"{task:<24} the thesis' landscape: random medians below 0: "
              f'{_yes(met["medians_negative"])}; a few SNNs positive (1 to 25 %): '
              f'{_yes(met["few_snn_positive"])}{snn}; a zero command below 0: '
              f'{_yes(met["zero_command_negative"])}; the SNN ahead (median and positives): '
              f'{_yes(met["snn_edge"])}', flush=True)
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())
