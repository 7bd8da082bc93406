"""``lowg-record``: run a genome's gait headless and write it as a rosbag2 bag.

    lowg-record --genome best.npz --task moon --steps 1000 --seed 0 --out gait_bag
                [--storage mcap|sqlite3] [--force]

``--force`` replaces an existing ``--out`` only if it is a bag (a directory holding
``metadata.yaml`` and nothing but ``.mcap`` / ``.db3`` files, what rosbag2 writes); a
directory holding anything else, or a plain file, is refused in one line.

The gait runs in a one-environment vector env (``make_vec(task, 1, autoreset=False)``,
``reset(seed=[seed])``) driven by the genome's policy, exactly as headless evaluation
runs it; the motors get ``task.action_to_effort(action)``. Recording stops after
``--steps`` control steps or when the episode ends. The bag's contents are described in
:mod:`lowg_rover_sim.bag`. The last line printed is a one-line summary.

A tool on top (``lowg_evolution.tools``): it drives the simulator with a controller, so it
knows both; the bag format and the telemetry it records are the simulator's own
(:mod:`lowg_rover_sim.bag`, :mod:`lowg_rover_sim.telemetry`). The executable stays
``ros2 run lowg_rover_sim record``.
"""
import argparse
from dataclasses import dataclass
import sys

import numpy as np

from lowg_rover_sim.bag import check_replaceable, STORAGES, write_gait_bag
from lowg_rover_sim.cli import cli_errors, ros_args_stripped, UserError
from lowg_rover_sim.resources import resource_path
from lowg_rover_sim.tasks import ROVER_TASKS, TASKS, VARIANT_TASKS
from lowg_rover_sim.telemetry import telemetry_from_env


@dataclass
class Gait:
    """A headless run of one genome: a Telemetry per control step, after the step."""

    frames: list
    episode_return: float
    episode_ended: bool   # the episode ended (terminated or truncated) in the last step
    terminated: bool      # it ended by a fall (body or wheel on the ground) or a failure
    task: str
    seed: int


def load_genome_for_task(path, task: str | None):
    """Load a genome file and its policy for ``task`` (None: the genome's own task).

    Returns (record, policy, task name). Raises GenomeFileError / UserError (one line) for
    a bad file, an unknown task, or a controller whose sizes do not fit the task.
    """
    from lowg_snn_controller import load_genome

    record = load_genome(path)
    task = task or record.task
    if task not in TASKS:
        raise UserError(f'unknown task {task!r}; valid tasks: {", ".join(TASKS)}')
    policy = record.policy()
    return record, policy, task


def gait_steps(policy, genome: np.ndarray, task: str, steps: int, seed: int):
    """Run ``genome`` on ``task`` for up to ``steps`` control steps from episode seed
    ``seed`` (the same loop as headless evaluation); after each step yield
    ``(env, efforts (act_dim,), reward, terminated)``. Ends with the episode."""
    from lowg_rover_sim.vec_env import make_vec

    if steps < 1:
        raise UserError(f'--steps must be >= 1, got {steps}')
    env = make_vec(task, 1, num_threads=1, autoreset=False)
    try:
        spec = env.task
        if (spec.obs_dim, spec.act_dim) != (policy.obs_dim, policy.act_dim):
            raise UserError(
                f"the genome's controller is built for observation {policy.obs_dim} / action "
                f'{policy.act_dim}, task {task!r} has {spec.obs_dim} / {spec.act_dim}')
        obs, _ = env.reset(seed=[int(seed)])
        params = policy.unpack(np.asarray(genome, dtype=np.float64)[None])
        state = policy.initial_state(1, 1)
        for _ in range(steps):
            action, state = policy.step(params, state, obs.reshape(1, 1, -1))
            action = np.asarray(action, dtype=np.float64).reshape(1, -1)
            efforts = spec.action_to_effort(action)
            obs, reward, terminated, _, info = env.step(action)
            if not info['active'][0]:
                return
            yield env, efforts[0], float(reward[0]), bool(terminated[0])
            if env.episode_done[0]:
                return
    finally:
        env.close()


def run_gait(policy, genome: np.ndarray, task: str, steps: int, seed: int) -> Gait:
    """Run ``genome`` on a rover ``task`` (see :func:`gait_steps`), with telemetry taken
    each step."""
    if task not in ROVER_TASKS + VARIANT_TASKS:
        raise UserError(f'bags are recorded for the rover tasks only '
                        f'({", ".join(ROVER_TASKS + VARIANT_TASKS)}), not {task!r}')
    frames, total, ended, fell = [], 0.0, False, False
    for env, efforts, reward, terminated in gait_steps(policy, genome, task, steps, seed):
        total += reward
        frames.append(telemetry_from_env(env, 0, efforts))
        ended, fell = bool(env.episode_done[0]), terminated
    return Gait(frames, total, ended, fell, task, int(seed))


def robot_description_for(task: str) -> str:
    """The URDF for the rover tasks; '' for the Gymnasium benchmarks (no URDF)."""
    if task in ROVER_TASKS + VARIANT_TASKS:
        return resource_path('urdf', 'rover.urdf').read_text()
    return ''


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='lowg-record', description='Run a genome headless and write a rosbag2 bag of '
        'the gait (/joint_states, /imu, /effort_controller/commands, /clock, /odom, /tf, '
        '/robot_description).')
    parser.add_argument('--genome', required=True, help='genome file (.npz)')
    parser.add_argument('--task', choices=TASKS, default=None,
                        help="task to run (default: the genome's task)")
    parser.add_argument('--steps', type=int, default=1000,
                        help='control steps to record at most (default 1000)')
    parser.add_argument('--seed', type=int, default=0, help='episode seed (default 0)')
    parser.add_argument('--out', required=True, help='bag directory to create')
    parser.add_argument('--storage', choices=tuple(STORAGES), default='mcap',
                        help='rosbag2 storage (default mcap)')
    parser.add_argument('--force', action='store_true',
                        help='replace an existing --out, if it is a bag (a directory of '
                        'metadata.yaml and .mcap/.db3 files); anything else is refused')
    return parser


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    check_replaceable(args.out, args.force)  # before the gait runs, and again at the end
    record, policy, task = load_genome_for_task(args.genome, args.task)
    if task != record.task:
        print(f'lowg-record: note: genome was evolved on {record.task!r}, running it on '
              f'{task!r}', file=sys.stderr)
    gait = run_gait(policy, record.genome, task, args.steps, args.seed)
    if not gait.frames:
        raise UserError('the episode recorded no control step')
    path = write_gait_bag(args.out, gait.frames, storage=args.storage,
                          robot_description=robot_description_for(task), force=args.force)
    end = ('episode terminated' if gait.terminated else 'episode truncated'
           if gait.episode_ended else 'step limit')
    print(f'recorded {len(gait.frames)} steps on {task} (seed {args.seed}, {end}), return '
          f'{gait.episode_return:.3f} -> {path} ({args.storage})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
