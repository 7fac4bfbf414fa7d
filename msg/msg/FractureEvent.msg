# A crack: one vertex was split along a plane.

# stamp: simulation time of the split; frame_id: the node's world_frame.
std_msgs/Header header

# Tet whose maximal principal stress exceeded fracture.toughness.
uint32 tet

# Vertex that was split (kept by one side of the plane).
uint32 split_vertex

# New vertex (appended) taken by the other side.
uint32 new_vertex

# [m] A point of the crack plane (the split vertex's position).
geometry_msgs/Point plane_point

# Unit normal of the crack plane (the principal stress direction).
geometry_msgs/Vector3 plane_normal

# [Pa] The maximal principal stress that caused the split.
float64 principal_stress

# Topology version after the split (see DeformedMesh).
uint32 topology_version

# Number of separate pieces after the split.
uint32 pieces
