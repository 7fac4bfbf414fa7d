//! Everything a [`crate::Simulation`] needs besides its mesh, and the errors of the core.

use crate::linalg::solver::{CgOutcome, CgParams, DirectError};
use crate::material::{Material, MaterialError};
use crate::model::ModelKind;
use crate::plasticity::Plasticity;
use nalgebra::Vector3;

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
    pub const ALL: [Integrator; 2] = [Integrator::ImplicitEuler, Integrator::ExplicitEuler];

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|i| i.name() == s)
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::ImplicitEuler => "implicit_euler",
            Self::ExplicitEuler => "explicit_euler",
        }
    }
}

/// Rayleigh damping `C = α·M + β·K`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rayleigh {
    /// Mass-proportional coefficient α [1/s] (`damping.mass`).
    pub mass: f64,
    /// Stiffness-proportional coefficient β [s] (`damping.stiffness`).
    pub stiffness: f64,
}

impl Rayleigh {
    /// No damping at all.
    pub const NONE: Rayleigh = Rayleigh {
        mass: 0.0,
        stiffness: 0.0,
    };
}

impl Default for Rayleigh {
    /// α = 0.5 /s, β = 0: a light mass damping that lets a scene settle (the node's default).
    fn default() -> Self {
        Rayleigh {
            mass: 0.5,
            stiffness: 0.0,
        }
    }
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
    pub contact: ContactParams,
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
            contact: ContactParams::default(),
        }
    }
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
        let r = self.fracture.release_fraction;
        if !(0.0..=1.0).contains(&r) {
            return Err(SimError::ReleaseFraction(r));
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
        self.contact.validate()
    }
}

/// What may differ between the objects of one scene: the material, its damping and plasticity,
/// and whether and at what stress it breaks (see [`crate::Simulation::set_object_params`]). The
/// rest (model, integrator, solver, contact, `fracture.max_splits_per_step` and
/// `fracture.release_fraction`) is the scene's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectParams {
    pub material: Material,
    pub damping: Rayleigh,
    pub plasticity: Plasticity,
    /// `fracture.enabled` for this object.
    pub fracture: bool,
    /// `fracture.toughness` for this object [Pa].
    pub toughness: f64,
}

impl ObjectParams {
    /// The object's part of the scene's parameters.
    pub fn of(p: &SimParams) -> Self {
        ObjectParams {
            material: p.material,
            damping: p.damping,
            plasticity: p.plasticity,
            fracture: p.fracture.enabled,
            toughness: p.fracture.toughness,
        }
    }

    /// `scene` with this object's values in place of its own.
    pub fn applied_to(&self, scene: &SimParams) -> SimParams {
        let mut p = *scene;
        p.material = self.material;
        p.damping = self.damping;
        p.plasticity = self.plasticity;
        p.fracture.enabled = self.fracture;
        p.fracture.toughness = self.toughness;
        p
    }
}

/// Brittle fracture: a vertex whose largest principal stress (of the tensile part of the
/// elastic strain's stress, averaged over the tets around it by volume) exceeds `toughness` is
/// split along the plane normal to that direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fracture {
    pub enabled: bool,
    /// [Pa]
    pub toughness: f64,
    pub max_splits_per_step: usize,
    /// A force all of whose vertices are on pieces smaller than this fraction of their object's
    /// volume is released (`fracture.release_fraction`, in [0, 1]; applied by the caller that
    /// holds the forces, see [`crate::Simulation::pieces`]): a chip that breaks off under a load
    /// does not fly away carrying it.
    pub release_fraction: f64,
}

impl Default for Fracture {
    fn default() -> Self {
        Fracture {
            enabled: false,
            toughness: 1e4,
            max_splits_per_step: 1,
            release_fraction: 0.01,
        }
    }
}

