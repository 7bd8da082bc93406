"""The nodes' parameter schemas (issue 20): the docs' tables are their output, the commands'
options come from them, each default is written once, and a schema with a wrong default
does not build. No ROS here (test/ros/test_node_parameters.py checks the running nodes)."""
from pathlib import Path
import re

import pytest

from lowg_rover_sim.base.node_parameters import Parameter, ParameterSchema
from lowg_rover_sim.sim_main import parse_args
from lowg_rover_sim.sim_parameters import SIM_PARAMETERS
from lowg_snn_controller.controller_main import parser as controller_parser
from lowg_snn_controller.controller_parameters import (
    age_limits,
    CONTROLLER_PARAMETERS,
    safety_config,
)
from lowg_snn_controller.input_monitor import AgeLimits
from lowg_snn_controller.safety import SafetyConfig

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = (SIM_PARAMETERS, CONTROLLER_PARAMETERS)
PACKAGES = ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution')


def _doc_table(node: str) -> str:
    text = (REPO / 'docs' / 'ros.md').read_text(encoding='utf-8')
    found = re.findall(rf'<!-- parameters of {node} -->\n(.*?)<!-- end of the parameters -->',
                       text, flags=re.S)
    assert len(found) == 1, f'docs/ros.md has {len(found)} parameter tables of {node}'
    return found[0]


@pytest.mark.parametrize('schema', SCHEMAS, ids=lambda s: s.node)
def test_the_docs_table_is_the_schemas(schema):
    assert _doc_table(schema.node) == schema.markdown(), (
        f"docs/ros.md: the parameter table of {schema.node} is not the schema's; paste "
        f"{schema.node}'s ParameterSchema.markdown() between its markers")


def test_the_sim_options_set_their_parameters_and_nothing_else():
    assert SIM_PARAMETERS.overrides(parse_args([])) == {}
    args = parse_args(['--task', 'mars', '--mode', 'realtime', '--seed', '7', '--max-steps',
                       '9', '--reset-noise-scale', '0.2', '--real-time-factor', '2',
                       '--no-autostart', '--ros-args', '-p', 'step_count:=3'])
    assert SIM_PARAMETERS.overrides(args) == {
        'task': 'mars', 'mode': 'realtime', 'episode_seed': 7, 'max_steps': 9,
        'reset_noise_scale': 0.2, 'real_time_factor': 2.0, 'autostart': False}
    with pytest.raises(SystemExit):
        parse_args(['--task', 'venus'])


def test_a_command_line_from_the_schema_parses_back_to_its_values():
    values = {'task': 'mars', 'mode': 'realtime', 'episode_seed': 7, 'max_steps': 9,
              'reset_noise_scale': 0.2, 'real_time_factor': 2.5, 'autostart': False}
    argv = SIM_PARAMETERS.command_line(values)
    assert argv[:4] == ['--task', 'mars', '--mode', 'realtime'] and argv[-1] == '--no-autostart'
    assert SIM_PARAMETERS.overrides(parse_args(argv)) == values
    assert SIM_PARAMETERS.command_line({'autostart': True, 'episode_seed': None}) == []
    with pytest.raises(ValueError, match='step_count has no command-line option'):
        SIM_PARAMETERS.command_line({'step_count': 2})
    assert CONTROLLER_PARAMETERS.ros_arguments({'autostart': True, 'max_tilt_rad': 0.5}) == [
        '-p', 'autostart:=true', '-p', 'max_tilt_rad:=0.5']
    with pytest.raises(KeyError):
        CONTROLLER_PARAMETERS.ros_arguments({'no_such_parameter': 1})


def test_the_controller_option_is_genome_path():
    args = controller_parser().parse_args(['--genome', 'best.npz'])
    assert CONTROLLER_PARAMETERS.overrides(args) == {'genome_path': 'best.npz'}


