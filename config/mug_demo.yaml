# ductile — mug demo: a rubber mug (a user's surface, data/surfaces/mug.obj: open, not
# watertight) standing on a table, to be grasped across its body and lifted. Nothing is fixed.
#   cargo run --release -- --ros-args --params-file config/mug_demo.yaml
#   cargo run --release --example grasp -- --squeeze 0.03
# The body is meshed from the surface on 5 mm cells; contact acts on the mug's own surface
# (published on ~/surface), and ~/contacts reports the wrench on each finger and on the table.
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    mesh:
      file: data/surfaces/mug.obj   # 446 vertices, 864 triangles; 8.2 cm across, 10 cm tall
      resolution: 0.005             # [m] grid cells (about 12,000 tets)
      position: [0.0, 0.0, 0.0]     # [m] its base (z = 0 in the file) on the table top
      fixed_box_min: []             # nothing fixed: the table carries it
      fixed_box_max: []
    material:
      youngs_modulus: 1.0e6         # [Pa] rubber
      poisson_ratio: 0.3
      density: 1100.0               # [kg/m^3]
    damping:
      mass: 5.0                     # [1/s]
    contact:
      stiffness: 1.0e4              # [N/m] per contact point
      damping: 1.0                  # [N s/m] per contact point
      friction: 0.8                 # [-] rubber on the fingers' pads
    static_colliders:
      names: [table]
      shapes: [box]
      dimensions: [0.4, 0.4, 0.02]  # [m]
      poses: [0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 1.0] # top face at z = 0
      friction: [0.5]
    markers:
      stress_max: 20000.0           # [Pa]