/// Contact parameters (`contact.*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Penalty stiffness per contact vertex, normal and tangential [N/m].
    pub stiffness: f64,
    /// Damping per contact vertex [N·s/m].
    pub damping: f64,
    /// Coulomb friction coefficient of colliders whose own is negative [-].
    pub friction: f64,
    /// Most contact points per step: beyond it the deepest are kept (see
    /// [`StepReport::contacts_dropped`](crate::StepReport::contacts_dropped)).
    pub max_points: usize,
    /// Contact of the body with itself: between its objects, its broken pieces, and parts of
    /// one piece folded onto each other (`contact.self_contact`), with `stiffness`, `damping`
    /// and `friction` as for colliders.
    pub self_contact: bool,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            stiffness: 1e4,
            damping: 1.0,
            friction: 0.5,
            max_points: 4096,
            self_contact: true,
        }
    }
}

impl ContactParams {
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(SimError::Contact {
                name: "stiffness",
                reason: format!("{} N/m must be finite and > 0", self.stiffness),
            });
        }
        if self.max_points == 0 {
            return Err(SimError::Contact {
                name: "max_points",
                reason: "0; at least 1 contact point per step".into(),
            });
        }
        for (name, v) in [("damping", self.damping), ("friction", self.friction)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::Contact {
                    name,
                    reason: format!("{v} must be finite and >= 0"),
                });
            }
        }
        Ok(())
    }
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
    #[error("contact.{name}: {reason}")]
    Contact { name: &'static str, reason: String },
    #[error("object labels: {0}")]
    Objects(String),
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
    #[error("fracture.release_fraction must be within [0, 1], got {0}")]
    ReleaseFraction(f64),
    #[error("fracture works in a tet's unrotated frame: it needs solver.model corotated or linear, not stvk")]
    FractureModel,
    #[error("external forces: expected {expected} vectors (one per vertex) or none, got {got}")]
    ForceCount { expected: usize, got: usize },
    #[error("external force on vertex {vertex} is not finite: {force:?}")]
    NonFiniteForce { vertex: usize, force: [f64; 3] },
    #[error("spring on vertex {vertex}: {reason}")]
    Spring { vertex: usize, reason: &'static str },
    #[error("carried points: {reason}")]
    Carried { reason: &'static str },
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

impl SimError {
    /// The parameter an invalid-parameter error is about (`material.youngs_modulus`, …), if it
    /// is about one.
    pub fn parameter(&self) -> Option<&'static str> {
        Some(match self {
            SimError::Material(MaterialError::YoungsModulus(_)) => "material.youngs_modulus",
            SimError::Material(MaterialError::PoissonRatio(_)) => "material.poisson_ratio",
            SimError::Material(MaterialError::Density(_)) => "material.density",
            SimError::TimeStep(_) => "solver.time_step",
            SimError::Gravity(_) => "gravity",
            SimError::Damping { name: "mass", .. } => "damping.mass",
            SimError::Damping { .. } => "damping.stiffness",
            SimError::Tolerance {
                name: "cg_tolerance", ..
            } => "solver.cg_tolerance",
            SimError::Tolerance { .. } => "solver.newton_tolerance",
            SimError::IterationCap {
                name: "cg_max_iterations",
                ..
            } => "solver.cg_max_iterations",
            SimError::IterationCap { .. } => "solver.newton_max_iterations",
            SimError::Contact { name: "stiffness", .. } => "contact.stiffness",
            SimError::Contact { name: "damping", .. } => "contact.damping",
            SimError::Contact { .. } => "contact.friction",
            SimError::PlasticityValue { name: "yield", .. } => "plasticity.yield",
            SimError::PlasticityValue { name: "creep", .. } => "plasticity.creep",
            SimError::PlasticityValue { .. } => "plasticity.max",
            SimError::PlasticityModel => "plasticity.yield",
            SimError::Toughness(_) => "fracture.toughness",
            SimError::ReleaseFraction(_) => "fracture.release_fraction",
            SimError::FractureModel => "fracture.enabled",
            _ => return None,
        })
    }
}
