"""``lowg-bench``: batched simulation throughput against the physics limit.

Measured in one run, on the same model and the same controls:

1. ``env_steps_per_s``: control steps per second of ``make_vec(task, envs)`` driven by
   smooth open-loop controls (random-phase sinusoids, a gait-like pattern; episodes that
   end are autoreset, and that cost is counted).
2. the single-thread ``mj_step`` rate: the same environments, seeds and controls on a
   one-thread env, counting only the time spent inside the physics calls (the batch's
   calls on the rover path, the ``mj_step`` calls on the Gymnasium path).
3. ``physics_limit_steps_per_s`` = threads * single-thread mj_step rate / frame_skip,
   in control steps per second, and ``ratio_to_physics_limit`` = 1 / 3.
4. where the gap is: ``physics_calls_ratio_to_physics_limit`` (the rate of 1 counting
   only the time inside its physics calls, against 3: how the threads scale) and
   ``outside_physics_share`` (the share of 1's time spent between the physics calls).

Shared machines are noisy, and a slow moment lasts seconds: 1 and 2 step alternately, one
control step each in turn, so that both see the same machine. A round runs ``--steps``
such pairs from the same reset; the figures are those of the round with the median
ratio, and ``ratio_rounds`` lists every round's.

The rover's single-thread rate is also reported beside Ant-v5's, measured in the same run
(``--no-compare`` skips that). With ``--controller ARCH``, ``--rounds`` more rounds drive
the threaded env with that controller, as an evaluation does (100 individuals, each on
``envs / 100`` of the environments; the policy acts, then the physics steps: see
:func:`lowg_evolution.tools.policy_timing.closed_loop_round`), and
``controller_to_physics`` is the median policy step against the median physics control
step of the batch it drives (the median round; ``controller_to_physics_rounds`` lists
all). The physics cost depends on
the gait, so the open-loop rounds' physics step is reported beside it
(``controller_to_open_loop_physics``). The policy runs on one thread:
``controller_to_one_thread_physics`` sets it against the same physics on the one-thread
env (core time against core time). ``controller_step_hot_s`` is the policy step timed
alone, 50 in a row, caches warm. The last line is one JSON object (``--json``).

Everything is measured through public APIs: ``make_vec``, ``reset``/``step``, the
policies' ``step``, and the physics time counted by a
:class:`~lowg_evolution.tools.physics_timing.PhysicsTimer` around the env's backend (the
env counts nothing itself).
"""
import argparse
from dataclasses import dataclass
import json
import sys
import time

import numpy as np

from lowg_evolution.tools.physics_timing import PhysicsTimer
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped, UserError
from lowg_rover_sim.open_loop import open_loop_controls
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_rover_sim.tasks import BENCHMARK_TASKS, TASKS
from lowg_rover_sim.vec_env import make_vec
from lowg_snn_controller.policy import ARCHITECTURES


@dataclass
class Round:
    """One round's figures (see the module docstring)."""

    env_steps_per_s: float
    physics_share: float          # of the threaded env's time, inside its physics calls
    single_mj_steps_per_s: float  # the one-thread env's mj_step rate inside its calls
    physics_step_s: float         # mean control step of the threaded env


def bench_round(multi, single, controls: np.ndarray, seed: int) -> Round:
    """Step the threaded env ``multi`` and the one-thread env ``single`` alternately through
    ``controls`` (steps, n, act), both from ``reset(seed)``."""
    for env in (multi, single):
        env.reset(seed=seed)
        env.step(controls[0])  # warm up the threads
    multi_physics, single_physics = PhysicsTimer(multi), PhysicsTimer(single)
    wall = 0.0
    try:
        for k in range(1, controls.shape[0]):
            for env in ((multi, single) if k % 2 else (single, multi)):
                t0 = time.perf_counter()
                env.step(controls[k])
                if env is multi:
                    wall += time.perf_counter() - t0
    finally:
        multi_physics.remove()
        single_physics.remove()
    steps = controls.shape[0] - 1
    return Round(multi.num_envs * steps / wall, multi_physics.seconds / wall,
                 single_physics.mj_steps_per_s, wall / steps)


