"""Gait recordings as rosbag2 bags, written and read with ``rosbags`` (no ROS install).

A bag holds, for N recorded control steps (one :class:`~lowg_rover_sim.telemetry.Telemetry`
each, taken after the step):

| topic                         | type                             | messages |
|-------------------------------|----------------------------------|----------|
| ``/joint_states``             | ``sensor_msgs/msg/JointState``   | N        |
| ``/imu``                      | ``sensor_msgs/msg/Imu``          | N        |
| ``/effort_controller/commands`` | ``std_msgs/msg/Float64MultiArray`` | N      |
| ``/clock``                    | ``rosgraph_msgs/msg/Clock``      | N        |
| ``/odom``                     | ``nav_msgs/msg/Odometry``        | N        |
| ``/tf``                       | ``tf2_msgs/msg/TFMessage``       | N        |
| ``/robot_description``        | ``std_msgs/msg/String``          | 1        |

Header stamps and bag timestamps are the sim time of the step (bag timestamps in ns). The
command on ``/effort_controller/commands`` at a stamp is the one applied during the step
that ended there (the same values as ``JointState.effort``). ``/odom`` and ``/tf`` carry
``odom -> base_link``; the odometry twist is in ``base_link``. ``/robot_description`` is
offered transient local (as robot_state_publisher does), so ``ros2 bag play`` latches it.

Types come from the ROS 2 Jazzy typestore; the storage is MCAP by default, sqlite3 on
request, bag format version 9 (what Jazzy's rosbag2 writes).

The task a bag was recorded on is in its ``metadata.yaml``, as rosbag2's ``custom_data``
entry ``lowg.task`` (``ros2 bag info`` leaves it alone; :attr:`GaitBag.task`,
:func:`recorded_task`). A bag replays on that task only (:func:`replay_task`: lowg-render
takes it as the default ``--task`` and refuses another one; a bag written before the task
was recorded needs ``--task``).
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
                                Qos,
                                QosDurability,
                                QosHistory,
                                QosLiveliness,
                                QosReliability,
                                QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
import yaml

from lowg_rover_sim.base.atomic_write import atomic_directory
from lowg_rover_sim.base.cli import UserError
from lowg_rover_sim.spec import (
    BODY_FRAME,
    CLOCK_TOPIC,
    COMMAND_TOPIC,
    IMU_TOPIC,
    JOINT_STATES_TOPIC,
    ODOM_FRAME,
    ODOM_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    TF_TOPIC,
)

TASK_KEY = 'lowg.task'
"""The ``custom_data`` key of metadata.yaml that holds the task a bag was recorded on."""

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9

# the topics as the sim node publishes them outside a namespace (names: the spec's)
JOINT_STATES = '/' + JOINT_STATES_TOPIC
IMU = '/' + IMU_TOPIC
COMMANDS = '/' + COMMAND_TOPIC
CLOCK = '/' + CLOCK_TOPIC
ODOM = '/' + ODOM_TOPIC
TF = '/' + TF_TOPIC
ROBOT_DESCRIPTION = '/' + ROBOT_DESCRIPTION_TOPIC

TOPICS = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    IMU: 'sensor_msgs/msg/Imu',
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    CLOCK: 'rosgraph_msgs/msg/Clock',
    ODOM: 'nav_msgs/msg/Odometry',
    TF: 'tf2_msgs/msg/TFMessage',
    ROBOT_DESCRIPTION: 'std_msgs/msg/String',
}
"""Every topic of a gait bag and its message type."""
PER_STEP_TOPICS = tuple(t for t in TOPICS if t != ROBOT_DESCRIPTION)

_DEFAULT_TIME = QosTime(0, 0)


def _qos(durability: QosDurability, depth: int) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability,
               _DEFAULT_TIME, _DEFAULT_TIME, QosLiveliness.AUTOMATIC, _DEFAULT_TIME, False)


STREAM_QOS = _qos(QosDurability.VOLATILE, 10)
LATCHED_QOS = _qos(QosDurability.TRANSIENT_LOCAL, 1)


class BagError(UserError):
    """A bag that cannot be written or read as a gait bag (one-line message)."""


def typestore():
    """The ROS 2 Jazzy typestore every gait bag is written with."""
    return get_typestore(Stores.ROS2_JAZZY)


def _stamp(ts, time_s: float):
    ns = int(round(time_s * 1e9))
    return ts.types['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                   nanosec=ns % 1_000_000_000), ns


def _messages(ts, frame):
    """The per-step messages of one Telemetry frame: (topic -> message, timestamp ns)."""
    t = ts.types
    stamp, ns = _stamp(ts, frame.time_s)
    header = t['std_msgs/msg/Header']
    vec = t['geometry_msgs/msg/Vector3']
    quat = t['geometry_msgs/msg/Quaternion']

    def quaternion(xyzw):
        return quat(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))

    def vector(v):
        return vec(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    f64 = np.float64
    joint_state = t['sensor_msgs/msg/JointState'](
        header=header(stamp=stamp, frame_id=''), name=list(frame.joint_names),
        position=np.asarray(frame.joint_position, f64).copy(),
        velocity=np.asarray(frame.joint_velocity, f64).copy(),
        effort=np.asarray(frame.joint_effort, f64).copy())
    zeros9 = np.zeros(9, f64)
    imu = t['sensor_msgs/msg/Imu'](
        header=header(stamp=stamp, frame_id=BODY_FRAME),
        orientation=quaternion(frame.imu_orientation_xyzw), orientation_covariance=zeros9,
        angular_velocity=vector(frame.imu_angular_velocity),
        angular_velocity_covariance=zeros9,
        linear_acceleration=vector(frame.imu_linear_acceleration),
        linear_acceleration_covariance=zeros9)
    efforts = np.asarray(frame.joint_effort, f64).copy()
    layout = t['std_msgs/msg/MultiArrayLayout'](
        dim=[t['std_msgs/msg/MultiArrayDimension'](label='joints', size=efforts.size,
                                                   stride=efforts.size)],
        data_offset=0)
    commands = t['std_msgs/msg/Float64MultiArray'](layout=layout, data=efforts)
    clock = t['rosgraph_msgs/msg/Clock'](clock=stamp)
    point = t['geometry_msgs/msg/Point']
    p = frame.body_position
    pose = t['geometry_msgs/msg/Pose'](
        position=point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=quaternion(frame.body_orientation_xyzw))
    twist = t['geometry_msgs/msg/Twist'](linear=vector(frame.body_linear_velocity),
                                        angular=vector(frame.body_angular_velocity))
    zeros36 = np.zeros(36, f64)
    odom = t['nav_msgs/msg/Odometry'](
        header=header(stamp=stamp, frame_id=ODOM_FRAME), child_frame_id=BODY_FRAME,
        pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=zeros36),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=zeros36.copy()))
    transform = t['geometry_msgs/msg/TransformStamped'](
        header=header(stamp=stamp, frame_id=ODOM_FRAME), child_frame_id=BODY_FRAME,
        transform=t['geometry_msgs/msg/Transform'](
            translation=vector(p), rotation=quaternion(frame.body_orientation_xyzw)))
    tf = t['tf2_msgs/msg/TFMessage'](transforms=[transform])
    return {JOINT_STATES: joint_state, IMU: imu, COMMANDS: commands, CLOCK: clock,
            ODOM: odom, TF: tf}, ns


BAG_FILE_SUFFIXES = ('.mcap', '.db3')
"""What rosbag2 writes in a bag directory, beside ``metadata.yaml``."""


def check_replaceable(out_dir, force: bool) -> None:
    """Refuse (BagError, one line) to write a bag at ``out_dir`` where something is: only
    with ``force``, and only over a bag, a directory holding ``metadata.yaml`` and
    otherwise nothing but ``.mcap`` / ``.db3`` files (what rosbag2 writes); a directory
    holding anything else, a plain file or a symbolic link is never replaced."""
    out = Path(out_dir)
    if not (out.exists() or out.is_symlink()):
        return
    if not force:
        raise BagError(f'{out} exists already; pass --force to replace it')
    if out.is_symlink() or not out.is_dir():
        raise BagError(f'{out} is a file, not a bag directory; not replaced (choose another '
                       '--out)')
    try:
        entries = list(out.iterdir())
    except OSError as error:
        raise BagError(f'{out}: cannot list it ({error.strerror or error}); not '
                       'replaced') from None
    others = sorted(p.name for p in entries
                    if p.is_symlink() or not p.is_file()
                    or not (p.name == 'metadata.yaml' or p.suffix in BAG_FILE_SUFFIXES))
    if others or not (out / 'metadata.yaml').is_file():
        what = (f'holds {", ".join(others[:3])}{" ..." if len(others) > 3 else ""}'
                if others else 'has no metadata.yaml')
        raise BagError(f'{out} is not a bag (it {what}); --force replaces only a bag '
                       'directory (metadata.yaml and .mcap/.db3 files), choose another --out')


def write_gait_bag(out_dir, frames, *, storage: str = 'mcap', robot_description: str = '',
                   force: bool = False, task: str = '') -> Path:
    """Write ``frames`` (a sequence of Telemetry, one per control step) as a rosbag2 bag.

    The bag is built in a temporary directory beside ``out_dir`` and renamed into place
    at the end (:func:`lowg_rover_sim.base.atomic_write.atomic_directory`), so ``out_dir`` is
    either absent or a complete bag. An existing ``out_dir`` is refused (BagError) unless
    ``force``, which replaces it if it is a bag (:func:`check_replaceable`; anything else
    is refused even then). ``task``: the task the frames were recorded on, kept in
    metadata.yaml (``custom_data``, ``lowg.task``). Returns the bag's path.
    """
    out = Path(out_dir)
    if storage not in STORAGES:
        raise BagError(f'unknown bag storage {storage!r}, expected one of '
                       f'{", ".join(STORAGES)}')
    frames = list(frames)
    if not frames:
        raise BagError('no frames to write, expected at least one control step')
    times = np.array([f.time_s for f in frames])
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        raise BagError('frame times must be finite and strictly increasing')
    check_replaceable(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_directory(out, before_replace=lambda: check_replaceable(out, force)) \
            as bag_path:  # force: the old bag swapped out only if it still is one
        ts = typestore()
        serialize = ts.serialize_cdr
        with Writer(bag_path, version=BAG_VERSION, storage_plugin=STORAGES[storage]) as writer:
            if task:
                writer.set_custom_data(TASK_KEY, str(task))
            connections = {
                topic: writer.add_connection(
                    topic, msgtype, typestore=ts,
                    offered_qos_profiles=[LATCHED_QOS if topic == ROBOT_DESCRIPTION
                                          else STREAM_QOS])
                for topic, msgtype in TOPICS.items()}
            description = ts.types['std_msgs/msg/String'](data=str(robot_description))
            _, first_ns = _stamp(ts, frames[0].time_s)
            writer.write(connections[ROBOT_DESCRIPTION], first_ns,
                         serialize(description, TOPICS[ROBOT_DESCRIPTION]))
            for frame in frames:
                messages, ns = _messages(ts, frame)
                for topic, message in messages.items():
                    writer.write(connections[topic], ns, serialize(message, TOPICS[topic]))
    return out


@dataclass(frozen=True)
class GaitBag:
    """The contents of a gait bag as arrays, one row per recorded control step."""

    path: Path
    storage: str                       # 'mcap' or 'sqlite3'
    topics: dict                       # topic -> (msgtype, message count)
    timestamps_ns: dict                # topic -> (n,) int64 bag timestamps
    time_s: np.ndarray                 # (N,) /joint_states header stamps
    joint_names: tuple[str, ...]
    joint_position: np.ndarray         # (N, J)
    joint_velocity: np.ndarray         # (N, J)
    joint_effort: np.ndarray           # (N, J)
    commands: np.ndarray               # (N, J) /effort_controller/commands
    clock_s: np.ndarray                # (N,)
    imu_orientation_xyzw: np.ndarray   # (N, 4)
    imu_angular_velocity: np.ndarray   # (N, 3)
    imu_linear_acceleration: np.ndarray  # (N, 3)
    body_position: np.ndarray          # (N, 3) /odom pose
    body_orientation_xyzw: np.ndarray  # (N, 4)
    body_linear_velocity: np.ndarray   # (N, 3) /odom twist, base_link frame
    body_angular_velocity: np.ndarray  # (N, 3)
    tf_translation: np.ndarray         # (N, 3) odom -> base_link
    tf_rotation_xyzw: np.ndarray       # (N, 4)
    frame_ids: dict                    # 'odom', 'odom_child', 'tf', 'tf_child', 'imu'
    robot_description: str
    robot_description_qos: list        # offered QoS profiles of /robot_description
    task: str | None = None            # the task it was recorded on (None: not recorded)

    @property
    def num_steps(self) -> int:
        return int(self.time_s.size)


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def _xyzw(q) -> list[float]:
    return [q.x, q.y, q.z, q.w]


def read_gait_bag(path) -> GaitBag:
    """Read a bag written by :func:`write_gait_bag` (any storage) into a :class:`GaitBag`.

    Raises BagError (one line) if ``path`` is not a rosbag2 bag or lacks a gait topic.
    """
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml), expected a directory '
                       'written by lowg-record')
    rows = {topic: [] for topic in TOPICS}
    stamps = {topic: [] for topic in TOPICS}
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            present = {c.topic: c for c in reader.connections}
            missing = [t for t in TOPICS if t not in present]
            if missing:
                raise BagError(f'{path}: missing topics {missing}, expected {list(TOPICS)}')
            storage = 'mcap' if any(p.suffix == '.mcap' for p in path.iterdir()) else 'sqlite3'
            qos = list(present[ROBOT_DESCRIPTION].ext.offered_qos_profiles)
            topics = {t: (present[t].msgtype, present[t].msgcount) for t in TOPICS}
            wanted = [present[t] for t in TOPICS]
            for connection, timestamp, raw in reader.messages(connections=wanted):
                rows[connection.topic].append(reader.deserialize(raw, connection.msgtype))
                stamps[connection.topic].append(timestamp)
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001 - rosbags raises many kinds; one line out
        message = str(error).replace('\n', ' ')
        raise BagError(f'{path}: unreadable bag ({type(error).__name__}: {message})') from None
    joints, imus, cmds = rows[JOINT_STATES], rows[IMU], rows[COMMANDS]
    odoms, tfs, clocks = rows[ODOM], rows[TF], rows[CLOCK]
    if not joints:
        raise BagError(f'{path}: no {JOINT_STATES} messages')
    if not rows[ROBOT_DESCRIPTION]:
        raise BagError(f'{path}: no {ROBOT_DESCRIPTION} message')
    tf0 = tfs[0].transforms[0] if tfs and tfs[0].transforms else None
    return GaitBag(
        path=path, storage=storage, topics=topics,
        timestamps_ns={t: np.array(v, dtype=np.int64) for t, v in stamps.items()},
        time_s=np.array([_stamp_s(m.header.stamp) for m in joints]),
        joint_names=tuple(joints[0].name),
        joint_position=np.array([m.position for m in joints]),
        joint_velocity=np.array([m.velocity for m in joints]),
        joint_effort=np.array([m.effort for m in joints]),
        commands=np.array([m.data for m in cmds]),
        clock_s=np.array([_stamp_s(m.clock) for m in clocks]),
        imu_orientation_xyzw=np.array([_xyzw(m.orientation) for m in imus]),
        imu_angular_velocity=np.array([_xyz(m.angular_velocity) for m in imus]),
        imu_linear_acceleration=np.array([_xyz(m.linear_acceleration) for m in imus]),
        body_position=np.array([_xyz(m.pose.pose.position) for m in odoms]),
        body_orientation_xyzw=np.array([_xyzw(m.pose.pose.orientation) for m in odoms]),
        body_linear_velocity=np.array([_xyz(m.twist.twist.linear) for m in odoms]),
        body_angular_velocity=np.array([_xyz(m.twist.twist.angular) for m in odoms]),
        tf_translation=np.array([_xyz(m.transforms[0].transform.translation) for m in tfs]),
        tf_rotation_xyzw=np.array([_xyzw(m.transforms[0].transform.rotation) for m in tfs]),
        frame_ids={'odom': odoms[0].header.frame_id if odoms else '',
                   'odom_child': odoms[0].child_frame_id if odoms else '',
                   'tf': tf0.header.frame_id if tf0 else '',
                   'tf_child': tf0.child_frame_id if tf0 else '',
                   'imu': imus[0].header.frame_id if imus else ''},
        robot_description=rows[ROBOT_DESCRIPTION][0].data,
        robot_description_qos=qos,
        task=recorded_task(path),
    )


def recorded_task(path) -> str | None:
    """The task the bag at ``path`` was recorded on (metadata.yaml's ``custom_data``
    ``lowg.task``); None when the bag does not say (written before it was recorded)."""
    metadata = Path(path) / 'metadata.yaml'
    try:
        with open(metadata, encoding='utf-8') as stream:
            data = yaml.safe_load(stream) or {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise BagError(f'{metadata}: unreadable ({" ".join(str(error).split())})') from None
    info = data.get('rosbag2_bagfile_information') if isinstance(data, dict) else None
    custom = (info or {}).get('custom_data') if isinstance(info, dict) else None
    task = custom.get(TASK_KEY) if isinstance(custom, dict) else None
    return str(task) if task else None


def replay_task(path, task: str | None) -> str:
    """The task to replay the bag at ``path`` on, by one rule: the task it was recorded
    on; ``task`` (a user's ``--task``) must be that one, or is refused (BagError: the
    video would show the gait under another world's name). A bag that does not record its
    task (written before it was) needs ``task``; so does a path that is not a bag (which
    :func:`read_gait_bag` then refuses)."""
    recorded = recorded_task(path) if (Path(path) / 'metadata.yaml').is_file() else None
    if recorded is None:
        if task is None:
            raise BagError(f'--task is required with --bag: {path} does not record its task '
                           '(a bag written before bags did, or not a bag)')
        return task
    if task is not None and task != recorded:
        raise BagError(f'{path} was recorded on {recorded!r}, not {task!r}; a bag replays on '
                       'its own task (leave out --task)')
    return recorded
