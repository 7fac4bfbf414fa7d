# Part of an object held by a moving frame: its vertices in a region (or listed) follow the
# frame from where they were when attached, held by springs (or stiffly: stiffness 0).

# Unique; names the attachment in ~/contacts ("attachment/NAME") and in ~/detach.
string name

# The object it holds ("" = the first, or the scene's one object).
string object

# The TF frame (a URDF link is one) or the collider whose motion the vertices follow.
string frame

uint8 BOX = 0
uint8 SPHERE = 1
uint8 VERTICES = 2

# Which vertices: the free ones inside a box (dimensions: full sizes x y z [m]) or a sphere
# (dimensions: radius [m]) at `pose` in `frame`, or the object's vertex ids in `vertices`.
uint8 region
geometry_msgs/Pose pose
float64[] dimensions
int32[] vertices

# Per vertex: [N/m] the spring that holds it to its place on the frame, 0 = stiff (the
# vertex's mass over the time step squared, times 100: held to within a micrometre or so);
# [N s/m] its damping, negative = critical.
float64 stiffness
float64 damping