def test_the_controller_defaults_are_the_cores():
    """The age limits and the safety settings at their parameters' defaults are the cores'
    defaults (each written once: in AgeLimits and safety.SETTINGS)."""
    defaults = CONTROLLER_PARAMETERS.defaults()
    assert age_limits(defaults) == AgeLimits()
    assert safety_config(defaults) == SafetyConfig()


@pytest.mark.parametrize(('kwargs', 'message'), [
    ({'type': float, 'default': 'x'}, "default 'x' is not a float"),
    ({'type': int, 'default': 5, 'range': (0, 3)}, 'outside'),
    ({'type': str, 'default': 'c', 'choices': ('a', 'b')}, 'is not one of'),
    ({'type': bool, 'default': False, 'option': '--no-x'}, 'would set the default'),
    ({'type': list, 'default': []}, 'expected one of bool'),
])
def test_a_wrong_schema_does_not_build(kwargs, message):
    with pytest.raises((TypeError, ValueError), match=message):
        Parameter('x', description='', **kwargs)


def test_a_parameter_declared_twice_is_refused():
    p = Parameter('x', int, 0, '')
    with pytest.raises(ValueError, match='declared twice: x'):
        ParameterSchema('n', (p, p))


#: a default, the one module that writes it, and the modules that must take it from there
ONCE = {
    'command_timeout_s': ('0.5', 'lowg_rover_sim/sim_loop.py', (
        'lowg_rover_sim/sim_parameters.py', 'lowg_rover_sim/sim_node.py',
        'lowg_rover_sim/sim_main.py')),
    'max_joint_state_age_s, max_imu_age_s': ('0.1', 'lowg_snn_controller/input_monitor.py', (
        'lowg_snn_controller/controller_parameters.py', 'lowg_snn_controller/controller_node.py',
        'lowg_snn_controller/controller_main.py')),
}


@pytest.mark.parametrize('setting', ONCE)
def test_a_default_is_written_once(setting):
    value, home, users = ONCE[setting]
    literal = re.compile(rf'(?<![\w.]){re.escape(value)}(?![\w.])')

    def lines(module):
        text = (REPO / module).read_text(encoding='utf-8')
        return [n for n, line in enumerate(text.splitlines(), 1)
                if literal.search(line.split('#')[0]) and not line.lstrip().startswith(
                    ('"', "'", '``', '-', '(', 'f"', "f'"))]

    assert len(lines(home)) == 1, f'{home} writes {value} at lines {lines(home)}'
    again = {module: lines(module) for module in users if lines(module)}
    assert not again, f'{setting}: {value} written again: {again}'
    names = [n.strip() for n in setting.split(',')]
    schema = SIM_PARAMETERS if names[0] in SIM_PARAMETERS.names() else CONTROLLER_PARAMETERS
    assert {schema[n].default for n in names} == {float(value)}


#: ROS names that only lowg_rover_sim/spec.py may spell out (as string literals)
NAMES = ('joint_states', '/joint_states', 'imu', '/imu', 'effort_controller/commands',
         '/effort_controller/commands', 'clock', '/clock', 'odom', '/odom', 'tf', '/tf',
         'robot_description', '/robot_description', 'episode_result', '~/episode_result',
         '/diagnostics', 'base_link', 'efforts@')


def test_topic_frame_and_label_names_are_the_specs():
    """No node, tool or client spells a topic, a frame or the efforts label itself."""
    # a string literal, not a dict key (bag.py's frame_ids are keyed by what they name)
    literal = re.compile(r"""(['"])(%s)\1(?!\s*:)""" % '|'.join(re.escape(n) for n in NAMES))
    modules = ('lowg_rover_sim/sim_node.py', 'lowg_rover_sim/bag.py',
               'lowg_snn_controller/controller_node.py', 'lowg_evolution/graph_client.py')
    found = [f'{module}:{number}: {line.strip()}' for module in modules
             for number, line in enumerate((REPO / module).read_text(
                 encoding='utf-8').splitlines(), 1) if literal.search(line.split('#')[0])]
    assert not found, 'use the names of lowg_rover_sim.spec:\n' + '\n'.join(found)
