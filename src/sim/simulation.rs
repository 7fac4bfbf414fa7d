//! The deformable body and its time integration and statics.
//!
//! Equation of motion (Vega's sign convention): `M·ẍ + C·ẋ + f_el(x) = f_ext + M·g`,
//! lumped mass `M` (each tet gives `ρV/4` to each vertex), Rayleigh damping `C = αM + βK`.
//! Fixed vertices are eliminated (they keep their rest position and zero velocity).
//!
//! [`Simulation::step`] runs the stages: rotations (corotated only) → element forces →
//! stiffness refill → solve → update. The core reads no clock: a caller that wants stage
//! timings passes an observer to [`Simulation::step_observed`], called as each stage ends.

use super::element::RestElement;
use super::material::{Material, MaterialError};
use super::mesh::TetMesh;
use super::model::{ModelKind, Tangent, TetState, extract_rotation, piola, strain, tangent_blocks};
use super::solver::{CgOutcome, CgParams, CgStop, CgWorkspace, DirectError, ShiftedOperator, cholesky_solve, pcg};
use super::sparse::{BlockCsr, DofMap, NO_SLOT, SharedMut, as_vec3, as_vec3_mut, chunked_sum};
use super::stress::{TetStress, vertex_average};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Time integrator (`solver.integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Backward Euler, one linear solve per step with the warped stiffness.
    #[default]
    ImplicitEuler,
    /// Symplectic Euler: no solve, stable only below the element time-step limit.
    ExplicitEuler,
}

impl Integrator {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "implicit_euler" => Some(Self::ImplicitEuler),
            "explicit_euler" => Some(Self::ExplicitEuler),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::ImplicitEuler => "implicit_euler",
            Self::ExplicitEuler => "explicit_euler",
        }
    }
}

/// Rayleigh damping `C = α·M + β·K`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rayleigh {
    /// Mass-proportional coefficient α [1/s] (`damping.mass`).
    pub mass: f64,
    /// Stiffness-proportional coefficient β [s] (`damping.stiffness`).
    pub stiffness: f64,
}

/// Newton–Raphson settings for statics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonParams {
    /// Stop when `‖f_ext + Mg − f_el‖ ≤ tolerance · ‖f_ext + Mg‖` (`solver.newton_tolerance`);
    /// without load, relative to the initial residual.
    pub tolerance: f64,
    /// Iteration cap (`solver.newton_max_iterations`).
    pub max_iterations: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            max_iterations: 50,
        }
    }
}

/// Everything the simulation needs besides the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimParams {
    pub material: Material,
    pub plasticity: Plasticity,
    pub fracture: Fracture,
    pub model: ModelKind,
    pub integrator: Integrator,
    /// Fixed time step h [s].
    pub time_step: f64,
    /// Gravity [m/s²].
    pub gravity: Vector3<f64>,
    pub damping: Rayleigh,
    pub cg: CgParams,
    pub newton: NewtonParams,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            material: Material::default(),
            plasticity: Plasticity::default(),
            fracture: Fracture::default(),
            model: ModelKind::default(),
            integrator: Integrator::default(),
            time_step: 1e-3,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            damping: Rayleigh::default(),
            cg: CgParams::default(),
            newton: NewtonParams::default(),
        }
    }
}

/// The plasticity rule, per tet in its unrotated frame, on strains written as
/// 6-vectors `[εx, εy, εz, γxy, γyz, γzx]` (engineering shear) with the Euclidean norm:
/// `ε_el = ε − ε_pl`; if `‖ε_el‖ > yield_strain`, `ε_pl += min(h·creep, 1)·ε_el`; then if
/// `‖ε_pl‖ > max`, `ε_pl *= max/‖ε_pl‖`. The stress is that of `ε_el`, i.e. the plastic force
/// `R·V·Bᵀ·E·ε_pl` joins the loads. `yield_strain` 0 = off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Plasticity {
    /// Elastic strain norm above which the material creeps [-] (0 = no plasticity).
    pub yield_strain: f64,
    /// Creep rate [1/s].
    pub creep: f64,
    /// Largest plastic strain norm [-].
    pub max: f64,
}

impl Plasticity {
    pub fn enabled(&self) -> bool {
        self.yield_strain > 0.0
    }

    /// One update of a tet's plastic strain `pl` given its total strain `eps` (both Voigt).
    pub fn update(&self, h: f64, eps: &[f64; 6], pl: &mut [f64; 6]) {
        let el: [f64; 6] = std::array::from_fn(|k| eps[k] - pl[k]);
        if norm6(&el) > self.yield_strain {
            let c = (h * self.creep).min(1.0);
            for k in 0..6 {
                pl[k] += c * el[k];
            }
        }
        let n = norm6(pl);
        if n > self.max {
            let s = if n > 0.0 { self.max / n } else { 0.0 };
            pl.iter_mut().for_each(|p| *p *= s);
        }
    }
}

fn norm6(v: &[f64; 6]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Brittle fracture: a tet whose largest principal stress (of its elastic strain)
/// exceeds `toughness` splits one of its vertices along the plane normal to that direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fracture {
    pub enabled: bool,
    /// [Pa]
    pub toughness: f64,
    pub max_splits_per_step: usize,
    /// Seed of the choice of the split vertex where no crack tip decides it.
    pub seed: u64,
}

impl Default for Fracture {
    fn default() -> Self {
        Fracture {
            enabled: false,
            toughness: 1e4,
            max_splits_per_step: 1,
            seed: 0,
        }
    }
}

/// One vertex split by fracture.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// Tet whose stress exceeded the toughness.
    pub tet: usize,
    /// Vertex split (kept by the negative side) and the new vertex (the positive side).
    pub vertex: usize,
    pub new_vertex: usize,
    /// A point of the crack plane (the vertex's position) and its unit normal (world frame).
    pub plane_point: Vector3<f64>,
    pub normal: Vector3<f64>,
    /// Largest principal stress of the tet [Pa].
    pub principal_stress: f64,
    /// Further vertices added to separate pieces touching at a vertex or edge.
    pub separated: Vec<(usize, usize)>,
}

/// A spring acting during a time step on a point of the body that moves with up to three
/// vertices (`Σ weights[a]·x[vertices[a]]`: a vertex, or a point of a surface triangle),
/// linearised at the start of the step (penalty contact): at the end of the step it pushes
/// the point with `force − stiffness·(x_{n+1} − x_n) − damping·(v_{n+1} − velocity)`, shared by
/// the vertices in proportion to their weights. The implicit step includes `stiffness` and
/// `damping` in its matrix (stable for any stiffness); the explicit step applies
/// `force − damping·(v_n − velocity)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexSpring {
    pub vertices: [usize; 3],
    /// Barycentric weights (≥ 0, summing to 1); a vertex spring is `[1, 0, 0]`.
    pub weights: [f64; 3],
    /// [N] force at the start of the step.
    pub force: Vector3<f64>,
    /// [N/m] symmetric positive semi-definite.
    pub stiffness: Matrix3<f64>,
    /// [N·s/m] symmetric positive semi-definite.
    pub damping: Matrix3<f64>,
    /// [m/s] velocity the damping is relative to (the collider's, at the point).
    pub velocity: Vector3<f64>,
}

impl VertexSpring {
    /// A spring on vertex `v` alone.
    pub fn at_vertex(
        v: usize,
        force: Vector3<f64>,
        stiffness: Matrix3<f64>,
        damping: Matrix3<f64>,
        velocity: Vector3<f64>,
    ) -> Self {
        VertexSpring {
            vertices: [v; 3],
            weights: [1.0, 0.0, 0.0],
            force,
            stiffness,
            damping,
            velocity,
        }
    }

    /// The point's velocity when the vertices move with `v`.
    pub fn point_velocity(&self, v: &[Vector3<f64>]) -> Vector3<f64> {
        (0..3).map(|a| v[self.vertices[a]] * self.weights[a]).sum()
    }

    /// The force it exerted over a step of length `h` that ended with vertex velocities `v`
    /// (the point moved by `h·v_point`), as the implicit step applied it.
    pub fn force_after(&self, h: f64, v: &[Vector3<f64>]) -> Vector3<f64> {
        let vp = self.point_velocity(v);
        self.force - self.stiffness * (vp * h) - self.damping * (vp - self.velocity)
    }
}

/// A symmetric strain tensor as `[εx, εy, εz, γxy, γyz, γzx]` (engineering shear).
pub fn to_voigt(e: &Matrix3<f64>) -> [f64; 6] {
    [
        e[(0, 0)],
        e[(1, 1)],
        e[(2, 2)],
        e[(0, 1)] + e[(1, 0)],
        e[(1, 2)] + e[(2, 1)],
        e[(2, 0)] + e[(0, 2)],
    ]
}

/// The tensor of a Voigt strain (engineering shear halved).
pub fn from_voigt(v: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(
        v[0],
        0.5 * v[3],
        0.5 * v[5],
        0.5 * v[3],
        v[1],
        0.5 * v[4],
        0.5 * v[5],
        0.5 * v[4],
        v[2],
    )
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Material(#[from] MaterialError),
    #[error("solver.time_step must be a finite value > 0 s, got {0}")]
    TimeStep(f64),
    #[error("gravity must be finite, got {0:?}")]
    Gravity([f64; 3]),
    #[error("damping.{name} must be finite and >= 0, got {value}")]
    Damping { name: &'static str, value: f64 },
    #[error("solver.{name} must be finite and > 0, got {value}")]
    Tolerance { name: &'static str, value: f64 },
    #[error("solver.{name} must be >= 1, got {value}")]
    IterationCap { name: &'static str, value: usize },
    #[error("fixed vertex {vertex} is out of range (mesh has {count} vertices)")]
    FixedOutOfRange { vertex: usize, count: usize },
    #[error("state has {positions} positions and {velocities} velocities, expected {expected} of each")]
    StateLength {
        expected: usize,
        positions: usize,
        velocities: usize,
    },
    #[error("every vertex is fixed: nothing to simulate")]
    AllFixed,
    #[error("fracture produced an invalid mesh: {0}")]
    Topology(String),
    #[error("plasticity.{name} must be finite and >= 0, got {value}")]
    PlasticityValue { name: &'static str, value: f64 },
    #[error("plasticity works in a tet's unrotated frame: it needs solver.model corotated or linear, not stvk")]
    PlasticityModel,
    #[error("fracture.toughness must be finite and > 0, got {0}")]
    Toughness(f64),
    #[error("fracture works in a tet's unrotated frame: it needs solver.model corotated or linear, not stvk")]
    FractureModel,
    #[error("external forces: expected {expected} vectors (one per vertex) or none, got {got}")]
    ForceCount { expected: usize, got: usize },
    #[error("external force on vertex {vertex} is not finite: {force:?}")]
    NonFiniteForce { vertex: usize, force: [f64; 3] },
    #[error("spring on vertex {vertex}: {reason}")]
    Spring { vertex: usize, reason: &'static str },
    #[error(
        "explicit integration is unstable at time step {time_step} s (step {step}): mechanical energy {energy:e} J exceeds {limit:e} J; the step was not taken (estimated stable step {stable:e} s)"
    )]
    Unstable {
        step: u64,
        time_step: f64,
        energy: f64,
        limit: f64,
        stable: f64,
    },
    #[error("the step produced a non-finite state ({0}); the step was not taken")]
    NonFinite(&'static str),
    #[error("linear solve failed: {0:?}; the step was not taken")]
    Solve(CgOutcome),
    #[error(transparent)]
    Direct(#[from] DirectError),
}

/// A stage of [`Simulation::step`], reported to the observer of
/// [`Simulation::step_observed`] when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Per-tet rotations (corotated) and rotated shape gradients.
    Rotations,
    /// Elastic forces and energies.
    Forces,
    /// Stiffness refill (implicit, or explicit with stiffness damping).
    Refill,
    /// Right-hand side and linear solve (implicit only).
    Solve,
    /// Velocity and position update.
    Update,
}

/// Energies at the start of a step [J].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Energy {
    pub kinetic: f64,
    pub elastic: f64,
    /// `−Σ m·g·(x − x0)`.
    pub gravity: f64,
}

impl Energy {
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Simulation time after the step [s].
    pub time: f64,
    /// Linear solve outcome (implicit only). A capped solve is applied as it stands.
    pub cg: Option<CgOutcome>,
    pub energy: Energy,
}

/// What a static solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticReport {
    pub newton_iterations: usize,
    /// CG iterations summed over Newton iterations (0 when the direct solver was used).
    pub cg_iterations: usize,
    /// `‖f_ext + Mg − f_el‖ / ‖f_ext + Mg‖` at the end.
    pub relative_residual: f64,
    pub converged: bool,
    /// True when every linear solve used the sparse Cholesky factorisation.
    pub direct: bool,
}

/// Linear solver used by statics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StaticSolver {
    /// Sparse Cholesky; falls back to CG when the matrix is singular or indefinite.
    #[default]
    Direct,
    /// Preconditioned CG only (works for self-equilibrated loads on free bodies).
    Cg,
}

/// Monitors explicit integration: the mechanical energy `KE + Ψ` may not exceed
/// `ENERGY_GROWTH_LIMIT ×` its budget, the initial mechanical energy plus the largest work done so
/// far by external forces and gravity. A stable symplectic Euler run stays within a factor
/// `1/(1 − (hω/2)²)` of the budget (about 10 at `hω = 1.9`, near the limit of 2); an unstable
/// one grows geometrically and crosses the limit within a few steps.
pub const ENERGY_GROWTH_LIMIT: f64 = 10.0;

#[derive(Debug, Clone, Copy, Default)]
struct ExplicitMonitor {
    initial: Option<f64>,
    work: f64,
    max_work: f64,
}

/// Reusable scratch space (no allocation per step after the first).
#[derive(Debug, Default, Clone)]
struct Workspace {
    forces: Vec<Vector3<f64>>,
    /// Per tet: nodal forces `V·P·b_a` (force stage).
    pv: Vec<[Vector3<f64>; 4]>,
    /// Per tet: the rotation of the previous time step (rotation prediction).
    q_prev: Vec<UnitQuaternion<f64>>,
    q_prev_valid: bool,
    /// Per tet: rotated gradients `c_a = R·b_a` (warped refill).
    c: Vec<[Vector3<f64>; 4]>,
    /// Per tet: full tangent blocks (exact-tangent refill only).
    blocks: Vec<[[Matrix3<f64>; 4]; 4]>,
    tet_energy: Vec<f64>,
    rot: Vec<Matrix3<f64>>,
    /// The positions and model `rot` (and `c`) were computed for.
    rot_at: Vec<Vector3<f64>>,
    rot_model: Option<ModelKind>,
    vel: Vec<f64>,
    kv: Vec<f64>,
    rhs: Vec<f64>,
    dv: Vec<f64>,
    dv_prev: Vec<f64>,
    dv_prev2: Vec<f64>,
    cg: CgWorkspace,
    x32: Vec<[f32; 4]>,
    /// Free-vertex positions (coarse-space set-up).
    xf: Vec<Vector3<f64>>,
    backup_x: Vec<Vector3<f64>>,
    backup_v: Vec<Vector3<f64>>,
    /// Plastic strains at the start of the step (restored when the step is refused).
    backup_plastic: Vec<[f64; 6]>,
    /// Spring force per vertex (explicit step).
    spring_forces: Vec<Vector3<f64>>,
}

/// A deformable tet-mesh body with its simulation state.
#[derive(Debug, Clone)]
pub struct Simulation {
    params: SimParams,
    mesh: TetMesh,
    rest: Vec<RestElement>,
    fixed: Vec<bool>,
    /// Lumped mass per vertex [kg].
    mass: Vec<f64>,
    /// Lumped mass per free row [kg].
    mass_free: Vec<f64>,
    /// Smallest free vertex mass [kg] and the rest mesh's bounding-box diagonal [m] (scales of
    /// the implicit step's CG floor).
    min_free_mass: f64,
    size: f64,
    dofs: DofMap,
    k: BlockCsr,
    inc: Incidence,
    x: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    rotations: Vec<UnitQuaternion<f64>>,
    rotations_valid: bool,
    /// Plastic strain per tet (Voigt, unrotated frame) and whether any may be nonzero.
    plastic: Vec<[f64; 6]>,
    plastic_nonzero: bool,
    /// Vertices made by or split by fracture (preferred for the next splits), ascending.
    crack_tips: Vec<usize>,
    time: f64,
    steps: u64,
    monitor: ExplicitMonitor,
    last_cg_iterations: usize,
    ws: Workspace,
}

impl SimParams {
    pub fn validate(&self) -> Result<(), SimError> {
        self.material.validate()?;
        if !(self.time_step.is_finite() && self.time_step > 0.0) {
            return Err(SimError::TimeStep(self.time_step));
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(SimError::Gravity([self.gravity.x, self.gravity.y, self.gravity.z]));
        }
        let pl = &self.plasticity;
        for (name, value) in [("yield", pl.yield_strain), ("creep", pl.creep), ("max", pl.max)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::PlasticityValue { name, value });
            }
        }
        if pl.enabled() && self.model == ModelKind::Stvk {
            return Err(SimError::PlasticityModel);
        }
        if !(self.fracture.toughness.is_finite() && self.fracture.toughness > 0.0) {
            return Err(SimError::Toughness(self.fracture.toughness));
        }
        if self.fracture.enabled && self.model == ModelKind::Stvk {
            return Err(SimError::FractureModel);
        }
        for (name, value) in [("mass", self.damping.mass), ("stiffness", self.damping.stiffness)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::Damping { name, value });
            }
        }
        for (name, value) in [
            ("cg_tolerance", self.cg.tolerance),
            ("newton_tolerance", self.newton.tolerance),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::Tolerance { name, value });
            }
        }
        for (name, value) in [
            ("cg_max_iterations", self.cg.max_iterations),
            ("newton_max_iterations", self.newton.max_iterations),
        ] {
            if value == 0 {
                return Err(SimError::IterationCap { name, value });
            }
        }
        Ok(())
    }
}

