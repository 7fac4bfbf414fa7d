//! ductile-core: soft, elasto-plastic, breakable bodies simulated by corotated tetrahedral FEM,
//! touched by kinematic rigid colliders with Coulomb friction.
//!
//! The core knows nothing of ROS, message types, files of parameters, clocks or logging: a
//! [`Simulation`] takes a [`StepInput`] and returns a [`StepReport`]. Its parts:
//!
//! - meshes ([`TetMesh`], [`load_mesh`] for Gmsh and TetGen files) and the rest elements;
//! - material models ([`ModelKind`]: linear, corotated, StVK) and [`Material`];
//! - assembly into a block-sparse stiffness and its solvers ([`linalg`]: PCG with block-Jacobi
//!   and an optional two-level coarse correction, sparse Cholesky);
//! - integrators (backward and symplectic Euler) and Newton statics;
//! - [`Plasticity`], brittle [`Fracture`] (vertex splits, [`topology`]) and stress queries;
//! - contact with rigid [`Collider`]s (parry3d; every conversion is in one module).
//!
//! ```
//! use ductile_core::{SimParams, Simulation, StepInput, TetMesh};
//! use nalgebra::Vector3;
//!
//! // A 0.2 m bar clamped at x = 0, sagging under gravity.
//! let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.2, 0.02, 0.02), [10, 1, 1]).unwrap();
//! let clamp = mesh.vertices_in_box(&Vector3::repeat(-1e-9), &Vector3::new(1e-9, 1.0, 1.0));
//! let mut sim = Simulation::new(mesh, &clamp, SimParams::default()).unwrap();
//! for _ in 0..10 {
//!     let report = sim.step(&StepInput::default()).unwrap();
//!     assert!(report.cg.unwrap().converged());
//! }
//! assert!(sim.positions().iter().all(|p| p.z <= 0.02 + 1e-12));
//! ```

// Index loops over small fixed ranges (vertices of a tet, components) read like the formulas.
#![allow(clippy::needless_range_loop)]

mod body;
mod contact;
mod element;
mod io;
pub mod linalg;
mod material;
mod mesh;
mod model;
mod params;
mod plasticity;
mod spring;
mod stress;
pub mod surface;
pub mod topology;

pub use body::step::{Energy, Stage, StepInput, StepReport};
pub use body::{ENERGY_GROWTH_LIMIT, MAX_CARRIED_WEIGHT, Pieces, Simulation, Split, StaticReport, StaticSolver};
pub use contact::{
    CarriedPoints, Collider, ColliderError, ColliderGroup, ColliderLoad, ConvexHull, DEPTH_WINDOW,
    MAX_COLLIDER_DISTANCE, MAX_COLLIDER_NAME, MAX_COLLIDER_SIZE, MAX_COLLIDERS, MAX_STAMP_LEAD, MAX_WAYPOINTS, Overlap,
    PairLoad, STREAM_SMOOTHING, Shape, ShapeKind, overlaps,
};
pub use element::RestElement;
pub use io::mesh::{MeshFileError, load_mesh, parse_gmsh, parse_tetgen};
pub use io::surface::{MAX_SURFACE_BYTES, is_surface_file, load_surface, parse_surface};
pub use linalg::par::on_workers;
pub use linalg::solver::{CgOutcome, CgParams, CgStop, DirectError, Preconditioner, PreconditionerUse};
pub use material::{Material, MaterialError, hooke};
pub use mesh::{LoadedMesh, MeshError, TET_FACES, TetMesh, boundary_faces, signed_volume};
pub use model::{ModelKind, Tangent, extract_rotation};
pub use params::{ContactParams, Fracture, Integrator, NewtonParams, ObjectParams, Rayleigh, SimError, SimParams};
pub use plasticity::{Plasticity, from_voigt, to_voigt};
pub use spring::VertexSpring;
pub use stress::{TetStress, von_mises};
