"""Env steps per second of a generation on MuJoCo Warp, against the physics alone.

``python -m lowg_evolution.tools.gpu_bench --device cuda [--population 100 --episodes 15
--steps 1000] [--mujoco]``

One generation of the thesis' shape (``--population`` random genomes of ``--arch`` x
``--episodes`` episodes of up to ``--steps`` control steps on ``--task``, default SNN on the
Moon, 100 x 15 x 1000) is evaluated on Warp's ``--device`` as ``lowg-evolve --physics
warp`` evaluates it: one batch of P x E worlds, controllers on the host. Then the same
worlds (the same initial states) are stepped ``--steps`` times with zero efforts and no
controller: the physics-only rate of those worlds on that device. Printed: both rates in
env steps/s, their ratio, and the time an epoch of this shape would take at the
evaluation's rate (100 generations plus the re-test on twice the episodes: 102
generations' worth of env steps, the episodes as long as this generation's; at the
default shape, the thesis epoch). ``--mujoco`` adds the same generation
on MuJoCo C (this machine's cores), measured in the same run. The first Warp call
compiles or loads the kernels; a warm-up control step is run and not timed. The last line
is JSON (``--json``: only it).
"""
import argparse
import json
import sys
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_evolution.run_config import RunConfig
from lowg_evolution.tools.physics_timing import TimedMakeVec
from lowg_evolution.warp_check import check_warp
from lowg_rover_sim.base.cli import cli_errors, UserError
from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_rover_sim.vec_env import make_vec
from lowg_snn_controller.policy import ARCHITECTURES, DEFAULT_ARCHITECTURE, make_policy

THESIS = RunConfig()
"""The thesis protocol's defaults: the generation's shape (4.4)."""
EPOCH_GENERATIONS = 102
"""A thesis epoch in generations' worth of env steps: 100, plus the re-test of the whole
population on twice the episodes (thesis 4.4)."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m lowg_evolution.tools.gpu_bench',
                                description=__doc__.split('\n\n')[0])
    p.add_argument('--device', default='cuda', help='cpu (for tests), cuda or cuda:N '
                   '(default: cuda)')
    p.add_argument('--task', default=DEFAULT_TASK)
    p.add_argument('--arch', default=DEFAULT_ARCHITECTURE, choices=tuple(ARCHITECTURES))
    p.add_argument('--population', type=int, default=THESIS.population)
    p.add_argument('--episodes', type=int, default=THESIS.episodes)
    p.add_argument('--steps', type=int, default=DEFAULT_EPISODE_STEPS)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--mujoco', action='store_true',
                   help='also time the generation on MuJoCo C, in the same run')
    p.add_argument('--threads', type=int, help='MuJoCo C threads with --mujoco (default: all)')
    p.add_argument('--json', action='store_true', help='print only the JSON line')
    return p


def _generation(task, policy, genomes, seeds, steps, **physics) -> dict:
    timed = TimedMakeVec()
    evaluator = BatchEvaluator(task, policy, steps=steps, env_factory=timed, **physics)
    try:
        t0 = time.perf_counter()
        result = evaluator.evaluate(genomes, seeds)
        wall = time.perf_counter() - t0
    finally:
        evaluator.close()
    env_steps = result.env_steps
    return {'env_steps': env_steps, 'wall_s': wall, 'env_steps_per_s': env_steps / wall,
            'physics_s': timed.seconds, 'mean_episode_steps': float(result.lengths.mean()),
            'median_fitness': float(np.median(result.fitness()))}


def _physics_only(task, seeds, population, steps, device) -> dict:
    """The same worlds, zero efforts, every world stepped ``steps`` times."""
    env = make_vec(task, population * seeds.size, autoreset=False, physics='warp',
                   device=device)
    try:
        env.reset(seed=np.tile(seeds, population).tolist())
        zeros = np.zeros((env.num_envs, env.task.act_dim))
        env.physics.step(zeros, None, env.buffers)  # warm-up: kernels, CUDA graph
        t0 = time.perf_counter()
        for _ in range(steps):
            env.physics.step(zeros, None, env.buffers)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    return {'env_steps': env.num_envs * steps, 'wall_s': wall,
            'env_steps_per_s': env.num_envs * steps / wall}


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    for name in ('population', 'episodes', 'steps'):
        if getattr(args, name) < 1:
            raise UserError(f'--{name} must be >= 1, got {getattr(args, name)}')
    device = check_warp('warp', args.device, 'gpu_bench', {})
    from lowg_rover_sim.tasks import make_task

    spec = make_task(args.task)
    policy = make_policy(args.arch, spec.obs_dim, spec.act_dim)
    genomes = policy.init_genomes(np.random.default_rng([args.seed, 7]), args.population)
    seeds = episode_seeds(args.seed, 0, args.episodes)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, flush=True))
    say(f'{args.arch} on {args.task}: {args.population} x {args.episodes} episodes of up to '
        f'{args.steps} steps on Warp {device}')
    # loads the kernels before anything is timed
    _generation(args.task, policy, genomes[:1], seeds[:1], 2, physics='warp', device=device)
    warp = _generation(args.task, policy, genomes, seeds, args.steps, physics='warp',
                       device=device)
    say(f"generation: {warp['env_steps_per_s']:,.0f} env steps/s ({warp['wall_s']:.1f} s)")
    physics = _physics_only(args.task, seeds, args.population, args.steps, device)
    say(f"physics only, the same worlds: {physics['env_steps_per_s']:,.0f} env steps/s")
    ratio = warp['env_steps_per_s'] / physics['env_steps_per_s']
    epoch_s = (EPOCH_GENERATIONS * args.population * args.episodes
               * warp['mean_episode_steps'] / warp['env_steps_per_s'])
    thesis = (args.population, args.episodes, args.steps) == (
        THESIS.population, THESIS.episodes, DEFAULT_EPISODE_STEPS)
    say(f'ratio {ratio:.2f}; {"a thesis epoch" if thesis else "an epoch of this shape"} '
        f'at this rate: {epoch_s / 60:.1f} min')
    out = {'device': device, 'task': args.task, 'arch': args.arch,
           'population': args.population, 'episodes': args.episodes, 'steps': args.steps,
           'warp_generation': warp, 'warp_physics_only': physics,
           'generation_to_physics_only': ratio, 'epoch_s': epoch_s, 'thesis_shape': thesis}
    if args.mujoco:
        mujoco = _generation(args.task, policy, genomes, seeds, args.steps,
                             threads=args.threads)
        out['mujoco_generation'] = mujoco
        out['warp_to_mujoco'] = warp['env_steps_per_s'] / mujoco['env_steps_per_s']
        say(f"MuJoCo C, the same generation: {mujoco['env_steps_per_s']:,.0f} env steps/s "
            f"(Warp / MuJoCo C: {out['warp_to_mujoco']:.2f})")
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
