"""The controller node: an evolved genome driving the rover over ROS 2.

``ros2 run lowg_snn_controller controller --genome best.npz`` /
``lowg-controller --genome best.npz`` (or ``--ros-args -p genome_path:=best.npz``).

Subscribes ``/joint_states`` and ``/imu`` (reliable, depth 10), pairs them by header
stamp and computes exactly one command per pair: ``task.action_to_effort(action)`` on
``/effort_controller/commands`` (std_msgs/Float64MultiArray, N m, ``ACTUATED_JOINTS``
order). The observation is rebuilt with ``observation_from_telemetry``, bit-identical
to the headless one, so the graph gives the headless returns.

Episodes: a pair stamped at or before the previous one (the sim's clock goes back to 0
at each ``~/reset``) starts a new episode: the controller's state is reset then.

Genome swap: set the parameter ``genome_path`` (rcl_interfaces SetParameters, e.g.
``ros2 param set /lowg_controller genome_path other.npz``). The file is loaded and
checked at once; a file that cannot be read, or whose architecture (description, genome
size) differs from the running controller's, is refused with the reason as the
SetParameters result's ``reason``. An accepted genome takes over at the next episode
start, never within an episode.
"""
import argparse
import array
import sys

import numpy as np

NODE_NAME = 'lowg_controller'


def genome_swap_problem(record, policy) -> str | None:
    """Why a loaded genome record cannot replace the running ``policy`` (None: it can)."""
    if record.genome.shape != (policy.genome_size,):
        return (f'genome has {record.genome.size} genes, the running {policy.arch} '
                f'controller takes {policy.genome_size}')
    if record.description != policy.description():
        return (f'architecture differs from the running one ({record.description.get("arch")}'
                f' vs {policy.arch}, or other settings)')
    return None


