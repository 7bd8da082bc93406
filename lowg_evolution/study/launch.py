"""How a study's run starts: a worker subprocess here, or a Ray task (``--ray``).

Both start the same worker (:mod:`lowg_evolution.study.worker`) on the run's
``DIR/configs/<name>.yaml``, with ``per_job`` physics threads, its output in
``DIR/logs/<name>.log``; the run loop (:mod:`lowg_evolution.study.runner`) sees either as
a process (``poll``, ``wait``, ``kill``). With Ray (:class:`RayRun`) the task starts the
worker on whichever node has ``per_job`` CPUs free, so results are the same as without
Ray; a task whose worker process or node dies is retried (``RAY_TASK_RETRIES``) and
resumes from the checkpoint. Ray is imported only by :func:`connect_ray`.
"""
import os
from pathlib import Path
import subprocess
import sys

from lowg_evolution.run_files import write_config
from lowg_evolution.study import records
from lowg_evolution.study.records import StudyError
from lowg_evolution.study.spec import RunSpec

RAY_TASK_RETRIES = 3   # how often a run's Ray task may lose its process or node


def worker_arguments(out: Path, spec: RunSpec, per_job: int, quiet: bool) -> list[str]:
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


def start_local(out: Path, spec: RunSpec, per_job: int, quiet: bool) -> subprocess.Popen:
    command = [sys.executable, '-m', 'lowg_evolution.study.worker',
               '--parent', str(os.getpid()), *worker_arguments(out, spec, per_job, quiet)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL if quiet else None)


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
        arguments = worker_arguments(out.resolve(), spec, per_job, quiet=True)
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
