# Contact between the object and one collider.

# The collider's name (from GripperState).
string name

# [N], [N m] Net force and torque that the object exerts on the collider; the torque is
# about the collider's origin; both in the world frame.
geometry_msgs/Wrench wrench

# Number of contact points: surface vertices inside the collider, and points of surface
# triangles that the collider reaches between vertices (a corner, an edge, a small sphere).
uint32 contact_count

# [m] Largest penetration depth.
float64 max_penetration
