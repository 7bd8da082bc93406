"""The controller node: an evolved genome driving the rover over ROS 2, armed on purpose.

``ros2 run lowg_snn_controller controller --genome best.npz`` /
``lowg-controller --genome best.npz`` (or ``--ros-args -p genome_path:=best.npz``;
the command: :mod:`lowg_snn_controller.controller_main`).
It needs a genome file and the rover's spec (:mod:`lowg_rover_sim.spec`) only: no
mujoco, no gymnasium, no simulator module. The node is a thin adapter: the policy is
:class:`lowg_snn_controller.rover_controller.RoverController`, which inputs make a step
:mod:`lowg_snn_controller.input_monitor`, which command each step sends
:mod:`lowg_snn_controller.control_loop`, the safe command, tilt stop, soft start, limits
and timing figures :mod:`lowg_snn_controller.safety`, the lifecycle and arming state, the
log lines and the /diagnostics status :mod:`lowg_snn_controller.controller_state`; all
ROS-free.

A managed (lifecycle) node (``rclpy.lifecycle``; ``ros2 lifecycle set /lowg_controller
configure|activate|deactivate|cleanup|shutdown``, or the ``~/change_state`` service):

- *unconfigured* (at start): the genome file given is checked (a file that cannot be
  used stops the node with one line); nothing is published on the command topic.
- ``configure``: loads the genome (``genome_path``'s value now) and the rover spec,
  builds the policy, subscribes to the inputs and starts the control loop; a genome that
  cannot be used fails the transition with the reason (logged, on ``/diagnostics``).
- *inactive* (configured, not armed): realtime, the safe command at the control rate
  (a ros2_control effort controller holds the last command it got, so a silent
  controller would leave its last effort applied); exact, no command.
- ``activate`` arms it: the policy drives, from its initial state, soft-started;
  refused (the reason logged) while the IMU says the rover is tilted past the limit.
- ``deactivate`` disarms it: the safe command from the next control step on.
- ``cleanup`` / ``shutdown`` (and the process ending): one last command of zero efforts
  (damping held constant would not be damping), then the loop and the subscriptions go.
- ``autostart`` (read-only, default false): configure and activate at once, as a
  simulation wants; the launch file and the graph supervisor (``lowg-evolve --graph``,
  the lockstep evaluation, ``make evolve``'s graph paths) set it.

Topics (relative names: a namespace moves them all):

- subscribes ``joint_states`` (sensor_msgs/JointState; joints matched by name, any
  order) and ``imu`` (sensor_msgs/Imu);
- publishes ``effort_controller/commands`` (std_msgs/Float64MultiArray, 13 efforts in N m,
  ``ACTUATED_JOINTS`` order; reliable, depth 10) and ``/diagnostics``
  (diagnostic_msgs/DiagnosticArray, about 1 Hz, one status ``<node>: control loop``: its
  level, message and values are :meth:`lowg_snn_controller.controller_state.
  ControllerState.health`'s);
- service ``~/rearm`` (std_srvs/Trigger): clear a latched tilt stop while active
  (refused while still tilted); deactivate + activate does the same.

Parameters: :data:`lowg_snn_controller.controller_parameters.CONTROLLER_PARAMETERS`
(names, types, defaults, ranges, descriptions; the table in ``docs/ros.md``), declared
from it, all read-only but ``genome_path``; a bad value stops the node with one line.
``input_pairing`` chooses how inputs make a step:

- ``realtime``, for a rover's drivers: a steady timer at the genome's control step
  (``control_dt_s`` of the rover spec, 0.02 s) uses the latest joint state and IMU sample,
  each no older than its age limit (``max_joint_state_age_s``, ``max_imu_age_s``); inputs
  best effort (sensor-data QoS, which matches reliable and best-effort drivers).
- ``exact``: a joint state and an IMU sample with the same stamp make one step at once,
  as the lockstep sim needs (reliable, depth 10; one command per pair, labelled
  :func:`lowg_rover_sim.spec.efforts_label` of their stamp); the project's graph
  evaluation selects it.

The safety settings (``safe_damping_nms_per_rad``, ``max_tilt_rad``, ``soft_start_s``,
``effort_limit_scale``, ``timing_window_s``) are :data:`lowg_snn_controller.safety.
SETTINGS` (why 0.6 rad: :mod:`lowg_snn_controller.safety`).

Faults (realtime; every one sends the safe command, leg damping by default; see
:mod:`lowg_snn_controller.control_loop`): stale or missing input (warned, throttled; the
first step with fresh input starts a new episode); a message with a joint missing or a
NaN/inf value (rejected, counted; steps while it is the latest are skipped); a tilt
past ``max_tilt_rad`` (latched, ERROR, until re-armed); a non-finite effort (never
published, counted). Exact pairing keeps the headless bits: no soft start, no tilt stop
(the reasons: :mod:`lowg_snn_controller.control_loop`); a skipped pair gets no command.

Episodes and genome swap: set ``genome_path`` (e.g. ``ros2 param set /lowg_controller
genome_path other.npz``). The file is loaded and checked at once; a file that cannot be
read, or whose architecture (description, genome size) differs from the running
controller's, is refused with the reason as the SetParameters result's ``reason``. An
accepted genome takes over at the next episode start, never within an episode: exact,
at the next pair stamped at or before the previous one (the sim's clock goes back to 0
at each ``~/reset``); real time, at the next control step, which starts a new episode
(soft-started). Unconfigured, a readable file is accepted and ``configure`` loads it.
"""
import array
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from lowg_rover_sim.base.ros_parameters import declare
from lowg_rover_sim.spec import (
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    efforts_label,
    IMU_TOPIC,
    JOINT_STATES_TOPIC,
    rover_spec,
)
from lowg_snn_controller.controller_parameters import (
    age_limits,
    CONTROLLER_PARAMETERS,
    NODE_NAME,
    safety_config,
)
from lowg_snn_controller.controller_state import ControllerState
from lowg_snn_controller.genome_file import load_genome

