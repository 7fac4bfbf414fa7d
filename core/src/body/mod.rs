//! The deformable body, its colliders, and its time integration and statics.
//!
//! Equation of motion (Vega's sign convention): `M·ẍ + C·ẋ + f_el(x) = f_ext + M·g`,
//! lumped mass `M` (each tet gives `ρV/4` to each vertex), Rayleigh damping `C = αM + βK`.
//! Fixed vertices are eliminated (they keep their rest position and zero velocity).
//!
//! A [`Simulation`] holds three kinds of data, kept apart: the body ([`Body`]: mesh, rest
//! elements, masses, numbering; it changes only when fracture splits a vertex), the state
//! ([`State`]: positions, velocities, rotations, plastic strains, time), and scratch space
//! (the stiffness values and the [`Workspace`], which hold no meaning between steps beyond
//! the solver's warm starts). [`Simulation::step`] runs the stages: contact → rotations
//! (corotated only) → element forces → stiffness refill → solve → update → fracture. The core
//! reads no clock: a caller that wants stage timings passes an observer in the [`StepInput`].

mod explicit;
mod fracture;
mod fused;
mod implicit;
mod objects;
mod queries;
mod stages;
mod statics;
pub(crate) mod step;
mod workspace;

pub use explicit::ENERGY_GROWTH_LIMIT;
pub use fracture::Split;
pub use implicit::{POSITION_ROUND_OFF, SINGLE_PRECISION_MIN_TOLERANCE, SINGLE_PRECISION_TOLERANCE_FACTOR};
pub use queries::Pieces;
pub use statics::{StaticReport, StaticSolver};

use crate::contact::{CarriedPoints, Collider, ColliderError, ColliderLoad, Contacts, Shape};
use crate::element::RestElement;
use crate::linalg::sparse::{BlockCsr, DofMap};
use crate::mesh::TetMesh;
use crate::params::{ObjectParams, SimError, SimParams};
use explicit::ExplicitMonitor;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
pub(crate) use objects::ByObject;
use stages::Incidence;
use step::VertexSpring;
use workspace::Workspace;

/// What the body is: fixed between fractures.
#[derive(Debug, Clone)]
struct Body {
    mesh: TetMesh,
    rest: Vec<RestElement>,
    /// The same, four tets at a time (the corotated element pass).
    lanes: fused::RestLanes,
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
    inc: Incidence,
    /// The single-precision refill's terms per row.
    upper: stages::UpperProgram,
    /// Boundary triangles (outward) and the free vertices on them (ascending).
    surface: Vec<[usize; 3]>,
    surface_vertices: Vec<usize>,
    /// Object of each vertex (see [`Simulation::set_objects`]).
    object: Vec<u32>,
}

impl Body {
    /// The body of `mesh` with the fixed-vertex mask and the rest data of every tet given,
    /// and the stiffness pattern it assembles into.
    fn new(
        mesh: TetMesh,
        fixed: Vec<bool>,
        rest: Vec<RestElement>,
        by_object: ByObject<'_>,
        tet_object: &[u32],
    ) -> (Self, BlockCsr) {
        let nv = mesh.num_vertices();
        let mut object = vec![0u32; nv];
        for (tet, &o) in mesh.tets().iter().zip(tet_object) {
            for &v in tet {
                object[v] = o;
            }
        }
        let dofs = DofMap::new(&fixed);
        let (k, slots) = BlockCsr::from_tets(mesh.tets(), &dofs);
        let inc = Incidence::new(mesh.tets(), nv, &slots);
        let upper = stages::UpperProgram::new(&inc, &dofs.vertex_of, &k);
        let (lo, hi) = mesh.vertices().iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let surface = mesh.boundary_faces();
        let surface_vertices = mesh.boundary_vertices().into_iter().filter(|&v| !fixed[v]).collect();
        let mut body = Body {
            size: (hi - lo).norm(),
            mesh,
            lanes: fused::RestLanes::new(&rest),
            rest,
            fixed,
            mass: Vec::new(),
            mass_free: Vec::new(),
            min_free_mass: 0.0,
            dofs,
            inc,
            upper,
            surface,
            surface_vertices,
            object,
        };
        body.update_mass(by_object);
        (body, k)
    }

