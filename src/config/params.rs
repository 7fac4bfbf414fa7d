//! Every parameter, declared once (see `table.rs` for what a declaration holds), in the order
//! of `config/default.yaml`.

use super::table::Init::*;
use super::table::Target::*;
use super::table::{MAX_OBJECTS, ParamSpec, p};

/// Every parameter the scene understands, in the order of `config/default.yaml`.
pub static PARAMS: &[ParamSpec] = &[
    p("world_frame", Str("world"), Node, "frame of every input and output"),
    p(
        "objects",
        Strs(&[]),
        Body,
        "names of the scene's objects ([] = one object, from the top-level mesh.*, material.*, damping.*, plasticity.* and fracture.enabled/toughness, on the topics ~/mesh, ~/surface, ~/fracture); each object NAME takes NAME.mesh.*, NAME.material.*, NAME.damping.*, NAME.plasticity.*, NAME.fracture.enabled and NAME.fracture.toughness, a key it does not set falling back to the top-level one, and publishes ~/NAME/mesh, ~/NAME/surface and ~/NAME/fracture",
    )
    .len_at_most(MAX_OBJECTS),
    p(
        "mesh.file",
        Str(""),
        Body,
        "the object: a volume mesh (.msh: Gmsh ASCII 2.2/4.1; .node: TetGen) or a surface (.stl binary or ASCII, .obj, .ply binary or ASCII) meshed on a grid of cells of mesh.resolution; \"\" = generate a box. A relative path is looked up in the working directory, then beside the parameter file",
    ),
    p(
        "mesh.box_size",
        Doubles(&[0.3, 0.05, 0.05]),
        Body,
        "generated box size (x, y, z)",
    )
    .unit("m")
    .range(1e-6, 1e3)
    .len(3),
    p(
        "mesh.box_cells",
        Ints(&[18, 3, 3]),
        Body,
        "generated box: hex cells per axis, 6 tets each",
    )
    .range(1.0, 1000.0)
    .len(3),
    p(
        "mesh.box_origin",
        Doubles(&[0.0, -0.025, 0.5]),
        Body,
        "min corner of the generated box",
    )
    .unit("m")
    .len(3)
    .range(-1e4, 1e4),
    p(
        "mesh.scale",
        Double(1.0),
        Body,
        "scale applied to a loaded mesh (e.g. 0.001 for a mesh in mm)",
    )
    .range(1e-9, 1e9),
    p(
        "mesh.resolution",
        Double(0.0),
        Body,
        "edge of the grid cells that mesh a surface file (6 tets each, kept where their centre is inside the surface); 0 = 1/20 of the surface's longest extent (after mesh.scale)",
    )
    .unit("m")
    .range(0.0, 1e3),
    p(
        "mesh.position",
        Doubles(&[0.0, 0.0, 0.0]),
        Body,
        "where a loaded mesh (volume or surface) is placed in world_frame: its file origin goes here, after mesh.scale and mesh.orientation",
    )
    .unit("m")
    .len(3)
    .range(-1e4, 1e4),
    p(
        "mesh.orientation",
        Doubles(&[0.0, 0.0, 0.0, 1.0]),
        Body,
        "rotation of a loaded mesh about its file origin, as a unit quaternion [qx, qy, qz, qw] (normalized; within 1e-3 of unit length)",
    )
    .len(4)
    .range(-1.0, 1.0),
    p(
        "mesh.max_tets",
        Int(1_000_000),
        Body,
        "most tets the body may have (about 1.5 kB of memory each); a larger mesh is refused before it is built",
    )
    .range(1.0, 1e8),
    p(
        "mesh.fixed_group",
        Str(""),
        Body,
        "Gmsh physical group whose vertices are fixed (\"\" = none)",
    ),
    p(
        "mesh.fixed_box_min",
        Doubles(&[-0.001, -1.0, -1.0]),
        Body,
        "vertices inside [min, max] are fixed ([] = none)",
    )
    .unit("m")
    .range(-1e6, 1e6),
    p(
        "mesh.fixed_box_max",
        Doubles(&[0.001, 1.0, 2.0]),
        Body,
        "max corner of the fixed box ([] = none)",
    )
    .unit("m")
    .range(-1e6, 1e6),
    p(
        "material.youngs_modulus",
        Double(1.0e6),
        Simulation,
        "Young's modulus E",
    )
    .unit("Pa")
    .range(1e-3, 1e13)
    .runtime(),
    p(
        "material.poisson_ratio",
        Double(0.3),
        Simulation,
        "Poisson ratio nu, -1 < nu < 0.5",
    )
    .range(-0.999_999, 0.499_999)
    .runtime(),
    p("material.density", Double(1000.0), Simulation, "density rho")
        .unit("kg/m^3")
        .range(1e-3, 1e5)
        .runtime(),
    p(
        "damping.mass",
        Double(0.5),
        Simulation,
        "Rayleigh mass damping alpha (C = alpha*M + beta*K)",
    )
    .unit("1/s")
    .range(0.0, 1e6)
    .runtime(),
    p(
        "damping.stiffness",
        Double(0.0),
        Simulation,
        "Rayleigh stiffness damping beta",
    )
    .unit("s")
    .range(0.0, 1e3)
    .runtime(),
    p("gravity", Doubles(&[0.0, 0.0, -9.81]), Simulation, "gravity")
        .unit("m/s^2")
        .len(3)
        .runtime()
        .range(-1e4, 1e4),
    p(
        "plasticity.yield",
        Double(0.0),
        Simulation,
        "elastic strain norm above which the material flows; 0 = elastic only",
    )
    .range(0.0, 10.0)
    .runtime(),
    p(
        "plasticity.creep",
        Double(50.0),
        Simulation,
        "rate at which plastic strain follows the elastic strain",
    )
    .unit("1/s")
    .range(0.0, 1e6)
    .runtime(),
    p("plasticity.max", Double(0.2), Simulation, "largest plastic strain norm")
        .range(0.0, 10.0)
        .runtime(),
    p(
        "fracture.enabled",
        Bool(false),
        Simulation,
        "brittle fracture: a vertex whose largest principal tensile stress, averaged over its tets, exceeds the toughness is split",
    )
    .runtime(),
    p(
        "fracture.toughness",
        Double(1.0e4),
        Simulation,
        "largest principal tensile stress, averaged over the tets around a vertex, the body bears before it cracks there",
    )
    .unit("Pa")
    .range(1e-3, 1e13)
    .runtime(),
    p(
        "fracture.max_splits_per_step",
        Int(1),
        Simulation,
        "most vertex splits per time step",
    )
    .range(0.0, 1000.0)
    .runtime(),
    p(
        "fracture.release_fraction",
        Double(0.01),
        Simulation,
        "an applied force whose vertices all end up on broken-off pieces smaller than this fraction of the object is released (and logged)",
    )
    .range(0.0, 1.0)
    .runtime(),
    p(
        "solver.model",
        Str("corotated"),
        Simulation,
        "element model: corotated, linear or stvk",
    )
    .choices(&["corotated", "linear", "stvk"]),
    p(
        "solver.integrator",
        Str("implicit_euler"),
        Simulation,
        "time integrator: implicit_euler or explicit_euler",
    )
    .choices(&["implicit_euler", "explicit_euler"]),
    p("solver.time_step", Double(0.001), Simulation, "fixed time step h")
        .unit("s")
        .range(1e-9, 1.0),
    p(
        "solver.cg_tolerance",
        Double(1.0e-4),
        Simulation,
        "relative residual of the implicit step's CG; the default is chosen by accuracy: on the benchmark beams (1,620 and 12,960 tets, 1 and 5 ms steps) the tip's error over 1 s against a 0.1 ms step changes by under 0.03% of its value from a 1e-10 solve, and the peak stress by under 0.001%, in a third of the iterations",
    )
    .range(1e-16, 1.0)
    .runtime(),
    p(
        "solver.cg_max_iterations",
        Int(200),
        Simulation,
        "CG iteration cap per step",
    )
    .range(1.0, 1e5)
    .runtime(),
    p(
        "solver.two_level",
        Bool(false),
        Simulation,
        "on meshes of 6,000 free vertices or more, add a coarse correction (rigid motions of vertex aggregates) to CG's block-Jacobi preconditioner",
    ),
    p(
        "solver.two_level_above",
        Int(40),
        Simulation,
        "switch the coarse correction on by itself once the block-Jacobi CG of five steps in a row needs more than this many iterations (meshes of 500 free vertices or more; off again when the time step or damping changes; 0 = never)",
    )
    .range(0.0, 1e5)
    .runtime(),
    p(
        "solver.preconditioner",
        Str("block_jacobi"),
        Simulation,
        "the implicit step's CG preconditioner: block_jacobi (with the coarse correction when it is on), or factored: the rotation-free part of the stiffness with the mass, factored once (made again when the time step, damping or material change, or the mesh breaks); fewer iterations (the 43,740-tet benchmark beam at CG 1e-6: 11 against 31) but each costs 5.7 times as much, slower on every benchmark measured",
    )
    .choices(&["block_jacobi", "factored"])
    .runtime(),
    p(
        "solver.newton_tolerance",
        Double(1.0e-8),
        Simulation,
        "relative residual of nonlinear statics (Newton; below 1e-12 is round-off, never reached)",
    )
    .range(1e-12, 1.0)
    .runtime(),
    p(
        "solver.newton_max_iterations",
        Int(50),
        Simulation,
        "Newton iteration cap (statics)",
    )
    .range(1.0, 1e4)
    .runtime(),
    p(
        "publish_rate",
        Double(30.0),
        Node,
        "rate of ~/mesh and ~/stress_markers, in simulation time",
    )
    .unit("Hz")
    .range(0.01, 1e4)
    .runtime(),
    p(
        "real_time_factor",
        Double(1.0),
        Node,
        "simulated seconds per wall-clock second (1 = real time, 0 = as fast as possible; slowest a thousandth)",
    )
    .range(1e-3, 1e6)
    .or_zero()
    .runtime(),
    p(
        "publish_clock",
        Bool(false),
        Node,
        "publish simulation time on /clock every step (for use_sim_time nodes)",
    ),
    p(
        "use_sim_time",
        Bool(false),
        Node,
        "follow an external /clock (Gazebo, Isaac Sim): step up to its time, never ahead; outputs carry it",
    ),
    p(
        "clock",
        Str("sim"),
        Node,
        "time of the stamps: sim = the node's own clock from 0; wall = wall-clock ROS time (a real robot's TF and inputs line up)",
    )
    .choices(&["sim", "wall"]),
    p(
        "start_type_description_service",
        Bool(true),
        Node,
        "taken for ROS compatibility (every Jazzy node declares it); this node serves no type descriptions",
    ),
    p(
        "tf.buffer_duration",
        Double(10.0),
        Node,
        "how long /tf samples are kept per frame (/tf_static ones are timeless)",
    )
    .unit("s")
    .range(0.01, 3600.0),
    p(
        "tf.wait",
        Double(0.1),
        Node,
        "an input in a frame whose transform is not there yet is held this long (simulation time), then refused",
    )
    .unit("s")
    .range(0.0, 10.0)
    .runtime(),
    p(
        "tf.max_lag",
        Double(0.1),
        Node,
        "a URDF collider whose link's TF lags the step uses the latest transform if it is at most this old; older is reported in /diagnostics",
    )
    .unit("s")
    .range(0.0, 10.0)
    .runtime(),
    p(
        "robot.description_topic",
        Str("/robot_description"),
        Colliders,
        "topic of the robot's URDF (std_msgs/String, transient local, as robot_state_publisher sends it); \"\" = off",
    ),
    p(
        "robot.urdf_file",
        Str(""),
        Colliders,
        "the robot's URDF read from a file instead (relative to the parameter file); \"\" = none",
    ),
    p(
        "robot.links",
        Strs(&["*"]),
        Colliders,
        "links whose <collision> elements become colliders that follow the links' TF frames; [\"*\"] = every link with one, [] = none",
    )
    .len_at_most(1024),
    p(
        "robot.package_paths",
        Strs(&[]),
        Colliders,
        "directories holding packages for package://NAME/... mesh paths, after the share/NAME of each AMENT_PREFIX_PATH entry",
    )
    .len_at_most(64),
    p(
        "robot.friction",
        Double(-1.0),
        Colliders,
        "Coulomb friction coefficient of the URDF colliders (negative = contact.friction)",
    )
    .range(-1.0, 100.0),
    p(
        "foxglove_port",
        Int(0),
        Node,
        "TCP port of the live view for Foxglove (its WebSocket protocol, no ROS needed); 0 = off",
    )
    .range(0.0, 65535.0),
    p(
        "foxglove_address",
        Str("127.0.0.1"),
        Node,
        "address the live view listens on (127.0.0.1: this machine only; 0.0.0.0: every interface)",
    ),
    p(
        "paused",
        Bool(false),
        Node,
        "stop stepping (inputs are still validated; outputs still published); ~/pause sets it",
    )
    .runtime(),
    p(
        "markers.stress_min",
        Double(0.0),
        Node,
        "von Mises stress at the low end of the ~/stress_markers colormap",
    )
    .unit("Pa")
    .range(0.0, 1e13)
    .runtime(),
    p(
        "markers.stress_max",
        Double(0.0),
        Node,
        "von Mises stress at the high end of the colormap; <= stress_min = automatic (0 to the current maximum)",
    )
    .unit("Pa")
    .range(0.0, 1e13)
    .runtime(),
    p(
        "input.max_force",
        Double(1000.0),
        Node,
        "largest accepted AppliedForce magnitude",
    )
    .unit("N")
    .range(0.0, 1e9)
    .runtime(),
    p(
        "input.max_rate",
        Double(5000.0),
        Node,
        "messages per second taken from each input topic (bursts of 0.1 s worth); the rest are dropped, counted in /diagnostics and not recorded",
    )
    .unit("1/s")
    .range(1.0, 1e6)
    .runtime(),
    p(
        "contact.stiffness",
        Double(1.0e4),
        Simulation,
        "penalty stiffness per contact vertex, normal and tangential (stick)",
    )
    .unit("N/m")
    .range(1e-3, 1e12)
    .runtime(),
    p(
        "contact.damping",
        Double(1.0),
        Simulation,
        "contact damping per contact vertex, on the velocity relative to the collider",
    )
    .unit("N s/m")
    .range(0.0, 1e9)
    .runtime(),
    p(
        "contact.friction",
        Double(0.5),
        Simulation,
        "Coulomb friction coefficient of colliders that give a negative one",
    )
    .range(0.0, 100.0)
    .runtime(),
    p(
        "contact.max_points",
        Int(4096),
        Simulation,
        "most contact points per step; beyond it the deepest are kept and the rest counted in /diagnostics",
    )
    .range(1.0, 1e6)
    .runtime(),
    p(
        "contact.self_contact",
        Bool(true),
        Simulation,
        "contact of the objects with each other and with themselves (broken pieces, folds), with the stiffness, damping and friction above",
    )
    .runtime(),
    p(
        "static_colliders.names",
        Strs(&[]),
        Colliders,
        "names of colliders that never move (e.g. a table); one entry per collider",
    ),
    p(
        "static_colliders.shapes",
        Strs(&[]),
        Colliders,
        "per static collider: box, sphere or cylinder",
    ),
    p(
        "static_colliders.dimensions",
        Doubles(&[]),
        Colliders,
        "per static collider, in order: box x y z (full sizes), sphere radius, cylinder height radius (along its z)",
    )
    .unit("m")
    .range(1e-9, 100.0),
    p(
        "static_colliders.poses",
        Doubles(&[]),
        Colliders,
        "per static collider, 7 values: x y z [m] qx qy qz qw (centre and unit quaternion, world frame)",
    )
    .range(-1e4, 1e4),
    p(
        "static_colliders.friction",
        Doubles(&[]),
        Colliders,
        "per static collider: Coulomb friction coefficient (negative = contact.friction); [] = all contact.friction",
    )
    .range(-1.0, 100.0),
    p(
        "static_colliders.frames",
        Strs(&[]),
        Colliders,
        "per static collider: the frame its pose is in, placed once its transform is known ([] = all in world_frame)",
    ),
    p(
        "attachments.names",
        Strs(&[]),
        Colliders,
        "names of attachments made at start: vertices held by a moving frame, as ~/attach makes them; one entry per attachment",
    )
    .len_at_most(64),
    p(
        "attachments.frames",
        Strs(&[]),
        Colliders,
        "per attachment: the TF frame (a URDF link) or collider it follows; made once the frame has a transform",
    )
    .len_at_most(64),
    p(
        "attachments.shapes",
        Strs(&[]),
        Colliders,
        "per attachment: box or sphere, the region whose free vertices it holds",
    )
    .len_at_most(64),
    p(
        "attachments.dimensions",
        Doubles(&[]),
        Colliders,
        "per attachment, in order: box x y z (full sizes), sphere radius",
    )
    .unit("m")
    .range(1e-9, 100.0)
    .len_at_most(192),
    p(
        "attachments.poses",
        Doubles(&[]),
        Colliders,
        "per attachment, 7 values: the region's centre x y z [m] and orientation qx qy qz qw, in its frame",
    )
    .range(-1e4, 1e4)
    .len_at_most(448),
    p(
        "attachments.stiffness",
        Doubles(&[]),
        Colliders,
        "per attachment: spring stiffness per vertex (0 = stiff); [] = all stiff",
    )
    .unit("N/m")
    .range(0.0, 1e9)
    .len_at_most(64),
    p(
        "attachments.objects",
        Strs(&[]),
        Colliders,
        "per attachment: the object it holds; [] = all the first",
    )
    .len_at_most(64),
    p(
        "record",
        Str(""),
        Recording,
        "rosbag2 directory to record to (must not exist); \"\" = no recording",
    ),
    p(
        "record_topics",
        Strs(&[]),
        Recording,
        "topics to record (e.g. mesh, ~/applied_force, /diagnostics); [] = every input and output",
    ),
];
