"""Stop signals and parent death, the same way in every process of the project.

- :func:`die_with_parent`: Linux ``prctl(PR_SET_PDEATHSIG)``, the kernel signals this
  process when the thread that started it ends (study workers, supervised nodes).
- :func:`handling`: a context manager that installs a handler for SIGINT/SIGTERM (or
  the signals given) and restores the previous handlers at its end (``lowg-evolve``'s
  Ctrl-C); :func:`install` installs one for good (a supervisor, a node).
- :func:`ignore_until_exit`: a process that is stopping ignores the stop signals from
  then on, at the OS level too (a node after its teardown).

Handlers can be set only in the main thread: elsewhere :func:`handling` installs
nothing. No MuJoCo, no ROS: the controller node uses it too.
"""
import contextlib
import ctypes
import signal
import sys
import threading

#: the signals that ask a process to stop
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_SIG_IGN = 1  # signal.h


def die_with_parent(signum: int) -> bool:
    """Ask the kernel for ``signum`` when this process's parent thread ends (Linux
    ``prctl(PR_SET_PDEATHSIG)``); False where that is not possible. The caller checks
    ``os.getppid()`` after it: a parent that ended before the call sent nothing."""
    if not sys.platform.startswith('linux'):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def install(handler, signals=STOP_SIGNALS) -> dict:
    """Make ``handler(signum, frame)`` the Python handler of ``signals``; the previous
    handlers, by signal."""
    previous = {}
    for signum in signals:
        previous[signum] = signal.signal(signum, handler)
    return previous


@contextlib.contextmanager
def handling(handler, signals=STOP_SIGNALS, *, only_over=None):
    """``with handling(handler):`` ``handler`` holds ``signals`` for the block; each
    signal's previous handler is restored at its end (an exception included).

    ``only_over``: replace only a signal whose current handler is one of these (e.g.
    ``(signal.default_int_handler,)``: not where the user made SIGINT ignored or handled
    otherwise). Outside the main thread nothing is installed. Yields the signals that
    were taken over."""
    taken = {}
    if threading.current_thread() is threading.main_thread():
        for signum in signals:
            current = signal.getsignal(signum)
            if only_over is None or any(current is h for h in only_over):
                taken[signum] = current
    try:
        install(handler, taken)
        yield tuple(taken)
    finally:
        for signum, previous in taken.items():
            signal.signal(signum, previous)


def ignore_until_exit(signals=STOP_SIGNALS) -> None:
    """Ignore ``signals`` from now until the process ends.

    At the OS level first (libc's ``signal``), with Python's table still holding its
    handlers: a signal caught before then is handed to them (``pthread_sigmask`` runs the
    pending Python handlers), none after. Then Python's table too, so that the
    interpreter's finalization leaves the signals ignored (it resets a Python function to
    the default action, which kills the process) and no race warning is printed."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.signal.restype = ctypes.c_void_p
        libc.signal.argtypes = (ctypes.c_int, ctypes.c_void_p)
        for signum in signals:
            libc.signal(int(signum), _SIG_IGN)
    except (OSError, AttributeError):  # no libc signal(): Python's alone below
        pass
    signal.pthread_sigmask(signal.SIG_BLOCK, [])  # runs the handlers of signals caught
    for signum in signals:
        signal.signal(signum, signal.SIG_IGN)