def _make_node_class():
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    import rclpy
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from lowg_rover_sim.rover_model import ACTUATED_JOINTS
    from lowg_rover_sim.tasks import make_task, RoverTask
    from lowg_rover_sim.telemetry import observation_from_telemetry
    from lowg_snn_controller.genome_file import GenomeFileError, load_genome
    from lowg_snn_controller.layers import padded_rows

    joint_order = list(ACTUATED_JOINTS)

    class ControllerNode(Node):
        """The controller node (see the module docstring)."""

        def __init__(self, genome_path: str = ''):
            super().__init__(NODE_NAME)
            self.declare_parameter('genome_path', genome_path, ParameterDescriptor(
                description='genome file (.npz) to run; setting it swaps the genome at the '
                'next episode start (refused if the architecture differs)'))
            path = self.get_parameter('genome_path').value
            if not path:
                raise ValueError('no genome: pass --genome FILE or -p genome_path:=FILE')
            record = load_genome(path)
            self.policy = record.policy()
            self.task = make_task(record.task)
            if not isinstance(self.task, RoverTask) or \
                    (self.policy.obs_dim, self.policy.act_dim) != (35, 13):
                raise ValueError(f'{path}: a genome for task {record.task!r} '
                                 f'(obs {self.policy.obs_dim}, action {self.policy.act_dim});'
                                 ' the controller node drives the rover (35 / 13)')
            self.params = self.policy.unpack(record.genome[None, :])
            # One real row, kept padded to a whole gemm block as BatchEvaluator does (rows
            # are independent, so the padding changes nothing in row 0): the policy then
            # never re-pads its state in a step.
            self._rows = padded_rows(1)
            self._obs = np.zeros((1, self._rows, self.policy.obs_dim))
            self.state = self.policy.initial_state(1, self._rows)
            # compile (or load) the numba kernels now, not inside the first step's callback
            self.policy.step(self.params, self.state, self._obs)
            self._command = Float64MultiArray()
            self._command_dim = MultiArrayDimension(size=self.policy.act_dim,
                                                    stride=self.policy.act_dim)
            self._command.layout.dim = [self._command_dim]
            self._pending = None
            self._last_key = None
            self._joints = None
            self._imu = None
            self.commands_published = 0
            self.episodes = 0
            self.add_on_set_parameters_callback(self._on_set_parameters)
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            # No QoS-event waitables on the per-step topics: each one costs every spin.
            quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
            self._pub = self.create_publisher(
                Float64MultiArray, 'effort_controller/commands', qos,
                event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
            self._per_step_subscriptions = (
                self.create_subscription(JointState, 'joint_states', self._on_joints, qos,
                                         event_callbacks=quiet),
                self.create_subscription(Imu, 'imu', self._on_imu, qos,
                                         event_callbacks=quiet))
            self.get_logger().info(f'{self.policy.arch} controller ready: {path} '
                                   f'({self.policy.genome_size} genes, task {record.task})')

        def lockstep_subscriptions(self):
            """The per-step subscriptions, served by :func:`lowg_rover_sim.spin.spin`'s lean
            lane."""
            return self._per_step_subscriptions

        def _on_set_parameters(self, parameters):
            for parameter in parameters:
                if parameter.name != 'genome_path':
                    continue
                try:
                    record = load_genome(parameter.value)
                except GenomeFileError as error:
                    return SetParametersResult(successful=False, reason=str(error))
                problem = genome_swap_problem(record, self.policy)
                if problem is not None:
                    return SetParametersResult(successful=False,
                                               reason=f'{parameter.value}: {problem}')
                self._pending = self.policy.unpack(record.genome[None, :])
                self.get_logger().info(f'genome {parameter.value} accepted; it takes over at '
                                       'the next episode start')
            return SetParametersResult(successful=True)

        def _on_joints(self, msg):
            self._joints = msg
            self._pair()

        def _on_imu(self, msg):
            self._imu = msg
            self._pair()

        def _pair(self):
            joints, imu = self._joints, self._imu
            if joints is None or imu is None:
                return
            key = (joints.header.stamp.sec, joints.header.stamp.nanosec)
            if key != (imu.header.stamp.sec, imu.header.stamp.nanosec):
                return  # the other half of this instant is still on its way
            self._joints = self._imu = None
            if self._last_key is None or key <= self._last_key:
                self._start_episode()
            self._last_key = key
            try:
                obs = self._observation(joints, imu)
            except ValueError as error:
                self.get_logger().warn(f'observation skipped: {error}',
                                       throttle_duration_sec=1.0)
                return
            self._obs[0, 0] = obs
            action, self.state = self.policy.step(self.params, self.state, self._obs)
            efforts = self.task.action_to_effort(action[0, :1])[0]
            msg = self._command  # reused: publish() serialises it at once
            msg.data = array.array('d', efforts.tobytes())
            # which observation this answers, so a lockstep sim can drop a late answer
            self._command_dim.label = f'efforts@{key[0]}.{key[1]:09d}'
            try:
                self._pub.publish(msg)
            except Exception:  # noqa: BLE001 - the context went away: we are shutting down
                if rclpy.ok():
                    raise
                return
            self.commands_published += 1

        def _start_episode(self):
            if self._pending is not None:
                self.params, self._pending = self._pending, None
                self.get_logger().info('new genome in use')
            self.state = self.policy.initial_state(1, self._rows)
            self.episodes += 1

        @staticmethod
        def _observation(joints, imu) -> np.ndarray:
            position = np.asarray(joints.position, dtype=np.float64)
            velocity = np.asarray(joints.velocity, dtype=np.float64)
            if list(joints.name) != joint_order:
                names = list(joints.name)
                missing = [n for n in joint_order if n not in names]
                if missing or len(position) != len(names) or len(velocity) != len(names):
                    raise ValueError(f'joint states lack {missing or "positions/velocities"}')
                order = [names.index(n) for n in joint_order]
                position, velocity = position[order], velocity[order]
            if position.shape != (13,) or velocity.shape != (13,):
                raise ValueError(f'{position.size} positions / {velocity.size} velocities, '
                                 'expected 13')
            o, g, a = imu.orientation, imu.angular_velocity, imu.linear_acceleration
            return observation_from_telemetry(position, velocity, [o.x, o.y, o.z, o.w],
                                              [g.x, g.y, g.z], [a.x, a.y, a.z])

    return ControllerNode


_NODE_CLASS = None


def controller_node_class():
    """The ControllerNode class (built on first use: importing this needs no rclpy)."""
    global _NODE_CLASS
    if _NODE_CLASS is None:
        _NODE_CLASS = _make_node_class()
    return _NODE_CLASS


def main(argv=None) -> int:
    from lowg_rover_sim.cli import cli_errors, ros_args_stripped
    from lowg_rover_sim.node_runner import run_node

    @cli_errors
    def _main():
        parser = argparse.ArgumentParser(
            prog='lowg-controller', description='The lowg rover controller node (ROS 2): '
            'runs an evolved genome on /joint_states + /imu -> /effort_controller/commands.')
        parser.add_argument('--genome', default='', help='genome file (.npz); or the '
                            'genome_path parameter')
        args = parser.parse_args(ros_args_stripped(argv))
        cls = controller_node_class()
        return run_node(lambda: cls(args.genome), argv)

    return _main()


if __name__ == '__main__':
    sys.exit(main())
