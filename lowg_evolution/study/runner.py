"""``lowg-study run``: a study's runs, one after another or N at a time.

Each run is an ordinary lowg-evolve run directory ``DIR/runs/<name>``, evolved by a worker
subprocess (:mod:`lowg_evolution.study.worker`) from ``DIR/configs/<name>.yaml``.
Crash-safe: a run is done when its final.json is there and its config.yaml matches the
study's; anything else is started again, resumed from its checkpoint, which lowg-evolve
continues to the same results, bit for bit, as an uninterrupted run. A killed
``lowg-study`` takes its workers with it (they die with their parent), and the same
command started again carries on. A failed run is recorded in ``DIR/failures.json`` with
its error; the others go on.

With ``ray`` (``--ray local|auto|HOST:PORT``) each run is a Ray task instead of a local
subprocess (:mod:`lowg_evolution.study.launch`): the task starts the same worker on
whichever node has ``threads`` CPUs free, so results are the same as without Ray. The run
directories must be on storage that every node sees at the same path (with ``--ray
local``: this machine). A task whose worker process or node dies is retried and resumes
from the checkpoint; a killed driver takes its tasks with it (Ray ends a dead driver's
tasks, and the worker dies with its Ray worker process), and the same command resumes as
ever. Ray is imported only when ``ray`` is given. The time estimate printed before the
runs start, and ``lowg-study status``: :mod:`lowg_evolution.study.progress`.
"""
import fcntl
import os
from pathlib import Path
import shlex
import subprocess
import sys
import time

from lowg_evolution.run_files import write_json
from lowg_evolution.study import records
from lowg_evolution.study.launch import connect_ray, RAY_TASK_RETRIES, RayRun, start_local
from lowg_evolution.study.progress import estimate, format_seconds
from lowg_evolution.study.records import StudyError
from lowg_evolution.study.spec import RunSpec, Study
from lowg_evolution.study.worker import run_here


def _lock_study(out: Path):
    lock = open(out / '.study.lock', 'w')  # noqa: SIM115 - held while the study runs
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise StudyError(f'another lowg-study run is working in {out}; wait for it or use '
                         'another --out') from None
    return lock


def _check_out(out: Path, study: Study, preset: str, specs: list[RunSpec]) -> None:
    manifest_path = out / records.MANIFEST
    if manifest_path.is_file():
        try:
            old = records.read_manifest(out)
        except records.DamagedFileError as error:  # written again below
            records.warn(f'{error.path} is damaged ({error.reason}); writing it again from '
                         f'{study.path} preset {preset} (each finished run is checked '
                         'against it)')
            old = {'study': study.name, 'preset': preset}
        if old.get('study') != study.name or old.get('preset') != preset:
            raise StudyError(f'{out} holds study {old.get("study")!r} preset '
                             f'{old.get("preset")!r}; use another --out for {study.name!r} '
                             f'preset {preset!r}')
    for spec in specs:
        directory = records.run_dir(out, spec.name)
        saved = records.saved_config(directory)
        if records.final_result(directory) is not None and saved != spec.config:
            raise StudyError(f'{directory} holds a finished run with other settings than the '
                             'study gives; use another --out')


def _last_error(log: Path, code: int) -> str:
    try:
        text = log.read_text(encoding='utf-8', errors='replace')
    except OSError:
        text = ''
    lines = [line.strip() for chunk in text.split('\n') for line in chunk.split('\r')]
    lines = [line for line in lines if line]
    for line in reversed(lines):
        if 'error' in line.lower():
            return line
    return lines[-1] if lines else f'exit status {code}'