    /// Lumped masses: a quarter of each tet's mass (its object's density) at each vertex.
    fn update_mass(&mut self, by_object: ByObject<'_>) {
        self.mass = vec![0.0; self.mesh.num_vertices()];
        for (t, (tet, r)) in self.mesh.tets().iter().zip(&self.rest).enumerate() {
            let rho = by_object.tet(t).material.density;
            for &i in tet {
                self.mass[i] += 0.25 * rho * r.volume;
            }
        }
        self.mass_free = self.dofs.vertex_of.iter().map(|&v| self.mass[v as usize]).collect();
        self.min_free_mass = self.mass_free.iter().copied().fold(f64::INFINITY, f64::min);
    }
}

/// What changes as the body moves.
#[derive(Debug, Clone)]
struct State {
    x: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    /// Per tet: the rotation of the polar decomposition (warm start of the next one), and
    /// whether it has been computed since the rest shape.
    rotations: Vec<UnitQuaternion<f64>>,
    rotations_valid: bool,
    /// Plastic strain per tet (Voigt, unrotated frame) and whether any may be nonzero.
    plastic: Vec<[f64; 6]>,
    plastic_nonzero: bool,
    /// Simulation time since the last reset and before it [s]; the time is their sum.
    time: f64,
    time_offset: f64,
    /// Steps since the last reset.
    steps: u64,
    monitor: ExplicitMonitor,
}

impl State {
    fn at_rest(mesh: &TetMesh) -> Self {
        State {
            x: mesh.vertices().to_vec(),
            v: vec![Vector3::zeros(); mesh.num_vertices()],
            rotations: vec![UnitQuaternion::identity(); mesh.num_tets()],
            rotations_valid: false,
            plastic: Vec::new(),
            plastic_nonzero: false,
            time: 0.0,
            time_offset: 0.0,
            steps: 0,
            monitor: ExplicitMonitor::default(),
        }
    }
}

/// Largest magnitude of a weight of a carried point. A point inside its tet has weights in
/// [0, 1]; one outside (a user's surface sticks out of the grid cells kept by their centres by
/// up to half a cell diagonal) has negative ones, about −d/H for a distance d outside a face of
/// a tet of height H: up to about −3 at d = 0.87 h for the slimmest of the 6 tets of a cell.
/// Beyond this bound the point would be a lever on its tet rather than carried by it.
pub const MAX_CARRIED_WEIGHT: f64 = 6.0;

/// Weights summing to 1 (within 1e-9), each finite and within ±[`MAX_CARRIED_WEIGHT`].
fn barycentric(w: &[f64; 4]) -> bool {
    w.iter().all(|x| x.is_finite() && x.abs() <= MAX_CARRIED_WEIGHT) && (w.iter().sum::<f64>() - 1.0).abs() <= 1e-9
}

/// A deformable tet-mesh body with its colliders and its simulation state.
#[derive(Debug, Clone)]
pub struct Simulation {
    params: SimParams,
    body: Body,
    state: State,
    contacts: Contacts,
    /// Points carried by the tets (a user's surface) on which contact acts instead of the
    /// boundary, if set (see [`Simulation::carry_points`]).
    carried: Option<CarriedPoints>,
    /// The unbroken rest mesh and fixed mask, kept from the first fracture on (for reset).
    unbroken: Option<(TetMesh, Vec<bool>)>,
    /// Object of each tet (empty: one object, 0); tets keep their indices through fracture.
    tet_object: Vec<u32>,
    /// Parameters of each object, by label (empty: the scene's, for every object).
    objects: Vec<ObjectParams>,
    k: BlockCsr,
    ws: Workspace,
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
        let state = State::at_rest(&mesh);
        let (body, k) = Body::new(mesh, fixed_mask, rest, ByObject::new(&params, &[], &[], &[]), &[]);
        Ok(Simulation {
            params,
            body,
            state,
            contacts: Contacts::default(),
            carried: None,
            unbroken: None,
            tet_object: Vec::new(),
            objects: Vec::new(),
            k,
            ws: Workspace::default(),
        })
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// Changes parameters between steps (material, damping, time step, solver, contact, …).
    /// Invalid parameters are refused and change nothing.
    pub fn set_params(&mut self, params: SimParams) -> Result<(), SimError> {
        params.validate()?;
        let density_changed = params.material.density != self.params.material.density;
        self.params = params;
        if density_changed && self.objects.is_empty() {
            self.refresh_mass();
        }
        self.state.monitor = ExplicitMonitor::default();
        self.ws.lin_step = None;
        Ok(())
    }

