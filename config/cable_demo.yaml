# ductile — the cable demo: a soft, cable-like bar (40 cm, 1.5 cm thick) held by one end by a
# robot's hand frame, which swings it. The end is bound by an attachment made from the
# parameters once the frame "hand" has a transform; the hand's motion comes on /tf:
#   cargo run --release -- --ros-args --params-file config/cable_demo.yaml   # terminal 1
#   cargo run --release --example robot -- --swing                           # terminal 2
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    world_frame: world
    clock: wall                     # stamps are wall-clock ROS time, as a real robot's TF
    mesh:
      file: ""
      box_size: [0.4, 0.015, 0.015] # [m] the cable
      box_cells: [40, 2, 2]         # 960 tets
      box_origin: [0.0, -0.0075, 0.5] # [m] its held end at x = 0
      fixed_box_min: []             # nothing fixed: the hand holds it
      fixed_box_max: []
    material:
      youngs_modulus: 5.0e5         # [Pa] soft rubber
      poisson_ratio: 0.45
      density: 1100.0               # [kg/m^3]
    damping:
      mass: 1.0                     # [1/s]
    robot:
      description_topic: ""         # no URDF: only the hand's frame, on /tf
    attachments:
      names: [end]
      frames: [hand]                # the frame the held end follows
      shapes: [box]
      dimensions: [0.025, 0.05, 0.05] # [m] the end: its first 2 cross-sections (x <= 12.5 mm)
      poses: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] # the box's centre: the hand frame's origin
      stiffness: []                 # stiff
    markers:
      stress_max: 20000.0           # [Pa]
