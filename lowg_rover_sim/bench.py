"""``lowg-bench``: batched simulation throughput against the physics limit.

Measured in one run, on the same model and the same controls:

1. ``env_steps_per_s``: control steps per second of ``make_vec(task, envs)`` driven by
   smooth open-loop controls (random-phase sinusoids, a gait-like pattern; episodes that
   end are autoreset, and that cost is counted).
2. the single-thread ``mj_step`` rate: the same environments, seeds and controls on a
   one-thread env, counting only the time spent inside the physics calls (the rollout
   calls on the rover path, the ``mj_step`` calls on the Gymnasium path).
3. ``physics_limit_steps_per_s`` = threads * single-thread mj_step rate / frame_skip,
   in control steps per second, and ``ratio_to_physics_limit`` = 1 / 3.
4. where the gap is: ``physics_calls_ratio_to_physics_limit`` (the rate of 1 counting
   only the time inside its physics calls, against 3: how the threads scale) and
   ``outside_physics_share`` (the share of 1's time spent between the physics calls).

Shared machines are noisy: 1 and 2 are measured in ``--rounds`` alternating rounds and
each figure is the best of its rounds, so that a slow moment hits both alike.

The rover's single-thread rate is also reported beside Ant-v5's, measured in the same run
(``--no-compare`` skips that). With ``--controller ARCH`` the time of one batched policy
step at the same batch is printed beside the time of one physics control step (the
median step of each round, the best of the rounds, like the other figures).
The last line is one JSON object (``--json``).
"""
import argparse
import json
import sys
import time

import numpy as np

from lowg_rover_sim.cli import cli_errors, ros_args_stripped
from lowg_rover_sim.tasks import TASKS
from lowg_rover_sim.vec_env import make_vec


def open_loop_controls(rng: np.random.Generator, steps: int, n: int, act_dim: int,
                       dt_s: float) -> np.ndarray:
    """(steps, n, act_dim) smooth controls in [-0.6, 0.6]: sinusoids of 0.5-2 Hz."""
    freq = rng.uniform(0.5, 2.0, (1, n, act_dim))
    phase = rng.uniform(0, 2 * np.pi, (1, n, act_dim))
    t = np.arange(steps)[:, None, None] * dt_s
    return 0.6 * np.sin(2 * np.pi * freq * t + phase)


def time_env(env, controls, seed: int) -> tuple[float, float]:
    """(env steps per second, share of that time inside the physics calls) of ``env``
    stepped through ``controls`` (steps, n, act); the rest of the time is this thread's
    numpy work between the physics calls."""
    env.reset(seed=seed)
    env.step(controls[0])  # warm up the thread pool
    inside = env.physics_seconds
    t0 = time.perf_counter()
    for k in range(1, controls.shape[0]):
        env.step(controls[k])
    wall = time.perf_counter() - t0
    return env.num_envs * (controls.shape[0] - 1) / wall, (env.physics_seconds - inside) / wall


def single_thread_mj_step_rate(task: str, envs: int, controls: np.ndarray, seed: int) -> float:
    """mj_step calls per second of one physics thread: the same environments, seeds and
    controls on a one-thread env, counting only the time spent inside the physics calls."""
    env = make_vec(task, envs, seed=seed, num_threads=1, autoreset=True)
    env.reset(seed=seed)
    env.step(controls[0])
    env.mj_steps, env.physics_seconds = 0, 0.0
    for k in range(1, controls.shape[0]):
        env.step(controls[k])
    rate = env.mj_steps / env.physics_seconds
    env.close()
    return rate


def measure_env(task: str, envs: int, threads: int, steps: int, seed: int):
    """Return (env_steps_per_s, physics_share, controls, env) for the batched run."""
    env = make_vec(task, envs, seed=seed, num_threads=threads, autoreset=True)
    controls = open_loop_controls(np.random.default_rng(seed), steps, envs, env.task.act_dim,
                                  env.task.dt_s)
    return *time_env(env, controls, seed), controls, env


