"""``lowg-sim`` / ``ros2 run lowg_rover_sim sim``: the sim node's command.

Its options are those of :data:`lowg_rover_sim.sim_parameters.SIM_PARAMETERS` that have
one (``--task``, ``--mode``, ``--seed``, ...): an option given sets its parameter's value
at start, and ``--ros-args -p name:=value`` overrides it. :func:`main` runs
:class:`lowg_rover_sim.sim_node.SimNode` with :func:`lowg_rover_sim.base.node_runner.run_node`
(signals, teardown); a refused value is one line and exit status 2.
"""
import argparse
import sys

from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped
from lowg_rover_sim.sim_parameters import SIM_PARAMETERS


def parser() -> argparse.ArgumentParser:
    """``lowg-sim``'s argument parser."""
    out = argparse.ArgumentParser(
        prog='lowg-sim', description='The lowg rover simulation node (ROS 2). ROS '
        'parameters (--ros-args -p name:=value) override these options; every parameter: '
        'docs/ros.md.')
    SIM_PARAMETERS.add_options(out)
    return out


def parse_args(argv=None) -> argparse.Namespace:
    return parser().parse_args(ros_args_stripped(argv))


def main(argv=None) -> int:
    @cli_errors
    def _main():
        from lowg_rover_sim.base.node_runner import run_node
        from lowg_rover_sim.sim_node import SimNode

        values = SIM_PARAMETERS.overrides(parse_args(argv))
        return run_node(lambda: SimNode(**values), argv)

    return _main()


if __name__ == '__main__':
    sys.exit(main())
