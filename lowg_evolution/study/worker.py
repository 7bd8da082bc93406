"""One run of a study, as ``lowg-study run`` starts it (not a user command).

``python -m lowg_evolution.study.worker --parent PID --log FILE -- LOWG-EVOLVE-ARGS``

The worker dies with its parent (``PR_SET_PDEATHSIG``: a SIGKILLed ``lowg-study`` leaves
no orphan writing into the run directory), takes the run directory's lock
(``.study.lock``, waiting for a predecessor still dying), then decides under the lock how
to start ``lowg-evolve``: ``--resume`` when the directory has a checkpoint, ``--force``
when it holds only the settings of a run killed before its first generation, nothing in an
empty directory. Its stderr (the progress bar, the one-line error) is also appended to
``FILE``, from which the study reports a failed run's error. ``lowg-evolve`` then takes
its own lock in the same directory (``.lowg-evolve.lock``, :mod:`lowg_evolution.run_lock`):
another file, so the two locks are independent and this process never waits on itself.

With ``lowg-study run --ray``, :func:`run_here` is the body of a run's Ray task: it starts
this same worker as a child of the Ray worker process (which it then dies with).
"""
import argparse
import fcntl
import os
from pathlib import Path
import signal
import subprocess
import sys

from lowg_rover_sim.base import process_signals

LOCK_NAME = '.study.lock'


class _Tee:
    """A text stream writing to the terminal and to the log file."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self):
        for stream in self.streams:
            stream.flush()

    def isatty(self):
        return self.streams[0].isatty()

    def fileno(self):
        return self.streams[0].fileno()


def die_with_parent(parent: int) -> None:
    """Ask the kernel for SIGKILL when the parent ends; exit now if it already has (not
    Linux: the run directory lock still protects)."""
    process_signals.die_with_parent(signal.SIGKILL)
    if os.getppid() != parent:
        sys.exit(137)


def evolve_arguments(args: list[str], out: Path) -> list[str]:
    """``args`` plus ``--resume`` or ``--force`` as the run directory needs."""
    if (out / 'checkpoint.npz').is_file():
        return args + ['--resume']
    if (out / 'config.yaml').is_file():
        return args + ['--force']  # killed before its first checkpoint: nothing to keep
    return args


def run_here(arguments: list[str], quiet: bool = True, interrupt_wait_s: float = 30.0) -> int:
    """Run the worker with ``arguments`` (all but ``--parent``) as a child of this
    process; its exit status. Interrupted (a Ray task cancelled), the child gets SIGINT:
    lowg-evolve checkpoints the generation under way and exits (SIGKILL after
    ``interrupt_wait_s``)."""
    command = [sys.executable, '-m', 'lowg_evolution.study.worker',
               '--parent', str(os.getpid()), *arguments]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL if quiet else None)
    try:
        while True:  # not one blocking wait: Ray's cancel interrupts Python code only
            try:
                return process.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                pass
    except KeyboardInterrupt:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=interrupt_wait_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        raise


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='lowg_evolution.study.worker')
    parser.add_argument('--parent', type=int, required=True)
    parser.add_argument('--log', type=Path, required=True)
    parser.add_argument('--out', type=Path, required=True)
    parser.add_argument('evolve', nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    die_with_parent(args.parent)
    # a child of a Ray worker inherits its blocked SIGINT: unblock it for lowg-evolve's Ctrl-C
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    args.out.mkdir(parents=True, exist_ok=True)
    lock = open(args.out / LOCK_NAME, 'w')  # noqa: SIM115 - held until the process ends
    fcntl.flock(lock, fcntl.LOCK_EX)
    evolve = [a for a in args.evolve if a != '--']
    evolve = evolve_arguments(evolve + ['--out', str(args.out)], args.out)
    log = open(args.log, 'a', encoding='utf-8')  # noqa: SIM115
    sys.stderr = _Tee(sys.stderr, log)
    sys.argv[0] = 'lowg-evolve'
    from lowg_evolution.evolve_cli import main as evolve_main

    try:
        code = evolve_main(evolve)
    except SystemExit as exit_:  # argparse
        code = exit_.code if isinstance(exit_.code, int) else 2
    except Exception as error:  # noqa: BLE001 - reported by the study as the run's error
        print(f'lowg-evolve: {type(error).__name__}: {error}', file=sys.stderr)
        code = 1
    sys.stderr.flush()
    return int(code or 0)


if __name__ == '__main__':
    sys.exit(main())
