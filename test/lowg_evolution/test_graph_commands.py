"""The graph supervisor's command lines are the nodes' own options and parameters
(:mod:`lowg_evolution.graph_supervisor`, issue 20): what it writes parses back, with the
nodes' parsers, to the values it was given. No ROS process is started."""
import sys

from lowg_evolution.graph_supervisor import controller_command, sim_command
from lowg_rover_sim.base.cli import ros_args_stripped
from lowg_rover_sim.sim_main import parse_args
from lowg_rover_sim.sim_parameters import SIM_PARAMETERS
from lowg_snn_controller.controller_main import parser as controller_parser
from lowg_snn_controller.controller_parameters import CONTROLLER_PARAMETERS


def test_sim_command_gives_each_value_with_its_parameters_option():
    argv = sim_command('mars', 'realtime', seed=3, max_steps=100, reset_noise_scale=0.5,
                       real_time_factor=2.0, autostart=False, namespace='/lowg_1')
    assert argv[:3] == [sys.executable, '-m', 'lowg_rover_sim.sim_node']
    assert argv[-3:] == ['--ros-args', '-r', '__ns:=/lowg_1']
    assert SIM_PARAMETERS.overrides(parse_args(argv[3:])) == {
        'task': 'mars', 'mode': 'realtime', 'episode_seed': 3, 'max_steps': 100,
        'reset_noise_scale': 0.5, 'real_time_factor': 2.0, 'autostart': False}
    assert SIM_PARAMETERS.overrides(parse_args(sim_command('moon')[3:])) == {
        'task': 'moon', 'mode': 'lockstep'}


def test_controller_command_gives_the_genome_option_and_declared_parameters():
    argv = controller_command('best.npz', '/lowg_2', input_pairing='realtime',
                              autostart=False)
    assert argv[:3] == [sys.executable, '-m', 'lowg_snn_controller.controller_node']
    args = controller_parser().parse_args(ros_args_stripped(argv[3:]))
    assert CONTROLLER_PARAMETERS.overrides(args) == {'genome_path': 'best.npz'}
    ros = argv[argv.index('--ros-args') + 1:]
    assert ros == ['-p', 'input_pairing:=realtime', '-p', 'autostart:=false',
                   '--ros-args', '-r', '__ns:=/lowg_2']