impl Simulation {
    /// Creates a body at rest in its rest shape. `fixed` lists vertices held in place.
    pub fn new(mesh: TetMesh, fixed: &[usize], params: SimParams) -> Result<Self, SimError> {
        params.validate()?;
        let nv = mesh.num_vertices();
        let mut fixed_mask = vec![false; nv];
        for &f in fixed {
            if f >= nv {
                return Err(SimError::FixedOutOfRange { vertex: f, count: nv });
            }
            fixed_mask[f] = true;
        }
        if fixed_mask.iter().all(|&f| f) {
            return Err(SimError::AllFixed);
        }
        let rest: Vec<RestElement> = mesh
            .tets()
            .iter()
            .map(|t| RestElement::new(t.map(|i| mesh.vertices()[i])))
            .collect();
        Self::with_rest(mesh, fixed_mask, params, rest)
    }

    /// [`Simulation::new`] with the fixed-vertex mask and the rest data of every tet given.
    fn with_rest(
        mesh: TetMesh,
        fixed_mask: Vec<bool>,
        params: SimParams,
        rest: Vec<RestElement>,
    ) -> Result<Self, SimError> {
        let nv = mesh.num_vertices();
        let dofs = DofMap::new(&fixed_mask);
        let (k, slots) = BlockCsr::from_tets(mesh.tets(), &dofs);
        let inc = Incidence::new(mesh.tets(), nv, &slots);
        let x = mesh.vertices().to_vec();
        let nt = mesh.num_tets();
        let mut sim = Self {
            params,
            rest,
            fixed: fixed_mask,
            mass: Vec::new(),
            mass_free: Vec::new(),
            min_free_mass: 0.0,
            size: 0.0,
            dofs,
            k,
            inc,
            v: vec![Vector3::zeros(); nv],
            x,
            rotations: vec![UnitQuaternion::identity(); nt],
            rotations_valid: false,
            plastic: Vec::new(),
            plastic_nonzero: false,
            crack_tips: Vec::new(),
            time: 0.0,
            steps: 0,
            monitor: ExplicitMonitor::default(),
            last_cg_iterations: 0,
            ws: Workspace::default(),
            mesh,
        };
        let (lo, hi) = sim.mesh.vertices().iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        sim.size = (hi - lo).norm();
        sim.update_mass();
        Ok(sim)
    }

