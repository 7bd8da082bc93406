"""The lowg rover graph for ROS 2 users: the sim and the controller node.

    ros2 launch lowg_rover_sim rover_graph.launch.py genome:=best.npz [task:=moon]
        [mode:=realtime|lockstep] [real_time_factor:=1.0]

Without ``launch`` (this repository's tests): ``python -m lowg_rover_sim.graph``. The
evolution node is ``ros2 run lowg_evolution evolve --graph``, which starts its own sim
and controller in lockstep.
"""
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription


def generate_launch_description():
    task = LaunchConfiguration('task')
    return LaunchDescription([
        DeclareLaunchArgument('task', default_value='moon',
                              description='mars, moon, ceres or earth'),
        DeclareLaunchArgument('genome', description='genome file (.npz) for the controller'),
        DeclareLaunchArgument('mode', default_value='realtime',
                              description='realtime or lockstep'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0'),
        Node(package='lowg_rover_sim', executable='sim', name='lowg_sim', output='screen',
             arguments=['--task', task],
             parameters=[{
                 'mode': LaunchConfiguration('mode'),
                 'real_time_factor': ParameterValue(LaunchConfiguration('real_time_factor'),
                                                    value_type=float)}]),
        Node(package='lowg_snn_controller', executable='controller', name='lowg_controller',
             output='screen',
             parameters=[{'genome_path': LaunchConfiguration('genome')}]),
    ])
