"""One run per directory: the exclusive lock ``lowg-evolve`` holds on its ``--out``.

For as long as it works (the directory checked, files written, the final test)
``lowg-evolve`` holds an exclusive OS lock (``flock``) on :data:`LOCK_NAME`
(``.lowg-evolve.lock``) in ``--out``, with its PID written into the file once it holds
it. The kernel drops the lock when the process ends, however it ends (a crash, SIGKILL);
the file is removed on the way out, and one that a killed run leaves behind means
nothing (the next run takes its lock). A second ``lowg-evolve`` on that directory, fresh,
``--force`` or ``--resume``, is refused with one line naming that PID before it writes
anything there.

The lock is taken without waiting. The study worker (:mod:`lowg_evolution.study.worker`)
holds ``.study.lock`` in the same directory and then runs ``lowg-evolve`` in its own
process: the two are different files, whose flock locks are independent (in one process
or two), so the worker never deadlocks on itself; a standalone ``lowg-evolve`` on a
study's run directory is refused while the worker runs, and the worker is refused while
it does.
"""
import fcntl
import os
from pathlib import Path
import time

from lowg_evolution.run_dir import check_usable_dir, RunDirError

LOCK_NAME = '.lowg-evolve.lock'


class RunDirLock:
    """``with RunDirLock(out):`` creates ``out`` (and its parents) when missing, takes the
    lock or raises RunDirError (one line, naming the holder's PID) and, on the way out,
    removes the lock file and those directories it created that are left empty."""

    def __init__(self, out):
        self.out = Path(out)
        self.path = self.out / LOCK_NAME
        self.fd = None
        self.created = []

    def __enter__(self):
        check_usable_dir(self.out)
        missing = [p for p in (self.out, *self.out.parents) if not p.exists()]
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise RunDirError(f'cannot create run directory {self.out}: '
                              f'{error.strerror or error}') from None
        self.created = missing  # innermost first
        try:
            self.fd = self._acquire()
        except BaseException:
            self._remove_created()
            raise
        return self

    def _acquire(self) -> int:
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as error:
                raise RunDirError(f'cannot lock run directory {self.out}: cannot open '
                                  f'{self.path}: {error.strerror or error}') from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = holder_of(fd)
                os.close(fd)
                raise RunDirError(
                    f'{self.out} is in use by another lowg-evolve ({holder}); wait for it '
                    'to end, or choose another --out') from None
            except OSError as error:
                os.close(fd)
                raise RunDirError(f'cannot lock run directory {self.out}: '
                                  f'{error.strerror or error}') from None
            # a file its last holder removed on its way out (we opened it before): the
            # lock on it protects nothing, take the one now at the path
            try:
                now, held = os.stat(self.path), os.fstat(fd)
                current = (now.st_dev, now.st_ino) == (held.st_dev, held.st_ino)
            except FileNotFoundError:
                current = False
            if current:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
        return fd

    def _remove_created(self) -> None:
        for path in self.created:
            try:
                path.rmdir()
            except OSError:  # not empty (the run wrote its files)
                break

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                self.path.unlink(missing_ok=True)  # while it is held: see _acquire
            except OSError:
                pass
            os.close(self.fd)
            self.fd = None
        self._remove_created()
        return False


def holder_of(fd: int, wait_s: float = 1.0) -> str:
    """``'PID n'`` of the process holding the lock file ``fd`` (it writes its PID just
    after it takes the lock, so this waits up to ``wait_s`` for it)."""
    deadline = time.monotonic() + wait_s
    while True:
        text = os.pread(fd, 32, 0).decode('ascii', 'replace').strip()
        if text.isdigit():
            return f'PID {int(text)}'
        if time.monotonic() > deadline:
            return 'PID unknown'
        time.sleep(0.02)