    pub fn mesh(&self) -> &TetMesh {
        &self.body.mesh
    }

    /// Makes contact act on `points` (each `Σ weights[a]·x[tet[a]]` of tet `points.tet[k]`:
    /// a user's surface embedded in the body) instead of on the body's boundary. Tets keep
    /// their indices through fracture, so the points stay carried. Refused, changing nothing,
    /// if a tet index is out of range, a weight is not finite, the weights of a point do not
    /// sum to 1 or exceed [`MAX_CARRIED_WEIGHT`], or a triangle names a point that does not
    /// exist.
    pub fn carry_points(&mut self, points: CarriedPoints) -> Result<(), SimError> {
        let n = self.body.mesh.num_tets();
        let bad = |reason: &'static str| Err(SimError::Carried { reason });
        if points.tet.len() != points.weights.len() {
            return bad("as many weights as points are needed");
        }
        if points.tet.iter().any(|&t| t as usize >= n) {
            return bad("a tet index is out of range");
        }
        if !points.weights.iter().all(barycentric) {
            return bad("weights must be finite, sum to 1 and lie within ±MAX_CARRIED_WEIGHT");
        }
        if points.triangles.iter().flatten().any(|&i| i >= points.tet.len()) {
            return bad("a triangle names a point that does not exist");
        }
        self.carried = Some(points);
        Ok(())
    }

    /// Labels the tets by object (`tet_object[t]`; all 0 by default): several objects are one
    /// mesh of disjoint parts, and contact between them (and of each with itself) is reported by
    /// pair of objects ([`Simulation::pair_loads`]). Refused, changing nothing, unless there is
    /// one label per tet and the tets around each vertex all have the same one.
    pub fn set_objects(&mut self, tet_object: &[u32]) -> Result<(), SimError> {
        let tets = self.body.mesh.tets();
        if tet_object.len() != tets.len() {
            return Err(SimError::Objects(format!(
                "{} labels for {} tets",
                tet_object.len(),
                tets.len()
            )));
        }
        let mut object = vec![u32::MAX; self.body.mesh.num_vertices()];
        for (tet, &o) in tets.iter().zip(tet_object) {
            for &v in tet {
                if object[v] != u32::MAX && object[v] != o {
                    return Err(SimError::Objects(format!(
                        "vertex {v} belongs to tets of objects {} and {o}",
                        object[v]
                    )));
                }
                object[v] = o;
            }
        }
        let labels = tet_object.iter().copied().max().map_or(0, |m| m as usize + 1);
        if !self.objects.is_empty() && self.objects.len() < labels {
            return Err(SimError::Objects(format!(
                "{labels} objects, but parameters for {} (see set_object_params)",
                self.objects.len()
            )));
        }
        object.iter_mut().filter(|o| **o == u32::MAX).for_each(|o| *o = 0);
        self.tet_object = tet_object.to_vec();
        self.body.object = object;
        if !self.objects.is_empty() {
            self.refresh_mass();
        }
        self.ws.lin_step = None;
        Ok(())
    }

    /// Gives each object its own material, damping, plasticity and fracture (`objects[label]`; see
    /// [`Simulation::set_objects`]); an empty list gives every object the scene's (from
    /// [`Simulation::set_params`]). Refused, changing nothing, if an object has no entry or an
    /// entry is invalid with the scene's other parameters. A later [`Simulation::set_params`]
    /// leaves these in place.
    pub fn set_object_params(&mut self, objects: &[ObjectParams]) -> Result<(), SimError> {
        let labels = self.tet_object.iter().copied().max().map_or(1, |m| m as usize + 1);
        if !objects.is_empty() && objects.len() < labels {
            return Err(SimError::Objects(format!(
                "parameters for {} objects, but the tets are labelled with {labels}",
                objects.len()
            )));
        }
        for o in objects {
            o.applied_to(&self.params).validate()?;
        }
        self.objects = objects.to_vec();
        self.ws.lin_step = None;
        self.refresh_mass();
        self.state.monitor = ExplicitMonitor::default();
        Ok(())
    }

    /// The parameters of each object, by label (empty: the scene's for every object).
    pub fn object_params(&self) -> &[ObjectParams] {
        &self.objects
    }

