"""The controller node: an evolved genome driving the rover over ROS 2.

``ros2 run lowg_snn_controller controller --genome best.npz`` /
``lowg-controller --genome best.npz`` (or ``--ros-args -p genome_path:=best.npz``).
It needs a genome file and the rover's spec (:mod:`lowg_rover_sim.spec`) only: no
mujoco, no gymnasium, no simulator module (the ROS-free core is
:class:`lowg_snn_controller.rover_controller.RoverController`; which inputs make a step:
:mod:`lowg_snn_controller.input_monitor`).

Topics (relative names: a namespace moves them all):

- subscribes ``joint_states`` (sensor_msgs/JointState; joints matched by name, any
  order) and ``imu`` (sensor_msgs/Imu);
- publishes ``effort_controller/commands`` (std_msgs/Float64MultiArray, 13 efforts in N m,
  ``ACTUATED_JOINTS`` order; reliable, depth 10) and ``/diagnostics``
  (diagnostic_msgs/DiagnosticArray, about 1 Hz: loop rate, input ages, rejected messages,
  skipped and stale steps, stale periods, the genome in use).

Parameters (declared with their type, range and description; a bad value is refused with
one line):

- ``input_pairing`` (string, read-only, default ``realtime``): ``realtime``, for a
  rover's drivers: a steady timer at the genome's control step (``control_dt_s`` of the
  rover spec, 0.02 s) uses the latest joint state and IMU sample, each no older than its
  age limit; inputs best effort (sensor-data QoS, which matches reliable and best-effort
  drivers). ``exact``: a joint state and an IMU sample with the same stamp make one step
  at once, as the lockstep sim needs (reliable, depth 10; one command per pair, its label
  ``efforts@<sec>.<nanosec>``); the project's graph evaluation selects it.
- ``max_joint_state_age_s``, ``max_imu_age_s`` (double, read-only, in [0.001, 10],
  default 0.1): real time, how old the latest good reading of each input may be.
- ``genome_path`` (string): the genome file; setting it swaps the genome.

Stale or bad input (see :mod:`lowg_snn_controller.input_monitor`): while an input is
missing or older than its limit, each control step sends zero efforts and warns
(throttled); the first step with fresh input starts a new episode (the policy's initial
state). A message with a joint missing or a NaN/inf value is rejected (counted, warned);
a step whose latest message is such is skipped: real time, zero efforts; exact, no
command.

Episodes and genome swap: set ``genome_path`` (e.g. ``ros2 param set /lowg_controller
genome_path other.npz``). The file is loaded and checked at once; a file that cannot be
read, or whose architecture (description, genome size) differs from the running
controller's, is refused with the reason as the SetParameters result's ``reason``. An
accepted genome takes over at the next episode start, never within an episode: exact,
at the next pair stamped at or before the previous one (the sim's clock goes back to 0
at each ``~/reset``); real time, at the next control step, which starts a new episode.
"""
import argparse
import array
import sys
import time

from lowg_snn_controller.input_monitor import (
    AgeLimits,
    ExactPairing,
    LoopRate,
    PAIRINGS,
    RealtimePairing,
)
from lowg_snn_controller.rover_controller import genome_swap_problem, RoverController

__all__ = ['controller_node_class', 'genome_swap_problem', 'main', 'NODE_NAME']

NODE_NAME = 'lowg_controller'
DIAGNOSTICS_PERIOD_S = 1.0
WARN_THROTTLE_S = 1.0


