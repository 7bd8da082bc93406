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
from pathlib import Path
import sys

import numpy as np

from lowg_rover_sim.bag import check_replaceable, STORAGES, write_gait_bag
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped, UserError
from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS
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
    gait: dict | None = None  # the episode's gait metrics (lowg_rover_sim.gait)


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


def gait_steps(policy, genome: np.ndarray, task: str, steps: int, seed: int, *,
               definition=None, reset_noise_scale=None, recorders: list | None = None):
    """Run ``genome`` on ``task`` for up to ``steps`` control steps from episode seed
    ``seed`` (the same loop as headless evaluation); after each step yield
    ``(env, efforts (act_dim,), reward, terminated)``. Ends with the episode.

    ``definition``: the task definition to run (a genome's recorded one; None: ``task``
    under the default fitness). ``recorders``: a list that gets the episode's
    :class:`~lowg_rover_sim.gait.GaitRecorder` (rover tasks), stepped as the gait runs."""
    from lowg_rover_sim.gait import GaitRecorder
    from lowg_rover_sim.tasks import RoverTask
    from lowg_rover_sim.vec_env import make_vec

    if steps < 1:
        raise UserError(f'--steps must be >= 1, got {steps}')
    target = task if definition is None or definition.is_default else definition
    env = make_vec(target, 1, num_threads=1, autoreset=False,
                   reset_noise_scale=reset_noise_scale)
    try:
        spec = env.task
        if (spec.obs_dim, spec.act_dim) != (policy.obs_dim, policy.act_dim):
            raise UserError(
                f"the genome's controller is built for observation {policy.obs_dim} / action "
                f'{policy.act_dim}, task {task!r} has {spec.obs_dim} / {spec.act_dim}')
        obs, _ = env.reset(seed=[int(seed)])
        recorder = None
        if recorders is not None and isinstance(spec, RoverTask):
            recorder = GaitRecorder(spec, env.buffers, 1)
            recorders.append(recorder)
        params = policy.unpack(np.asarray(genome, dtype=np.float64)[None])
        state = policy.initial_state(1, 1)
        for _ in range(steps):
            action, state = policy.step(params, state, obs.reshape(1, 1, -1))
            action = np.asarray(action, dtype=np.float64).reshape(1, -1)
            efforts = spec.action_to_effort(action)
            obs, reward, terminated, truncated, info = env.step(action)
            if recorder is not None:
                recorder.step(env.buffers, action, info['active'], terminated, truncated,
                              info['failure'])
            if not info['active'][0]:
                return
            yield env, efforts[0], float(reward[0]), bool(terminated[0])
            if env.episode_done[0]:
                return
    finally:
        env.close()


def run_gait(policy, genome: np.ndarray, task: str, steps: int, seed: int, *,
             definition=None, reset_noise_scale=None) -> Gait:
    """Run ``genome`` on a rover ``task`` (see :func:`gait_steps`), with telemetry taken
    each step and the episode's gait metrics (its ``distance_m`` is the last /odom x: the
    episode starts at x = 0)."""
    if task not in ROVER_TASKS + VARIANT_TASKS:
        raise UserError(f'bags are recorded for the rover tasks only '
                        f'({", ".join(ROVER_TASKS + VARIANT_TASKS)}), not {task!r}')
    frames, total, ended, fell, recorders = [], 0.0, False, False, []
    for env, efforts, reward, terminated in gait_steps(
            policy, genome, task, steps, seed, definition=definition,
            reset_noise_scale=reset_noise_scale, recorders=recorders):
        total += reward
        frames.append(telemetry_from_env(env, 0, efforts))
        ended, fell = bool(env.episode_done[0]), terminated
    gait = recorders[0].episodes()[0] if recorders else None
    return Gait(frames, total, ended, fell, task, int(seed), gait)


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
    parser.add_argument('--steps', type=int, default=DEFAULT_EPISODE_STEPS,
                        help='control steps to record at most (default %(default)s)')
    parser.add_argument('--seed', type=int, default=0, help='episode seed (default 0)')
    parser.add_argument('--out', required=True, help='bag directory to create')
    parser.add_argument('--storage', choices=tuple(STORAGES), default='mcap',
                        help='rosbag2 storage (default mcap)')
    parser.add_argument('--metrics', metavar='FILE.json',
                        help="also write the episode's gait metrics (lowg_rover_sim.gait) "
                        'as JSON (outside the bag directory)')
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
    from lowg_evolution.evaluate_cli import recorded_definition

    definition, noise = recorded_definition(record, task)
    gait = run_gait(policy, record.genome, task, args.steps, args.seed,
                    definition=definition, reset_noise_scale=noise)
    if not gait.frames:
        raise UserError('the episode recorded no control step')
    path = write_gait_bag(args.out, gait.frames, storage=args.storage,
                          robot_description=robot_description_for(task), force=args.force,
                          task=task)
    end = ('episode terminated' if gait.terminated else 'episode truncated'
           if gait.episode_ended else 'step limit')
    if gait.gait is not None:
        g = gait.gait
        print(f'gait: {g["verdict"]}, {g["distance_m"]:.3f} m forward at {g["speed_mps"]:.3f} '
              f'm/s, {g["energy_j"]:.1f} J, max tilt {g["max_tilt_rad"]:.2f} rad')
        if args.metrics:
            from lowg_evolution.run_files import write_json

            write_json(Path(args.metrics), {'task': task, 'seed': args.seed,
                                            'definition': definition.to_dict(), **g})
    print(f'recorded {len(gait.frames)} steps on {task} (seed {args.seed}, {end}), return '
          f'{gait.episode_return:.3f} -> {path} ({args.storage})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
