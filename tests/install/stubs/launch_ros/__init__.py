"""A stand-in for ROS 2's `launch_ros` package (absent here)."""
