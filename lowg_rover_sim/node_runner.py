"""Running one ROS 2 node in its own process: spin, signals, a bounded teardown.

``run_node(node_factory, argv)`` is the ``main`` of every node of this project (the sim
node, the controller node): it initialises rclpy with the ``--ros-args`` part of
``argv``, builds the node, spins it until SIGINT/SIGTERM and tears it down. Nothing here
knows the simulator or a controller: importing this module imports neither mujoco nor
gymnasium nor rclpy (rclpy is imported when a node runs).

- Spinning: a node that offers ``lockstep_subscriptions()`` is spun by
  :func:`lowg_rover_sim.spin.spin` (rclpy's executor plus a lean lane for its per-step
  topics); any other node by rclpy's ``SingleThreadedExecutor``. ``LOWG_EXECUTOR=events``
  selects rclpy's experimental ``EventsExecutor`` for every node instead.
- Signals: SIGINT and SIGTERM end the spin; once stopping, further ones are absorbed, so
  a clean stop exits 0 however many signals arrive.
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

#: seconds the node's teardown (destroying the node, shutting rclpy down) may take
TEARDOWN_GRACE_S = 5.0
#: seconds after that before the GIL-free backstop (faulthandler) ends a stuck teardown
TEARDOWN_BACKSTOP_S = 5.0
#: the environment variables through which a supervisor names itself to its nodes
SUPERVISOR_PID_ENV = 'LOWG_SUPERVISOR_PID'
SUPERVISOR_PDEATHSIG_ENV = 'LOWG_SUPERVISOR_PDEATHSIG'
#: seconds between two checks of the watcher thread
SUPERVISOR_POLL_S = 0.5
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _executor():
    if os.environ.get('LOWG_EXECUTOR') == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def run_node(node_factory, argv=None) -> int:
    """Spin the node ``node_factory()`` builds until SIGINT/SIGTERM; 0 on a clean stop.

    ``argv``: the process's arguments (default ``sys.argv[1:]``); only the ``--ros-args``
    part reaches rclpy. A ``rclpy`` ParameterException while building the node (a bad
    ``-p name:=value``) becomes a :class:`lowg_rover_sim.cli.UserError`.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from lowg_rover_sim.cli import ros_args_only, UserError
    from lowg_rover_sim.spin import spin

    supervisor = supervisor_pid()
    if supervisor is not None:
        if not _follow_supervisor(supervisor):
            sys.stderr.write(f'lowg: supervisor process {supervisor} is gone; not starting\n')
            return 0
    node = None
    try:
        rclpy.init(args=['lowg'] + ros_args_only(argv))
        try:
            node = node_factory()
        except ParameterException as error:
            raise UserError(f'bad parameter: {error}') from None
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
        if rclpy.ok():
            raise
    finally:
        # rclpy also forwards SIGINT to Python, whose KeyboardInterrupt may still be on its
        # way (rclpy's own handler may have ended the spin first); once we are stopping, no
        # signal may turn exit 0 into a crash, so they are ignored first of all
        try:
            _ignore_stop_signals()
        except KeyboardInterrupt:  # the one that was already on its way
            _ignore_stop_signals()
        _teardown(node)
    return 0


def supervisor_pid() -> int | None:
    """The pid in ``LOWG_SUPERVISOR_PID`` (None when unset, empty or not a pid)."""
    value = os.environ.get(SUPERVISOR_PID_ENV, '').strip()
    return int(value) if value.isdigit() and int(value) > 0 else None


def _follow_supervisor(pid: int) -> bool:
    """Arrange for this process to stop when process ``pid`` ends; False if it already has."""
    parent = os.getppid() == pid
    if parent and os.environ.get(SUPERVISOR_PDEATHSIG_ENV) == '1':
        _set_parent_death_signal(signal.SIGTERM)
    if not _supervisor_alive(pid, parent):  # it ended before the death signal was set
        return False
    watcher = threading.Thread(target=_watch_supervisor, args=(pid, parent),
                               name='lowg-supervisor-watch', daemon=True)
    watcher.start()
    return True


def _set_parent_death_signal(signum: int) -> bool:
    """Linux: the kernel sends ``signum`` to this process when its parent thread ends."""
    if not sys.platform.startswith('linux'):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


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


def _ignore_stop_signals() -> None:
    # a handler that does nothing, not SIG_IGN: a signal already caught but not yet handed
    # to Python then finds a callable (SIG_IGN would make Python print a race warning)
    signal.signal(signal.SIGINT, _stopping)
    signal.signal(signal.SIGTERM, _stopping)


def _stopping(signum, frame) -> None:
    """Handler of SIGINT/SIGTERM once a node is stopping: nothing more to do."""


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
