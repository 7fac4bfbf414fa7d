//! ductile: soft, elasto-plastic, breakable objects for robotics stacks, simulated by
//! corotated tetrahedral FEM.
//!
//! [`sim`] is the pure simulation core; [`contact`] touches it with rigid colliders (parry3d); [`config`] reads the ROS 2 parameter file shared by
//! the node and the headless commands; [`vtk`] writes results for ParaView; [`msgdef`] reads
//! the `.msg` interface definitions of `msg/` (package `ductile_msgs`).
//!
//! ```
//! use ductile::sim::{SimParams, Simulation, TetMesh};
//! use nalgebra::Vector3;
//!
//! // A 0.2 m bar clamped at x = 0, sagging under gravity.
//! let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.2, 0.02, 0.02), [10, 1, 1]).unwrap();
//! let clamp = mesh.vertices_in_box(&Vector3::repeat(-1e-9), &Vector3::new(1e-9, 1.0, 1.0));
//! let mut sim = Simulation::new(mesh, &clamp, SimParams::default()).unwrap();
//! for _ in 0..10 {
//!     let report = sim.step(&[]).unwrap();
//!     assert!(report.cg.unwrap().converged());
//! }
//! assert!(sim.positions().iter().all(|p| p.z <= 0.02 + 1e-12));
//! ```

// Index loops over small fixed ranges (vertices of a tet, components) read like the formulas.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod contact;
pub mod msgdef;
pub mod msgs;
#[cfg(feature = "ros")]
pub mod node;
#[cfg(feature = "record")]
pub mod record;
#[cfg(feature = "record")]
pub mod replay;
pub mod rosargs;
pub mod session;
pub mod sim;
pub mod vtk;

/// Events that the DDS stack reports at error level although nothing is wrong, as
/// `(target, message start)`: the node's default log filter drops exactly these.
pub const BENIGN_LOG_EVENTS: &[(&str, &str)] = &[
    // Node::drop signals a spinner that stop_spinner() has already stopped.
    ("ros2_client::node", "Cannot notify spin task to stop"),
];
