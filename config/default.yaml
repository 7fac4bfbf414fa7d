# ductile — default scene: a soft rubber-like beam clamped at one end, sagging under gravity.
# ROS 2 parameter-file form: load with `--ros-args --params-file config/default.yaml`
# (node) or `--params-file config/default.yaml` (headless commands); override any value with
# `-p name:=value`, e.g. `-p material.youngs_modulus:=2.0e6`. Units are SI.
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    world_frame: world              # frame of every input and output
    objects: []                     # names of the objects; [] = one object from mesh.*, material.*, ...

    mesh:
      file: ""                      # .msh (Gmsh) or .node (TetGen) volume, .stl/.obj/.ply surface; "" = generate a box
      box_size: [0.3, 0.05, 0.05]   # [m] generated box size (x, y, z)
      box_cells: [18, 3, 3]         # hex cells per axis, 6 tets each (972 tets)
      box_origin: [0.0, -0.025, 0.5] # [m] min corner of the generated box
      scale: 1.0                    # scale applied to a loaded mesh
      resolution: 0.0               # [m] grid cell edge for a surface; 0 = 1/20 of its longest extent
      position: [0.0, 0.0, 0.0]     # [m] where a loaded mesh's origin is placed
      orientation: [0.0, 0.0, 0.0, 1.0] # rotation of a loaded mesh [qx, qy, qz, qw]
      max_tets: 1000000             # most tets the body may have; a larger mesh is refused
      fixed_group: ""               # Gmsh physical group whose vertices are fixed ("" = none)
      fixed_box_min: [-0.001, -1.0, -1.0] # [m] vertices inside [min, max] are fixed ([] = none)
      fixed_box_max: [0.001, 1.0, 2.0]    # [m]

    material:
      youngs_modulus: 1.0e6         # [Pa] E
      poisson_ratio: 0.3            # [-] nu, -1 < nu < 0.5
      density: 1000.0               # [kg/m^3] rho

    damping:
      mass: 0.5                     # [1/s] Rayleigh alpha (C = alpha*M + beta*K)
      stiffness: 0.0                # [s] Rayleigh beta

    gravity: [0.0, 0.0, -9.81]      # [m/s^2]

    plasticity:
      yield: 0.0                    # [-] elastic strain norm where flow starts; 0 = elastic only
      creep: 50.0                   # [1/s] rate at which plastic strain follows the elastic strain
      max: 0.2                      # [-] largest plastic strain norm

    fracture:
      enabled: false                # brittle fracture
      toughness: 1.0e4              # [Pa] largest principal stress, averaged around a vertex, it bears
      max_splits_per_step: 1        # vertex splits per step at most
      release_fraction: 0.01        # [-] a force left on broken-off pieces smaller than this share of the object is released

    solver:
      model: corotated              # corotated | linear | stvk
      integrator: implicit_euler    # implicit_euler | explicit_euler
      time_step: 0.001              # [s] fixed step h
      cg_tolerance: 1.0e-4          # relative residual of the implicit step's CG
      cg_max_iterations: 200        # CG iteration cap per step
      two_level: false              # coarse correction for CG on meshes of >= 6000 free vertices
      two_level_above: 40           # turn it on by itself after 5 steps over this many CG iterations (0 = never)
      preconditioner: block_jacobi  # block_jacobi | factored (the rotation-free stiffness, factored once)
      newton_tolerance: 1.0e-8      # relative residual of nonlinear statics
      newton_max_iterations: 50     # Newton iteration cap (statics)

    publish_rate: 30.0              # [Hz] ~/mesh and ~/stress_markers, in simulation time
    real_time_factor: 1.0           # 1 = real time, 0 = as fast as possible
    publish_clock: false            # publish /clock (simulation time)
    use_sim_time: false             # follow an external /clock (Gazebo, Isaac Sim)
    clock: sim                      # stamps: sim = own clock from 0; wall = wall-clock ROS time
    start_type_description_service: true # taken for ROS compatibility; not served
    tf:
      buffer_duration: 10.0         # [s] /tf samples kept per frame
      wait: 0.1                     # [s] an input in a frame without its transform yet is held this long
      max_lag: 0.1                  # [s] a URDF collider may use a transform this old
    robot:
      description_topic: /robot_description # the robot's URDF (from robot_state_publisher); "" = off
      urdf_file: ""                 # or the URDF from a file
      links: ["*"]                  # links whose <collision> elements become colliders; ["*"] = all
      package_paths: []             # where package://NAME/... is found besides AMENT_PREFIX_PATH
      friction: -1.0                # URDF colliders' friction (negative = contact.friction)
    foxglove_port: 0                # live view for the Foxglove app (ws://foxglove_address:port); 0 = off
    foxglove_address: 127.0.0.1     # 127.0.0.1 = this machine only; 0.0.0.0 = every interface
    paused: false                   # start paused (~/pause toggles it)

    markers:
      stress_min: 0.0               # [Pa] colormap low end
      stress_max: 0.0               # [Pa] colormap high end; <= stress_min = automatic

    input:
      max_force: 1000.0             # [N] larger AppliedForce magnitudes are rejected
      max_rate: 5000.0              # [1/s] per input topic; messages beyond it are dropped and counted

    contact:                        # gripper (~/gripper) and static colliders touching the surface
      stiffness: 1.0e4              # [N/m] penalty per contact vertex, normal and tangential (stick)
      damping: 1.0                  # [N s/m] per contact vertex, on the velocity relative to the collider
      friction: 0.5                 # [-] Coulomb coefficient of colliders that give a negative one
      max_points: 4096              # most contact points per step (the deepest kept; the rest counted)
      self_contact: true            # the objects touching each other and themselves (broken pieces, folds)

    static_colliders:               # shapes that never move, as parallel lists (one entry each)
      names: []                     # e.g. [table]
      shapes: []                    # box | sphere | cylinder
      dimensions: []                # [m] box: x y z; sphere: r; cylinder: height radius (along z)
      poses: []                     # 7 per collider: x y z [m], qx qy qz qw
      friction: []                  # per collider (negative = contact.friction); [] = all default
      frames: []                    # per collider: its frame, placed once known ([] = world_frame)
    attachments:                    # vertices held by moving frames from the start (as ~/attach)
      names: []
      frames: []                    # per attachment: the TF frame or collider it follows
      shapes: []                    # box or sphere: the region whose free vertices it holds
      dimensions: []                # [m] box x y z, sphere radius, in order
      poses: []                     # per attachment: x y z qx qy qz qw of the region, in its frame
      stiffness: []                 # [N/m] per vertex, 0 = stiff; [] = all stiff
      objects: []                   # per attachment: the object ([] = the first)

    record: ""                      # rosbag2 directory to record to ("" = off); must not exist
    record_topics: []               # topics to record ([] = every input and output)
