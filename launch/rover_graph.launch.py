"""The lowg rover graph for ROS 2 users: the sim, the controller and, optionally, evolution.

    ros2 launch lowg_rover_sim rover_graph.launch.py genome:=best.npz [task:=moon]
        [mode:=realtime|lockstep] [real_time_factor:=1.0] [autostart:=true|false]
    ros2 launch lowg_rover_sim rover_graph.launch.py genome:=seed.npz evolve:=true \\
        [out:=runs/graph] [generations:=10] [population:=12] [episodes:=2]

With ``evolve:=true`` the sim runs in lockstep without autostart and the evolution node
(``lowg-evolve --graph --attach``) tunes the controller in place, swapping genomes through
its ``genome_path`` parameter; ``genome`` must then hold a genome of the evolved
architecture (any, e.g. from a short headless ``lowg-evolve`` run).

Without ``launch`` (this repository's tests): ``python -m lowg_evolution.graph_supervisor``
starts the sim and the controller as supervised processes, and ``lowg-evolve --graph``
starts its own.

The controller is a managed (lifecycle) node. In this simulated graph it arms itself
(``autostart:=true``, the default here); ``autostart:=false`` leaves it unconfigured, as
on a rover, for an operator to bring up (docs/ros.md, "Bringing a rover up"):
``ros2 lifecycle set /lowg_controller configure``, check ``/diagnostics``, then
``ros2 lifecycle set /lowg_controller activate``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    task = LaunchConfiguration('task')
    evolve = LaunchConfiguration('evolve')
    sim_parameters = {
        'real_time_factor': ParameterValue(LaunchConfiguration('real_time_factor'),
                                           value_type=float)}
    return LaunchDescription([
        DeclareLaunchArgument('task', default_value='moon',
                              description='mars, moon, ceres or earth'),
        DeclareLaunchArgument('genome', description='genome file (.npz) for the controller'),
        DeclareLaunchArgument('mode', default_value='realtime',
                              description='realtime or lockstep (evolve:=true: lockstep)'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='the controller configures and activates itself '
                              '(false: an operator arms it)'),
        DeclareLaunchArgument('evolve', default_value='false',
                              description='also run the evolution node on this graph'),
        DeclareLaunchArgument('out', default_value='runs/graph'),
        DeclareLaunchArgument('generations', default_value='10'),
        DeclareLaunchArgument('population', default_value='12'),
        DeclareLaunchArgument('episodes', default_value='2'),
        Node(package='lowg_rover_sim', executable='sim', name='lowg_sim', output='screen',
             arguments=['--task', task, '--mode', LaunchConfiguration('mode')],
             parameters=[sim_parameters], condition=UnlessCondition(evolve)),
        Node(package='lowg_rover_sim', executable='sim', name='lowg_sim', output='screen',
             arguments=['--task', task, '--mode', 'lockstep', '--no-autostart'],
             condition=IfCondition(evolve)),
        Node(package='lowg_snn_controller', executable='controller', name='lowg_controller',
             output='screen',
             parameters=[{'genome_path': LaunchConfiguration('genome'),
                          'autostart': ParameterValue(LaunchConfiguration('autostart'),
                                                      value_type=bool),
                          # a lockstep sim needs one command per step, paired by stamp
                          'input_pairing': PythonExpression([
                              "'exact' if '", evolve, "' == 'true' or '",
                              LaunchConfiguration('mode'), "' == 'lockstep' else 'realtime'"])}]),
        ExecuteProcess(
            cmd=['ros2', 'run', 'lowg_evolution', 'evolve', '--graph', '--attach',
                 '--task', task, '--out', LaunchConfiguration('out'),
                 '--generations', LaunchConfiguration('generations'),
                 '--population', LaunchConfiguration('population'),
                 '--episodes', LaunchConfiguration('episodes'), '--force'],
            output='screen', condition=IfCondition(evolve)),
    ])
