"""``python -m lowg_evolution.ray_bench``: one generation locally and on a local Ray instance.

In one run on the same cores (issue 14 section 4): a thesis-sized generation (population
100, 15 episodes, SNN, the Moon by default) evaluated by the local ``BatchEvaluator`` and by
a ``RayEvaluator`` on a private loopback instance, both warm (a first generation builds the
envs and loads the kernels; its time is the warm-up). Reported: env steps per second of
each and their ratio; Ray's start-up and first-generation warm-up; a warm generation with
one worker SIGKILLed in its middle (the cost of a kill); the bytes shipped per generation;
and two single-thread worker processes against one two-thread worker (the prototype's
claim). Every Ray generation is checked bit for bit against the local one. ``--json``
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
from lowg_evolution.ray_evaluation import RayEvaluator, RaySession, set_loopback_environment
from lowg_rover_sim.cli import cli_errors
from lowg_rover_sim.tasks import make_task, TASKS
from lowg_snn_controller import make_policy


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m lowg_evolution.ray_bench',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--task', choices=TASKS, default='moon')
    p.add_argument('--arch', default='snn', choices=('snn', 'rnn', 'mlp'))
    p.add_argument('--population', type=int, default=100)
    p.add_argument('--episodes', type=int, default=15)
    p.add_argument('--steps', type=int, help="episode length cap (default: the task's)")
    p.add_argument('--threads', type=int, default=os.cpu_count(),
                   help='cores for both sides (default: all)')
    p.add_argument('--seed', type=int, default=0)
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
    if args.population < 1 or args.episodes < 1 or args.threads < 1:
        raise ValueError('--population, --episodes and --threads must be >= 1')
    set_loopback_environment()
    spec = make_task(args.task)
    policy = make_policy(args.arch, spec.obs_dim, spec.act_dim)
    genomes = policy.init_genomes(np.random.default_rng([args.seed, 11]), args.population)
    warm_seeds, seeds = (episode_seeds(args.seed, g, args.episodes) for g in (0, 1))
    figures = {'task': args.task, 'arch': args.arch, 'population': args.population,
               'episodes': args.episodes, 'threads': args.threads, 'steps': args.steps}

    def say(text):
        print(text, file=sys.stderr, flush=True)

    local = BatchEvaluator(args.task, policy, threads=args.threads, steps=args.steps)
    try:
        figures['local_first_generation_s'] = round(_timed(local, genomes, warm_seeds)[1], 3)
        expected, local_s = _timed(local, genomes, seeds)
    finally:
        local.close()
    steps = expected.env_steps
    figures.update(env_steps=steps, local_s=round(local_s, 3),
                   local_env_steps_per_s=round(steps / local_s, 1))
    say(f'local: {steps / local_s:,.0f} env steps/s ({local_s:.2f} s)')

    start = time.perf_counter()
    session = RaySession('local', cpus=args.threads)
    try:
        figures['ray_start_s'] = round(time.perf_counter() - start, 3)
        for label, workers, threads in (('ray', args.threads, 1),
                                        ('ray_one_worker', 1, args.threads)):
            start = time.perf_counter()
            kill, killed = [False], []

            def kill_once(evaluator, index, pid, node, kill=kill, killed=killed, first=workers):
                # the first slice handed out after the first round: mid-generation
                if kill[0] and not killed and index == first:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)

            evaluator = RayEvaluator(args.task, policy, session, steps=args.steps,
                                     workers=workers, threads_per_worker=threads,
                                     on_submit=kill_once)
            try:
                figures[f'{label}_workers_start_s'] = round(time.perf_counter() - start, 3)
                figures[f'{label}_first_generation_s'] = round(
                    _timed(evaluator, genomes, warm_seeds)[1], 3)
                before = evaluator.bytes_shipped
                result, warm_s = _timed(evaluator, genomes, seeds)
                if not _same(result, expected):
                    raise RuntimeError(f'{label}: results differ from the local evaluator')
                figures[f'{label}_s'] = round(warm_s, 3)
                figures[f'{label}_env_steps_per_s'] = round(steps / warm_s, 1)
                figures[f'{label}_bytes_per_generation'] = evaluator.bytes_shipped - before
                say(f'{label} ({workers} x {threads} thread(s)): {steps / warm_s:,.0f} env '
                    f'steps/s ({warm_s:.2f} s)')
                if label == 'ray':
                    kill[0] = True
                    result, kill_s = _timed(evaluator, genomes, seeds)
                    if not killed or not _same(result, expected):
                        raise RuntimeError('the generation with a worker killed differs')
                    figures['ray_killed_worker_generation_s'] = round(kill_s, 3)
                    figures['ray_kill_cost_s'] = round(kill_s - warm_s, 3)
                    say(f'ray, one worker SIGKILLed mid-generation: {kill_s:.2f} s')
            finally:
                evaluator.close()
    finally:
        session.close()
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
