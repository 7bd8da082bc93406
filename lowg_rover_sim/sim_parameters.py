"""The sim node's ROS parameters, each declared once (:class:`ParameterSchema`).

:mod:`lowg_rover_sim.sim_node` declares exactly these (with their ranges, read-only and
descriptions), ``lowg-sim``'s options come from the ``option`` of each, and the table in
``docs/ros.md`` is :func:`markdown` (``test/lowg_rover_sim/test_node_parameters.py``
checks the document, ``test/ros/test_node_parameters.py`` the running node). No ROS here.
"""
from lowg_rover_sim.base.node_parameters import Parameter, ParameterSchema
from lowg_rover_sim.sim_loop import COMMAND_TIMEOUT_S, LOCKSTEP, MODES
from lowg_rover_sim.spec import DEFAULT_TASK, rover_task_names

NODE_NAME = 'lowg_sim'
IMU_STAMP_OFFSET_S = 0.003
"""Real time: the IMU's stamp after the joint states' (see :mod:`lowg_rover_sim.sim_node`)."""

SIM_PARAMETERS = ParameterSchema(NODE_NAME, (
    Parameter('task', str, DEFAULT_TASK, 'rover task (world), fixed at start',
              read_only=True, choices=rover_task_names(), option='--task'),
    Parameter('mode', str, LOCKSTEP, 'lockstep (each step waits for its command) or '
              'realtime (timer, last command held, watchdog), fixed at start',
              read_only=True, choices=MODES, option='--mode'),
    Parameter('reset_noise_scale', float, -1.0, "initial-state noise scale; negative: the "
              "task's default; fixed at start", read_only=True, option='--reset-noise-scale'),
    Parameter('episode_seed', int, 0, 'seed of the episode ~/reset starts (>= 0)',
              range=(0, 2**62), option='--seed'),
    Parameter('max_steps', int, 0, "episode length cap in control steps; 0: the task's",
              range=(0, 10**9), option='--max-steps'),
    Parameter('step_count', int, 1, 'control steps one ~/step call allows while paused',
              range=(1, 10**6)),
    Parameter('real_time_factor', float, 1.0, 'realtime mode: sim speed / wall speed',
              range=(0.01, 100.0), option='--real-time-factor'),
    Parameter('command_timeout_s', float, COMMAND_TIMEOUT_S, 'realtime mode: zero efforts '
              'after this long without a command (lockstep: how long a reset waits for the '
              "old episode's command)", range=(0.001, 3600.0)),
    Parameter('imu_stamp_offset_s', float, IMU_STAMP_OFFSET_S, 'realtime mode: /imu is '
              'stamped this long after /joint_states, as a separate IMU driver would '
              '(lockstep: equal stamps)', range=(0.0, 0.01)),
    Parameter('publish_odom', bool, True, 'publish /odom (and /tf where available)'),
    Parameter('autostart', bool, True, 'start an episode at launch (else: at the first '
              '~/reset)', read_only=True, option='--no-autostart'),
))
"""The sim node's parameters, in declaration order."""


def markdown() -> str:
    """The sim node's parameter table (``docs/ros.md``)."""
    return SIM_PARAMETERS.markdown()
