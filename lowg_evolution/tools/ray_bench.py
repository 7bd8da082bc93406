"""``python -m lowg_evolution.tools.ray_bench``: a generation locally and on a local Ray instance.

In one run on the same cores (issue 14 section 4): a thesis-sized generation (population
100, 15 episodes, SNN, the Moon by default) evaluated by the local ``BatchEvaluator`` and by
a ``RayEvaluator`` on a private loopback instance, both warm (a first generation builds the
envs and loads the kernels; its time is the warm-up). Reported: env steps per second of
each and their ratio; Ray's start-up and first-generation warm-up; a warm generation with
one worker SIGKILLed in its middle (the cost of a kill); the bytes shipped per generation;
and two single-thread worker processes against one two-thread worker (the prototype's
claim). The warm generations of the three alternate (``--rounds``), so that a slow moment
of a shared machine hits all of them. Every Ray generation is checked bit for bit against
the local one. ``--json``
ends with one JSON line. The timings are wall clock on a machine that may be shared: run it
on a quiet one and more than once.
"""
import argparse
import json
import os
import signal
import sys
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.ray_cluster import RaySession, set_loopback_environment
from lowg_evolution.ray_evaluation import RayEvaluator
from lowg_rover_sim.base.cli import cli_errors, UserError
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_rover_sim.tasks import make_task, TASKS
from lowg_snn_controller import make_policy
from lowg_snn_controller.policy import ARCHITECTURES, DEFAULT_ARCHITECTURE


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m lowg_evolution.tools.ray_bench',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--task', choices=TASKS, default=DEFAULT_TASK)
    p.add_argument('--arch', default=DEFAULT_ARCHITECTURE, choices=tuple(ARCHITECTURES))
    p.add_argument('--population', type=int, default=100)
    p.add_argument('--episodes', type=int, default=15)
    p.add_argument('--steps', type=int, help="episode length cap (default: the task's)")
    p.add_argument('--threads', type=int, default=os.cpu_count(),
                   help='cores for both sides (default: all)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--rounds', type=int, default=1,
                   help='warm generations of each evaluator, interleaved (medians reported)')
    p.add_argument('--json', action='store_true', help='end with one JSON line')
    return p


def _timed(evaluator, genomes, seeds):
    start = time.perf_counter()
    result = evaluator.evaluate(genomes, seeds)
    return result, time.perf_counter() - start


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ('returns', 'lengths', 'failures'))


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if min(args.population, args.episodes, args.threads, args.rounds) < 1:
        raise UserError('--population, --episodes, --threads and --rounds must be >= 1')
    set_loopback_environment()
    spec = make_task(args.task)
    policy = make_policy(args.arch, spec.obs_dim, spec.act_dim)
    genomes = policy.init_genomes(np.random.default_rng([args.seed, 11]), args.population)
    warm_seeds, seeds = (episode_seeds(args.seed, g, args.episodes) for g in (0, 1))
    figures = {'task': args.task, 'arch': args.arch, 'population': args.population,
               'episodes': args.episodes, 'threads': args.threads, 'steps': args.steps,
               'rounds': args.rounds}

    def say(text):
        print(text, file=sys.stderr, flush=True)

    kill, killed = [False], []

    def kill_once(evaluator, index, pid, node):
        # the first slice handed out after the first round of slices: mid-generation
        if kill[0] and not killed and index == args.threads:
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    start = time.perf_counter()
    # Ray's CPUs are bookkeeping: twice the cores lets both Ray layouts stay warm at once,
    # while only one of the three evaluators runs at any time.
    session = RaySession('local', cpus=2 * args.threads)
    evaluators = {}
    try:
        figures['ray_start_s'] = round(time.perf_counter() - start, 3)
        evaluators['local'] = BatchEvaluator(args.task, policy, threads=args.threads,
                                             steps=args.steps)
        for label, workers, threads in (('ray', args.threads, 1),
                                        ('ray_one_worker', 1, args.threads)):
            start = time.perf_counter()
            evaluators[label] = RayEvaluator(args.task, policy, session, steps=args.steps,
                                             workers=workers, threads_per_worker=threads,
                                             on_submit=kill_once if label == 'ray' else None)
            figures[f'{label}_workers_start_s'] = round(time.perf_counter() - start, 3)
        for label, evaluator in evaluators.items():
            figures[f'{label}_first_generation_s'] = round(
                _timed(evaluator, genomes, warm_seeds)[1], 3)
        expected, rates = None, {label: [] for label in evaluators}
        for _ in range(args.rounds):  # interleaved, so that a slow moment hits all three
            for label, evaluator in evaluators.items():
                before = getattr(evaluator, 'bytes_shipped', 0)
                result, seconds = _timed(evaluator, genomes, seeds)
                expected = expected or result
                if not _same(result, expected):
                    raise RuntimeError(f'{label}: results differ from the local evaluator')
                rates[label].append(round(result.env_steps / seconds, 1))
                if label != 'local':
                    figures[f'{label}_bytes_per_generation'] = \
                        evaluator.bytes_shipped - before
                say(f'{label}: {rates[label][-1]:,.0f} env steps/s ({seconds:.2f} s)')
        kill[0] = True
        result, kill_s = _timed(evaluators['ray'], genomes, seeds)
        if not killed or not _same(result, expected):
            raise RuntimeError('the generation with a worker killed differs')
        warm_s = expected.env_steps / float(np.median(rates['ray']))
        figures.update(ray_killed_worker_generation_s=round(kill_s, 3),
                       ray_kill_cost_s=round(kill_s - warm_s, 3))
        say(f'ray, one worker SIGKILLed mid-generation: {kill_s:.2f} s')
    finally:
        for evaluator in evaluators.values():
            evaluator.close()
        session.close()
    figures['env_steps'] = expected.env_steps
    for label, values in rates.items():
        figures[f'{label}_env_steps_per_s'] = round(float(np.median(values)), 1)
        figures[f'{label}_env_steps_per_s_rounds'] = values
    figures['ray_to_local'] = round(figures['ray_env_steps_per_s']
                                    / figures['local_env_steps_per_s'], 3)
    figures['workers_1thread_to_1worker'] = round(
        figures['ray_env_steps_per_s'] / figures['ray_one_worker_env_steps_per_s'], 3)
    for key, value in figures.items():
        print(f'{key}: {value}')
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == '__main__':
    sys.exit(main())
