"""``lowg-study`` / ``ros2 run lowg_evolution study``: run, follow and report a study.

    lowg-study run config/studies/low_gravity.yaml --preset quick --out studies/lowg
    lowg-study run config/studies/low_gravity.yaml --preset quick --out studies/lowg \
        --ray HEAD:6379 --jobs 8 --threads 8   # 8 runs at a time on a Ray cluster
    lowg-study status studies/lowg
    lowg-study report studies/lowg        # studies/lowg/report.md, results.csv, *.png
    lowg-study verify docs/results/low_gravity-quick --run moon-snn-de-s0  # bit for bit

A study (``config/studies/*.yaml``, :mod:`lowg_evolution.study.spec`) is many lowg-evolve
runs; ``run`` evolves them under ``DIR/runs/<name>`` (crash-safe: the same command after
any interruption skips the finished runs and resumes the interrupted one), ``status``
says what is done, running and pending with the time left, ``report`` writes the thesis'
tables, Welch's t-tests and figures from the runs' own files (and runs.json, what produced
each run), ``verify`` regenerates runs of a report and compares them with its results.csv,
bit for bit (:mod:`lowg_evolution.study.verify`; exit 0 only when all match).
"""
import argparse
from pathlib import Path
import shlex
import sys

from lowg_evolution.study.progress import format_seconds, study_status
from lowg_evolution.study.records import read_manifest
from lowg_evolution.study.runner import run_study
from lowg_evolution.study.spec import load_study
from lowg_evolution.warp_check import check_warp
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped
from lowg_rover_sim.config import PHYSICS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='lowg-study', description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run (or continue) every run of a study preset')
    run.add_argument('study', type=Path, help='study file, e.g. config/studies/low_gravity.yaml')
    run.add_argument('--preset', required=True, help="thesis, quick, smoke or the study's own")
    run.add_argument('--out', type=Path, required=True, help='study directory')
    run.add_argument('--jobs', type=int, default=1, help='runs at a time (default 1)')
    run.add_argument('--threads', type=int,
                     help='physics threads in all, split between the jobs (default: all cores)')
    run.add_argument('--no-progress', action='store_true', help='no progress bars')
    run.add_argument('--physics', choices=PHYSICS,
                     help="evaluate every run's generations on this physics (default: the "
                     "study's, MuJoCo C; warp: MuJoCo Warp, the 'gpu' extra; final tests stay "
                     'on MuJoCo C)')
    run.add_argument('--device', help='with --physics warp: cpu (for tests), cuda or cuda:N')
    run.add_argument('--ray', metavar='local|auto|HOST:PORT',
                     help='run the runs as tasks on Ray: a private instance on loopback '
                     "(local), the cluster `ray start` left here (auto) or a head's HOST:PORT; "
                     'run directories must be on storage every node sees; same results as '
                     "without (needs pip install '.[ray]')")
    status = sub.add_parser('status', help='done / running / pending per run, time left')
    status.add_argument('out', type=Path, help='study directory')
    report = sub.add_parser('report', help='write DIR/report.md, results.csv and figures')
    report.add_argument('out', type=Path, help='study directory')
    verify = sub.add_parser('verify', help='regenerate runs of a report and compare them '
                            'with its results.csv, bit for bit (exit 0: all match)')
    verify.add_argument('report', type=Path,
                        help='study or report directory holding runs.json and results.csv')
    which = verify.add_mutually_exclusive_group(required=True)
    which.add_argument('--run', action='append', metavar='NAME',
                       help='a run to verify (repeatable)')
    which.add_argument('--sample', type=int, metavar='K',
                       help='verify K finished runs drawn at random (see --seed)')
    which.add_argument('--all', action='store_true', help='verify every finished run')
    verify.add_argument('--seed', type=int, default=0, help='seed of --sample (default 0)')
    verify.add_argument('--threads', type=int,
                        help='physics threads (default: all cores; results do not depend '
                        'on it)')
    verify.add_argument('--keep', type=Path, metavar='DIR',
                        help='regenerate the runs under DIR and keep them (default: a '
                        'temporary directory)')
    verify.add_argument('--no-progress', action='store_true', help='no progress bars')
    return p


def print_status(out: Path) -> int:
    rows = study_status(out)
    jobs = max(1, int(read_manifest(out).get('jobs', 1)))
    width = max(len(r['name']) for r in rows) if rows else 4
    left = 0.0
    counts = {}
    for row in rows:
        counts[row['state']] = counts.get(row['state'], 0) + 1
        detail = f'{row["generations"]}/{row["of"]} generations'
        if row['state'] in ('running', 'pending', 'damaged'):
            detail += f', {format_seconds(row["seconds_left"])} left'
            left += row['seconds_left']
        if row['error']:
            detail += f': {row["error"]}'
        print(f'{row["name"]:<{width}}  {row["state"]:<8} {detail}')
    summary = ', '.join(f'{counts.get(s, 0)} {s}' for s in ('done', 'running', 'failed',
                                                          'pending')) + (
        f', {counts["damaged"]} damaged' if counts.get('damaged') else '')
    print(f'{len(rows)} runs: {summary}; about {format_seconds(left / jobs)} left ({jobs} at '
          'a time, at the rates the runs measured)')
    return 0


@cli_errors
def main(argv=None) -> int:
    args = build_parser().parse_args(ros_args_stripped(argv))
    try:
        return _command(args, argv)
    except OSError as error:  # a full disk, say: one line, as lowg-evolve says it
        if isinstance(error, (FileNotFoundError, PermissionError)):
            raise  # cli_errors' one line, exit 2
        text = str(error) if 'cannot write' in str(error) else (
            f'cannot write in {args.out if args.command != "verify" else args.report}: '
            f'{error.strerror or error}' + (f' ({error.filename})' if error.filename else ''))
        print(f'lowg-study: error: {text}', file=sys.stderr)
        return 1


def _command(args, argv) -> int:
    if args.command == 'run':
        study = load_study(args.study)
        study.runs(args.preset)  # the preset is checked before anything is written
        args.device = check_warp(args.physics, args.device, 'lowg-study',
                                 {'--ray': bool(args.ray)})
        for what in study.empty_in(args.preset):
            print(f'lowg-study: note: the {what} matches no run of preset {args.preset}; '
                  'the report shows it empty', file=sys.stderr)
        command = 'lowg-study ' + ' '.join(shlex.quote(a) for a in (
            sys.argv[1:] if argv is None else argv))
        return run_study(study, args.preset, args.out, jobs=args.jobs, threads=args.threads,
                         progress=not args.no_progress, command=command, ray=args.ray,
                         physics=args.physics, device=args.device)
    if args.command == 'status':
        return print_status(args.out)
    if args.command == 'verify':
        from lowg_evolution.study.verify import verify

        return verify(args.report, names=args.run, sample=args.sample, seed=args.seed,
                      every=args.all, threads=args.threads, keep=args.keep,
                      progress=False if args.no_progress else None)
    from lowg_evolution.study.report import write_report

    path = write_report(args.out)
    print(f'wrote {path} (and results.csv, timing.csv, figures in {args.out})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
