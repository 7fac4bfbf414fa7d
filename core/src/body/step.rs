//! The one step of a [`Simulation`]: what goes in, what comes out, and the stages between.

use super::{Simulation, Split};
use crate::contact::BodyView;
use crate::linalg::solver::CgOutcome;
use crate::params::{Integrator, SimError};
pub use crate::spring::VertexSpring;
use nalgebra::Vector3;

/// What one step takes besides the state: the external forces, and who watches the stages.
#[derive(Clone, Copy, Default)]
pub struct StepInput<'a> {
    /// External force per vertex [N]: one per vertex, or none at all (empty).
    pub forces: &'a [Vector3<f64>],
    /// Springs of the caller's, acting in the step with the contact springs (e.g. vertices
    /// held by a moving frame), checked as those are.
    pub springs: &'a [VertexSpring],
    /// Called as each [`Stage`] ends (e.g. to time the stages; the core reads no clock).
    pub observer: Option<&'a dyn Fn(Stage)>,
}

impl std::fmt::Debug for StepInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepInput")
            .field("forces", &self.forces.len())
            .field("springs", &self.springs.len())
            .field("observer", &self.observer.is_some())
            .finish()
    }
}

impl<'a> StepInput<'a> {
    /// A step with these per-vertex forces (empty = none).
    pub fn forces(forces: &'a [Vector3<f64>]) -> Self {
        StepInput {
            forces,
            springs: &[],
            observer: None,
        }
    }

    /// A step with these forces and springs of the caller's.
    pub fn with_springs(forces: &'a [Vector3<f64>], springs: &'a [VertexSpring]) -> Self {
        StepInput {
            forces,
            springs,
            observer: None,
        }
    }
}

/// A stage of [`Simulation::step`], reported to the [`StepInput::observer`] when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Contact springs of the colliders for this step.
    Contact,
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
    /// Collider loads, fracture check and vertex splits.
    Fracture,
}

/// Tells the observer, if any, that `stage` has ended.
#[inline]
pub(super) fn notify(observer: Option<&dyn Fn(Stage)>, stage: Stage) {
    if let Some(f) = observer {
        f(stage);
    }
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

/// What one step did. What each collider felt over it is [`Simulation::collider_loads`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepReport {
    /// Simulation time after the step [s].
    pub time: f64,
    /// Linear solve outcome (implicit only). A capped solve is applied as it stands.
    pub cg: Option<CgOutcome>,
    /// The preconditioner of that solve.
    pub preconditioner: Option<crate::PreconditionerUse>,
    /// The backward-Euler residual the previous step left by linearising the elastic forces,
    /// relative to its right-hand side (CG's measure), from this step's element pass; `None`
    /// when the previous step was not an implicit one on this state (see the README's method).
    pub linearization_residual: Option<f64>,
    /// Energies at the start of the step.
    pub energy: Energy,
    /// The contact springs that acted during the step (one per contact point).
    pub springs: Vec<VertexSpring>,
    /// Contact points beyond `contact.max_points` that the step left out (the deepest are kept).
    pub contacts_dropped: usize,
    /// The vertex splits fracture made after the step (the mesh has changed when not empty).
    pub splits: Vec<Split>,
}

impl Simulation {
    /// Advances one time step: the colliders' contact springs for the step, the element
    /// stages and the integrator, then the collider loads and the fracture check (which may
    /// split vertices: see [`StepReport::splits`]). On error the state is as it was before the
    /// step, except for an error of the fracture check, which comes after a completed step.
    pub fn step(&mut self, input: &StepInput) -> Result<StepReport, SimError> {
        self.check_forces(input.forces)?;
        let observe = input.observer;
        let (t, h) = (self.time(), self.params.time_step);
        let mut contacts = std::mem::take(&mut self.contacts);
        contacts.springs(
            &self.params.contact,
            &self.state.x,
            &self.state.v,
            &self.body.surface_vertices,
            &self.body.surface,
            self.carried
                .as_ref()
                .map(|c| (c, self.body.mesh.tets(), self.body.fixed.as_slice())),
            t,
            h,
        );
        let view = BodyView {
            x: &self.state.x,
            v: &self.state.v,
            tets: self.body.mesh.tets(),
            surface: &self.body.surface,
            surface_vertices: &self.body.surface_vertices,
            object: &self.body.object,
        };
        let contact_springs = contacts.self_springs(&self.params.contact, &view);
        let joined: Vec<VertexSpring>;
        let springs = if input.springs.is_empty() {
            contact_springs
        } else {
            joined = contact_springs.iter().chain(input.springs).copied().collect();
            &joined
        };
        let integrated = self.check_springs(springs).and_then(|()| {
            notify(observe, Stage::Contact);
            self.integrate(input.forces, springs, observe)
        });
        let used = if integrated.is_ok() {
            springs.to_vec()
        } else {
            Vec::new()
        };
        if integrated.is_ok() {
            contacts.finish_step(&self.params.contact, &self.state.x, &self.state.v, h);
        }
        self.contacts = contacts;
        let mut report = integrated?;
        report.time = self.time();
        report.springs = used;
        report.contacts_dropped = self.contacts.dropped();
        report.splits = self.fracture()?;
        notify(observe, Stage::Fracture);
        Ok(report)
    }

    /// One step of the integrator with the given springs. A refused step leaves the state as
    /// it was (the plastic strains too).
    fn integrate(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
        observe: Option<&dyn Fn(Stage)>,
    ) -> Result<StepReport, SimError> {
        let plastic = self.by_object().any(|o| o.plasticity.enabled());
        if plastic {
            self.ws.backup_plastic.clone_from(&self.state.plastic);
        }
        let r = match self.params.integrator {
            Integrator::ImplicitEuler => self.step_implicit(ext, springs, observe),
            Integrator::ExplicitEuler => self.step_explicit(ext, springs, observe),
        };
        if r.is_err() && plastic {
            self.state.plastic.clone_from(&self.ws.backup_plastic);
        }
        r
    }
}
