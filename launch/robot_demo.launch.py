"""The robot demo's scene (config/robot_demo.yaml: a soft block on a table, colliders from the
robot's URDF following TF), the node named ductile at the root namespace, where the example
that plays robot_state_publisher finds it: `ros2 launch ductile robot_demo.launch.py`, then
`cargo run --release --example robot` (or the robot's own robot_state_publisher)."""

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
            namespace="",
            parameters=[os.path.join(share, "config", "robot_demo.yaml")],
            output="screen",
        ),
    ])
