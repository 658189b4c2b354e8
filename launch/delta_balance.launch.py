"""
Start the delta_balance node suite: planner, simulated robot and monitor, in one namespace.

    ros2 launch delta_balance delta_balance.launch.py [namespace:=cell_a]

Each node takes its parameter file from the package's share/delta_balance/config; the
monitor records to delta_bag_<date>_<time> in the working directory.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory('delta_balance'), 'config')
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='delta',
                              description='namespace of every topic of the cell'),
        Node(package='delta_balance', executable='planner_node', namespace=namespace,
             parameters=[os.path.join(config, 'planner_node.yaml')], output='screen'),
        Node(package='delta_balance', executable='sim_node', namespace=namespace,
             parameters=[os.path.join(config, 'sim_node.yaml')], output='screen'),
        Node(package='delta_balance', executable='monitor_node', namespace=namespace,
             parameters=[os.path.join(config, 'monitor_node.yaml')], output='screen'),
    ])