    /// When some object's damping differs from the scene's, puts each vertex's `α` [1/s] in
    /// `ws.damp_alpha` and each tet's `β` [s] in `ws.damp_beta` (buffers kept between steps) and
    /// returns true.
    pub(super) fn damping_by_object(&mut self) -> bool {
        let scene = self.params.damping;
        if self.objects.iter().all(|o| o.damping == scene) {
            return false;
        }
        let by = ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object);
        let (nv, nt) = (self.state.x.len(), self.body.mesh.num_tets());
        self.ws.damp_alpha.clear();
        self.ws.damp_alpha.extend((0..nv).map(|v| by.vertex(v).damping.mass));
        self.ws.damp_beta.clear();
        self.ws.damp_beta.extend((0..nt).map(|t| by.tet(t).damping.stiffness));
        true
    }

    pub(crate) fn by_object(&self) -> ByObject<'_> {
        ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object)
    }

    fn refresh_mass(&mut self) {
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &[]);
        self.body.update_mass(by_object);
    }

    /// Object of each vertex (see [`Simulation::set_objects`]).
    pub fn vertex_objects(&self) -> &[u32] {
        &self.body.object
    }

    /// What the objects pressed on each other with (and each on itself) over the last step, by
    /// pair of objects ascending.
    pub fn pair_loads(&self) -> &[crate::contact::PairLoad] {
        self.contacts.pair_loads()
    }

    /// The carried points, if any (see [`Simulation::carry_points`]).
    pub fn carried_points(&self) -> Option<&CarriedPoints> {
        self.carried.as_ref()
    }
    pub fn rest_elements(&self) -> &[RestElement] {
        &self.body.rest
    }
    /// Current positions [m].
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.state.x
    }
    /// Current velocities [m/s].
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.state.v
    }
    pub fn masses(&self) -> &[f64] {
        &self.body.mass
    }
    /// Lumped mass per free row of the reduced system [kg].
    pub fn free_masses(&self) -> &[f64] {
        &self.body.mass_free
    }
    pub fn fixed(&self) -> &[bool] {
        &self.body.fixed
    }
    /// Boundary triangles of the current mesh, outward.
    pub fn surface(&self) -> &[[usize; 3]] {
        &self.body.surface
    }
    /// Free vertices on the boundary (where forces and contact act), ascending.
    pub fn surface_vertices(&self) -> &[usize] {
        &self.body.surface_vertices
    }
    /// Simulation time [s]; it keeps running across resets.
    pub fn time(&self) -> f64 {
        self.state.time_offset + self.state.time
    }
    /// Steps since the last reset.
    pub fn step_count(&self) -> u64 {
        self.state.steps
    }
    /// The stiffness assembled by the last step or [`Simulation::assemble_stiffness`]. After a
    /// step of a scene whose objects have their own damping, each tet's part is scaled by its
    /// damping (see the implicit and explicit steps); [`Simulation::assemble_stiffness`] gives
    /// the plain one.
    pub fn stiffness(&self) -> &BlockCsr {
        &self.k
    }
    pub fn dof_map(&self) -> &DofMap {
        &self.body.dofs
    }
    /// Plastic strain of each tet, `[εx, εy, εz, γxy, γyz, γzx]` in its unrotated frame.
    pub fn plastic_strains(&self) -> &[[f64; 6]] {
        &self.state.plastic
    }

    /// Sets positions and velocities (an initial condition). Fixed vertices take the given
    /// position as their prescribed (Dirichlet) position and get zero velocity.
    pub fn set_state(&mut self, x: &[Vector3<f64>], v: &[Vector3<f64>]) -> Result<(), SimError> {
        let s = &mut self.state;
        if x.len() != s.x.len() || v.len() != s.v.len() {
            return Err(SimError::StateLength {
                expected: s.x.len(),
                positions: x.len(),
                velocities: v.len(),
            });
        }
        if x.iter().chain(v).any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SimError::NonFinite("set_state input"));
        }
        for i in 0..s.x.len() {
            s.x[i] = x[i];
            s.v[i] = if self.body.fixed[i] { Vector3::zeros() } else { v[i] };
        }
        s.monitor = ExplicitMonitor::default();
        self.ws.clear_increments();
        self.ws.q_prev_valid = false;
        Ok(())
    }

    /// Back to the rest shape, at rest, unbroken (the mesh from before any fracture), with no
    /// gripper collider (static colliders stay); the time keeps running. Returns whether the
    /// mesh changed (it had been broken).
    pub fn reset(&mut self) -> bool {
        let time_offset = self.time();
        let restored = match &self.unbroken {
            Some((mesh, fixed)) if mesh.num_vertices() != self.body.mesh.num_vertices() => {
                let fixed: Vec<usize> = (0..fixed.len()).filter(|&v| fixed[v]).collect();
                match Simulation::new(mesh.clone(), &fixed, self.params) {
                    Ok(mut fresh) => {
                        fresh.contacts = std::mem::take(&mut self.contacts);
                        fresh.contacts.retain_vertices(&fresh.body.surface_vertices);
                        fresh.carried = self.carried.take();
                        fresh.tet_object = std::mem::take(&mut self.tet_object);
                        fresh.body.object.clone_from(&self.body.object);
                        fresh.body.object.truncate(fresh.body.mesh.num_vertices());
                        fresh.objects = std::mem::take(&mut self.objects);
                        fresh.refresh_mass();
                        *self = fresh;
                        true
                    }
                    Err(_) => false,
                }
            }
            _ => false,
        };
        if !restored {
            self.reset_state();
        }
        self.state.time_offset = time_offset;
        self.contacts.reset();
        restored
    }

    /// The rest shape at rest, time 0, no plastic strain, on the current mesh.
    fn reset_state(&mut self) {
        let s = &mut self.state;
        s.x.copy_from_slice(self.body.mesh.vertices());
        s.v.fill(Vector3::zeros());
        s.rotations.fill(UnitQuaternion::identity());
        s.rotations_valid = false;
        s.time = 0.0;
        s.steps = 0;
        s.plastic.fill([0.0; 6]);
        s.plastic_nonzero = false;
        s.monitor = ExplicitMonitor::default();
        self.ws.q_prev_valid = false;
        self.ws.clear_increments();
    }

    /// Replaces the static colliders (poses fixed). Invalid colliders change nothing.
    pub fn set_static_colliders(&mut self, colliders: &[Collider]) -> Result<(), ColliderError> {
        Collider::validate(colliders)?;
        self.contacts.set_static(colliders);
        Ok(())
    }

    /// Sets the gripper's colliders, given now for the time `stamp` [s] (0 = now): the
    /// colliders listed (the others are removed), each reaching its pose at the stamp (see the
    /// contact model). Invalid colliders change nothing.
    pub fn set_gripper(&mut self, colliders: &[Collider], stamp: f64) -> Result<(), ColliderError> {
        Collider::validate(colliders)?;
        let now = self.time();
        self.contacts.apply(colliders, stamp, now)
    }

    /// Replaces the robot's colliders (a URDF's collision elements), placed now; see
    /// [`Simulation::move_robot`]. Invalid colliders, or a name of a gripper or static
    /// collider, change nothing.
    pub fn set_robot_colliders(&mut self, colliders: &[Collider]) -> Result<(), ColliderError> {
        Collider::validate(colliders)?;
        let now = self.time();
        self.contacts.set_robot(colliders, now)
    }

    /// Moves the robot's colliders (in [`Simulation::set_robot_colliders`] order) to `poses`,
    /// reached at time `at` [s] (no earlier than now): the poses its frames have then (`None`:
    /// the collider goes on as it moves). A pose that is not finite or is beyond
    /// [`crate::MAX_COLLIDER_DISTANCE`] leaves its collider where it is; returns how many did.
    pub fn move_robot(&mut self, poses: &[Option<Isometry3<f64>>], at: f64) -> usize {
        let now = self.time();
        self.contacts.move_robot(poses, at, now)
    }

    /// Names of the colliders: the gripper's in the order given, then the robot's, then the
    /// static ones.
    pub fn collider_names(&self) -> impl Iterator<Item = &str> {
        self.contacts.names()
    }

    /// What each collider felt over the last step, in [`Simulation::collider_names`] order.
    pub fn collider_loads(&self) -> &[ColliderLoad] {
        self.contacts.loads()
    }

    /// Each collider now: name, shape, pose and where it comes from, in
    /// [`Simulation::collider_names`] order.
    pub fn colliders_now(&self) -> impl Iterator<Item = (&str, &Shape, Isometry3<f64>, crate::ColliderGroup)> {
        self.contacts.placed_at(self.time())
    }

    /// The pose of collider `name` at time `t` [s].
    pub fn collider_pose(&self, name: &str, t: f64) -> Option<Isometry3<f64>> {
        self.contacts.pose_at(name, t)
    }

    /// Replaces the mesh after fracture: vertex `i ≥ old count` copies vertex `origin[i]`.
    /// Positions, velocities, rotations, plastic strains and time carry over; the
    /// solver's warm start follows each new row's original vertex.
    fn rebuild_topology(
        &mut self,
        rest_x: Vec<Vector3<f64>>,
        tets: Vec<[usize; 4]>,
        origin: &[usize],
    ) -> Result<(), SimError> {
        let old_n = self.state.x.len();
        let mesh = TetMesh::new(rest_x, tets).map_err(|e| SimError::Topology(e.to_string()))?;
        let fixed: Vec<bool> = origin.iter().map(|&o| self.body.fixed[o]).collect();
        // Every tet keeps its rest shape (new vertices sit where their originals are).
        let rest = std::mem::take(&mut self.body.rest);
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &[]);
        let (body, k) = Body::new(mesh, fixed, rest, by_object, &self.tet_object);
        let old = std::mem::replace(&mut self.body, body);
        self.k = k;
        if self.unbroken.is_none() {
            self.unbroken = Some((old.mesh, old.fixed));
        }
        let copy = |a: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
            (0..origin.len())
                .map(|i| if i < old_n { a[i] } else { a[origin[i]] })
                .collect()
        };
        self.state.x = copy(&self.state.x);
        self.state.v = copy(&self.state.v);
        // Warm start: each new row starts from its original vertex's increment.
        let ws = &mut self.ws;
        if ws.dv.len() == 3 * old.dofs.num_rows() {
            let new_rows = &self.body.dofs;
            let remap = |old_inc: &[f64]| -> Vec<f64> {
                let mut out = vec![0.0; 3 * new_rows.num_rows()];
                for (r, &vtx) in new_rows.vertex_of.iter().enumerate() {
                    let o = old.dofs.row_of[origin[vtx as usize]] as usize;
                    out[3 * r..3 * r + 3].copy_from_slice(&old_inc[3 * o..3 * o + 3]);
                }
                out
            };
            ws.dv = remap(&ws.dv);
            ws.dv_prev = remap(&ws.dv_prev);
            ws.dv_prev2 = remap(&ws.dv_prev2);
        } else {
            ws.dv.clear();
        }
        // Per-tet arrays keep their meaning (same tets, same order); the others are resized
        // where they are used; the coarse space and the coupled rows' factor belong to the old
        // pattern.
        ws.cg.coarse = None;
        ws.cg.factored = None;
        ws.two_level_auto = None;
        ws.cg.coupled = Default::default();
        ws.extra.clear();
        self.contacts.retain_vertices(&self.body.surface_vertices);
        Ok(())
    }

    fn check_forces(&self, ext: &[Vector3<f64>]) -> Result<(), SimError> {
        if !ext.is_empty() && ext.len() != self.state.x.len() {
            return Err(SimError::ForceCount {
                expected: self.state.x.len(),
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

    fn check_springs(&self, springs: &[VertexSpring]) -> Result<(), SimError> {
        for s in springs {
            let vertex = s.vertices[0];
            if let Some(&vertex) = s.vertices.iter().find(|&&v| v >= self.state.x.len()) {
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
            if !barycentric(&s.weights) && !relative(&s.weights) {
                return Err(SimError::Spring {
                    vertex,
                    reason: "weights neither barycentric (summing to 1, each within ±MAX_CARRIED_WEIGHT) \
                             nor relative (1 and a triangle's negated weights)",
                });
            }
        }
        Ok(())
    }
}

/// The weights of a point relative to a triangle point (self-contact): 1, then three in
/// [−1, 0] summing to −1 (within 1e-9).
fn relative(w: &[f64; 4]) -> bool {
    w[0] == 1.0 && w[1..].iter().all(|x| (-1.0..=0.0).contains(x)) && w.iter().sum::<f64>().abs() <= 1e-9
}

/// The external force on vertex `i`: `ext` is empty (no forces) or has one per vertex.
#[inline(always)]
fn external_force(ext: &[Vector3<f64>], i: usize) -> Vector3<f64> {
    ext.get(i).copied().unwrap_or_else(Vector3::zeros)
}
