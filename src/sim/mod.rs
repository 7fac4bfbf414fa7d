//! The simulation core: meshes, elements, material models, assembly, solvers, integrators and
//! stress. It knows nothing of ROS, MCAP, async runtimes, clocks or logging: it takes a step
//! input and returns a step report.

pub mod coarse;
pub mod element;
pub mod fracture;
pub mod material;
pub mod mesh;
pub mod meshio;
pub mod model;
pub mod simulation;
pub mod solver;
pub mod sparse;
pub mod stress;

pub use material::Material;
pub use mesh::{LoadedMesh, MeshError, TetMesh};
pub use meshio::{MeshFileError, load_mesh};
pub use model::{ModelKind, Tangent};
pub use simulation::{
    Energy, Fracture, Integrator, NewtonParams, Plasticity, Rayleigh, SimError, SimParams, Simulation, Split, Stage,
    StaticReport, StaticSolver, StepReport, VertexSpring,
};
pub use solver::{CgOutcome, CgParams, CgStop};
pub use stress::TetStress;
