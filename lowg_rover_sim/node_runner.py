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
  stopping at once) ends the process with exit 0 and a note on stderr.
"""
import os
import signal
import sys
import threading

#: seconds the node's teardown (destroying the node, shutting rclpy down) may take
TEARDOWN_GRACE_S = 5.0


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
    try:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()


def _end_stuck_teardown() -> None:
    sys.stderr.write(f'lowg: the ROS teardown did not finish within {TEARDOWN_GRACE_S:g} s '
                     'of the node stopping; exiting without it\n')
    sys.stderr.flush()
    os._exit(0)
