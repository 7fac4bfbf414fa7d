# ductile — two objects: two soft blocks side by side on a table, a soft one and a firmer,
# lighter one, 4 cm apart. Each is an object of its own, with its own topics
# (~/soft/mesh, ~/firm/mesh, ~/soft/fracture, ...); ~/contacts reports the table, any fingers,
# and every pair of objects that touch (soft|firm). Pick one with the example program
# (see README, "Several objects"):
#   cargo run --release -- --ros-args --params-file config/two_objects_demo.yaml
#   cargo run --release --example grasp -- --object soft
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    objects: [soft, firm]
    # What both objects share (each object's own keys below take precedence).
    mesh:
      file: ""
      box_size: [0.05, 0.04, 0.04]  # [m] each block
      box_cells: [5, 4, 4]          # 480 tets each
      fixed_box_min: []             # nothing fixed: the table carries them
      fixed_box_max: []
    material:
      youngs_modulus: 2.0e5         # [Pa] soft foam-like rubber
      poisson_ratio: 0.3
      density: 1000.0               # [kg/m^3]
    soft:
      mesh:
        box_origin: [-0.025, -0.06, 0.0] # [m] y from -6 to -2 cm, on the table top (z = 0)
    firm:
      mesh:
        box_origin: [-0.025, 0.02, 0.0]  # [m] y from 2 to 6 cm
      material:
        youngs_modulus: 1.0e6       # [Pa] five times firmer
        density: 500.0              # [kg/m^3] and half as heavy
    damping:
      mass: 5.0                     # [1/s]
    contact:
      stiffness: 1.0e4              # [N/m] per contact vertex
      damping: 1.0                  # [N s/m] per contact vertex
      friction: 0.8                 # [-] rubber on the fingers' pads
    static_colliders:
      names: [table]
      shapes: [box]
      dimensions: [0.4, 0.4, 0.02]  # [m]
      poses: [0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 1.0] # top face at z = 0
      friction: [0.5]
    markers:
      stress_max: 5000.0            # [Pa]
