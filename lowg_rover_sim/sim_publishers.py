"""The sim node's state topics: one instant of the rover as ROS messages.

:class:`StatePublisher` makes the publishers of ``/joint_states``, ``/imu``, ``/clock``,
``/odom`` and ``/tf`` on a node (reliable, depth 10, no QoS-event waitables: each one
costs every spin; names relative and from :mod:`lowg_rover_sim.spec`) and publishes a
:class:`lowg_rover_sim.telemetry.Telemetry` on them: the joint states and the IMU sample
first (what a lockstep controller waits for), then ``/clock``, ``/odom`` and ``/tf``, each
of these three only while it has a subscriber (a lockstep evaluation does not pay for
them); ``/tf`` only where ``tf2_msgs`` imports (a ROS install). The message objects are
made once and refilled (``publish()`` serialises them at once). The stamps and their
meaning: :mod:`lowg_rover_sim.sim_node`.
"""
import array

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from lowg_rover_sim.spec import (
    ACTUATED_JOINTS,
    BODY_FRAME,
    CLOCK_TOPIC,
    IMU_TOPIC,
    JOINT_STATES_TOPIC,
    ODOM_FRAME,
    ODOM_TOPIC,
    TF_TOPIC,
)

try:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs outside a ROS install: no live /tf
    TFMessage = None

__all__ = ['StatePublisher', 'time_msg']


def time_msg(nanoseconds: int) -> Time:
    """The builtin_interfaces/Time of ``nanoseconds``."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def _doubles(values) -> array.array:
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


class StatePublisher:
    """The state topics of ``node`` with the QoS ``qos`` (see the module docstring).
    ``publish_odom``: false, no /odom and no /tf (the node's parameter)."""

    def __init__(self, node, qos: QoSProfile, publish_odom: bool = True):
        # No QoS-event waitables on the per-step topics: each one costs every spin.
        quiet = {'event_callbacks': PublisherEventCallbacks(use_default_callbacks=False)}
        self._joint_pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, qos, **quiet)
        self._imu_pub = node.create_publisher(Imu, IMU_TOPIC, qos, **quiet)
        self._clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos, **quiet)
        self._odom_pub = node.create_publisher(Odometry, ODOM_TOPIC, qos, **quiet)
        self._tf_pub = (node.create_publisher(TFMessage, TF_TOPIC, qos, **quiet)
                        if TFMessage is not None else None)
        self.publish_odom = publish_odom
        self._joint_msg = JointState(name=list(ACTUATED_JOINTS))
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = BODY_FRAME
        self._clock_msg = Clock()
        self._odom_msg = Odometry(child_frame_id=BODY_FRAME)
        self._odom_msg.header.frame_id = ODOM_FRAME
        if TFMessage is not None:
            transform = TransformStamped(child_frame_id=BODY_FRAME)
            transform.header.frame_id = ODOM_FRAME
            self._tf_msg = TFMessage(transforms=[transform])

    def listening(self) -> bool:
        """/joint_states and /imu both have a subscriber (a lockstep observation waits
        for them)."""
        return bool(self._joint_pub.get_subscription_count() and
                    self._imu_pub.get_subscription_count())

    def publish(self, t, stamp_ns: int, imu_offset_ns: int = 0) -> None:
        """Publish the instant ``t`` (a Telemetry) of sim time ``stamp_ns``; /imu stamped
        ``imu_offset_ns`` later."""
        stamp = time_msg(stamp_ns)
        joints, imu = self._joint_msg, self._imu_msg
        joints.header.stamp = stamp
        joints.position = _doubles(t.joint_position)
        joints.velocity = _doubles(t.joint_velocity)
        joints.effort = _doubles(t.joint_effort)
        imu.header.stamp = time_msg(stamp_ns + imu_offset_ns) if imu_offset_ns else stamp
        o = imu.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in t.imu_orientation_xyzw)
        g = imu.angular_velocity
        g.x, g.y, g.z = (float(v) for v in t.imu_angular_velocity)
        a = imu.linear_acceleration
        a.x, a.y, a.z = (float(v) for v in t.imu_linear_acceleration)
        self._joint_pub.publish(joints)
        self._imu_pub.publish(imu)
        if self._clock_pub.get_subscription_count():
            self._clock_msg.clock = stamp
            self._clock_pub.publish(self._clock_msg)
        if not self.publish_odom:
            return
        odom_wanted = self._odom_pub.get_subscription_count() > 0
        tf_wanted = self._tf_pub is not None and self._tf_pub.get_subscription_count() > 0
        if not (odom_wanted or tf_wanted):
            return
        odom = self._odom_msg
        odom.header.stamp = stamp
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in t.body_position)
        q.x, q.y, q.z, q.w = (float(v) for v in t.body_orientation_xyzw)
        v, w = odom.twist.twist.linear, odom.twist.twist.angular
        v.x, v.y, v.z = (float(x) for x in t.body_linear_velocity)
        w.x, w.y, w.z = (float(x) for x in t.body_angular_velocity)
        if odom_wanted:
            self._odom_pub.publish(odom)
        if tf_wanted:
            tf = self._tf_msg.transforms[0]
            tf.header.stamp = stamp
            tf.transform.translation.x = p.x
            tf.transform.translation.y = p.y
            tf.transform.translation.z = p.z
            tf.transform.rotation = q
            self._tf_pub.publish(self._tf_msg)
