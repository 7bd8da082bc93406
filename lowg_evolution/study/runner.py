"""``lowg-study run`` and ``status``: a study's runs, one after another or N at a time.

Each run is an ordinary lowg-evolve run directory ``DIR/runs/<name>``, evolved by a worker
subprocess (:mod:`lowg_evolution.study.worker`) from ``DIR/configs/<name>.yaml``.
Crash-safe: a run is done when its final.json is there and its config.yaml matches the
study's; anything else is started again, resumed from its checkpoint, which lowg-evolve
continues to the same results, bit for bit, as an uninterrupted run. A killed
``lowg-study`` takes its workers with it (they die with their parent), and the same
command started again carries on. A failed run is recorded in ``DIR/failures.json`` with
its error; the others go on.

With ``ray`` (``--ray local|auto|HOST:PORT``) each run is a Ray task instead of a local
subprocess (:class:`RayRun`): the task starts the same worker on whichever node has
``threads`` CPUs free, so results are the same as without Ray. The run directories must be
on storage that every node sees at the same path (with ``--ray local``: this machine). A
task whose worker process or node dies is retried (``RAY_TASK_RETRIES``) and resumes from
the checkpoint; a killed driver takes its tasks with it (Ray ends a dead driver's tasks,
and the worker dies with its Ray worker process), and the same command resumes as ever.
Ray is imported only when ``ray`` is given.
"""
import fcntl
import os
from pathlib import Path
import shlex
import subprocess
import sys
import time

from lowg_evolution.run_files import write_config, write_json
from lowg_evolution.study import records
from lowg_evolution.study.spec import RunSpec, Study, StudyError
from lowg_evolution.study.worker import run_here

PROBE_STEPS = 100      # episode length of the throughput probe
RUN_OVERHEAD_S = 4.0   # a worker's start (interpreter, imports, envs), measured on 2 cores
RAY_TASK_RETRIES = 3   # how often a run's Ray task may lose its process or node


def spec_from_manifest(entry: dict) -> RunSpec:
    return RunSpec(entry['name'], entry['task'], entry['arch'], entry['algo'], entry['seed'],
                   tuple((k, v) for k, v in entry['point']), entry['config'])


def manifest_entry(spec: RunSpec) -> dict:
    return {'name': spec.name, 'task': spec.task, 'arch': spec.arch, 'algo': spec.algo,
            'seed': spec.seed, 'point': [list(p) for p in spec.point], 'config': spec.config}


def format_seconds(seconds: float) -> str:
    if seconds != seconds:  # NaN
        return 'unknown'
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f'{seconds:.0f} s'
    if seconds < 5400:
        return f'{seconds / 60:.1f} min'
    return f'{seconds / 3600:.1f} h'


# -- throughput ------------------------------------------------------------------------------
def recorded_rates(out: Path, specs: list[RunSpec]) -> dict:
    """Budget steps per second by (task, arch), from the runs' own history.csv records."""
    totals = {}
    for spec in specs:
        rows = records.history_or_empty(records.run_dir(out, spec.name))
        if not rows or not rows[-1]['wall_s'] > 0:
            continue
        done = len(rows)
        steps = spec.budget_steps(generations=done, final=False)
        key = (spec.task, spec.arch)
        s, w = totals.get(key, (0, 0.0))
        totals[key] = (s + steps, w + rows[-1]['wall_s'])
    return {key: s / w for key, (s, w) in totals.items() if w > 0}


