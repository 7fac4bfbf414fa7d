# ductile — grasp demo: a soft block on a table, to be squeezed and lifted by two box fingers.
# The block (5 x 4 x 4 cm, 80 g) rests on a static table; nothing is fixed. Drive a gripper
# with the example program (see README, "Grasp a block"):
#   cargo run --release -- --ros-args --params-file config/grasp_demo.yaml
#   cargo run --release --example grasp
# ~/contacts reports the wrench on each finger and on the table.
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    mesh:
      file: ""
      box_size: [0.05, 0.04, 0.04]  # [m] the block
      box_cells: [5, 4, 4]          # 480 tets
      box_origin: [-0.025, -0.02, 0.0] # [m] resting on the table top (z = 0)
      fixed_box_min: []             # nothing fixed: the table carries it
      fixed_box_max: []
    material:
      youngs_modulus: 2.0e5         # [Pa] soft foam-like rubber
      poisson_ratio: 0.3
      density: 1000.0               # [kg/m^3]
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