    fn update_mass(&mut self) {
        let rho = self.params.material.density;
        self.mass = vec![0.0; self.mesh.num_vertices()];
        for (tet, r) in self.mesh.tets().iter().zip(&self.rest) {
            for &i in tet {
                self.mass[i] += 0.25 * rho * r.volume;
            }
        }
        self.mass_free = self.dofs.vertex_of.iter().map(|&v| self.mass[v as usize]).collect();
        self.min_free_mass = self.mass_free.iter().copied().fold(f64::INFINITY, f64::min);
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// Changes parameters between steps (material, damping, time step, solver settings, …).
    /// Invalid parameters are refused and change nothing.
    pub fn set_params(&mut self, params: SimParams) -> Result<(), SimError> {
        params.validate()?;
        let density_changed = params.material.density != self.params.material.density;
        self.params = params;
        if density_changed {
            self.update_mass();
        }
        self.monitor = ExplicitMonitor::default();
        Ok(())
    }

    pub fn mesh(&self) -> &TetMesh {
        &self.mesh
    }
    pub fn rest_elements(&self) -> &[RestElement] {
        &self.rest
    }
    /// Current positions [m].
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.x
    }
    /// Current velocities [m/s].
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.v
    }
    pub fn masses(&self) -> &[f64] {
        &self.mass
    }
    /// Lumped mass per free row of the reduced system [kg].
    pub fn free_masses(&self) -> &[f64] {
        &self.mass_free
    }
    pub fn fixed(&self) -> &[bool] {
        &self.fixed
    }
    /// Simulation time [s].
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn step_count(&self) -> u64 {
        self.steps
    }
    /// The stiffness assembled by the last step or [`Simulation::assemble_stiffness`].
    pub fn stiffness(&self) -> &BlockCsr {
        &self.k
    }
    pub fn dof_map(&self) -> &DofMap {
        &self.dofs
    }

    /// Sets positions and velocities (an initial condition). Fixed vertices take the given
    /// position as their prescribed (Dirichlet) position and get zero velocity.
    pub fn set_state(&mut self, x: &[Vector3<f64>], v: &[Vector3<f64>]) -> Result<(), SimError> {
        if x.len() != self.x.len() || v.len() != self.v.len() {
            return Err(SimError::StateLength {
                expected: self.x.len(),
                positions: x.len(),
                velocities: v.len(),
            });
        }
        if x.iter().chain(v).any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SimError::NonFinite("set_state input"));
        }
        for i in 0..self.x.len() {
            self.x[i] = x[i];
            self.v[i] = if self.fixed[i] { Vector3::zeros() } else { v[i] };
        }
        self.monitor = ExplicitMonitor::default();
        self.ws.dv.fill(0.0);
        self.ws.dv_prev.fill(0.0);
        self.ws.dv_prev2.fill(0.0);
        self.ws.q_prev_valid = false;
        Ok(())
    }

    /// Back to the rest shape, at rest, time 0.
    pub fn reset(&mut self) {
        self.x.copy_from_slice(self.mesh.vertices());
        self.v.fill(Vector3::zeros());
        self.rotations.fill(UnitQuaternion::identity());
        self.rotations_valid = false;
        self.ws.q_prev_valid = false;
        self.time = 0.0;
        self.steps = 0;
        self.plastic.fill([0.0; 6]);
        self.plastic_nonzero = false;
        self.crack_tips.clear();
        self.monitor = ExplicitMonitor::default();
        self.ws.dv.fill(0.0);
        self.ws.dv_prev.fill(0.0);
        self.ws.dv_prev2.fill(0.0);
    }

    fn check_forces(&self, ext: &[Vector3<f64>]) -> Result<(), SimError> {
        if !ext.is_empty() && ext.len() != self.x.len() {
            return Err(SimError::ForceCount {
                expected: self.x.len(),
                got: ext.len(),
            });
        }
        if let Some(i) = ext.iter().position(|f| !f.iter().all(|c| c.is_finite())) {
            return Err(SimError::NonFiniteForce {
                vertex: i,
                force: [ext[i].x, ext[i].y, ext[i].z],
            });
        }
        Ok(())
    }

    #[inline(always)]
    fn tet_positions(&self, t: usize) -> [Vector3<f64>; 4] {
        self.mesh.tets()[t].map(|i| self.x[i])
    }

    /// Stage 1: per-tet rotations of the polar decomposition (warm-started; corotated only)
    /// and the rotated shape gradients `c_a = R·b_a` used by the warped refill.
    /// Nothing to do when they were computed at the current positions with the current model
    /// (e.g. the fracture check after a step, then the published stress).
    pub fn update_rotations(&mut self) {
        let current = self.ws.rot_model == Some(self.params.model)
            && self.ws.rot.len() == self.mesh.num_tets()
            && self.ws.rot_at == self.x;
        if !current {
            self.update_rotations_with(false);
        }
    }

    /// As [`Simulation::update_rotations`]; with `predict` (once per time step) the warm start
    /// repeats each tet's last rotation increment, `q_n·q_{n−1}⁻¹·q_n`, which leaves Newton
    /// only the change of angular velocity to correct (typically one iteration instead of two).
    fn update_rotations_with(&mut self, predict: bool) {
        let nt = self.mesh.num_tets();
        self.ws.rot.resize(nt, Matrix3::identity());
        self.ws.c.resize(nt, [Vector3::zeros(); 4]);
        self.ws.q_prev.resize(nt, UnitQuaternion::identity());
        let corotated = self.params.model == ModelKind::Corotated;
        let valid = self.rotations_valid;
        let use_prev = predict && valid && self.ws.q_prev_valid;
        let (tets, x, rest) = (self.mesh.tets(), &self.x, &self.rest);
        let work = |t: usize,
                    q: &mut UnitQuaternion<f64>,
                    qp: &mut UnitQuaternion<f64>,
                    r: &mut Matrix3<f64>,
                    c: &mut [Vector3<f64>; 4]| {
            if corotated {
                let p = tets[t].map(|i| x[i]);
                let f = rest[t].deformation_gradient(&p);
                let guess = if use_prev {
                    Some(*q * qp.inverse() * *q)
                } else {
                    valid.then_some(*q)
                };
                let (nq, _) = extract_rotation(&f, guess);
                if predict {
                    *qp = *q;
                }
                *q = nq;
                *r = nq.to_rotation_matrix().into_inner();
            } else {
                *r = Matrix3::identity();
            }
            *c = rest[t].grads.map(|g| *r * g);
        };
        let (q, qp, r, c) = (
            &mut self.rotations,
            &mut self.ws.q_prev,
            &mut self.ws.rot,
            &mut self.ws.c,
        );
        if nt >= PAR_TETS {
            q.par_iter_mut()
                .zip(qp.par_iter_mut())
                .zip(r.par_iter_mut())
                .zip(c.par_iter_mut())
                .enumerate()
                .with_min_len(256)
                .for_each(|(t, (((q, qp), r), c))| work(t, q, qp, r, c));
        } else {
            q.iter_mut()
                .zip(qp.iter_mut())
                .zip(r.iter_mut())
                .zip(c.iter_mut())
                .enumerate()
                .for_each(|(t, (((q, qp), r), c))| work(t, q, qp, r, c));
        }
        if predict {
            self.ws.q_prev_valid = valid && corotated;
        }
        self.rotations_valid = corotated;
        self.ws.rot_at.clone_from(&self.x);
        self.ws.rot_model = Some(self.params.model);
    }

    /// Stage 2: elastic forces `f_el,i = Σ_e V_e·P_e·b_{e,a(i)}` per vertex (into `ws.forces`)
    /// and the elastic energy, with the rotations of the last [`Simulation::update_rotations`].
    /// Per-tet stresses first, then a gather per vertex (no write conflicts, a fixed summation
    /// order). The stress is that of the elastic
    /// strain `ε − ε_pl`; with `plastic_step = Some(h)` (once per time step) the plastic strains
    /// are first updated by the rule of [`Plasticity`].
    fn compute_forces(&mut self, plastic_step: Option<f64>) -> f64 {
        let nt = self.mesh.num_tets();
        let nv = self.x.len();
        self.ws.pv.resize(nt, [Vector3::zeros(); 4]);
        self.ws.tet_energy.resize(nt, 0.0);
        self.ws.forces.resize(nv, Vector3::zeros());
        self.plastic.resize(nt, [0.0; 6]);
        let (lambda, mu) = self.params.material.lame();
        let model = self.params.model;
        let plasticity = self.params.plasticity;
        let plastic_on = plasticity.enabled() || self.plastic_nonzero;
        let (tets, x, rest, rot) = (self.mesh.tets(), &self.x, &self.rest, &self.ws.rot);
        let per_tet = |t: usize, fa: &mut [Vector3<f64>; 4], e: &mut f64, pl: &mut [f64; 6]| {
            let p = tets[t].map(|i| x[i]);
            let re = &rest[t];
            let s = TetState {
                f: re.deformation_gradient(&p),
                r: rot[t],
            };
            let mut eps = strain(model, &s);
            if plastic_on {
                if let Some(h) = plastic_step.filter(|_| plasticity.enabled()) {
                    plasticity.update(h, &to_voigt(&eps), pl);
                }
                eps -= from_voigt(pl);
            }
            let (pk, psi) = piola(model, lambda, mu, &s, &eps);
            let pv = pk * re.volume;
            *fa = re.grads.map(|g| pv * g);
            *e = psi * re.volume;
        };
        let (pv, en, pl) = (&mut self.ws.pv, &mut self.ws.tet_energy, &mut self.plastic);
        if nt >= PAR_TETS {
            pv.par_iter_mut()
                .zip(en.par_iter_mut())
                .zip(pl.par_iter_mut())
                .enumerate()
                .with_min_len(256)
                .for_each(|(t, ((p, e), l))| per_tet(t, p, e, l));
        } else {
            pv.iter_mut()
                .zip(en.iter_mut())
                .zip(pl.iter_mut())
                .enumerate()
                .for_each(|(t, ((p, e), l))| per_tet(t, p, e, l));
        }
        if plasticity.enabled() {
            self.plastic_nonzero = true;
        }
        let (inc, pv) = (&self.inc, &self.ws.pv);
        let gather = |i: usize, f: &mut Vector3<f64>| {
            let mut acc = Vector3::zeros();
            for &(t, a) in inc.of(i) {
                acc += pv[t as usize][a as usize];
            }
            *f = acc;
        };
        if nv >= PAR_TETS {
            self.ws
                .forces
                .par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .for_each(|(i, f)| gather(i, f));
        } else {
            self.ws.forces.iter_mut().enumerate().for_each(|(i, f)| gather(i, f));
        }
        chunked_sum(nt, |r| self.ws.tet_energy[r].iter().sum())
    }

    /// Stage 3: refills the stiffness values (pattern fixed) with the model's tangent, row by
    /// row: each free vertex's row sums the blocks `K_ab` of its incident tets (a = its local
    /// index). Warped/linear blocks come straight from `c = R·b`:
    /// `K_ab = V·[λ c_a c_bᵀ + μ c_b c_aᵀ + μ (b_a·b_b) I]`; exact tangents are formed per tet first.
    fn refill(&mut self, tangent: Tangent, single: bool) {
        let (lambda, mu) = self.params.material.lame();
        let model = self.params.model;
        let exact = model == ModelKind::Stvk || (tangent == Tangent::Exact && model == ModelKind::Corotated);
        let nt = self.mesh.num_tets();
        if exact {
            self.ws.blocks.resize(nt, [[Matrix3::zeros(); 4]; 4]);
            let (tets, x, rest, rot) = (self.mesh.tets(), &self.x, &self.rest, &self.ws.rot);
            let per_tet = |t: usize, kb: &mut [[Matrix3<f64>; 4]; 4]| {
                let re = &rest[t];
                let s = TetState {
                    f: re.deformation_gradient(&tets[t].map(|i| x[i])),
                    r: rot[t],
                };
                *kb = tangent_blocks(model, Tangent::Exact, lambda, mu, re, &s);
            };
            if nt >= PAR_TETS {
                self.ws
                    .blocks
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(128)
                    .for_each(|(t, kb)| per_tet(t, kb));
            } else {
                self.ws.blocks.iter_mut().enumerate().for_each(|(t, kb)| per_tet(t, kb));
            }
        }
        self.k.single = single;
        let n_upper = *self.k.up_ptr.last().unwrap_or(&0);
        if single && self.k.vals32.len() != 9 * n_upper + 3 {
            self.k.vals32 = vec![0.0; 9 * n_upper + 3];
        }
        let (inc, rest, c, blocks) = (&self.inc, &self.rest, &self.ws.c, &self.ws.blocks);
        let (row_ptr, vertex_of, diag, up_ptr) = (&self.k.row_ptr, &self.dofs.vertex_of, &self.k.diag, &self.k.up_ptr);
        let vals = SharedMut(self.k.vals.as_mut_ptr());
        let vals32 = SharedMut(self.k.vals32.as_mut_ptr());
        let row = |r: usize| {
            let (lo, hi) = (row_ptr[r], row_ptr[r + 1]);
            // Sums in f64 (for single precision: then rounded once, while the row is in cache).
            // SAFETY: row r owns the value range [row_ptr[r], row_ptr[r+1]); rows are disjoint.
            let out = unsafe { vals.slice(lo, hi - lo) };
            out.fill(Matrix3::zeros());
            let i = vertex_of[r] as usize;
            for (&(t, a), sl) in inc.of(i).iter().zip(inc.slots_of(i)) {
                let (t, a) = (t as usize, a as usize);
                let row = if exact {
                    blocks[t][a]
                } else {
                    rest[t].rotated_row(&c[t], a, lambda, mu)
                };
                for b in 0..4 {
                    if sl[b] != NO_SLOT {
                        out[sl[b] as usize - lo] += row[b];
                    }
                }
            }
            if single {
                // SAFETY: row r owns its upper blocks [up_ptr[r], up_ptr[r+1]) of the
                // single-precision copy (9 floats per block); rows are disjoint.
                let out32 = unsafe { vals32.slice(9 * up_ptr[r], 9 * (up_ptr[r + 1] - up_ptr[r])) };
                super::sparse::narrow_into(&out[diag[r] - lo..], out32);
            }
        };
        let n = self.dofs.num_rows();
        if n >= PAR_TETS {
            (0..n).into_par_iter().with_min_len(128).for_each(row);
        } else {
            (0..n).for_each(row);
        }
    }

    /// Assembles the stiffness at the current state (for tests, eigen-analysis and statics).
    pub fn assemble_stiffness(&mut self, tangent: Tangent) -> &BlockCsr {
        self.update_rotations();
        self.refill(tangent, false);
        &self.k
    }

    /// Elastic forces `f_el(x)` at the current state and the elastic energy `Ψ(x)`.
    pub fn elastic_forces(&mut self) -> (Vec<Vector3<f64>>, f64) {
        self.update_rotations();
        let e = self.compute_forces(None);
        (self.ws.forces.clone(), e)
    }

    fn kinetic_energy(&self) -> f64 {
        let n = self.v.len();
        chunked_sum(n, |r| r.map(|i| 0.5 * self.mass[i] * self.v[i].norm_squared()).sum())
    }

    fn gravity_energy(&self) -> f64 {
        let g = self.params.gravity;
        let x0 = self.mesh.vertices();
        chunked_sum(self.x.len(), |r| {
            r.map(|i| -self.mass[i] * g.dot(&(self.x[i] - x0[i]))).sum()
        })
    }

    /// Energies of the current state (computes rotations and forces).
    pub fn energy(&mut self) -> Energy {
        self.element_stages(false, &mut |_| {})
    }

    /// Advances one time step with external per-vertex forces `ext` [N] (empty = none).
    /// On error the state is unchanged.
    pub fn step(&mut self, ext: &[Vector3<f64>]) -> Result<StepReport, SimError> {
        self.step_observed(ext, &mut |_| {})
    }

    /// As [`Simulation::step`] with linearised vertex springs (contact) acting during the step.
    /// What a spring puts on a fixed vertex does nothing. On error the state is unchanged.
    pub fn step_with_springs(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
    ) -> Result<StepReport, SimError> {
        self.check_springs(springs)?;
        self.step_inner(ext, springs, &mut |_| {})
    }

    fn check_springs(&self, springs: &[VertexSpring]) -> Result<(), SimError> {
        for s in springs {
            let vertex = s.vertices[0];
            if let Some(&vertex) = s.vertices.iter().find(|&&v| v >= self.x.len()) {
                return Err(SimError::Spring {
                    vertex,
                    reason: "out of range",
                });
            }
            let finite = s
                .force
                .iter()
                .chain(&s.velocity)
                .chain(s.stiffness.iter())
                .chain(s.damping.iter())
                .chain(&s.weights);
            if !finite.into_iter().all(|c| c.is_finite()) {
                return Err(SimError::Spring {
                    vertex,
                    reason: "not finite",
                });
            }
            if s.weights.iter().any(|&w| w < 0.0) {
                return Err(SimError::Spring {
                    vertex,
                    reason: "negative weight",
                });
            }
        }
        Ok(())
    }

    /// As [`Simulation::step`], calling `observe` as each [`Stage`] ends (e.g. to time them).
    pub fn step_observed(
        &mut self,
        ext: &[Vector3<f64>],
        observe: &mut dyn FnMut(Stage),
    ) -> Result<StepReport, SimError> {
        self.step_inner(ext, &[], observe)
    }

    fn step_inner(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
        observe: &mut dyn FnMut(Stage),
    ) -> Result<StepReport, SimError> {
        self.check_forces(ext)?;
        // A refused step leaves the plastic strains as they were too.
        let plastic = self.params.plasticity.enabled();
        if plastic {
            self.ws.backup_plastic.clone_from(&self.plastic);
        }
        let r = match self.params.integrator {
            Integrator::ImplicitEuler => self.step_implicit(ext, springs, observe),
            Integrator::ExplicitEuler => self.step_explicit(ext, springs, observe),
        };
        if r.is_err() && plastic {
            self.plastic.clone_from(&self.ws.backup_plastic);
        }
        r
    }

    /// Brittle fracture after a step: the tets whose largest principal stress of the
    /// elastic strain exceeds `fracture.toughness`, highest first (ties by tet index), each
    /// split one vertex — a crack tip of the tet if it has one, else one picked by the seeded
    /// generator — along the plane through it normal to the principal direction, up to
    /// `max_splits_per_step`; then pieces touching at a vertex or edge are separated. The body
    /// is rebuilt (sparsity, mass, incidence) keeping positions, velocities, rotations, plastic
    /// strains and the solver's warm start. Returns the splits made.
    pub fn fracture(&mut self) -> Result<Vec<Split>, SimError> {
        let fr = self.params.fracture;
        if !fr.enabled || fr.max_splits_per_step == 0 {
            return Ok(Vec::new());
        }
        self.update_rotations();
        let nt = self.mesh.num_tets();
        let toughness = fr.toughness;
        let sigma_of = |t: usize| -> (Matrix3<f64>, Matrix3<f64>) {
            let (_, sigma, s) = self.tet_local_strain_stress(t);
            (sigma, s.r)
        };
        // Bound: the largest eigenvalue of a symmetric 3×3 is at most its mean plus
        // sqrt(2/3)·‖deviator‖_F (equality when the other two are equal, as in tension).
        let bound = |t: usize| -> Option<(f64, usize)> {
            let (sigma, _) = sigma_of(t);
            let mean = sigma.trace() / 3.0;
            let b = mean + (2.0f64 / 3.0).sqrt() * (sigma - Matrix3::identity() * mean).norm();
            (b > toughness).then_some((b, t))
        };
        let mut bounds: Vec<(f64, usize)> = if nt >= PAR_TETS {
            (0..nt).into_par_iter().with_min_len(256).filter_map(bound).collect()
        } else {
            (0..nt).filter_map(bound).collect()
        };
        if bounds.is_empty() {
            return Ok(Vec::new());
        }
        bounds.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        // Exact principal stresses, computed lazily in the order of the bounds: a candidate is
        // taken once no tet still unsolved could exceed it, so the order is that of a full sort
        // by (stress descending, tet ascending) without solving every tet.
        let exact = |t: usize| -> (f64, Vector3<f64>) {
            let (sigma, r) = sigma_of(t);
            let eig = nalgebra::SymmetricEigen::new(sigma);
            let i = eig.eigenvalues.imax();
            (eig.eigenvalues[i], r * eig.eigenvectors.column(i).into_owned())
        };
        let mut solved: Vec<(f64, usize, Vector3<f64>)> = Vec::new();
        let mut next_bound = 0;
        let mut candidates = std::iter::from_fn(|| {
            loop {
                // The best solved so far (stress descending, tet ascending).
                let best = solved
                    .iter()
                    .enumerate()
                    .max_by(|(_, a), (_, b)| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
                    .map(|(i, c)| (i, c.0));
                let bounded = bounds.get(next_bound).map(|b| b.0);
                match (best, bounded) {
                    (Some((i, s1)), b) if b.is_none_or(|b| s1 > b) => return Some(solved.swap_remove(i)),
                    (_, Some(_)) => {
                        let t = bounds[next_bound].1;
                        next_bound += 1;
                        let (s1, n) = exact(t);
                        if s1 > toughness {
                            solved.push((s1, t, n));
                        }
                    }
                    (_, None) => return None,
                }
            }
        });
        let mut tets = self.mesh.tets().to_vec();
        let mut rest_x = self.mesh.vertices().to_vec();
        let mut x = self.x.clone();
        let mut origin: Vec<usize> = (0..x.len()).collect();
        let mut touched = vec![false; nt];
        let mut splits = Vec::new();
        while splits.len() < fr.max_splits_per_step {
            let Some((s1, t, n)) = candidates.next() else { break };
            if touched[t] {
                continue;
            }
            let tet = tets[t];
            let mut order: Vec<usize> = tet
                .iter()
                .copied()
                .filter(|v| self.crack_tips.binary_search(v).is_ok())
                .collect();
            if order.is_empty() {
                // Seeded and reproducible: the step count and tet pick the starting corner.
                let mut h = fr.seed
                    ^ self.steps.wrapping_mul(0x9e37_79b9_7f4a_7c15)
                    ^ (t as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                h ^= h >> 31;
                let start = (h % 4) as usize;
                order = (0..4).map(|k| tet[(start + k) % 4]).collect();
            } else {
                let rest: Vec<usize> = tet.iter().copied().filter(|v| !order.contains(v)).collect();
                order.extend(rest);
            }
            for v in order {
                if self.fixed[origin[v]] {
                    continue;
                }
                let Some((new, separated)) = super::fracture::split_and_separate(&mut tets, &mut x, v, &n) else {
                    continue;
                };
                rest_x.push(rest_x[v]);
                origin.push(origin[v]);
                for &(o, _) in &separated {
                    rest_x.push(rest_x[o]);
                    origin.push(origin[o]);
                }
                for (q, tq) in tets.iter().enumerate() {
                    if tq.contains(&v) || tq.contains(&new) {
                        touched[q] = true;
                    }
                }
                splits.push(Split {
                    tet: t,
                    vertex: v,
                    new_vertex: new,
                    plane_point: x[v],
                    normal: n,
                    principal_stress: s1,
                    separated,
                });
                break;
            }
        }
        if !splits.is_empty() {
            self.rebuild_topology(rest_x, tets, &origin)?;
            for s in &splits {
                self.crack_tips.push(s.vertex);
                self.crack_tips.push(s.new_vertex);
            }
            self.crack_tips.sort_unstable();
            self.crack_tips.dedup();
        }
        Ok(splits)
    }

    /// Replaces the mesh after fracture: vertex `i ≥ old count` copies vertex `origin[i]`.
    fn rebuild_topology(
        &mut self,
        rest_x: Vec<Vector3<f64>>,
        tets: Vec<[usize; 4]>,
        origin: &[usize],
    ) -> Result<(), SimError> {
        let old_n = self.x.len();
        let mesh = TetMesh::new(rest_x, tets).map_err(|e| SimError::Topology(e.to_string()))?;
        let fixed: Vec<bool> = origin.iter().map(|&o| self.fixed[o]).collect();
        // Every tet keeps its rest shape (new vertices sit where their originals are).
        let rest = std::mem::take(&mut self.rest);
        let mut next = Simulation::with_rest(mesh, fixed, self.params, rest)?;
        next.x = (0..origin.len())
            .map(|i| if i < old_n { self.x[i] } else { self.x[origin[i]] })
            .collect();
        next.v = (0..origin.len())
            .map(|i| if i < old_n { self.v[i] } else { self.v[origin[i]] })
            .collect();
        next.rotations = std::mem::take(&mut self.rotations);
        next.rotations_valid = self.rotations_valid;
        next.plastic = std::mem::take(&mut self.plastic);
        next.plastic_nonzero = self.plastic_nonzero;
        next.crack_tips = std::mem::take(&mut self.crack_tips);
        next.time = self.time;
        next.steps = self.steps;
        next.monitor = self.monitor;
        // Warm start: each new row starts from its original vertex's increment.
        let warm = (self.ws.dv.len() == 3 * self.dofs.num_rows()).then(|| {
            let remap = |old: &[f64]| -> Vec<f64> {
                let mut out = vec![0.0; 3 * next.dofs.num_rows()];
                for (r, &vtx) in next.dofs.vertex_of.iter().enumerate() {
                    let o = self.dofs.row_of[origin[vtx as usize]] as usize;
                    out[3 * r..3 * r + 3].copy_from_slice(&old[3 * o..3 * o + 3]);
                }
                out
            };
            [remap(&self.ws.dv), remap(&self.ws.dv_prev), remap(&self.ws.dv_prev2)]
        });
        // The workspace is reused: per-tet arrays keep their meaning (same tets, same order),
        // the others are resized where they are used; the coarse space belongs to the old
        // pattern.
        next.ws = std::mem::take(&mut self.ws);
        next.ws.cg.coarse = None;
        match warm {
            Some([a, b, c]) => {
                next.ws.dv = a;
                next.ws.dv_prev = b;
                next.ws.dv_prev2 = c;
            }
            None => next.ws.dv.clear(),
        }
        *self = next;
        Ok(())
    }

    /// Plastic strain of each tet, `[εx, εy, εz, γxy, γyz, γzx]` in its unrotated frame.
    pub fn plastic_strains(&self) -> &[[f64; 6]] {
        &self.plastic
    }

    /// The element stages shared by both integrators and [`Simulation::energy`]: rotations
    /// (with `predict`, once per time step, the warm start repeats the last increment), then
    /// elastic forces; returns the energies of the current state.
    fn element_stages(&mut self, predict: bool, observe: &mut dyn FnMut(Stage)) -> Energy {
        self.update_rotations_with(predict);
        observe(Stage::Rotations);
        let plastic_step = predict.then_some(self.params.time_step);
        let elastic = self.compute_forces(plastic_step);
        let energy = Energy {
            kinetic: self.kinetic_energy(),
            elastic,
            gravity: self.gravity_energy(),
        };
        observe(Stage::Forces);
        energy
    }

    /// Gathers free-vertex velocities into `ws.vel` and returns `K·v` in `ws.kv`.
    fn gather_velocity_and_kv(&mut self) {
        let n = self.dofs.num_rows();
        self.ws.vel.resize(3 * n, 0.0);
        self.ws.kv.resize(3 * n, 0.0);
        let vel = as_vec3_mut(&mut self.ws.vel);
        for (r, &v) in self.dofs.vertex_of.iter().enumerate() {
            vel[r] = self.v[v as usize];
        }
        self.k.mul_shifted(
            &self.ws.vel,
            &mut self.ws.kv,
            0.0,
            &self.mass_free,
            1.0,
            &mut self.ws.x32,
        );
    }

    fn backup(&mut self) {
        self.ws.backup_x.clone_from(&self.x);
        self.ws.backup_v.clone_from(&self.v);
    }

    fn restore(&mut self) {
        self.x.clone_from(&self.ws.backup_x);
        self.v.clone_from(&self.ws.backup_v);
    }

    /// Backward Euler, linearised once per step:
    /// `(M + hC + h²K)·Δv = h·(f_ext + Mg − f_el − C·v − h·K·v)`, `v += Δv`, `x += h·v`,
    /// with `K` the warped (corotated) or exact tangent at the start of the step.
    fn step_implicit(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
        observe: &mut dyn FnMut(Stage),
    ) -> Result<StepReport, SimError> {
        let h = self.params.time_step;
        let (alpha, beta) = (self.params.damping.mass, self.params.damping.stiffness);
        let g = self.params.gravity;
        let energy = self.element_stages(true, observe);
        let single = self.params.cg.tolerance >= SINGLE_PRECISION_MIN_TOLERANCE;
        self.refill(Tangent::Warped, single);
        let (a_m, b_k) = (1.0 + h * alpha, h * beta + h * h);
        // Springs join the matrix as (h²·K_s + h·D_s)/b_k on their diagonal block, so that the
        // operator a_m·M + b_k·K carries h²·K_s + h·D_s and K·v the matching h·(h·K_s + D_s)·v/b_k
        // (b_k = h·(β + h) is exactly the factor of K·v in the right-hand side).
        for s in springs {
            let m = (s.stiffness * (h * h) + s.damping * h) / b_k;
            for a in 0..3 {
                for b in 0..3 {
                    let (va, vb) = (s.vertices[a], s.vertices[b]);
                    let w = s.weights[a] * s.weights[b];
                    if w > 0.0 && !self.fixed[va] && !self.fixed[vb] {
                        let (ra, rb) = (self.dofs.row_of[va] as usize, self.dofs.row_of[vb] as usize);
                        self.k.add_to_block(ra, rb, &(m * w));
                    }
                }
            }
        }
        observe(Stage::Refill);

        self.gather_velocity_and_kv();
        let n = self.dofs.num_rows();
        self.ws.rhs.resize(3 * n, 0.0);
        {
            let rhs = as_vec3_mut(&mut self.ws.rhs);
            let vel = as_vec3(&self.ws.vel);
            let kv = as_vec3(&self.ws.kv);
            for (r, &vi) in self.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                let m = self.mass[i];
                let fe = external_force(ext, i);
                rhs[r] = (fe + g * m - self.ws.forces[i] - vel[r] * (alpha * m) - kv[r] * (beta + h)) * h;
            }
            for s in springs {
                let f = (s.force + s.damping * s.velocity) * h;
                for a in 0..3 {
                    let v = s.vertices[a];
                    if s.weights[a] > 0.0 && !self.fixed[v] {
                        rhs[self.dofs.row_of[v] as usize] += f * s.weights[a];
                    }
                }
            }
        }
        if self.ws.dv.len() != 3 * n {
            self.ws.dv = vec![0.0; 3 * n];
            self.ws.dv_prev = vec![0.0; 3 * n];
            self.ws.dv_prev2 = vec![0.0; 3 * n];
        }
        // Warm start: extrapolate the last three steps' Δv quadratically (Δv varies smoothly).
        for ((d, p), q) in self
            .ws
            .dv
            .iter_mut()
            .zip(self.ws.dv_prev.iter_mut())
            .zip(self.ws.dv_prev2.iter_mut())
        {
            let last = *d;
            *d = 3.0 * (last - *p) + *q;
            *q = *p;
            *p = last;
        }
        self.prepare_coarse(a_m, b_k);
        let op = ShiftedOperator {
            k: &self.k,
            mass: &self.mass_free,
            a: a_m,
            b: b_k,
        };
        op.block_jacobi(&mut self.ws.cg.precond);
        let mut cg = self.params.cg;
        if single {
            cg.tolerance *= SINGLE_PRECISION_TOLERANCE_FACTOR;
        }
        // A residual r moves the positions by h·‖A⁻¹r‖ ≤ h·‖r‖ / (a_m·m_min) (A ≥ a_m·M): below
        // POSITION_ROUND_OFF of the mesh size, solving further changes nothing that matters.
        cg.absolute_floor = POSITION_ROUND_OFF * self.size * a_m * self.min_free_mass / h;
        let outcome = pcg(&op, &self.ws.rhs, &mut self.ws.dv, &cg, &mut self.ws.cg);
        if let Some(c) = self.ws.cg.coarse.as_mut() {
            if c.steps_since_rebuild == 0 {
                c.baseline_iterations = outcome.iterations;
            }
            c.steps_since_rebuild += 1;
        }
        self.last_cg_iterations = outcome.iterations;
        observe(Stage::Solve);
        if matches!(outcome.stop, CgStop::NonFinite | CgStop::NegativeCurvature) {
            self.ws.dv.fill(0.0);
            self.ws.dv_prev.fill(0.0);
            self.ws.dv_prev2.fill(0.0);
            // Positions and velocities are untouched; the rotations were computed from those same
            // positions, so they stay valid as the next warm start (only the increment is not).
            self.ws.q_prev_valid = false;
            return Err(SimError::Solve(outcome));
        }
        let dv = as_vec3(&self.ws.dv);
        for (r, &vi) in self.dofs.vertex_of.iter().enumerate() {
            let i = vi as usize;
            self.v[i] += dv[r];
            self.x[i] += self.v[i] * h;
        }
        self.time += h;
        self.steps += 1;
        observe(Stage::Update);
        Ok(StepReport {
            time: self.time,
            cg: Some(outcome),
            energy,
        })
    }

    /// Sets up the coarse correction of the implicit step's CG (meshes with at least
    /// `cg.two_level_min_vertices` free vertices): rebuilt from the current operator when the operator
    /// scalings changed, every `COARSE_REBUILD_STEPS` steps, or when the iteration count has
    /// more than doubled (plus 4) since the last rebuild; otherwise only its aggregate rotations follow.
    fn prepare_coarse(&mut self, a: f64, b: f64) {
        if self.dofs.num_rows() < self.params.cg.two_level_min_vertices.max(1) || !self.params.cg.two_level {
            self.ws.cg.coarse = None;
            return;
        }
        let k = &self.k;
        let cs = self
            .ws
            .cg
            .coarse
            .get_or_insert_with(|| super::coarse::CoarseSpace::new(k));
        self.ws.xf.clear();
        self.ws
            .xf
            .extend(self.dofs.vertex_of.iter().map(|&v| self.x[v as usize]));
        let stale = !cs.is_factored()
            || cs.scalings != (a, b)
            || cs.steps_since_rebuild >= COARSE_REBUILD_STEPS
            || (cs.baseline_iterations > 0 && self.last_cg_iterations > 2 * cs.baseline_iterations + 4);
        if stale {
            cs.rebuild(&self.k, &self.mass_free, a, b, &self.ws.xf);
        } else {
            cs.update_rotations(&self.ws.xf);
        }
    }

    /// Symplectic Euler: `v += h·M⁻¹(f_ext + Mg − f_el − C·v)`, `x += h·v`.
    fn step_explicit(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
        observe: &mut dyn FnMut(Stage),
    ) -> Result<StepReport, SimError> {
        let h = self.params.time_step;
        let (alpha, beta) = (self.params.damping.mass, self.params.damping.stiffness);
        let g = self.params.gravity;
        let energy = self.element_stages(true, observe);
        let mech = energy.kinetic + energy.elastic;
        let initial = *self.monitor.initial.get_or_insert(mech);
        let limit = ENERGY_GROWTH_LIMIT * (initial + self.monitor.max_work) + 1e-300;
        if !mech.is_finite() || mech > limit {
            let stable = self.estimate_stable_time_step();
            return Err(SimError::Unstable {
                step: self.steps,
                time_step: h,
                energy: mech,
                limit,
                stable,
            });
        }
        if beta > 0.0 {
            self.refill(Tangent::Warped, false);
            self.gather_velocity_and_kv();
            observe(Stage::Refill);
        }
        self.backup();
        if !springs.is_empty() {
            self.ws.spring_forces.clear();
            self.ws.spring_forces.resize(self.x.len(), Vector3::zeros());
            for s in springs {
                let f = s.force - s.damping * (s.point_velocity(&self.v) - s.velocity);
                for a in 0..3 {
                    self.ws.spring_forces[s.vertices[a]] += f * s.weights[a];
                }
            }
        }
        let mut work = 0.0;
        for (r, &vi) in self.dofs.vertex_of.iter().enumerate() {
            let i = vi as usize;
            let m = self.mass[i];
            let fe = external_force(ext, i);
            let fs = if springs.is_empty() {
                Vector3::zeros()
            } else {
                self.ws.spring_forces[i]
            };
            let fload = fe + g * m + fs;
            let damp = if beta > 0.0 {
                as_vec3(&self.ws.kv)[r] * beta
            } else {
                Vector3::zeros()
            };
            let acc = (fload - self.ws.forces[i] - damp) / m - self.v[i] * alpha;
            self.v[i] += acc * h;
            self.x[i] += self.v[i] * h;
            work += fload.dot(&(self.v[i] * h));
        }
        if !work.is_finite() || self.x.iter().chain(&self.v).any(|p| !p.iter().all(|c| c.is_finite())) {
            self.restore();
            return Err(SimError::NonFinite("explicit update"));
        }
        self.monitor.work += work;
        self.monitor.max_work = self.monitor.max_work.max(self.monitor.work);
        self.time += h;
        self.steps += 1;
        observe(Stage::Update);
        Ok(StepReport {
            time: self.time,
            cg: None,
            energy,
        })
    }

    /// Estimated largest stable explicit time step `2/ω_max` [s], never above the true one.
    /// With `K = Σ K_e` and `M = Σ M_e`, every Rayleigh quotient of `(K, M)` is bounded by the
    /// largest element quotient, and `λ_max(K_e) ≤ tr(K_e) = V(λ + 4μ)Σ_a|b_a|²` with
    /// `M_e = ρV/4` per vertex, so `ω_max² ≤ max_e 4(λ + 4μ)Σ_a|b_a|²/ρ`.
    pub fn estimate_stable_time_step(&self) -> f64 {
        let (lambda, mu) = self.params.material.lame();
        let rho = self.params.material.density;
        let s_max = self
            .rest
            .iter()
            .map(|re| re.grads.iter().map(|b| b.norm_squared()).sum::<f64>())
            .fold(0.0, f64::max);
        let wmax2 = 4.0 * (lambda + 4.0 * mu) * s_max / rho;
        2.0 / wmax2.sqrt()
    }

    /// Solves static equilibrium `f_el(x) = f_ext + M·g` from the current state by
    /// Newton–Raphson with a backtracking line search on `Π = Ψ(x) − (f_ext + Mg)·(x − x0)`.
    /// The linear model converges in one iteration. Velocities are set to zero.
    pub fn solve_static(&mut self, ext: &[Vector3<f64>], solver: StaticSolver) -> Result<StaticReport, SimError> {
        self.check_forces(ext)?;
        let n = self.dofs.num_rows();
        let g = self.params.gravity;
        let mut load = vec![0.0; 3 * n];
        {
            let l = as_vec3_mut(&mut load);
            for (r, &vi) in self.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                l[r] = g * self.mass[i] + external_force(ext, i);
            }
        }
        let load_norm = super::solver::norm(&load);
        let x0 = self.mesh.vertices().to_vec();
        let potential = |sim: &mut Simulation| -> (f64, Vec<f64>) {
            let (f, psi) = sim.elastic_forces();
            let mut res = vec![0.0; 3 * n];
            let mut work = 0.0;
            let rv = as_vec3_mut(&mut res);
            let l = as_vec3(&load);
            for (r, &vi) in sim.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                rv[r] = l[r] - f[i];
                work += l[r].dot(&(sim.x[i] - x0[i]));
            }
            (psi - work, res)
        };
        let (mut pi, mut res) = potential(self);
        let mut report = StaticReport {
            newton_iterations: 0,
            cg_iterations: 0,
            relative_residual: 0.0,
            converged: false,
            direct: true,
        };
        // Relative to the load, or to the initial imbalance when there is no load (prescribed
        // displacements only).
        let initial = super::solver::norm(&res);
        let scale = if load_norm > 0.0 {
            load_norm
        } else if initial > 0.0 {
            initial
        } else {
            1.0
        };
        let saved = self.x.clone();
        for it in 0..=self.params.newton.max_iterations {
            let rn = super::solver::norm(&res);
            report.relative_residual = rn / scale;
            if rn <= self.params.newton.tolerance * scale {
                report.converged = true;
                report.newton_iterations = it;
                break;
            }
            if it == self.params.newton.max_iterations {
                report.newton_iterations = it;
                break;
            }
            let dx = self.static_direction(&res, solver, &mut report)?;
            // Backtracking line search (Armijo on Π, or any decrease of the residual).
            let slope = -super::sparse::dot(&res, &dx);
            let start = self.x.clone();
            let mut s = 1.0;
            loop {
                let dxv = as_vec3(&dx);
                for (r, &vi) in self.dofs.vertex_of.iter().enumerate() {
                    self.x[vi as usize] = start[vi as usize] + dxv[r] * s;
                }
                let (pi_new, res_new) = potential(self);
                let ok = pi_new.is_finite() && (pi_new <= pi + 1e-4 * s * slope || super::solver::norm(&res_new) < rn);
                if ok || s < 1e-6 {
                    pi = pi_new;
                    res = res_new;
                    break;
                }
                s *= 0.5;
            }
            report.newton_iterations = it + 1;
        }
        if self.x.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            self.x = saved;
            return Err(SimError::NonFinite("static solve"));
        }
        self.v.fill(Vector3::zeros());
        Ok(report)
    }

    /// Newton direction `K_T·Δx = r`: exact tangent by Cholesky, then the warped tangent, then CG.
    fn static_direction(
        &mut self,
        res: &[f64],
        solver: StaticSolver,
        report: &mut StaticReport,
    ) -> Result<Vec<f64>, SimError> {
        if solver == StaticSolver::Direct {
            for tangent in [Tangent::Exact, Tangent::Warped] {
                self.assemble_stiffness(tangent);
                if let Ok(dx) = cholesky_solve(&self.k, &self.mass_free, 0.0, 1.0, res) {
                    return Ok(dx);
                }
                if self.params.model != ModelKind::Corotated {
                    break;
                }
            }
        }
        report.direct = false;
        self.assemble_stiffness(Tangent::Warped);
        // A free body's stiffness is singular: solve in the complement of its rigid motions.
        let free_body = self.fixed.iter().all(|f| !f);
        let mut res = res.to_vec();
        if free_body {
            project_out_rigid_modes(&self.x, &mut res);
        }
        let res = &res[..];
        let op = ShiftedOperator {
            k: &self.k,
            mass: &self.mass_free,
            a: 0.0,
            b: 1.0,
        };
        op.block_jacobi(&mut self.ws.cg.precond);
        let mut dx = vec![0.0; res.len()];
        // Block-Jacobi alone: a coarse space, if any, was built for the implicit step's operator.
        let cg = CgParams {
            tolerance: (self.params.newton.tolerance * 0.1).min(self.params.cg.tolerance),
            max_iterations: self.params.cg.max_iterations.max(20 * res.len()),
            two_level: false,
            ..self.params.cg
        };
        let out = pcg(&op, res, &mut dx, &cg, &mut self.ws.cg);
        report.cg_iterations += out.iterations;
        if matches!(out.stop, CgStop::NonFinite | CgStop::NegativeCurvature) {
            return Err(SimError::Solve(out));
        }
        if free_body {
            project_out_rigid_modes(&self.x, &mut dx);
        }
        Ok(dx)
    }

    /// Per-tet strain and stress of the current state (see [`TetStress`]).
    pub fn tet_stresses(&mut self) -> Vec<TetStress> {
        self.update_rotations();
        (0..self.mesh.num_tets())
            .map(|t| {
                let (eps, sigma) = self.tet_strain_stress(t);
                TetStress::new(eps, sigma)
            })
            .collect()
    }

    /// Per-tet von Mises stress of the current state [Pa]: [`Self::tet_stresses`] without the
    /// principal axes (what the node publishes every frame).
    pub fn tet_von_mises(&mut self) -> Vec<f64> {
        self.update_rotations();
        (0..self.mesh.num_tets())
            .map(|t| super::stress::von_mises(&self.tet_strain_stress(t).1))
            .collect()
    }

    /// Tet `t`'s strain in the model's measure (for `corotated`, in the tet's unrotated frame),
    /// the stress of its elastic part `ε − ε_pl` (what the element feels), and the tet's state
    /// (rotations must be current).
    fn tet_local_strain_stress(&self, t: usize) -> (Matrix3<f64>, Matrix3<f64>, TetState) {
        let (lambda, mu) = self.params.material.lame();
        let s = TetState {
            f: self.rest[t].deformation_gradient(&self.tet_positions(t)),
            r: self.ws.rot[t],
        };
        let eps = strain(self.params.model, &s);
        let elastic = match self.plastic.get(t) {
            Some(pl) if self.plastic_nonzero => eps - from_voigt(pl),
            _ => eps,
        };
        (eps, super::material::hooke(lambda, mu, &elastic), s)
    }

    /// World-frame strain (total) and stress (of the elastic strain) of tet `t` (rotations must
    /// be current).
    fn tet_strain_stress(&self, t: usize) -> (Matrix3<f64>, Matrix3<f64>) {
        let (eps, sigma, s) = self.tet_local_strain_stress(t);
        match self.params.model {
            ModelKind::Linear => (eps, sigma),
            ModelKind::Corotated => (s.r * eps * s.r.transpose(), s.r * sigma * s.r.transpose()),
            ModelKind::Stvk => {
                let j = s.f.determinant();
                let cauchy = if j.abs() > 1e-300 {
                    s.f * sigma * s.f.transpose() / j
                } else {
                    Matrix3::zeros()
                };
                (eps, cauchy)
            }
        }
    }

    /// Volume-weighted average of per-tet von Mises stress at each vertex [Pa].
    pub fn vertex_von_mises(&self, stresses: &[TetStress]) -> Vec<f64> {
        let vm: Vec<f64> = stresses.iter().map(|s| s.von_mises).collect();
        self.vertex_average(&vm)
    }

    /// Volume-weighted average at each vertex of a per-tet value.
    pub fn vertex_average(&self, per_tet: &[f64]) -> Vec<f64> {
        vertex_average(
            self.mesh.tets(),
            self.rest.iter().map(|r| r.volume),
            per_tet,
            self.mesh.num_vertices(),
        )
    }
}

