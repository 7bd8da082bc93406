"""Running one ROS 2 node in its own process: spin, signals, a bounded teardown.

``run_node(node_factory, argv)`` is the ``main`` of every node of this project (the sim
node, the controller node): it initialises rclpy with the ``--ros-args`` part of
``argv``, builds the node, spins it until SIGINT/SIGTERM and tears it down. Nothing here
knows the simulator or a controller: importing this module imports neither mujoco nor
gymnasium nor rclpy (rclpy is imported when a node runs).

- Spinning: a node that offers ``lockstep_subscriptions()`` is spun by
  :func:`lowg_rover_sim.base.spin.spin` (rclpy's executor plus a lean lane for its per-step
  topics); any other node by rclpy's ``SingleThreadedExecutor``. ``LOWG_EXECUTOR=events``
  selects rclpy's experimental ``EventsExecutor`` for every node instead.
- Signals: SIGINT and SIGTERM end the spin; once stopping, further ones are absorbed, so
  a clean stop exits 0 however many signals arrive, and whenever they arrive (before the
  node is built, while it spins, during its teardown, while the interpreter exits). How:
  a Python handler of this module's for both is installed before ``rclpy.init``, so that
  rclpy's own handler (which shuts the context down, ending the spin) chains to it and not
  to Python's default one: no ``KeyboardInterrupt`` is ever raised, at whatever bytecode
  the main thread is (one raised in the wrong place escaped the clean stop, or left a lock
  of rclpy's held). A stop that comes before rclpy's handler is installed is noticed
  after ``rclpy.init``; once the node is built the context is checked before an executor
  is made (an executor made on a context already shut down, half built, printed
  ``Exception ignored in Executor.__del__ ... '_sigint_gc'``). rclpy's handler is removed
  before the teardown (a second signal's shutdown must not run beside the teardown's), and
  after it both signals are ignored at the OS level (Python's finalization would reset a
  handler that is a Python function to the default, which kills the process: -2 or -15
  for a signal in the last milliseconds of a clean stop).
- Teardown: destroying the node and shutting rclpy down may take at most
  ``TEARDOWN_GRACE_S`` seconds; a teardown that hangs (seen, rarely, with several nodes
  stopping at once) ends the process with exit 0 and a note on stderr. That watchdog is a
  Python thread: should the teardown hang inside a C call that holds the GIL, a second,
  ``faulthandler``'s C thread, writes every thread's stack to stderr
  ``TEARDOWN_BACKSTOP_S`` later and ends the process with exit 1.
- Supervisor: when the environment names the process that started this node
  (``LOWG_SUPERVISOR_PID``, set by :class:`lowg_evolution.graph_supervisor.Graph`), the
  node ends when that process ends, however it ends (SIGKILL included), so that no
  orphaned node outlives its run. On Linux the kernel sends SIGTERM at the parent's death
  (``prctl(PR_SET_PDEATHSIG)``, asked for only when ``LOWG_SUPERVISOR_PDEATHSIG=1``: the
  kernel ties it to the parent's thread that started the node, so the supervisor sets it
  only when that thread is its main thread); everywhere a watcher thread checks every
  ``SUPERVISOR_POLL_S`` whether the supervisor is still this process's parent (alive at
  all, if it is not the parent) and stops the node as a SIGTERM would. A supervisor that
  is already gone when the node starts ends it at once (exit 0, a note on stderr).
"""
import faulthandler
import os
import signal
import sys
import threading

from lowg_rover_sim.base.process_signals import (
    die_with_parent,
    ignore_until_exit,
    install,
    STOP_SIGNALS,
)

#: seconds the node's teardown (destroying the node, shutting rclpy down) may take
TEARDOWN_GRACE_S = 5.0
#: seconds after that before the GIL-free backstop (faulthandler) ends a stuck teardown
TEARDOWN_BACKSTOP_S = 5.0
#: the environment variables through which a supervisor names itself to its nodes
SUPERVISOR_PID_ENV = 'LOWG_SUPERVISOR_PID'
SUPERVISOR_PDEATHSIG_ENV = 'LOWG_SUPERVISOR_PDEATHSIG'
#: seconds between two checks of the watcher thread
SUPERVISOR_POLL_S = 0.5


#: SIGINT/SIGTERM seen (set by this module's handler, whichever handler ran first)
_STOP = threading.Event()


def _executor():
    if os.environ.get('LOWG_EXECUTOR') == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    class Executor(SingleThreadedExecutor):
        # rclpy's __del__ reads _sigint_gc, which its __init__ sets last: an __init__ cut
        # short (the context shut down under it) must not print noise at exit
        _sigint_gc = None

    return Executor()