def run_study(study: Study, preset: str, out: Path, *, jobs: int = 1,
              threads: int | None = None, progress: bool = True, command: str = '',
              ray: str | None = None, physics: str | None = None,
              device: str | None = None) -> int:
    """Run every run of ``preset`` not yet done; 0 when all are done, 1 when any failed.
    ``ray``: run them as tasks on that Ray cluster (``local``, ``auto`` or ``HOST:PORT``).
    ``physics``/``device``: every run's (``RunConfig.physics``), over the study's."""
    specs = study.runs(preset)
    if physics is not None:
        specs = [spec.on_physics(physics, device) for spec in specs]
    if jobs < 1:
        raise StudyError(f'--jobs must be >= 1, got {jobs}')
    if threads is not None and threads < 1:
        raise StudyError(f'--threads must be >= 1, got {threads}')
    if ray is not None:
        from lowg_evolution.ray_evaluation import preflight

        preflight(ray)  # a malformed address, no cluster, an unreachable one: before any write
    total_threads = threads or os.cpu_count() or 1
    per_job = max(1, total_threads // jobs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lock = _lock_study(out)
    try:
        _check_out(out, study, preset, specs)
        write_json(out / records.MANIFEST, {
            'study': study.name, 'study_file': str(study.path), 'preset': preset,
            'command': command, 'jobs': jobs, 'definition': study.data,
            'runs': [records.manifest_entry(s) for s in specs]})
        (out / 'configs').mkdir(exist_ok=True)
        (out / 'logs').mkdir(exist_ok=True)
        (out / 'runs').mkdir(exist_ok=True)
        pending = [s for s in specs
                   if not records.is_done(records.run_dir(out, s.name), s.config)]
        print(f'{study.name} ({preset}): {len(specs)} runs, {len(specs) - len(pending)} done, '
              f'{len(pending)} to run, {jobs} at a time with {per_job} physics thread(s) each',
              flush=True)
        if not pending:
            return 0 if not records.read_failures(out) else 1
        if ray is None:
            return _estimate_and_run(out, specs, pending, jobs, per_job, progress)
        session = connect_ray(ray, cpus=total_threads, per_job=per_job)
        try:
            task = session.ray.remote(max_retries=RAY_TASK_RETRIES)(run_here)
            return _estimate_and_run(out, specs, pending, jobs, per_job, progress,
                                     start=lambda *a: RayRun(session.ray, task, *a))
        finally:
            session.close()
    finally:
        lock.close()


def _estimate_and_run(out: Path, specs: list[RunSpec], pending: list[RunSpec], jobs: int,
                      per_job: int, progress: bool, start=None) -> int:
    """Print the estimated time, then run ``pending`` (``start``: how a run starts)."""
    seconds, source = estimate(out, specs, pending, jobs, per_job)
    print(f'estimated time: {format_seconds(seconds)} (from {source}; evolved '
          'controllers survive longer than random ones, so take it as a lower bound)',
          flush=True)
    return _run_pending(out, pending, jobs, per_job, progress, start=start or start_local)


def _run_pending(out: Path, pending: list[RunSpec], jobs: int, per_job: int,
                 progress: bool, start=start_local) -> int:
    failures = records.read_failures(out)
    queue = list(pending)
    running = {}
    total = len(pending)
    finished = 0
    quiet = jobs > 1 or not progress
    try:
        while queue or running:
            while queue and len(running) < jobs:
                spec = queue.pop(0)
                directory = records.run_dir(out, spec.name)
                what = 'resuming' if (directory / 'checkpoint.npz').is_file() else 'starting'
                damaged = records.damage(directory)
                if damaged:
                    what = (('repairing from its checkpoint' if what == 'resuming' else
                             'running again (no checkpoint)') + ': damaged '
                            + '; '.join(damaged))
                print(f'[{finished + len(running) + 1}/{total}] {spec.name}: {what}',
                      file=sys.stderr, flush=True)
                running[spec.name] = (start(out, spec, per_job, quiet), spec, time.time())
            time.sleep(0.2)
            for name, (process, spec, started) in list(running.items()):
                code = process.poll()
                if code is None:
                    continue
                del running[name]
                finished += 1
                directory = records.run_dir(out, name)
                if code == 0 and records.is_done(directory, spec.config):
                    failures.pop(name, None)
                    final = records.final_result(directory)
                    print(f'[{finished}/{total}] {name}: done in {time.time() - started:.0f} s, '
                          f'final test median {final["median"]:.1f}', file=sys.stderr,
                          flush=True)
                else:
                    failures[name] = _last_error(out / 'logs' / f'{name}.log', code)
                    print(f'[{finished}/{total}] {name}: FAILED: {failures[name]}',
                          file=sys.stderr, flush=True)
                records.write_failures(out, failures)
    except KeyboardInterrupt:
        for process, _, _ in running.values():
            try:
                process.wait(timeout=30)  # lowg-evolve checkpoints and exits on Ctrl-C
            except subprocess.TimeoutExpired:
                process.kill()
        print(f'interrupted; continue with the same command (runs in {out} resume from their '
              'checkpoints)', file=sys.stderr)
        return 130
    if failures:
        print(f'{len(failures)} run(s) failed: ' + '; '.join(f'{k}: {v}'
              for k, v in failures.items()), file=sys.stderr)
        return 1
    print(f'all runs done; report with: lowg-study report {shlex.quote(str(out))}')
    return 0