/// Removes from the flat vector `v` (one 3-vector per vertex) its components along the six
/// rigid motions of the point set `x` (translations and rotations about the centroid),
/// orthonormalised by Gram–Schmidt.
fn project_out_rigid_modes(x: &[Vector3<f64>], v: &mut [f64]) {
    let n = x.len();
    let c: Vector3<f64> = x.iter().sum::<Vector3<f64>>() / n as f64;
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(6);
    for k in 0..6 {
        let mut m = vec![0.0; 3 * n];
        for (i, p) in x.iter().enumerate() {
            let mv = if k < 3 {
                Vector3::ith(k, 1.0)
            } else {
                Vector3::<f64>::ith(k - 3, 1.0).cross(&(p - c))
            };
            m[3 * i..3 * i + 3].copy_from_slice(mv.as_slice());
        }
        for b in &basis {
            let d = super::sparse::dot(&m, b);
            m.iter_mut().zip(b).for_each(|(m, b)| *m -= d * b);
        }
        let norm = super::solver::norm(&m);
        if norm > 1e-12 {
            m.iter_mut().for_each(|m| *m /= norm);
            basis.push(m);
        }
    }
    for b in &basis {
        let d = super::sparse::dot(v, b);
        v.iter_mut().zip(b).for_each(|(v, b)| *v -= d * b);
    }
}

