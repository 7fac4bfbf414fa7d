# Poses of the gripper's colliders at one instant.

# stamp: the time the poses refer to; frame_id: empty or the node's world_frame.
std_msgs/Header header

# Colliders with unique names.
Collider[] colliders