def probe_rates(shapes: dict, threads: int | None) -> dict:
    """Budget steps per second by (task, arch), timed on one batch of the shape its runs
    evaluate (``shapes``: (task, arch) -> (individuals, episodes)) for ``PROBE_STEPS``
    steps, warm (after one untimed evaluation). The shape matters: a step of the batch
    costs about the same for 2 episodes as for 8 (the controllers' weights are read once
    per individual). Random controllers end episodes early, so evolved ones run slower."""
    import numpy as np

    from lowg_evolution.evaluation import BatchEvaluator
    from lowg_rover_sim.tasks import make_task
    from lowg_snn_controller import make_policy

    rates = {}
    for (task_name, arch), (individuals, episodes) in shapes.items():
        task = make_task(task_name)
        policy = make_policy(arch, task.obs_dim, task.act_dim, {})
        genomes = policy.init_genomes(np.random.default_rng(0), individuals)
        evaluator = BatchEvaluator(task_name, policy, threads=threads, steps=PROBE_STEPS)
        try:
            evaluator.evaluate(genomes, np.arange(episodes) + 1)
            start = time.perf_counter()
            evaluator.evaluate(genomes, np.arange(episodes) + 1 + episodes)
            wall = time.perf_counter() - start
        finally:
            evaluator.close()
        rates[task_name, arch] = individuals * episodes * PROBE_STEPS / max(wall, 1e-6)
    return rates


def remaining_seconds(out: Path, spec: RunSpec, rates: dict) -> float:
    """Seconds left for ``spec`` at its (task, arch) rate (any rate's mean when unknown)."""
    if records.is_done(records.run_dir(out, spec.name), spec.config):
        return 0.0
    rate = rates.get((spec.task, spec.arch))
    if rate is None:
        if not rates:
            return float('nan')
        rate = sum(rates.values()) / len(rates)
    done = len(records.history_or_empty(records.run_dir(out, spec.name)))
    left = spec.budget_steps() - spec.budget_steps(generations=done, final=False)
    return left / rate


# -- the run loop ------------------------------------------------------------------------------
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
              ray: str | None = None) -> int:
    """Run every run of ``preset`` not yet done; 0 when all are done, 1 when any failed.
    ``ray``: run them as tasks on that Ray cluster (``local``, ``auto`` or ``HOST:PORT``)."""
    specs = study.runs(preset)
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
            'runs': [manifest_entry(s) for s in specs]})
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
    rates = recorded_rates(out, specs)
    shapes = {}  # unrecorded (task, arch) -> the generation batch of its first pending run
    for spec in pending:
        if (spec.task, spec.arch) not in rates:
            shapes.setdefault((spec.task, spec.arch),
                              (spec.new_per_generation(), spec.config['episodes']))
    missing = sorted(shapes)
    source = 'the records of the runs so far'
    if missing:
        rates.update(probe_rates(shapes, per_job))
        source = (f'a {PROBE_STEPS}-step probe of {len(missing)} task/arch pair(s)'
                  + (' and the records so far' if len(missing) < len(rates) else ''))
    seconds = sum(remaining_seconds(out, s, rates) + RUN_OVERHEAD_S
                  for s in pending) / jobs
    print(f'estimated time: {format_seconds(seconds)} (from {source}; evolved '
          'controllers survive longer than random ones, so take it as a lower bound)',
          flush=True)
    return _run_pending(out, pending, jobs, per_job, progress, start=start or _start)


def connect_ray(address: str, *, cpus: int, per_job: int):
    """A checked :class:`~lowg_evolution.ray_evaluation.RaySession` (the project and its
    versions on every node; a node with ``per_job`` CPUs), closed again on failure."""
    from lowg_evolution.ray_evaluation import RaySession

    session = RaySession(address, cpus=cpus)
    try:
        nodes = session.check_nodes()
        most = max((int(n.get('Resources', {}).get('CPU', 0)) for n in nodes), default=0)
        if most < per_job:
            raise StudyError(f'a run needs {per_job} CPUs and no node of the Ray cluster '
                             f'{address!r} has more than {most}; give fewer --threads or '
                             'more --jobs')
        print(f'ray: {len(nodes)} node(s), {session.cpus()} CPUs; run directories must be '
              'on storage every node sees', flush=True)
        return session
    except BaseException:
        session.close()
        raise


