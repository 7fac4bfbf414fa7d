# ductile — fracture demo: a notched bar on two supports, pushed down in the middle until it
# cracks from the notch across into two pieces, which fall onto the table and come to rest.
# The bar (0.21 x 0.02 x 0.03 m, 126 g, data/meshes/notched_bar.msh) has a sharp notch, a slit
# 10 mm deep, across the middle of its bottom face; it lies on two 1 cm wide supports 18 cm
# apart, 5 cm above the table. Push its top in the middle (10 N for 0.1 s):
#   cargo run --release -- --ros-args --params-file config/fracture_demo.yaml
#   ros2 topic pub --once /ductile/applied_force ductile_msgs/msg/AppliedForce \
#     "{id: 1, vertex: -1, point: {x: 0.105, y: 0.0, z: 0.08}, radius: 0.012, force: {z: -10.0}, duration: {sec: 0, nanosec: 100000000}}"
#   ros2 topic echo /ductile/fracture     # one FractureEvent per split (transient local)
# ~/reset restores the unbroken bar on its supports.
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    mesh:
      file: data/meshes/notched_bar.msh
      fixed_box_min: []             # nothing fixed: the supports carry it
      fixed_box_max: []
    material:
      youngs_modulus: 1.0e6         # [Pa]
      poisson_ratio: 0.3
      density: 1000.0               # [kg/m^3]
    damping:
      mass: 2.0                     # [1/s]
    fracture:
      enabled: true
      toughness: 1.0e5              # [Pa] largest principal stress around a vertex it bears
      max_splits_per_step: 2
    solver:
      cg_max_iterations: 500        # the stiff bar and its contacts need more than the default 200
    contact:
      stiffness: 1.0e4              # [N/m] per contact point
      damping: 1.0                  # [N s/m] per contact point
      friction: 0.5
    static_colliders:
      names: [table, left_support, right_support]
      shapes: [box, box, box]
      dimensions: [0.4, 0.3, 0.02, 0.01, 0.06, 0.05, 0.01, 0.06, 0.05] # [m]
      poses: [0.105, 0.0, -0.01, 0.0, 0.0, 0.0, 1.0,
              0.015, 0.0, 0.025, 0.0, 0.0, 0.0, 1.0,
              0.195, 0.0, 0.025, 0.0, 0.0, 0.0, 1.0] # table top z = 0; supports' tops z = 0.05
      friction: [0.5, 0.5, 0.5]
    markers:
      stress_max: 2.0e5             # [Pa] fixed colour scale up to twice the toughness
