"""What every command-line entry point shares: ROS argument stripping, loopback-only DDS
by default, and one-line errors instead of tracebacks for user mistakes.

A user mistake is a :class:`UserError` (``ConfigError``, ``RunDirError``,
``GenomeFileError``, ``StudyError``, ... derive from it, and a command raises it for a bad
argument): :func:`cli_errors` prints it as one line and exits 2. Any other exception, a
plain ``ValueError`` included, is a bug of the program and keeps its traceback."""
import functools
import os
import sys


def default_loopback() -> None:
    """Keep DDS discovery on this machine unless the user chose otherwise.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when it is unset; set it to
    ``SUBNET`` to reach a real rover on the network.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def ros_args_stripped(argv=None) -> list[str]:
    """Command-line arguments without ``--ros-args ... [--]``, as ROS executables must."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' not in argv:
        return argv
    start = argv.index('--ros-args')
    end = argv.index('--', start) + 1 if '--' in argv[start:] else len(argv)
    return argv[:start] + argv[end:]


def ros_args_only(argv=None) -> list[str]:
    """The ``--ros-args ...`` part of the command line (for rclpy.init)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' not in argv:
        return []
    start = argv.index('--ros-args')
    end = argv.index('--', start) if '--' in argv[start:] else len(argv)
    return argv[start:end]


class UserError(ValueError):
    """A mistake of the user's that the command reports in one line (exit status 2).

    A ``ValueError``, so that callers that refuse bad values with ``except ValueError``
    (and tests with ``pytest.raises(ValueError)``) keep working; but :func:`cli_errors`
    turns only this type (and a missing or unreadable file) into one line."""


class GraphError(RuntimeError):
    """The ROS graph failed (a node exited, a service refused); reported, exit status 1."""


class GraphTimeoutError(GraphError, TimeoutError):
    """A node of the ROS graph did not answer in time (e.g. a silent controller)."""


def cli_errors(main):
    """Run ``main`` with loopback DDS defaulted; user errors (:class:`UserError`, a missing
    or unreadable file) print one line, exit 2; anything else keeps its traceback."""
    @functools.wraps(main)
    def wrapper(*args, **kwargs):
        default_loopback()
        try:
            return main(*args, **kwargs)
        except KeyboardInterrupt:
            print('interrupted', file=sys.stderr)
            return 130
        except (UserError, FileNotFoundError, PermissionError) as error:
            prog = os.path.basename(sys.argv[0]) or 'lowg'
            print(f'{prog}: error: {error}', file=sys.stderr)
            return 2
        except GraphError as error:
            prog = os.path.basename(sys.argv[0]) or 'lowg'
            print(f'{prog}: ROS graph error: {error}', file=sys.stderr)
            return 1
    return wrapper