def _make_node_class():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import (
        FloatingPointRange,
        ParameterDescriptor,
        ParameterType,
        SetParametersResult,
    )
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from lowg_rover_sim.spec import COMMAND_TOPIC, IMU_TOPIC, JOINT_STATES_TOPIC

    string, double = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE
    age_range = [FloatingPointRange(from_value=0.001, to_value=10.0)]

    def stamp_of(msg) -> tuple[int, int]:
        return (msg.header.stamp.sec, msg.header.stamp.nanosec)

    class ControllerNode(Node):
        """The controller node (see the module docstring)."""

        def __init__(self, genome_path: str = ''):
            super().__init__(NODE_NAME)
            self.declare_parameter('genome_path', genome_path, ParameterDescriptor(
                type=string, description='genome file (.npz) to run; setting it swaps the '
                'genome at the next episode start (refused if the architecture differs)'))
            self.declare_parameter('input_pairing', PAIRINGS[0], ParameterDescriptor(
                type=string, read_only=True, additional_constraints='realtime or exact',
                description="realtime: a control loop at the genome's control step on "
                "the latest joint state and IMU sample (a rover's drivers); exact: one "
                'step per joint state and IMU sample of equal stamp (lockstep sim)'))
            for name, what in (('max_joint_state_age_s', 'joint state'),
                               ('max_imu_age_s', 'IMU sample')):
                self.declare_parameter(name, 0.1, ParameterDescriptor(
                    type=double, read_only=True, floating_point_range=age_range,
                    description=f'realtime: the oldest the latest {what} may be (s, since '
                    'it arrived); older, the controller sends zero efforts'))
            path = self.get_parameter('genome_path').value
            if not path:
                raise ValueError('no genome: pass --genome FILE or -p genome_path:=FILE')
            pairing = self.get_parameter('input_pairing').value
            if pairing not in PAIRINGS:
                raise ValueError(f'input_pairing {pairing!r}: expected one of '
                                 f'{", ".join(PAIRINGS)}')
            self.core = RoverController.from_file(path)
            if pairing == 'exact':
                self.inputs = ExactPairing(self.core.spec.joint_names)
            else:
                self.inputs = RealtimePairing(AgeLimits(
                    self.get_parameter('max_joint_state_age_s').value,
                    self.get_parameter('max_imu_age_s').value), self.core.spec.joint_names)
            self._rate = LoopRate()
            self._stale_since_s = None  # real time: when the current stale spell began
            self._reported = self.inputs.snapshot()
            self._command = Float64MultiArray()
            self._command_dim = MultiArrayDimension(size=self.core.spec.act_dim,
                                                    stride=self.core.spec.act_dim)
            self._command.layout.dim = [self._command_dim]
            self._zeros = array.array('d', self.core.zero_efforts().tobytes())
            self.add_on_set_parameters_callback(self._on_set_parameters)
            quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
            commands_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            # No QoS-event waitables on the per-step topics: each one costs every spin.
            self._pub = self.create_publisher(
                Float64MultiArray, COMMAND_TOPIC, commands_qos,
                event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
            self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            inputs_qos = commands_qos if pairing == 'exact' else qos_profile_sensor_data
            self._per_step_subscriptions = (
                self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joints,
                                         inputs_qos, event_callbacks=quiet),
                self.create_subscription(Imu, IMU_TOPIC, self._on_imu, inputs_qos,
                                         event_callbacks=quiet))
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            if pairing == 'realtime':
                self.create_timer(self.core.spec.control_dt_s, self._on_control_tick,
                                  clock=steady)
            self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=steady)
            self._rate.report(time.monotonic())
            rate = ('every joint state + IMU pair of equal stamp' if pairing == 'exact' else
                    f'{1 / self.core.spec.control_dt_s:g} Hz, inputs at most '
                    f'{self.inputs.limits.joint_states_s:g} s (joint states) / '
                    f'{self.inputs.limits.imu_s:g} s (IMU) old')
            self.get_logger().info(
                f'{self.core.policy.arch} controller ready: {path} '
                f'({self.core.policy.genome_size} genes, task {self.core.task}); '
                f'input_pairing {pairing}: {rate}')

        def lockstep_subscriptions(self):
            """Exact pairing: the per-step subscriptions, served by
            :func:`lowg_rover_sim.spin.spin`'s lean lane; real time: none (the control
            timer sets the pace, the executor serves everything)."""
            return self._per_step_subscriptions if self.inputs.mode == 'exact' else ()

        def _on_set_parameters(self, parameters):
            for parameter in parameters:
                if parameter.name != 'genome_path':
                    continue
                problem = self.core.offer_genome(parameter.value)
                if problem is not None:
                    return SetParametersResult(successful=False, reason=problem)
                if self.inputs.mode == 'realtime':
                    self.inputs.restart()
                self.get_logger().info(f'genome {parameter.value} accepted; it takes over at '
                                       'the next episode start')
            return SetParametersResult(successful=True)

        def _on_joints(self, msg):
            problem = self.inputs.on_joint_state(msg.name, msg.position, msg.velocity,
                                                 stamp_of(msg), time.monotonic())
            if problem is not None:
                self.get_logger().warn(f'joint state rejected: {problem}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
            if self.inputs.mode == 'exact':
                self._on_exact_input()

        def _on_imu(self, msg):
            o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
            problem = self.inputs.on_imu((o.x, o.y, o.z, o.w), (g.x, g.y, g.z),
                                         (a.x, a.y, a.z), stamp_of(msg), time.monotonic())
            if problem is not None:
                self.get_logger().warn(f'IMU sample rejected: {problem}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
            if self.inputs.mode == 'exact':
                self._on_exact_input()

        def _on_exact_input(self):
            step = self.inputs.pair()
            if step is None:
                return
            self._rate.step()
            if step.new_episode:
                self._start_episode()
            if step.kind == 'skip':
                self.get_logger().warn(f'step skipped: {step.reason}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
                return
            # which observation this answers, so a lockstep sim can drop a late answer
            self._command_dim.label = f'efforts@{step.stamp[0]}.{step.stamp[1]:09d}'
            self._publish(array.array('d', self.core.efforts(step.observation).tobytes()))

        def _on_control_tick(self):
            now = time.monotonic()
            step = self.inputs.tick(now)
            self._rate.step()
            if step.kind == 'stale':
                self.get_logger().warn(f'stale input, sending zero efforts: {step.reason}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
                if self._stale_since_s is None:
                    self._stale_since_s = now
                self._publish(self._zeros)
            elif step.kind == 'skip':
                self.get_logger().warn(f'step skipped, sending zero efforts: {step.reason}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
                self._publish(self._zeros)
            else:
                if step.new_episode:
                    self._start_episode()
                if self._stale_since_s is not None:
                    waited = now - self._stale_since_s
                    self.get_logger().info(
                        f'inputs fresh after {waited:.2f} s: control starts' if
                        self.core.episodes == 1 and not self.inputs.counters.stale_periods
                        else f'fresh input after {waited:.2f} s without: control resumes '
                        'with a new episode')
                    self._stale_since_s = None
                self._publish(array.array('d', self.core.efforts(step.observation).tobytes()))

        def _publish(self, efforts: array.array):
            msg = self._command  # reused: publish() serialises it at once
            msg.data = efforts
            try:
                self._pub.publish(msg)
            except Exception:  # noqa: BLE001 - the context went away: we are shutting down
                if rclpy.ok():
                    raise

        def _start_episode(self):
            taken = self.core.start_episode()
            if taken is not None:
                self.get_logger().info(f'new genome in use: {taken}')

        def _publish_diagnostics(self):
            now = time.monotonic()
            ok, summary = self.inputs.health(now, self._reported)
            self._reported = self.inputs.snapshot()
            values = {
                'input_pairing': self.inputs.mode,
                'genome': self.core.genome_path,
                'genome_pending': self.core.genome_pending,
                'task': self.core.task,
                'architecture': self.core.policy.arch,
                'loop_rate_hz': f'{self._rate.report(now):.2f}',
                'episodes': self.core.episodes,
            }
            if self.inputs.mode == 'realtime':
                values['control_period_s'] = self.core.spec.control_dt_s
                for name, age in self.inputs.ages_s(now).items():
                    values[f'{name}_age_s'] = 'none yet' if age is None else f'{age:.4f}'
                values['max_joint_state_age_s'] = self.inputs.limits.joint_states_s
                values['max_imu_age_s'] = self.inputs.limits.imu_s
            values.update(vars(self.inputs.counters))
            status = DiagnosticStatus(
                level=DiagnosticStatus.OK if ok else DiagnosticStatus.WARN,
                name=f'{self.get_fully_qualified_name()}: control loop',
                hardware_id=self.core.task, message=summary,
                values=[KeyValue(key=key, value=str(value)) for key, value in values.items()])
            array_msg = DiagnosticArray(status=[status])
            array_msg.header.stamp = self.get_clock().now().to_msg()
            try:
                self._diagnostics.publish(array_msg)
            except Exception:  # noqa: BLE001 - shutting down
                if rclpy.ok():
                    raise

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
            'runs an evolved genome on /joint_states + /imu -> /effort_controller/commands '
            '(parameters: genome_path, input_pairing realtime|exact, max_joint_state_age_s, '
            'max_imu_age_s; see the README).')
        parser.add_argument('--genome', default='', help='genome file (.npz); or the '
                            'genome_path parameter')
        args = parser.parse_args(ros_args_stripped(argv))
        cls = controller_node_class()
        return run_node(lambda: cls(args.genome), argv)

    return _main()


if __name__ == '__main__':
    sys.exit(main())
