# Contact between the objects and one collider, or between two objects (see ContactState).

# The collider's name (from GripperState or static_colliders), or "a|b" for objects a and b.
string name

# [N], [N m] Net force and torque that the objects exert on the collider; the torque is
# about the collider's origin; both in the world frame. For "a|b": the force on a from b,
# and a zero torque.
geometry_msgs/Wrench wrench

# Number of contact points: surface vertices inside the collider, and points of surface
# triangles that the collider reaches between vertices (a corner, an edge, a small sphere).
uint32 contact_count

# [m] Largest penetration depth.
float64 max_penetration
