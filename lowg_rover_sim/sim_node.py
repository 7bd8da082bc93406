"""The simulation node: one rover (``make_vec(task, 1)``) on the ROS 2 graph.

``ros2 run lowg_rover_sim sim --task moon`` / ``lowg-sim --task moon [--mode realtime]``
(:mod:`lowg_rover_sim.sim_main`; its parameters: :mod:`lowg_rover_sim.sim_parameters`,
the table in ``docs/ros.md``).

A thin adapter: the episode logic (lockstep, real time, pause, step, reset, watchdog) is
:class:`lowg_rover_sim.sim_loop.SimLoop`, which has no ROS in it; this node turns
messages, service calls and timer ticks into its events and publishes what it returns.
:func:`lowg_rover_sim.base.node_runner.run_node` runs it (signals, teardown). The state
topics' messages are :class:`lowg_rover_sim.sim_publishers.StatePublisher`'s.

Publishes (per control step, reliable, depth 10; stamps are sim time; names relative,
so that ``--ros-args -r __ns:=/rover_1`` moves them all under ``/rover_1``;
names from :mod:`lowg_rover_sim.spec`):
``/joint_states`` (sensor_msgs/JointState, ``ACTUATED_JOINTS`` order, effort = the command
applied), ``/imu`` (sensor_msgs/Imu, frame ``base_link``), ``/clock``
(rosgraph_msgs/Clock), ``/odom`` (nav_msgs/Odometry, ``odom`` -> ``base_link``) and
``/tf`` where ``tf2_msgs`` imports (a ROS install); these last three only in steps where
they have a subscriber. Once, transient local:
``/robot_description`` (std_msgs/String, the URDF). At each episode end:
``~/episode_result`` (std_msgs/Float64MultiArray ``[return, length, failure (0/1),
episode_seed, episode_id]``, the same numbers ``BatchEvaluator`` gives; reliable,
transient local, depth 10, so a late subscriber still gets the last ones).

Stamps: ``/joint_states``, ``/clock``, ``/odom`` and ``/tf`` carry the sim time ``t`` of
the state they describe (0 at each episode start). ``/imu``:
- lockstep: stamped ``t`` too, exactly the joint states' stamp: one observation is the
  pair with equal stamps (the controller's ``exact`` pairing, which gives the headless
  bits);
- realtime: stamped ``t + imu_stamp_offset_s`` (default 0.003 s), as a separate IMU
  driver would stamp it: its samples are never taken at the encoders' instant, so a
  controller must pair the latest joint state with the latest IMU sample (each within an
  age limit) as on hardware. The reading itself is the state at ``t`` (the few ms of
  motion between the two instants are not simulated). Both come once per control step
  (``dt`` sim seconds, ``dt / real_time_factor`` wall seconds), the IMU right after the
  joint states. ``imu_stamp_offset_s:=0.0`` stamps them alike again.

Subscribes ``/effort_controller/commands`` (std_msgs/Float64MultiArray, 13 efforts in N m
in ``ACTUATED_JOINTS`` order). As ros2_controllers' forward command controller does, a
command of the wrong length or with non-finite values is dropped, counted
(``dropped_commands``) and warned about (throttled); no message crashes the node. A
finite effort beyond the spec's limit (60 N m legs, 10 N m wheel by default) is clamped
to it (:func:`lowg_rover_sim.efforts.clamp_to_limits`, the headless env's rule), counted
(``clamped_efforts``, values) and warned about (throttled): what is applied, costed in the
reward and echoed on ``/joint_states.effort`` is the clamped effort.

Services (std_srvs): ``~/reset`` (Trigger: a new episode from the ``episode_seed``
parameter; the reply's message is ``episode <id> seed <seed>``), ``~/pause`` (SetBool:
true pauses, false resumes), ``~/step`` (Trigger, while paused: allow ``step_count``
more control steps; in lockstep each of them still waits for its command).

Modes (``mode``, fixed at start):
- ``lockstep`` (default): the sim publishes an observation (joint states + IMU of one
  instant), waits for exactly one command, steps with it and publishes the next one; an
  ended episode waits for ``~/reset``; a reset while an observation awaits its
  command first takes (and drops) that command, so no command of the old episode ever
  reaches the new one (it gives up waiting after ``command_timeout_s``). Nothing is
  published to nobody: the first observation waits until /joint_states and /imu have a
  subscriber. Commands that arrive when none is awaited, or that name (in their layout
  label ``efforts@<sec>.<nanosec>``) another observation than the last, are ignored
  (counted in ``ignored_commands``).
- ``realtime``: a timer steps at ``real_time_factor`` x real time with the last command;
  after ``command_timeout_s`` without a command the watchdog applies zero efforts (as
  ros2_control's command timeouts do). An ended episode is reset at once (same seed
  parameter). The sim time on /clock goes back to 0 at each reset: the controller uses
  this to start its own episode.
"""
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import SetBool, Trigger

