"""``lowg-evolve`` / ``ros2 run lowg_evolution evolve``: evolve a controller.

Headless and batched by default; ``--graph`` evaluates every individual through the ROS 2
sim and controller nodes instead. Settings come from a YAML preset (``--config``,
e.g. ``config/evolve_thesis.yaml`` or ``config/evolve_quick.yaml``) and then the flags,
one per run-config field (:mod:`lowg_evolution.run_flags`).

One run per directory: while it works the run holds an exclusive OS lock on ``--out``
(:mod:`lowg_evolution.run_lock`); another ``lowg-evolve`` there (fresh, ``--force`` or
``--resume``) is refused with one line naming its PID. ``--resume --generations N`` with
N below the generations already done is refused.
"""
import argparse
from pathlib import Path
import signal
import sys

from lowg_evolution.evolution import Evolution, read_checkpoint, RunDirError, saved_config
from lowg_evolution.run_config import load_run_config
from lowg_evolution.run_flags import (  # key_values: also the old import path's
    add_run_config_flags,
    key_values,
    mapping_flags,
    scalar_flags,
    with_overrides,
)
from lowg_evolution.run_lock import RunDirLock
from lowg_evolution.warp_check import check_warp
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped, UserError
from lowg_rover_sim.base.process_signals import handling

__all__ = ['build_parser', 'key_values', 'main', 'with_overrides']


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='lowg-evolve', description=__doc__.split('\n\n')[0])
    p.add_argument('--config', type=Path, help='YAML preset of run settings')
    add_run_config_flags(p)
    p.add_argument('--out', type=Path, default=Path('runs/latest'), help='run directory')
    p.add_argument('--resume', action='store_true',
                   help='continue the run in --out with its saved settings (flags given '
                   'override them; --generations may extend the run)')
    p.add_argument('--force', action='store_true', help='overwrite the run in --out')
    p.add_argument('--graph', action='store_true',
                   help='evaluate through the ROS 2 nodes (needs rclpy)')
    p.add_argument('--graphs', type=int, default=1,
                   help='with --graph: sim + controller pairs run side by side, each in a '
                   'namespace of its own (default 1; 2 uses two cores)')
    p.add_argument('--attach', action='store_true',
                   help='with --graph: drive the sim and controller already running (a '
                   'launch file) instead of starting them')
    p.add_argument('--ray', metavar='local|auto|HOST:PORT',
                   help='evaluate on Ray workers: a private instance on loopback (local), '
                   "the cluster `ray start` left here (auto) or a head's HOST:PORT; same "
                   "results as without (needs pip install '.[ray]')")
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def graph_factory(attach: bool, graphs: int = 1):
    def factory(task, policy, cfg):
        try:
            from lowg_evolution.graph_evaluator import GraphEvaluator
        except ImportError as error:
            raise UserError(f'--graph needs ROS 2 (rclpy): {error}') from None
        if not isinstance(task, str):
            raise UserError(f'--graph runs a task under the default fitness only; this run '
                            f'asks for {task}: run it headless (without --graph)')
        return GraphEvaluator(task, policy, reset_noise_scale=cfg.reset_noise_scale,
                              steps=cfg.steps, attach=attach, graphs=graphs)
    return factory


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    if args.resume and args.force:
        raise UserError('--resume and --force exclude each other')
    if args.ray and args.graph:
        raise UserError('--ray and --graph exclude each other')
    if args.attach and not args.graph:
        raise UserError('--attach needs --graph')
    if args.graphs != 1 and not args.graph:
        raise UserError('--graphs needs --graph')
    if not 1 <= args.graphs <= 64:
        raise UserError(f'--graphs must be in [1, 64], got {args.graphs}')
    if args.config is not None and args.config.is_dir():
        raise UserError(f'--config {args.config} is a directory, expected a YAML file of '
                        'run settings')
    with RunDirLock(args.out):  # before anything in --out is read: one run at a time
        return _main(args)


def _main(args) -> int:
    flags = scalar_flags(args)
    checkpoint = args.out / 'checkpoint.npz'
    saved = saved_config(checkpoint) if args.resume and args.config is None \
        and checkpoint.is_file() else None
    if saved is not None:  # continue with the settings the run's state matches
        config = load_run_config(None, **{**saved, **{k: v for k, v in flags.items()
                                                       if v is not None}})
    else:
        preset = args.config
        if args.resume and preset is None and (args.out / 'config.yaml').is_file():
            preset = args.out / 'config.yaml'  # continue with the run's own settings
        config = load_run_config(preset, **flags)
    config = with_overrides(config, **mapping_flags(args))
    try:
        return _run(args, config)
    except OSError as error:  # a full disk, a file that vanished: one line, no traceback
        if isinstance(error, (FileNotFoundError, PermissionError)):
            raise
        print(f'lowg-evolve: error: {error}', file=sys.stderr)
        return 1


class _CtrlC:
    """SIGINT raises KeyboardInterrupt and is remembered: one that Python swallows (it
    lands in a finalizer, 'Exception ignored in ...') still stops the run after the
    generation under way. While the evolution writes a generation's files it is only
    remembered, so the run stops once they agree (the history and the checkpoint)."""

    def __init__(self, evolution):
        self.evolution = evolution
        self.requested = False

    def __call__(self, signum, frame):
        self.requested = True
        if not self.evolution.saving:
            raise KeyboardInterrupt


def _check_resume_generations(out: Path, config) -> None:
    """Refuse (one line) a resume asking for fewer generations than its checkpoint holds;
    a checkpoint that does not read is the evolution's to report."""
    try:
        done = int(read_checkpoint(out / 'checkpoint.npz')['generation'])
    except (RunDirError, ValueError, TypeError, OSError):
        return
    if config.generations < done:
        raise RunDirError(f'--generations {config.generations} is below the {done} '
                          f'generations already done in {out}; resume with --generations '
                          f'{done} or more, or start a new run in another --out')


def _run(args, config) -> int:
    if args.resume:
        _check_resume_generations(args.out, config)
    check_warp(config.physics, config.device, 'lowg-evolve',
               {'--graph': args.graph, '--ray': bool(args.ray)})
    factory = graph_factory(args.attach, args.graphs) if args.graph else None
    if args.ray:  # Ray is imported only here
        from lowg_evolution.ray_evaluation import ray_evaluator_factory, stderr_note
        factory = ray_evaluator_factory(args.ray, progress=stderr_note)
    evolution = Evolution(config, args.out, resume=args.resume, force=args.force,
                          evaluator_factory=factory)
    ctrl_c = _CtrlC(evolution)
    try:  # not where SIGINT is ignored or handled otherwise, nor outside the main thread
        with handling(ctrl_c, (signal.SIGINT,), only_over=(signal.default_int_handler,)):
            result = evolution.run(progress=not args.no_progress,
                                   should_stop=lambda: ctrl_c.requested)
    except KeyboardInterrupt:
        print(f'\nstopped; the last finished generation is checkpointed in {args.out}. '
              f'Continue with: lowg-evolve --out {args.out} --resume', file=sys.stderr)
        return 130
    if evolution.repaired:
        print(f'repaired from the checkpoint: {", ".join(evolution.repaired)}',
              file=sys.stderr)
    final = result.final
    print(f'{result.generations_done} generations; best fitness {result.best_fitness:.2f}'
          + (' (stopped early: an epoch did not improve)' if result.stopped_early else ''))
    print(f'final test on {final["episodes"]} episodes: median {final["median"]:.2f}, '
          f'mean {final["mean"]:.2f}, std {final["std"]:.2f}')
    print(f'run directory: {result.out_dir} (best.npz, history.csv, fitness.png, final.json)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
