"""The node on its built-in scene (the parameter file config/default.yaml of the package's
share directory), named ductile in namespace /sim: `ros2 launch ductile ductile.launch.py`."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("ductile")
    return LaunchDescription([
        Node(
            package="ductile",
            executable="ductile",
            name="ductile",
            namespace="sim",
            parameters=[os.path.join(share, "config", "default.yaml")],
            output="screen",
        ),
    ])
