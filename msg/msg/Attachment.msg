# Part of an object held by a moving frame: its vertices in a region (or listed) follow the
# frame from where they were when attached, held by springs (or stiffly: stiffness 0).

# Unique; names the attachment in ~/contacts ("attachment/NAME") and in ~/detach.
string name

# The object it holds ("" = the first, or the scene's one object).
string object

# The TF frame (a URDF link is one) or the collider whose motion the vertices follow.
string frame

uint8 BOX = 0       # region: the free vertices inside a box
uint8 SPHERE = 1    # region: the free vertices inside a sphere
uint8 VERTICES = 2  # region: the vertices listed

# BOX, SPHERE or VERTICES.
uint8 region
# The box's centre and orientation, or the sphere's centre, in `frame` [m].
geometry_msgs/Pose pose
# BOX: full sizes x y z; SPHERE: radius [m].
float64[] dimensions
# VERTICES: the object's vertex ids (those of its ~/mesh).
int32[] vertices

# [N/m] per vertex: the spring that holds it to its place on the frame; 0 = stiff (the
# vertex's mass over the time step squared, times 100).
float64 stiffness
# [N s/m] per vertex: the spring's damping; negative = critical.
float64 damping
