"""``lowg-controller`` / ``ros2 run lowg_snn_controller controller``: the controller's command.

Its one option, ``--genome FILE``, is the ``genome_path`` parameter's
(:data:`lowg_snn_controller.controller_parameters.CONTROLLER_PARAMETERS`); every other
parameter is set with ``--ros-args -p name:=value``. :func:`main` runs
:class:`lowg_snn_controller.controller_node.ControllerNode` with
:func:`lowg_rover_sim.base.node_runner.run_node` (signals, teardown); a refused value or a
genome file that cannot be used is one line and exit status 2.
"""
import argparse
import sys

from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped
from lowg_snn_controller.controller_parameters import CONTROLLER_PARAMETERS


def parser() -> argparse.ArgumentParser:
    """``lowg-controller``'s argument parser."""
    out = argparse.ArgumentParser(
        prog='lowg-controller', description='The lowg rover controller node (ROS 2, a '
        'managed node: configure, then activate to arm it, or -p autostart:=true): runs an '
        'evolved genome on /joint_states + /imu -> /effort_controller/commands (parameters: '
        + ', '.join(CONTROLLER_PARAMETERS.names()) + '; see docs/ros.md).')
    CONTROLLER_PARAMETERS.add_options(out)
    return out


def main(argv=None) -> int:
    @cli_errors
    def _main():
        from lowg_rover_sim.base.node_runner import run_node
        from lowg_snn_controller.controller_node import ControllerNode

        values = CONTROLLER_PARAMETERS.overrides(parser().parse_args(ros_args_stripped(argv)))
        return run_node(lambda: ControllerNode(**values), argv)

    return _main()


if __name__ == '__main__':
    sys.exit(main())