/// The implicit step stores its operator in single precision when CG is asked for a relative
/// residual of at least this. f32 rounding (6e-8 relative per entry, and of the vector) perturbs
/// `A·x` by about 6e-8·‖|A|·|x|‖, and `‖|A|·|x|‖` stays within ~10× `‖A·x‖` because the mass
/// term, which has no cancellation, is not small against `h²K`: a few 1e-7 of the residual (3e-7
/// measured on the benchmark beam). CG then runs to [`SINGLE_PRECISION_TOLERANCE_FACTOR`] × the
/// tolerance, so that the true double-precision residual meets the requested one (checked by a
/// test). Tighter tolerances keep double precision.
pub const SINGLE_PRECISION_MIN_TOLERANCE: f64 = 1e-6;
/// See [`SINGLE_PRECISION_MIN_TOLERANCE`].
pub const SINGLE_PRECISION_TOLERANCE_FACTOR: f64 = 0.7;

/// Position change, relative to the mesh size, below which the implicit step's CG stops
/// refining (1e-12: ~4,000 ulps of a coordinate, far below any physical effect, far above the
/// round-off of a body at rest).
pub const POSITION_ROUND_OFF: f64 = 1e-12;

/// Steps between rebuilds of the coarse operator at most.
const COARSE_REBUILD_STEPS: usize = 50;