from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.base.ros_parameters import declare
from lowg_rover_sim.efforts import clamp_to_limits
from lowg_rover_sim.sim_loop import Publish, REALTIME, SimLoop
from lowg_rover_sim.sim_parameters import NODE_NAME, SIM_PARAMETERS
from lowg_rover_sim.sim_publishers import StatePublisher
from lowg_rover_sim.spec import (
    answered_stamp,
    COMMAND_TOPIC,
    EPISODE_RESULT_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
)
from lowg_rover_sim.telemetry import telemetry_from_env
from lowg_rover_sim.vec_env import make_vec

__all__ = ['check_command', 'command_stamp', 'NODE_NAME', 'RESULT_LABEL', 'SimNode']

RESULT_LABEL = 'return|length|failure|episode_seed|episode_id'


def command_stamp(msg) -> str | None:
    """The observation stamp a command answers, if its sender put it in the first layout
    dimension's label (:func:`lowg_rover_sim.spec.efforts_label`, as our controller
    does); None for plain commands, which are taken as the answer to the current
    observation."""
    try:
        label = msg.layout.dim[0].label if msg.layout.dim else ''
    except (AttributeError, IndexError):
        return None
    return answered_stamp(label)


def check_command(data, size: int) -> str | None:
    """Why a command cannot be applied (None if it can): wrong length or non-finite."""
    values = np.asarray(data, dtype=np.float64)
    if values.shape != (size,):
        return f'{values.size} values, expected {size} (one per actuated joint)'
    if not np.isfinite(values).all():
        return 'non-finite values (NaN/inf)'
    return None