def run_node(node_factory, argv=None) -> int:
    """Spin the node ``node_factory()`` builds until SIGINT/SIGTERM; 0 on a clean stop.

    ``argv``: the process's arguments (default ``sys.argv[1:]``); only the ``--ros-args``
    part reaches rclpy. A ``rclpy`` ParameterException or a ``ValueError`` while building
    the node (a bad ``-p name:=value``, a value the node refuses) becomes a
    :class:`lowg_rover_sim.base.cli.UserError`: one line; later errors keep their traceback.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from lowg_rover_sim.base.cli import ros_args_only, UserError
    from lowg_rover_sim.base.spin import spin

    supervisor = supervisor_pid()
    if supervisor is not None:
        if not _follow_supervisor(supervisor):
            sys.stderr.write(f'lowg: supervisor process {supervisor} is gone; not starting\n')
            return 0
    node = None
    _STOP.clear()
    _catch_stop_signals()  # before rclpy.init: rclpy's handler chains to this one
    try:
        rclpy.init(args=['lowg'] + ros_args_only(argv))
        if _STOP.is_set():  # a stop before rclpy's handler was in place: no node, no spin
            return 0  # (the teardown below runs)
        try:
            node = node_factory()
        except ParameterException as error:
            raise UserError(f'bad parameter: {error}') from None
        except UserError:
            raise
        except ValueError as error:  # the node refused a parameter's value while building
            raise UserError(str(error)) from error
        if _STOP.is_set() or not rclpy.ok():  # a stop while the node was built
            return 0
        executor = _executor()
        executor.add_node(node)
        if hasattr(node, 'lockstep_subscriptions') and \
                os.environ.get('LOWG_EXECUTOR') != 'events':
            spin(executor, node)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - e.g. a publish racing the shutdown a signal began
        if rclpy.ok() and not _STOP.is_set():
            raise
    finally:
        # stopping: no second shutdown beside the teardown's, and no signal may turn exit 0
        # into a crash, during the teardown or while the interpreter exits after it
        _remove_rclpy_signal_handlers()
        try:
            _teardown(node)
        finally:
            ignore_until_exit(STOP_SIGNALS)  # Python's handler sees those caught before
    return 0


def supervisor_pid() -> int | None:
    """The pid in ``LOWG_SUPERVISOR_PID`` (None when unset, empty or not a pid)."""
    value = os.environ.get(SUPERVISOR_PID_ENV, '').strip()
    return int(value) if value.isdigit() and int(value) > 0 else None


def _follow_supervisor(pid: int) -> bool:
    """Arrange for this process to stop when process ``pid`` ends; False if it already has."""
    parent = os.getppid() == pid
    if parent and os.environ.get(SUPERVISOR_PDEATHSIG_ENV) == '1':
        die_with_parent(signal.SIGTERM)
    if not _supervisor_alive(pid, parent):  # it ended before the death signal was set
        return False
    watcher = threading.Thread(target=_watch_supervisor, args=(pid, parent),
                               name='lowg-supervisor-watch', daemon=True)
    watcher.start()
    return True


def _supervisor_alive(pid: int, parent: bool) -> bool:
    if parent:  # an orphan is re-parented at once, even while its parent is a zombie
        return os.getppid() == pid
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _watch_supervisor(pid: int, parent: bool) -> None:
    stop = threading.Event()
    while _supervisor_alive(pid, parent):
        stop.wait(SUPERVISOR_POLL_S)
    sys.stderr.write(f'lowg: supervisor process {pid} is gone; stopping\n')
    sys.stderr.flush()
    os.kill(os.getpid(), signal.SIGTERM)  # the node's own clean stop
    stop.wait(TEARDOWN_GRACE_S + 10.0)  # a node that does not stop is ended all the same
    sys.stderr.write('lowg: the node did not stop after its supervisor ended; exiting\n')
    sys.stderr.flush()
    os._exit(1)


def _catch_stop_signals() -> None:
    """This module's handler for SIGINT and SIGTERM (no KeyboardInterrupt, ever)."""
    install(_stopping, STOP_SIGNALS)


def _stopping(signum, frame) -> None:
    """Handler of SIGINT/SIGTERM: remember the stop. While rclpy's handler is installed
    it runs first (from C) and shuts the context down, which ends the spin; before and
    after, the stop is seen where ``run_node`` checks ``_STOP``."""
    _STOP.set()


def _remove_rclpy_signal_handlers() -> None:
    """Give SIGINT/SIGTERM back to :func:`_stopping` (rclpy restores the handlers it
    found, which are this module's)."""
    try:
        from rclpy.signals import uninstall_signal_handlers

        uninstall_signal_handlers()
    except Exception:  # noqa: BLE001 - not installed (init failed early): nothing to undo
        pass
    _catch_stop_signals()  # whatever rclpy restored, this module's handler holds them


def _teardown(node) -> None:
    """Destroy ``node`` and shut rclpy down. Should the middleware's teardown hang (seen,
    rarely, with several nodes stopping at once), the process still ends, and says so."""
    import rclpy

    watchdog = threading.Timer(TEARDOWN_GRACE_S, _end_stuck_teardown)
    watchdog.daemon = True
    watchdog.start()
    faulthandler.dump_traceback_later(TEARDOWN_GRACE_S + TEARDOWN_BACKSTOP_S, exit=True,
                                      file=sys.stderr)
    try:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()
        faulthandler.cancel_dump_traceback_later()


def _end_stuck_teardown() -> None:
    sys.stderr.write(f'lowg: the ROS teardown did not finish within {TEARDOWN_GRACE_S:g} s '
                     'of the node stopping; exiting without it\n')
    sys.stderr.flush()
    os._exit(0)
