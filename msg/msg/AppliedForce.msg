# A force pushing on the object, held in a numbered slot until replaced, removed or expired.

# stamp: when the force was sent; frame_id: empty or the node's world_frame.
std_msgs/Header header

# Slot: a later message with the same id replaces this one.
uint32 id

# Vertex the force acts on, or -1 to choose vertices by point and radius.
int32 vertex

# [m] Where the force acts when vertex is -1 (world frame).
geometry_msgs/Point point

# [m] The force is shared equally by the surface vertices within this distance of point;
# 0 applies it to the nearest surface vertex. Must be >= 0.
float64 radius

# [N] Total force (world frame). An all-zero force removes the slot.
geometry_msgs/Vector3 force

# How long the force acts, in simulation time; 0 = until replaced.
builtin_interfaces/Duration duration

# The object the force acts on (a name of the node's `objects`); empty = the first object.
# vertex and the surface vertices near point are that object's (the indices of its ~/NAME/mesh).
string object
