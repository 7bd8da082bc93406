"""Shared pieces of the ROS tests: graphs of node processes and a probe node."""
import time

import numpy as np

from lowg_evolution.graph_supervisor import controller_command, Graph, sim_command
from lowg_snn_controller import make_policy, save_genome

TASK = 'moon'


def snn_policy():
    return make_policy('snn', 35, 13)


def write_genome(path, policy, seed=0):
    genome = policy.init_genomes(np.random.default_rng(seed), 1)[0]
    return save_genome(path, genome, policy.description(), TASK, 0.0)


def start_graph(tmp_path, *, controller_genome=None, sim_args=None, input_pairing='exact',
                **sim_kwargs):
    commands = {'sim': sim_command(TASK, **sim_kwargs) + list(sim_args or [])}
    if controller_genome is not None:
        commands['controller'] = controller_command(controller_genome,
                                                    input_pairing=input_pairing)
    return Graph(commands, log_dir=tmp_path / 'logs').start()


def wait_until(predicate, timeout_s, spin=None, what='condition'):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)


class Probe:
    """An rclpy node of the test's own (own context, no signal handlers)."""

    def __init__(self, name='lowg_test_probe'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds=0.05):
        self.executor.spin_once(timeout_sec=seconds)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin(0.02)

    def close(self):
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
