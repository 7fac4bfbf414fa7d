# One rigid gripper finger (or other kinematic shape) that the object can touch.

# Identifies the collider in ContactState.
string name

# BOX, SPHERE or CYLINDER; dimensions [m], centred on the pose (shape_msgs conventions).
shape_msgs/SolidPrimitive shape

# Pose of the shape's centre in the world frame ([m], unit quaternion).
geometry_msgs/Pose pose

# Coulomb friction coefficient, >= 0; a negative value uses the node's contact.friction.
float64 friction
