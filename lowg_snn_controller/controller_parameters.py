"""The controller node's ROS parameters, each declared once (:class:`ParameterSchema`).

:mod:`lowg_snn_controller.controller_node` declares exactly these (type, range, read-only,
description); ``lowg-controller``'s ``--genome`` is ``genome_path``'s option; the table in
``docs/ros.md`` is :func:`markdown` (``test/lowg_rover_sim/test_node_parameters.py``
checks the document, ``test/ros/test_node_parameters.py`` the running node). The
defaults are written where their meaning is: the age limits' in
:class:`lowg_snn_controller.input_monitor.AgeLimits`, the safety settings' (with their
ranges and descriptions) in :data:`lowg_snn_controller.safety.SETTINGS`. All read-only
but ``genome_path``. No ROS here.
"""
from typing import Any, Mapping

from lowg_rover_sim.base.node_parameters import Parameter, ParameterSchema
from lowg_snn_controller.input_monitor import AgeLimits, PAIRINGS
from lowg_snn_controller.safety import SafetyConfig, SETTINGS

NODE_NAME = 'lowg_controller'
AGE_RANGE_S = (0.001, 10.0)
"""The range of the age limit parameters (s)."""
#: parameter -> (AgeLimits field, what the input is)
_AGE_LIMITS = {'max_joint_state_age_s': ('joint_states_s', 'joint state'),
               'max_imu_age_s': ('imu_s', 'IMU sample')}
_AGE_DEFAULTS = AgeLimits()

CONTROLLER_PARAMETERS = ParameterSchema(NODE_NAME, (
    Parameter('genome_path', str, '', 'genome file (.npz) to run; setting it swaps the '
              'genome at the next episode start (refused if the architecture differs)',
              option='--genome', default_text='from `--genome`'),
    Parameter('input_pairing', str, PAIRINGS[0], "realtime: a control loop at the genome's "
              "control step on the latest joint state and IMU sample (a rover's drivers); "
              'exact: one step per joint state and IMU sample of equal stamp (lockstep sim)',
              read_only=True, choices=PAIRINGS),
    *(Parameter(name, float, getattr(_AGE_DEFAULTS, field), f'realtime: the oldest the '
                f'latest {what} may be (s, since it arrived); older, the controller sends '
                'the safe command', read_only=True, range=AGE_RANGE_S)
      for name, (field, what) in _AGE_LIMITS.items()),
    Parameter('autostart', bool, False, 'configure and activate at start (a simulation); '
              'false: an operator arms the node (configure, activate)', read_only=True),
    *(Parameter(s.name, float, s.default, s.description, read_only=True,
                range=(s.low, s.high)) for s in SETTINGS),
))
"""The controller node's parameters, in declaration order."""


def age_limits(values: Mapping[str, Any]) -> AgeLimits:
    """The :class:`AgeLimits` of the parameter values ``values`` (by name)."""
    return AgeLimits(**{field: values[name] for name, (field, _) in _AGE_LIMITS.items()})


def safety_config(values: Mapping[str, Any]) -> SafetyConfig:
    """The :class:`SafetyConfig` of the parameter values ``values`` (by name)."""
    return SafetyConfig(**{s.name: values[s.name] for s in SETTINGS})


def markdown() -> str:
    """The controller node's parameter table (``docs/ros.md``)."""
    return CONTROLLER_PARAMETERS.markdown()