class SimNode(Node):
    """The sim node (see the module docstring)."""

    def __init__(self, **values):
        """``values``: parameter values at start by name (:data:`SIM_PARAMETERS`; the
        ``--ros-args`` ones win); a value refused stops the node (ValueError, one line)."""
        super().__init__(NODE_NAME)
        start = declare(self, SIM_PARAMETERS, values)
        task, mode, noise = start['task'], start['mode'], start['reset_noise_scale']
        self.env = make_vec(task, 1, num_threads=1, autoreset=False,
                            reset_noise_scale=None if noise < 0 else noise)
        self.task = self.env.task
        self.mode = mode
        self.add_on_set_parameters_callback(self._check_parameters)

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._state = StatePublisher(self, qos, publish_odom=bool(start['publish_odom']))
        results = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._result_pub = self.create_publisher(
            Float64MultiArray, f'~/{EPISODE_RESULT_TOPIC}', results)
        description = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, latched)
        description.publish(String(data=resource_path('urdf', 'rover.urdf').read_text()))
        self._description_pub = description
        self._command_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command, qos,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        # resolved: /effort_controller/commands, or under the namespace
        self._command_topic = self._command_sub.topic_name
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/step', self._on_step)

        self._result_dim = [MultiArrayDimension(label=RESULT_LABEL, size=5, stride=5)]
        # read every step: cached, and refreshed once a parameter change is accepted
        self._imu_offset_ns = self._imu_offset(start['imu_stamp_offset_s'])
        self.loop = SimLoop(
            self.env, mode, listening=self._state.listening, episode_seed=start['episode_seed'],
            max_steps=start['max_steps'], step_count=start['step_count'],
            command_timeout_s=start['command_timeout_s'])
        self.add_post_set_parameters_callback(self._parameters_changed)
        self.dropped_commands = 0
        self.clamped_efforts = 0
        self._timer = None
        if start['autostart']:
            self._publish(self.loop.start())
        if mode == 'lockstep':
            self.create_timer(0.05, self._on_timer)
        else:
            self._make_timer()
        self.get_logger().info(
            f'{task} sim ready ({mode}, dt {self.task.dt_s:g} s, '
            f'{self.task.act_dim} joints)')

    @property
    def ignored_commands(self) -> int:
        return self.loop.ignored_commands

    @property
    def episode_id(self) -> int:
        return self.loop.episode_id

    # -- parameters ----------------------------------------------------------------
    def lockstep_subscriptions(self):
        """The subscriptions :func:`lowg_rover_sim.base.spin.spin` serves in its lean lane:
        the command topic in lockstep; none in real time (the timer sets the pace)."""
        return (self._command_sub,) if self.mode == 'lockstep' else ()

    def _check_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'real_time_factor' and self._timer is not None:
                self._make_timer(float(parameter.value))
        return SetParametersResult(successful=True)

    def _imu_offset(self, seconds: float) -> int:
        """The IMU stamp's offset in ns: the parameter in realtime, 0 in lockstep."""
        if self.mode != REALTIME:
            return 0
        return int(round(float(seconds) * 1e9))

    def _parameters_changed(self, parameters):
        loop = self.loop
        for parameter in parameters:
            if parameter.name == 'publish_odom':
                self._state.publish_odom = bool(parameter.value)
            elif parameter.name == 'max_steps':
                loop.max_steps = int(parameter.value)
            elif parameter.name == 'episode_seed':
                loop.episode_seed = int(parameter.value)
            elif parameter.name == 'step_count':
                loop.step_count = int(parameter.value)
            elif parameter.name == 'command_timeout_s':
                loop.command_timeout_s = float(parameter.value)
            elif parameter.name == 'imu_stamp_offset_s':
                self._imu_offset_ns = self._imu_offset(parameter.value)

    def _make_timer(self, factor: float | None = None):
        if self._timer is not None:
            self.destroy_timer(self._timer)
        factor = factor or self.get_parameter('real_time_factor').value
        self._timer = self.create_timer(self.task.dt_s / factor, self._on_timer)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- publishing ----------------------------------------------------------------
    def _publish(self, out: Publish) -> None:
        """Publish what the loop asked for: the state, then an episode's result."""
        if out.state:
            self._publish_state()
        if out.result is not None:
            msg = Float64MultiArray()
            msg.layout.dim = self._result_dim
            msg.data = out.result.as_list()
            self._result_pub.publish(msg)
            self.get_logger().debug(
                f'episode {out.result.episode_id} ended: return '
                f'{out.result.episode_return:.6g}, {out.result.length} steps')

    def _publish_state(self):
        """Publish the current instant (:class:`lowg_rover_sim.sim_publishers.
        StatePublisher`: /joint_states and /imu, then /clock, /odom and /tf where they
        have a subscriber)."""
        self._state.publish(telemetry_from_env(self.env, 0, self.loop.efforts),
                            self.loop.observation_ns, self._imu_offset_ns)

    # -- events --------------------------------------------------------------------
    def _on_command(self, msg):
        try:
            data = np.array(msg.data, dtype=np.float64)
            problem = check_command(data, self.task.act_dim)
        except Exception as error:  # noqa: BLE001 - no message may crash the sim
            problem = f'unreadable ({error})'
        if problem is not None:
            self.dropped_commands += 1
            self.get_logger().warn(
                f'dropped a command on {self._command_topic}: {problem} '
                f'({self.dropped_commands} dropped so far)', throttle_duration_sec=1.0)
            return
        data, clamped = clamp_to_limits(data, self.task.effort_limits)
        if clamped:
            self.clamped_efforts += clamped
            self.get_logger().warn(
                f'clamped {clamped} effort(s) on {self._command_topic} to the limits '
                f'({self.clamped_efforts} clamped so far)', throttle_duration_sec=1.0)
        loop = self.loop
        tripped, ignored = loop.watchdog_tripped, loop.ignored_commands
        if self.mode == 'realtime':
            self._publish(loop.command(data, now_ns=self._now_ns()))
            if tripped and not loop.watchdog_tripped:
                self.get_logger().info('commands are back')
            return
        self._publish(loop.command(data, command_stamp(msg)))
        if loop.ignored_commands != ignored:
            self.get_logger().debug('command ignored: it answers no awaited observation')

    def _on_timer(self):
        loop = self.loop
        tripped = loop.watchdog_tripped
        self._publish(loop.tick(self._now_ns()))
        if loop.watchdog_tripped and not tripped:
            self.get_logger().warn(f'no command for {loop.command_timeout_s:g} s: '
                                   'zero efforts')

    def _on_reset(self, request, response):
        seed = self.loop.episode_seed
        self._publish(self.loop.reset(self._now_ns()))
        response.success = True
        response.message = f'episode {self.loop.requested_episode_id} seed {seed}'
        return response

    def _on_pause(self, request, response):
        self._publish(self.loop.pause(bool(request.data)))
        response.success = True
        response.message = 'paused' if self.loop.paused else 'running'
        return response

    def _on_step(self, request, response):
        if not self.loop.paused:
            response.success = False
            response.message = 'the sim is running; pause it (~/pause true) to step'
            return response
        allowed = self.loop.step_budget + self.loop.step_count  # before a held command
        self._publish(self.loop.step())
        response.success = True
        response.message = f'{allowed} steps allowed'
        return response


if __name__ == '__main__':  # python -m lowg_rover_sim.sim_node: lowg-sim
    from lowg_rover_sim.sim_main import main

    sys.exit(main())
