# ductile — the robot demo: the grasp demo's soft block on a table, picked up by a robot's
# gripper. The gripper is not in this file: its colliders come from the robot's URDF on
# /robot_description, and they follow its links on /tf, as with any robot stack. Run it with the
# program that plays robot_state_publisher for the two-finger gripper of data/robots/:
#   cargo run --release -- --ros-args --params-file config/robot_demo.yaml   # terminal 1
#   cargo run --release --example robot                                      # terminal 2
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    world_frame: world
    clock: wall                     # stamps are wall-clock ROS time, as a real robot's TF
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
    robot:
      description_topic: /robot_description # robot_state_publisher's (transient local)
      links: ["*"]                  # every link with a <collision>: palm, left_finger, right_finger
    markers:
      stress_max: 5000.0            # [Pa]
