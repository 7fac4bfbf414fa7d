# Contact wrenches on every collider, and between the objects of a scene of named objects.

# stamp: simulation time; frame_id: the node's world_frame.
std_msgs/Header header

# One entry per collider: the gripper's in GripperState order, then the static ones. With named
# objects, then one entry per pair of objects in contact, ascending by pair: name "a|b", the
# force on object a from object b; "a|a" for an object touching itself (or its own broken
# pieces), the force summed over the touching points of one side.
ColliderContact[] colliders