class RayRun:
    """One run as a Ray task, with the part of Popen's interface the run loop uses
    (``poll``, ``wait``, ``kill``). The task (:func:`~lowg_evolution.study.worker.run_here`)
    reserves ``per_job`` CPUs; a task Ray gave up on is an exit status of 1, its error
    appended to the run's log. Always quiet: a task's output goes nowhere but the log."""

    def __init__(self, ray, task, out: Path, spec: RunSpec, per_job: int, quiet: bool):
        self.ray = ray
        self.log = out / 'logs' / f'{spec.name}.log'
        arguments = _worker_arguments(out.resolve(), spec, per_job, quiet=True)
        self.ref = task.options(num_cpus=per_job).remote(arguments, True)
        self.code = None
        self.cancelled = False

    def poll(self) -> int | None:
        if self.code is None:
            ready, _ = self.ray.wait([self.ref], timeout=0)
            if ready:
                try:
                    self.code = int(self.ray.get(self.ref))
                except self.ray.exceptions.RayError as error:
                    self.code = 1
                    if self.cancelled:
                        return self.code
                    line = str(error).strip().splitlines()[0] if str(error).strip() else ''
                    with open(self.log, 'a', encoding='utf-8') as log:
                        log.write(f'\nray: error: the task failed ({type(error).__name__}: '
                                  f'{line})\n')
        return self.code

    def wait(self, timeout: float) -> int:
        """Cancel the task (its worker checkpoints and exits) and wait for it."""
        if self.poll() is None and not self.cancelled:
            self.cancelled = True
            self.ray.cancel(self.ref)
        ready, _ = self.ray.wait([self.ref], timeout=timeout)
        if not ready:
            raise subprocess.TimeoutExpired('ray task', timeout)
        return self.poll()

    def kill(self) -> None:
        try:
            self.ray.cancel(self.ref, force=True)
        except Exception:  # noqa: BLE001 - a finished task or a gone cluster is fine
            pass


def _worker_arguments(out: Path, spec: RunSpec, per_job: int, quiet: bool) -> list[str]:
    """The worker's arguments but ``--parent``; writes the run's config, empties its log."""
    config_path = out / 'configs' / f'{spec.name}.yaml'
    write_config(config_path, spec.config)
    log = out / 'logs' / f'{spec.name}.log'
    log.write_text('', encoding='utf-8')
    arguments = ['--log', str(log), '--out', str(records.run_dir(out, spec.name)), '--',
                 '--config', str(config_path), '--threads', str(per_job)]
    if quiet:
        arguments.append('--no-progress')
    return arguments


def _start(out: Path, spec: RunSpec, per_job: int, quiet: bool) -> subprocess.Popen:
    command = [sys.executable, '-m', 'lowg_evolution.study.worker',
               '--parent', str(os.getpid()), *_worker_arguments(out, spec, per_job, quiet)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL if quiet else None)


def _run_pending(out: Path, pending: list[RunSpec], jobs: int, per_job: int,
                 progress: bool, start=_start) -> int:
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


# -- status ----------------------------------------------------------------------------------
def study_status(out: Path) -> list[dict]:
    """Per run: name, state (done / running / damaged / failed / pending), generations,
    seconds left; a damaged run's error says which of its files is damaged."""
    out = Path(out)
    manifest = records.read_manifest(out)
    specs = [spec_from_manifest(e) for e in manifest['runs']]
    failures = records.read_failures(out)
    rates = recorded_rates(out, specs)
    rows = []
    for spec in specs:
        directory = records.run_dir(out, spec.name)
        done_generations = len(records.history_or_empty(directory))
        damaged = records.damage(directory)
        if records.is_done(directory, spec.config):
            state = 'done'
        elif records.is_running(directory):
            state = 'running'
        elif damaged:
            state = 'damaged'
        elif spec.name in failures:
            state = 'failed'
        else:
            state = 'pending'
        rows.append({'name': spec.name, 'state': state, 'generations': done_generations,
                     'of': spec.config['generations'],
                     'seconds_left': remaining_seconds(out, spec, rates)
                     + (RUN_OVERHEAD_S if state in ('pending', 'damaged') else 0.0),
                     'error': failures.get(spec.name, '') if state == 'failed' else
                     'damaged ' + '; '.join(damaged) + ' (lowg-study run repairs it)'
                     if state == 'damaged' else ''})
    return rows