/// The external force on vertex `i`: `ext` is empty (no forces) or has one per vertex.
#[inline(always)]
fn external_force(ext: &[Vector3<f64>], i: usize) -> Vector3<f64> {
    ext.get(i).copied().unwrap_or_else(Vector3::zeros)
}

/// Below this many items the per-tet and per-vertex stages run on the calling thread.
const PAR_TETS: usize = 2048;

/// Vertex → incident (tet, local index) lists, with the stiffness slots of each incidence.
#[derive(Debug, Clone)]
struct Incidence {
    ptr: Vec<usize>,
    list: Vec<(u32, u8)>,
    /// For incidence (t, a): slots of blocks (a, b), b = 0..3.
    slots: Vec<[u32; 4]>,
}

impl Incidence {
    fn new(tets: &[[usize; 4]], nv: usize, tet_slots: &[[u32; 16]]) -> Self {
        let (ptr, list) = super::mesh::vertex_incidence(tets, nv);
        let slots = list
            .iter()
            .map(|&(t, a)| [0, 1, 2, 3].map(|b| tet_slots[t as usize][4 * a as usize + b]))
            .collect();
        Self { ptr, list, slots }
    }

    #[inline(always)]
    fn of(&self, v: usize) -> &[(u32, u8)] {
        &self.list[self.ptr[v]..self.ptr[v + 1]]
    }

    #[inline(always)]
    fn slots_of(&self, v: usize) -> &[[u32; 4]] {
        &self.slots[self.ptr[v]..self.ptr[v + 1]]
    }
}