def median_round(rounds: list, figures: list[float]):
    """The round whose figure is the median of ``figures`` (one per round; the upper of
    the two middle ones for an even count)."""
    return rounds[int(np.argsort(figures)[len(figures) // 2])]


def make_envs(task: str, envs: int, threads: int, steps: int, seed: int):
    """Return (threaded env, one-thread env, controls (steps, envs, act))."""
    multi = make_vec(task, envs, seed=seed, num_threads=threads, autoreset=True)
    single = make_vec(task, envs, seed=seed, num_threads=1, autoreset=True)
    controls = open_loop_controls(np.random.default_rng(seed), steps, envs,
                                  multi.task.act_dim, multi.task.dt_s)
    return multi, single, controls


def controller_figures(arch: str, multi, single, args, open_loop_step_s: float) -> dict:
    """``--controller``: the policy step against the physics step of the batch it drives
    (see :func:`~lowg_evolution.tools.policy_timing.closed_loop_round`), over
    ``args.rounds`` rounds."""
    from lowg_evolution.tools.policy_timing import closed_loop_round, PolicyStepTimer
    from lowg_snn_controller import make_policy
    from lowg_snn_controller.layers import padded_rows

    individuals = 100 if args.envs % 100 == 0 else 1
    config = {'common': {'dtype': args.controller_dtype}} if args.controller_dtype else None
    policy = make_policy(arch, multi.task.obs_dim, multi.task.act_dim, config)
    rounds = [closed_loop_round(multi, single, policy, args.steps, args.seed, individuals)
              for _ in range(args.rounds)]
    shares = [r.policy_to_physics for r in rounds]
    median = median_round(rounds, shares)
    timer = PolicyStepTimer(policy, individuals, padded_rows(args.envs // individuals),
                            args.seed)
    hot_s = float(np.median([timer() for _ in range(50)]))
    return {
        'controller': arch, 'controller_dtype': str(policy.network.dtype),
        'controller_step_s': median.policy_step_s,
        'physics_control_step_s': median.physics_step_s,
        'controller_to_physics': round(median.policy_to_physics, 4),
        'controller_to_physics_rounds': [round(x, 4) for x in shares],
        'one_thread_physics_control_step_s': median.one_thread_step_s,
        'controller_to_one_thread_physics': round(
            median.policy_step_s / median.one_thread_step_s, 4),
        'controller_step_hot_s': hot_s,
        'open_loop_physics_control_step_s': open_loop_step_s,
        'controller_to_open_loop_physics': round(median.policy_step_s / open_loop_step_s, 4),
    }


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='lowg-bench', description=__doc__.split('\n\n')[0])
    parser.add_argument('--task', default=DEFAULT_TASK, choices=TASKS)
    parser.add_argument('--envs', type=int, default=1500,
                        help='batch size (default 1500 = 100 individuals x 15 episodes)')
    parser.add_argument('--threads', type=int, default=2, help='physics threads (default 2)')
    parser.add_argument('--steps', type=int, default=60, help='control steps to time')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rounds', type=int, default=3,
                        help='measurement rounds (default 3); the median round is reported')
    parser.add_argument('--controller', choices=tuple(ARCHITECTURES), default=None,
                        help='also time the policy step of this architecture driving the batch')
    parser.add_argument('--controller-dtype', choices=('float32', 'float64'), default=None,
                        help="the controller's arithmetic (default: controllers.yaml's)")
    parser.add_argument('--no-compare', action='store_true',
                        help='skip the Ant-v5 single-thread reference')
    parser.add_argument('--json', action='store_true', help='end with one JSON line')
    return parser


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    if args.envs < 1 or args.threads < 1 or args.steps < 2 or args.rounds < 1:
        raise UserError('--envs, --threads and --rounds must be >= 1 and --steps >= 2')
    multi, single, controls = make_envs(args.task, args.envs, args.threads, args.steps,
                                        args.seed)
    fs = multi.task.frame_skip
    rounds = [bench_round(multi, single, controls, args.seed) for _ in range(args.rounds)]
    ratios = [r.env_steps_per_s * fs / (args.threads * r.single_mj_steps_per_s)
              for r in rounds]
    median = median_round(rounds, ratios)
    rate, share, mj_rate = median.env_steps_per_s, median.physics_share, \
        median.single_mj_steps_per_s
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
        'ratio_rounds': [round(r, 4) for r in ratios],
    }
    print(f'{args.task}: {rate:,.0f} env steps/s with {args.threads} threads at a batch of '
          f'{args.envs}; physics limit {limit:,.0f} ({args.threads} x {mj_rate:,.0f} mj_step/s '
          f'/ {fs}); ratio {rate / limit:.3f} (rounds: {", ".join(f"{r:.3f}" for r in ratios)})')
    print(f'  the physics calls alone run at {rate / share / limit:.3f} of the limit; '
          f'{1 - share:.1%} of the time is spent between them')
    if args.controller:
        figures = controller_figures(args.controller, multi, single, args,
                                     median.physics_step_s)
        result.update(figures)
        print(f'{args.controller} ({figures["controller_dtype"]}) policy step at {args.envs} '
              f'rows, driving the batch: {figures["controller_step_s"] * 1e3:.2f} ms, after '
              f'each physics step of {figures["physics_control_step_s"] * 1e3:.2f} ms: '
              f'{100 * figures["controller_to_physics"]:.1f}% (rounds: '
              f'{", ".join(f"{100 * x:.1f}%" for x in figures["controller_to_physics_rounds"])})')
        print(f'  alone, caches warm: {figures["controller_step_hot_s"] * 1e3:.2f} ms; the '
              f'policy runs on one thread: against the same physics on one thread '
              f'({figures["one_thread_physics_control_step_s"] * 1e3:.2f} ms) '
              f'{100 * figures["controller_to_one_thread_physics"]:.1f}%; against the '
              f"open-loop gait's physics step above "
              f'({figures["open_loop_physics_control_step_s"] * 1e3:.2f} ms) '
              f'{100 * figures["controller_to_open_loop_physics"]:.1f}%')
    multi.close()
    single.close()
    if not args.no_compare:
        other = BENCHMARK_TASKS[-1] if args.task != BENCHMARK_TASKS[-1] else DEFAULT_TASK
        o_multi, o_single, o_controls = make_envs(other, 64, 1, 40, args.seed)
        o_mj = bench_round(o_multi, o_single, o_controls, args.seed).single_mj_steps_per_s
        o_multi.close()
        o_single.close()
        result[f'{other}_single_thread_mj_steps_per_s'] = round(o_mj, 1)
        print(f'single-thread mj_step/s, same run: {args.task} {mj_rate:,.0f}, '
              f'{other} {o_mj:,.0f}')
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
