# Contact wrenches on every collider.

# stamp: simulation time; frame_id: the node's world_frame.
std_msgs/Header header

# One entry per collider, in GripperState order.
ColliderContact[] colliders