__all__ = ['ControllerNode', 'NODE_NAME']

DIAGNOSTICS_PERIOD_S = 1.0
WARN_THROTTLE_S = 1.0
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
#: controller_state's levels (0, 1, 2) as diagnostic_msgs writes them
LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def stamp_of(msg) -> tuple[int, int]:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


class ControllerNode(LifecycleNode):
    """The controller node (see the module docstring); its state is :attr:`control`
    (:class:`lowg_snn_controller.controller_state.ControllerState`)."""

    def __init__(self, **values):
        """``values``: parameter values at start by name (:data:`CONTROLLER_PARAMETERS`;
        the ``--ros-args`` ones win); a value refused, no genome or a genome file that
        cannot be used stops the node (ValueError, one line)."""
        super().__init__(NODE_NAME)
        start = declare(self, CONTROLLER_PARAMETERS, values)
        path = start['genome_path']
        if not path:
            raise ValueError('no genome: pass --genome FILE or -p genome_path:=FILE')
        self.pairing = start['input_pairing']
        load_genome(path)  # a file that cannot be used stops the node now, in one line
        self.spec = rover_spec()
        self.control = ControllerState(self.pairing, age_limits(start), safety_config(start),
                                       self.spec, autostart=start['autostart'])
        self._timer = None
        self._command = Float64MultiArray()
        self._command_dim = MultiArrayDimension(size=self.spec.act_dim,
                                                stride=self.spec.act_dim)
        self._command.layout.dim = [self._command_dim]
        self._zeros = array.array('d', bytes(8 * self.spec.act_dim))
        self._per_step_subscriptions = ()
        commands_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # No QoS-event waitables on the per-step topics: each one costs every spin. A
        # plain publisher, not a lifecycle one, made once: inactive, realtime, it sends
        # the safe command, and cleanup's last zero command must still reach the rover.
        self._pub = self.create_publisher(
            Float64MultiArray, COMMAND_TOPIC, commands_qos,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics,
                          clock=self._steady)
        self.create_service(Trigger, '~/rearm', self._on_rearm)
        self.control.rate.report(time.monotonic())
        if start['autostart']:
            for transition in (self.trigger_configure, self.trigger_activate):
                if transition() != SUCCESS:
                    raise ValueError(f'autostart: {self.control.problem}')
        else:
            self.get_logger().info(
                f'controller unconfigured, genome {path}: configure, check '
                '/diagnostics, then activate to arm it')

    @property
    def loop(self):
        """The control loop (None unless configured)."""
        return self.control.loop

    # lifecycle transitions
    def on_configure(self, state):
        path = self.get_parameter('genome_path').value
        if self.control.configure(path) is not None:
            return self._refused()
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        commands_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        inputs_qos = commands_qos if self.pairing == 'exact' else qos_profile_sensor_data
        self._per_step_subscriptions = (
            self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joints,
                                     inputs_qos, event_callbacks=quiet),
            self.create_subscription(Imu, IMU_TOPIC, self._on_imu, inputs_qos,
                                     event_callbacks=quiet))
        self._timer = None
        if self.pairing == 'realtime':
            self._timer = self.create_timer(self.control.core.spec.control_dt_s,
                                            self._on_control_tick, clock=self._steady)
        self.get_logger().info(self.control.ready_message(path))
        return SUCCESS

    def on_activate(self, state):
        if self.control.activate() is not None:
            return self._refused()
        self.get_logger().info(self.control.armed_message())
        return SUCCESS

    def on_deactivate(self, state):
        self.control.deactivate()
        if self.pairing == 'realtime':
            self._publish(self._safe_now())
        self.get_logger().info('disarmed: sending the safe command')
        return SUCCESS

    def on_cleanup(self, state):
        self._release()
        self.control.state = 'unconfigured'
        self.get_logger().info('cleaned up: unconfigured')
        return SUCCESS

    def on_shutdown(self, state):
        self._release()
        self.control.state = 'finalized'
        return SUCCESS

    def on_error(self, state):
        self._release()
        self.control.state = 'unconfigured'
        return SUCCESS

    def _refused(self):
        self.get_logger().error(self.control.problem)
        return FAILURE

    def _release(self):
        """Zero efforts last (realtime), then the loop's entities go."""
        if self.loop is None:
            return
        if self.pairing == 'realtime':
            self._publish(self._zeros)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        for subscription in self._per_step_subscriptions:
            self.destroy_subscription(subscription)
        self._per_step_subscriptions = ()
        self.control.released()
        self._timer = None

    def destroy_node(self):
        try:
            self._release()
        except Exception:  # noqa: BLE001 - the context may be gone already
            pass
        return super().destroy_node()

    def lockstep_subscriptions(self):
        """Exact pairing, configured: the per-step subscriptions, served by
        :func:`lowg_rover_sim.base.spin.spin`'s lean lane; else none (real time: the
        control timer sets the pace, the executor serves everything)."""
        if self.pairing != 'exact' or self.loop is None:
            return ()
        return self._per_step_subscriptions

    # parameters and services
    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name != 'genome_path':
                continue
            configured = self.loop is not None
            problem = self.control.offer_genome(parameter.value)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
            if configured:
                self.get_logger().info(f'genome {parameter.value} accepted; it takes over '
                                       'at the next episode start')
        return SetParametersResult(successful=True)

    def _on_rearm(self, request, response):
        response.success, response.message = self.control.rearm()
        if self.control.state == 'active' and self.pairing == 'realtime':
            self.get_logger().info(response.message if response.success else
                                   f'rearm refused: {response.message}')
        return response

    # inputs and the control step
    def _on_joints(self, msg):
        problem = self.control.inputs.on_joint_state(msg.name, msg.position, msg.velocity,
                                                     stamp_of(msg), time.monotonic())
        if problem is not None:
            self.get_logger().warn(f'joint state rejected: {problem}',
                                   throttle_duration_sec=WARN_THROTTLE_S)
        if self.pairing == 'exact':
            self._on_exact_input()

    def _on_imu(self, msg):
        o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        problem = self.control.inputs.on_imu((o.x, o.y, o.z, o.w), (g.x, g.y, g.z),
                                             (a.x, a.y, a.z), stamp_of(msg),
                                             time.monotonic())
        if problem is not None:
            self.get_logger().warn(f'IMU sample rejected: {problem}',
                                   throttle_duration_sec=WARN_THROTTLE_S)
        if self.pairing == 'exact':
            self._on_exact_input()

    def _on_exact_input(self):
        step = self.control.inputs.pair()
        if step is None:
            return
        self.control.rate.step()
        tick = self.loop.step(step)
        if tick is None:
            if step.kind == 'skip' and self.loop.armed:
                self.get_logger().warn(f'step skipped: {step.reason}',
                                       throttle_duration_sec=WARN_THROTTLE_S)
            return
        self._announce(tick)
        # which observation this answers, so a lockstep sim can drop a late answer
        self._command_dim.label = efforts_label(*step.stamp)
        self._publish(array.array('d', tick.efforts.tobytes()))

    def _on_control_tick(self):
        now = time.monotonic()
        tick = self.loop.tick(now)
        self.control.rate.step()
        self._publish(array.array('d', tick.efforts.tobytes()))
        self.loop.computed(now)
        if tick.kind in ('stale', 'skip') and self.loop.armed:
            what = 'stale input' if tick.kind == 'stale' else 'step skipped'
            self.get_logger().warn(f'{what}, sending the safe command: {tick.reason}',
                                   throttle_duration_sec=WARN_THROTTLE_S)
        fresh = self.control.fresh_message(tick, now)
        if fresh is not None:
            self.get_logger().info(fresh)
        self._announce(tick)

    def _announce(self, tick):
        if tick.genome_taken is not None:
            self.get_logger().info(f'new genome in use: {tick.genome_taken}')
        if tick.new_stop:
            self.get_logger().error(f'{tick.reason}: sending the safe command until '
                                    're-armed (deactivate + activate, or ~/rearm)')
        elif tick.kind == 'nonfinite':
            self.get_logger().warn(f'{tick.reason}: sent the safe command instead',
                                   throttle_duration_sec=WARN_THROTTLE_S)

    def _safe_now(self) -> array.array:
        velocity = self.loop.fresh_velocity(time.monotonic())
        return array.array('d', self.loop.guard.safe(velocity).tobytes())

    def _publish(self, efforts: array.array):
        msg = self._command  # reused: publish() serialises it at once
        msg.data = efforts
        try:
            self._pub.publish(msg)
        except Exception:  # noqa: BLE001 - the context went away: we are shutting down
            if rclpy.ok():
                raise

    def _publish_diagnostics(self):
        level, message, values = self.control.health(time.monotonic())
        status = DiagnosticStatus(
            level=LEVELS[level], name=f'{self.get_fully_qualified_name()}: control loop',
            hardware_id=self.control.core.task if self.loop is not None else '',
            message=message,
            values=[KeyValue(key=key, value=str(value)) for key, value in values.items()])
        array_msg = DiagnosticArray(status=[status])
        array_msg.header.stamp = self.get_clock().now().to_msg()
        try:
            self._diagnostics.publish(array_msg)
        except Exception:  # noqa: BLE001 - shutting down
            if rclpy.ok():
                raise


if __name__ == '__main__':  # python -m lowg_snn_controller.controller_node: lowg-controller
    from lowg_snn_controller.controller_main import main

    sys.exit(main())