def time_controller(arch: str, env, envs: int) -> float | None:
    """Seconds per batched policy step at ``envs`` rows (100 individuals x the rest), as
    the evaluator runs it: the episode axis padded to whole 8-row gemm blocks (15 -> 16)."""
    try:
        from lowg_snn_controller import make_policy
        from lowg_snn_controller.bench import time_policy_step
        from lowg_snn_controller.layers import padded_rows
    except ImportError:
        return None
    individuals = 100 if envs % 100 == 0 else 1
    policy = make_policy(arch, env.task.obs_dim, env.task.act_dim)
    return time_policy_step(policy, individuals, padded_rows(envs // individuals))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lowg-bench', description=__doc__.split('\n\n')[0])
    parser.add_argument('--task', default='moon', choices=TASKS)
    parser.add_argument('--envs', type=int, default=1500,
                        help='batch size (default 1500 = 100 individuals x 15 episodes)')
    parser.add_argument('--threads', type=int, default=2, help='physics threads (default 2)')
    parser.add_argument('--steps', type=int, default=60, help='control steps to time')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rounds', type=int, default=3,
                        help='alternating measurement rounds; the best of each is reported')
    parser.add_argument('--controller', choices=('snn', 'rnn', 'mlp'), default=None,
                        help='also time one batched policy step of this architecture')
    parser.add_argument('--no-compare', action='store_true',
                        help='skip the Ant-v5 single-thread reference')
    parser.add_argument('--json', action='store_true', help='end with one JSON line')
    return parser


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    if args.envs < 1 or args.threads < 1 or args.steps < 2 or args.rounds < 1:
        raise ValueError('--envs, --threads and --rounds must be >= 1 and --steps >= 2')
    rate, share, controls, env = measure_env(args.task, args.envs, args.threads, args.steps,
                                             args.seed)
    mj_rate = single_thread_mj_step_rate(args.task, args.envs, controls, args.seed)
    policy_s = time_controller(args.controller, env, args.envs) if args.controller else None
    for _ in range(args.rounds - 1):
        round_rate, round_share = time_env(env, controls, args.seed)
        if round_rate > rate:
            rate, share = round_rate, round_share
        mj_rate = max(mj_rate, single_thread_mj_step_rate(args.task, args.envs, controls,
                                                          args.seed))
        if policy_s is not None:
            policy_s = min(policy_s, time_controller(args.controller, env, args.envs))
    fs = env.task.frame_skip
    limit = args.threads * mj_rate / fs
    result = {
        'task': args.task, 'envs': args.envs, 'threads': args.threads,
        'env_steps_per_s': round(rate, 1),
        'physics_limit_steps_per_s': round(limit, 1),
        'ratio_to_physics_limit': round(rate / limit, 4),
        'mj_steps_per_control_step': fs,
        'single_thread_mj_steps_per_s': round(mj_rate, 1),
        # where the gap to the limit is: the physics calls themselves on `threads` threads
        # (their rate against the limit) and the numpy work between them (its share)
        'physics_calls_ratio_to_physics_limit': round(rate / share / limit, 4),
        'outside_physics_share': round(1.0 - share, 4),
    }
    print(f'{args.task}: {rate:,.0f} env steps/s with {args.threads} threads at a batch of '
          f'{args.envs}; physics limit {limit:,.0f} ({args.threads} x {mj_rate:,.0f} mj_step/s '
          f'/ {fs}); ratio {rate / limit:.3f}')
    print(f'  the physics calls alone run at {rate / share / limit:.3f} of the limit; '
          f'{1 - share:.1%} of the time is spent between them')
    if args.controller:
        if policy_s is not None:
            physics_s = args.envs / rate
            result.update(controller=args.controller, controller_step_s=policy_s,
                          physics_control_step_s=physics_s,
                          controller_to_physics=round(policy_s / physics_s, 4))
            print(f'{args.controller} policy step at {args.envs} rows: {policy_s * 1e3:.2f} ms; '
                  f'physics control step: {physics_s * 1e3:.2f} ms '
                  f'({100 * policy_s / physics_s:.1f}%)')
    env.close()
    if not args.no_compare:
        other = 'ant' if args.task != 'ant' else 'moon'
        _, _, o_controls, o_env = measure_env(other, 64, 1, 40, args.seed)
        o_env.close()
        o_mj = single_thread_mj_step_rate(other, 64, o_controls, args.seed)
        result[f'{other}_single_thread_mj_steps_per_s'] = round(o_mj, 1)
        print(f'single-thread mj_step/s, same run: {args.task} {mj_rate:,.0f}, '
              f'{other} {o_mj:,.0f}')
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
