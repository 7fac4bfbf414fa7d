# The deformed tetrahedral mesh and its stress.

# stamp: simulation time; frame_id: the node's world_frame.
std_msgs/Header header

# Increments whenever fracture adds vertices or changes tets (vertex ids stay stable:
# new vertices are appended).
uint32 topology_version

# [m] Current vertex positions, x y z per vertex.
float32[] positions

# Boundary triangles, 3 vertex indices each, counter-clockwise seen from outside.
uint32[] surface_triangles

# Tetrahedra, 4 vertex indices each, positively oriented in the rest shape.
uint32[] tets

# [Pa] Von Mises stress per vertex (volume-weighted average of the tets around it).
float32[] von_mises
