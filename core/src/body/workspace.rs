//! The scratch space of a [`super::Simulation`]: buffers reused from step to step, and the
//! warm starts of the next step (rotations, velocity increments, the solver's preconditioners).

use super::fused;
use crate::linalg::solver::CgWorkspace;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Reusable scratch space (no allocation per step after the first). The rotation and
/// velocity-increment histories are the warm starts of the next step.
#[derive(Debug, Default, Clone)]
pub(super) struct Workspace {
    pub(super) forces: Vec<Vector3<f64>>,
    /// Per tet: nodal forces `V·P·b_a` (force stage), four tets per entry.
    pub(super) pv: Vec<fused::CornerLanes>,
    /// Per tet: the rotation of the previous time step (rotation prediction).
    pub(super) q_prev: Vec<UnitQuaternion<f64>>,
    pub(super) q_prev_valid: bool,
    /// Per tet: rotated gradients `c_a = R·b_a` (warped refill), four tets per entry.
    pub(super) c: Vec<fused::CornerLanes>,
    /// Per tet: full tangent blocks (exact-tangent refill only).
    pub(super) blocks: Vec<[[Matrix3<f64>; 4]; 4]>,
    pub(super) tet_energy: Vec<f64>,
    pub(super) rot: Vec<Matrix3<f64>>,
    /// The positions and model `rot` (and `c`) were computed for.
    pub(super) rot_at: Vec<Vector3<f64>>,
    pub(super) rot_model: Option<crate::model::ModelKind>,
    pub(super) vel: Vec<f64>,
    pub(super) kv: Vec<f64>,
    pub(super) rhs: Vec<f64>,
    pub(super) dv: Vec<f64>,
    pub(super) dv_prev: Vec<f64>,
    pub(super) dv_prev2: Vec<f64>,
    pub(super) cg: CgWorkspace,
    pub(super) last_cg_iterations: usize,
    /// The operator scalings `(a, b)` at which a slow block-Jacobi solve switched the coarse
    /// correction on (see [`crate::CgParams::two_level_above`]).
    pub(super) two_level_auto: Option<(f64, f64)>,
    /// Consecutive slow block-Jacobi solves so far.
    pub(super) slow_solves: usize,
    /// Implicit steps since the velocity-increment history was last cleared.
    pub(super) warm_steps: usize,
    pub(super) x32: Vec<[f32; 4]>,
    /// Free-vertex positions (coarse-space set-up).
    pub(super) xf: Vec<Vector3<f64>>,
    /// The implicit step's mass term `(1 + h·α_i)·m_i` per free row, when the objects' damping
    /// differs.
    pub(super) damped_mass: Vec<f64>,
    /// Per-object damping of the step: `α` per vertex, `β` per tet (or the tet's stiffness
    /// scale made from it).
    pub(super) damp_alpha: Vec<f64>,
    pub(super) damp_beta: Vec<f64>,
    pub(super) backup_x: Vec<Vector3<f64>>,
    pub(super) backup_v: Vec<Vector3<f64>>,
    /// Plastic strains at the start of the step (restored when the step is refused).
    pub(super) backup_plastic: Vec<[f64; 6]>,
    /// Spring force per vertex (explicit step).
    pub(super) spring_forces: Vec<Vector3<f64>>,
    /// Spring blocks outside the stiffness pattern (implicit step).
    pub(super) extra: Vec<crate::linalg::operator::ExtraBlock>,
    /// What the factored preconditioner would be made from at this step.
    pub(super) factor_key: crate::linalg::factored::FactorKey,
    /// The linearisation residual of the last implicit step (see
    /// `Simulation::linearization_residual`): the elastic forces at its start, its
    /// right-hand side's norm, the step count it left (`None`: no such step just before), and
    /// scratch for `Δx` and `K·Δx`.
    pub(super) lin_forces: Vec<Vector3<f64>>,
    pub(super) lin_rhs_norm: f64,
    /// The residual below which that step's CG stopped refining (`CgParams::absolute_floor`).
    pub(super) lin_floor: f64,
    pub(super) lin_step: Option<u64>,
    pub(super) lin_dx: Vec<f64>,
    pub(super) lin_kdx: Vec<f64>,
}

impl Workspace {
    /// Forgets the warm starts of the velocity increment.
    pub(super) fn clear_increments(&mut self) {
        self.lin_step = None;
        self.dv.fill(0.0);
        self.dv_prev.fill(0.0);
        self.dv_prev2.fill(0.0);
        self.warm_steps = 0;
    }
}
