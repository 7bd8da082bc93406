"""Wall time of one thesis-protocol epoch, extrapolated from a few generations (Table 16).

``python -m lowg_evolution.tools.epoch_bench [--generations 3] [--algo de] [--task moon]``

Runs ``--generations`` generations of the thesis protocol (population 100, 15 episodes of
up to 1000 steps, SNN, 2 threads) and times each. An epoch is 100 such generations plus
the re-test of the whole population on 30 episodes, which costs what two generations
cost (twice the episodes); so the estimate is ``mean generation time * 102``. It also
reports the environment steps per second the evaluation reached and, measured in the
same run, ``lowg-bench``'s batched env steps per second (1500 environments, open-loop
controls), and their ratio; the two drive different gaits, so the physics costs differ:
``physics_share_of_evolution_wall`` says which part of the run was physics (the rest:
the controllers, the optimizer, files). The rover standing on four legs costs more
physics per step than the benchmark's open-loop gait (more contacts), so the fair
yardstick is the physics limit of the same episodes: the first generation is evaluated
again on one thread, timing only the physics calls, and
``evaluation_to_same_episode_physics_limit`` compares the first generation's evaluation
rate with ``threads`` times that rate. The last line is JSON.

Measured through public APIs: ``Evolution(evaluator_factory=...)`` gets a
:class:`~lowg_evolution.evaluation.BatchEvaluator` whose envs are made by a
:class:`~lowg_evolution.tools.physics_timing.TimedMakeVec` (the physics time), and which
keeps the genomes and seeds of its first ``evaluate`` call (the first generation).
"""
import argparse
import json
import sys
import tempfile
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator
from lowg_evolution.evolution import Evolution
from lowg_evolution.optimizers import DEFAULT_OPTIMIZER
from lowg_evolution.run_config import load_run_config
from lowg_evolution.tools.bench import bench_round, make_envs
from lowg_evolution.tools.physics_timing import TimedMakeVec
from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_snn_controller.policy import DEFAULT_ARCHITECTURE


class FirstCallEvaluator(BatchEvaluator):
    """A :class:`BatchEvaluator` that keeps ``first = (genomes, seeds)`` of its first
    :meth:`evaluate` call (the first generation's new individuals and episodes)."""

    first = None

    def evaluate(self, genomes, seeds, **options):
        if self.first is None:
            self.first = (np.array(genomes, dtype=np.float64), np.array(seeds))
        return super().evaluate(genomes, seeds, **options)


def timed_evaluator_factory(timed: TimedMakeVec):
    """An ``Evolution(evaluator_factory=...)``: the default evaluator's settings, its envs
    made by ``timed``, the first call kept (:class:`FirstCallEvaluator`)."""
    def factory(task, policy, cfg):
        return FirstCallEvaluator(task, policy, threads=cfg.threads,
                                  reset_noise_scale=cfg.reset_noise_scale, steps=cfg.steps,
                                  env_factory=timed)

    return factory


def same_episode_physics_limit(config, policy, genomes, seeds, threads: int) -> float:
    """``threads`` x the one-thread physics rate of the episodes of ``genomes`` on
    ``seeds`` (the first generation's), in env steps/s."""
    timed = TimedMakeVec()
    evaluator = BatchEvaluator(config.task, policy, threads=1,
                               reset_noise_scale=config.reset_noise_scale, steps=config.steps,
                               env_factory=timed)
    try:
        evaluator.evaluate(genomes, seeds)
    finally:
        evaluator.close()
    return threads * timed.env_steps / timed.seconds


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='epoch_bench', description=__doc__.split('\n\n')[0])
    p.add_argument('--generations', type=int, default=3)
    p.add_argument('--algo', default=DEFAULT_OPTIMIZER)
    p.add_argument('--arch', default=DEFAULT_ARCHITECTURE)
    p.add_argument('--task', default=DEFAULT_TASK)
    p.add_argument('--threads', type=int, default=2)
    args = p.parse_args(argv)
    config = load_run_config(resource_path('config', 'evolve_thesis.yaml'), task=args.task,
                             algo=args.algo, arch=args.arch, generations=args.generations,
                             threads=args.threads)
    timed = TimedMakeVec()
    with tempfile.TemporaryDirectory() as out:
        evolution = Evolution(config, out, force=True,
                              evaluator_factory=timed_evaluator_factory(timed))
        t0 = time.perf_counter()
        evolution.run(progress=False)
        physics_share = timed.seconds / (time.perf_counter() - t0)
        import csv

        rows = list(csv.DictReader(open(f'{out}/history.csv')))
    walls = np.diff([0.0] + [float(r['wall_s']) for r in rows])
    steps = np.diff([0] + [int(r['env_steps']) for r in rows])
    per_generation = float(walls.mean())
    eval_rate = float(steps.sum() / walls.sum())
    first_rate = float(steps[0] / walls[0])
    same_limit = same_episode_physics_limit(config, evolution.policy,
                                            *evolution.evaluator.first, args.threads)
    multi, single, controls = make_envs(args.task, 1500, args.threads, 40, 0)
    bench = bench_round(multi, single, controls, 0)
    multi.close()
    single.close()
    bench_rate = bench.env_steps_per_s
    limit = args.threads * bench.single_mj_steps_per_s / multi.task.frame_skip
    result = {
        'generations_timed': len(rows), 'seconds_per_generation': round(per_generation, 2),
        'epoch_estimate_s': round(per_generation * 102, 1),
        'epoch_estimate_min': round(per_generation * 102 / 60, 1),
        'evaluation_env_steps_per_s': round(eval_rate, 1),
        'bench_env_steps_per_s': round(bench_rate, 1),
        'evaluation_to_bench': round(eval_rate / bench_rate, 3),
        'physics_limit_steps_per_s': round(limit, 1),
        'evaluation_to_physics_limit': round(eval_rate / limit, 3),
        'physics_share_of_evolution_wall': round(physics_share, 3),
        'first_generation_env_steps_per_s': round(first_rate, 1),
        'same_episode_physics_limit_steps_per_s': round(same_limit, 1),
        'evaluation_to_same_episode_physics_limit': round(first_rate / same_limit, 3),
        'mean_episode_steps': round(float(steps.sum()) / (len(rows) * 100 * 15), 1),
        'total_wall_s': round(time.perf_counter() - t0, 1),
    }
    print(f'{per_generation:.1f} s per generation ({eval_rate:,.0f} env steps/s, '
          f'{result["evaluation_to_bench"]:.0%} of lowg-bench\'s {bench_rate:,.0f}, '
          f'{result["evaluation_to_same_episode_physics_limit"]:.0%} of the physics limit '
          f'of the same episodes); '
          f'one epoch (100 generations + re-test) ~ {result["epoch_estimate_min"]} min')
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
