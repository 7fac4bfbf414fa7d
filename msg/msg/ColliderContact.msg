# Contact between the object and one collider.

# The collider's name (from GripperState).
string name

# [N], [N m] Net force and torque that the object exerts on the collider; the torque is
# about the collider's origin; both in the world frame.
geometry_msgs/Wrench wrench

# Number of surface vertices in contact.
uint32 contact_count

# [m] Largest penetration depth.
float64 max_penetration
