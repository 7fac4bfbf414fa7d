//! A simulation session as the node runs it, without any middleware: input validation (forces
//! and gripper poses), force slots, the tick (inputs, step, fracture events, the outputs due),
//! and the output messages. The node, the headless replay and the tests all drive the same
//! [`Session`] through [`Session::tick`], so what a message does, and the sequence of one step,
//! are defined once.
//!
//! Inputs change state only between steps; a rejected input changes nothing and says which
//! field was wrong and why.

mod messages;

pub use messages::{colormap, stress_range};

use crate::colliders::gripper_from_msg;
use crate::config::{ConfigError, EmbeddedSurface, Scene};
use crate::input::reject;
use crate::input::{Input, InputError};
use crate::msgs::{
    AppliedForce, ContactState, DeformedMesh, FractureEvent, GripperState, MarkerArray, Point, Vector3 as MsgVector3,
};
use ductile_core::topology::pieces_by_faces;
use ductile_core::{SimError, SimParams, Simulation, StepInput, StepReport, TetMesh};
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Most force slots held at once.
pub const MAX_FORCE_SLOTS: usize = 1024;

/// What an accepted `AppliedForce` did.
#[derive(Debug, Clone, PartialEq)]
pub enum ForceChange {
    /// The slot now holds this force on these vertices (a new slot, or `replaced`).
    Set {
        id: u32,
        vertices: Vec<usize>,
        replaced: bool,
    },
    /// An all-zero force removed the slot (`existed` = false: there was nothing to remove).
    Removed { id: u32, existed: bool },
}

/// Which outputs are due after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Publish {
    Nothing,
    /// `~/mesh` alone: an input took effect in this step.
    Mesh,
    /// `~/mesh` and `~/stress_markers`: the publish period has come round.
    All,
}

/// What an accepted input did.
#[derive(Debug, Clone, PartialEq)]
pub enum Applied {
    Force(ForceChange),
    Gripper,
}

/// One tick: the inputs applied, then one step ([`Session::tick`]).
#[derive(Debug)]
pub struct Tick {
    /// Each input's outcome, in order.
    pub applied: Vec<Result<Applied, InputError>>,
    /// The step, or why it failed (see [`Simulation::step`]).
    pub stepped: Result<Stepped, SimError>,
}

/// What a successful step of a tick produced.
#[derive(Debug)]
pub struct Stepped {
    pub report: StepReport,
    /// Force slots whose duration ran out in the step.
    pub expired: Vec<u32>,
    /// One event per vertex split, in order.
    pub fracture: Vec<FractureEvent>,
    /// Forces released because fracture left all their vertices on small pieces.
    pub released: Vec<ReleasedForce>,
    /// The outputs due after the step ([`Session::publish_due`]), if any, or
    /// [`NonFiniteOutput`] (nothing can be published).
    pub outputs: Result<Option<Outputs>, NonFiniteOutput>,
    /// Wall-clock time of the step alone.
    pub step_time: Duration,
}

/// An output held a value that is not finite (the core never accepts a non-finite state:
/// this guards the conversions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("non-finite output")]
pub struct NonFiniteOutput;

/// The output messages of one publication ([`Session::outputs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    pub mesh: DeformedMesh,
    /// `~/surface`, when the body was meshed from a user's surface.
    pub surface: Option<DeformedMesh>,
    pub markers: Option<MarkerArray>,
    pub contacts: Option<ContactState>,
}

/// A force released after fracture: all its vertices were on pieces smaller than
/// `fracture.release_fraction` of their object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleasedForce {
    pub id: u32,
    /// The largest piece its vertices were on [m³], and that piece's share of its object.
    pub volume: f64,
    pub fraction: f64,
}

/// A force held in a slot.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceSlot {
    /// Vertices sharing the force equally (free vertices only).
    pub vertices: Vec<usize>,
    /// Force on each of them [N].
    pub per_vertex: Vector3<f64>,
    /// Steps still to act (`None` = until replaced or removed).
    pub steps_left: Option<u64>,
}

/// The object being simulated, with its inputs.
#[derive(Clone)]
pub struct Session {
    sim: Simulation,
    world_frame: String,
    slots: BTreeMap<u32, ForceSlot>,
    ext: Vec<Vector3<f64>>,
    topology_version: u32,
    /// Largest accepted force magnitude [N].
    pub max_force: f64,
    publish_period: f64,
    next_publish: f64,
    input_changed: bool,
    fracture_events: Vec<FractureEvent>,
    released: Vec<ReleasedForce>,
    /// The marker id of each collider shown in `~/stress_markers` (ids are never reused), and
    /// the last id given.
    collider_markers: BTreeMap<String, i32>,
    last_marker_id: i32,
    /// The user's surface, when the body was meshed from one.
    surface: Option<EmbeddedSurface>,
}

/// Whether `frame` is acceptable for an input in `world`.
fn frame_ok(frame: &str, world: &str) -> bool {
    frame.is_empty() || frame == world
}

fn finite3(v: &MsgVector3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

impl Session {
    /// Builds the scene's mesh and simulation (`params_dir`: where relative mesh paths are
    /// also looked up).
    pub fn from_scene(scene: &Scene, params_dir: Option<&Path>, max_force: f64) -> Result<Self, ConfigError> {
        let built = scene.build_mesh(params_dir)?;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.into(),
            message,
        };
        let mut s = Self::new(built.mesh, &built.fixed, scene.sim, &scene.world_frame, max_force)
            .map_err(|e| invalid("mesh", e.to_string()))?;
        if let Some(surface) = &built.surface {
            // Contact acts on the user's surface (sampled at the cell size), carried by the tets,
            // not on the grid's boundary.
            s.sim
                .carry_points(surface.carried_points())
                .map_err(|e| invalid("mesh.file", e.to_string()))?;
        }
        s.surface = built.surface;
        s.sim
            .set_static_colliders(&scene.static_colliders)
            .map_err(|e| invalid(&format!("static_colliders ({})", e.field), e.reason))?;
        Ok(s)
    }

    /// Replaces the static colliders (as given in messages: converted, then checked).
    pub fn set_static_colliders(&mut self, colliders: &[crate::msgs::Collider]) -> Result<(), InputError> {
        let colliders = crate::colliders::from_msgs(colliders)?;
        Ok(self.sim.set_static_colliders(&colliders)?)
    }

    pub fn new(
        mesh: TetMesh,
        fixed: &[usize],
        params: SimParams,
        world_frame: &str,
        max_force: f64,
    ) -> Result<Self, SimError> {
        let sim = Simulation::new(mesh, fixed, params)?;
        let n = sim.positions().len();
        Ok(Session {
            sim,
            world_frame: world_frame.to_string(),
            slots: BTreeMap::new(),
            ext: vec![Vector3::zeros(); n],
            topology_version: 0,
            max_force,
            publish_period: 1.0 / 30.0,
            next_publish: 0.0,
            input_changed: false,
            fracture_events: Vec::new(),
            released: Vec::new(),
            collider_markers: BTreeMap::new(),
            last_marker_id: 0,
            surface: None,
        })
    }

    pub fn sim(&self) -> &Simulation {
        &self.sim
    }
    pub fn sim_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }
    pub fn world_frame(&self) -> &str {
        &self.world_frame
    }
    /// Simulation time [s], monotonic across resets.
    pub fn time(&self) -> f64 {
        self.sim.time()
    }
    pub fn slots(&self) -> &BTreeMap<u32, ForceSlot> {
        &self.slots
    }

    /// Sets the rate [Hz of simulation time] of the periodic outputs; the next is due now.
    pub fn set_publish_rate(&mut self, hz: f64) {
        self.publish_period = 1.0 / hz;
        self.next_publish = self.time();
    }

    /// What to publish after a step: everything once per publish period (simulation time),
    /// and `~/mesh` alone after a step in which an input took effect (a force set, replaced,
    /// removed or expired, a gripper state), so a controller sees the reaction at once.
    pub fn publish_due(&mut self) -> Publish {
        let t = self.time();
        let half = 0.5 * self.sim.params().time_step;
        if t + half >= self.next_publish {
            self.next_publish = (self.next_publish + self.publish_period).max(t + half);
            self.input_changed = false;
            Publish::All
        } else if std::mem::take(&mut self.input_changed) {
            Publish::Mesh
        } else {
            Publish::Nothing
        }
    }

    /// Validates and applies an `AppliedForce` (between steps).
    pub fn apply_force(&mut self, msg: &AppliedForce) -> Result<ForceChange, InputError> {
        let r = self.apply_force_inner(msg);
        if matches!(
            r,
            Ok(ForceChange::Set { .. }) | Ok(ForceChange::Removed { existed: true, .. })
        ) {
            self.input_changed = true;
        }
        r
    }

    fn apply_force_inner(&mut self, msg: &AppliedForce) -> Result<ForceChange, InputError> {
        if !frame_ok(&msg.header.frame_id, &self.world_frame) {
            return reject(
                "header.frame_id",
                format!(
                    "'{}' is not the world frame '{}' (leave it empty or use the world frame)",
                    msg.header.frame_id, self.world_frame
                ),
            );
        }
        if !finite3(&msg.force) {
            return reject(
                "force",
                format!("not finite: {:?}", [msg.force.x, msg.force.y, msg.force.z]),
            );
        }
        let force = Vector3::new(msg.force.x, msg.force.y, msg.force.z);
        if force == Vector3::zeros() {
            let existed = self.slots.remove(&msg.id).is_some();
            return Ok(ForceChange::Removed { id: msg.id, existed });
        }
        if force.norm() > self.max_force {
            return reject(
                "force",
                format!(
                    "magnitude {:.6e} N exceeds input.max_force = {} N",
                    force.norm(),
                    self.max_force
                ),
            );
        }
        let Some(duration) = msg.duration.seconds() else {
            return reject("duration.nanosec", format!("{} is not below 1e9", msg.duration.nanosec));
        };
        if duration < 0.0 {
            return reject("duration", format!("{duration} s is negative (0 = until replaced)"));
        }
        let n = self.sim.positions().len();
        let vertices = match msg.vertex {
            v if v < -1 => return reject("vertex", format!("{v} is not a vertex id (use -1 to choose by point)")),
            v if v >= 0 => {
                let v = v as usize;
                if v >= n {
                    return reject("vertex", format!("{v} is out of range (the mesh has {n} vertices)"));
                }
                if self.sim.fixed()[v] {
                    return reject("vertex", format!("{v} is fixed; a force on it would have no effect"));
                }
                vec![v]
            }
            _ => self.vertices_near(&msg.point, msg.radius)?,
        };
        if !self.slots.contains_key(&msg.id) && self.slots.len() >= MAX_FORCE_SLOTS {
            return reject(
                "id",
                format!("{MAX_FORCE_SLOTS} force slots are in use; remove one first"),
            );
        }
        let h = self.sim.params().time_step;
        let steps_left = (duration > 0.0).then(|| ((duration / h) * (1.0 - 1e-12)).ceil().max(1.0) as u64);
        let per_vertex = force / vertices.len() as f64;
        let replaced = self
            .slots
            .insert(
                msg.id,
                ForceSlot {
                    vertices: vertices.clone(),
                    per_vertex,
                    steps_left,
                },
            )
            .is_some();
        Ok(ForceChange::Set {
            id: msg.id,
            vertices,
            replaced,
        })
    }

    /// Free surface vertices within `radius` of `point` (the nearest one for radius 0).
    fn vertices_near(&self, point: &Point, radius: f64) -> Result<Vec<usize>, InputError> {
        if !(point.x.is_finite() && point.y.is_finite() && point.z.is_finite()) {
            return reject("point", format!("not finite: {:?}", [point.x, point.y, point.z]));
        }
        if !radius.is_finite() || radius < 0.0 {
            return reject("radius", format!("{radius} m must be finite and >= 0"));
        }
        let p = Vector3::new(point.x, point.y, point.z);
        let x = self.sim.positions();
        let dist = |v: usize| (x[v] - p).norm();
        let surface_vertices = self.sim.surface_vertices();
        let Some(nearest) = surface_vertices
            .iter()
            .copied()
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(a.cmp(&b)))
        else {
            return reject("point", "the mesh has no free surface vertex");
        };
        if radius == 0.0 {
            return Ok(vec![nearest]);
        }
        let within: Vec<usize> = surface_vertices
            .iter()
            .copied()
            .filter(|&v| dist(v) <= radius)
            .collect();
        if within.is_empty() {
            return reject(
                "radius",
                format!(
                    "no free surface vertex within {radius} m of the point (nearest: vertex {nearest} at {:.6} m)",
                    dist(nearest)
                ),
            );
        }
        Ok(within)
    }

    /// Validates and stores a `GripperState` (its contact physics is applied by the contact model).
    pub fn apply_gripper(&mut self, msg: &GripperState) -> Result<(), InputError> {
        let (colliders, stamp) = gripper_from_msg(msg, &self.world_frame)?;
        self.sim.set_gripper(&colliders, stamp)?;
        self.input_changed = true;
        Ok(())
    }

    /// Applies an input between steps. A force that removes an empty slot is refused too.
    pub fn apply(&mut self, input: &Input) -> Result<Applied, InputError> {
        match input {
            Input::Force(f) => match self.apply_force(f)? {
                ForceChange::Removed { id, existed: false } => {
                    reject("id", format!("slot {id} holds no force to remove"))
                }
                change => Ok(Applied::Force(change)),
            },
            Input::Gripper(g) => self.apply_gripper(g).map(|()| Applied::Gripper),
        }
    }

    /// One tick, as the node and replay run it: applies `inputs` in order, takes one step, and
    /// makes the outputs that are due after it (`markers`: the colormap range of
    /// `~/stress_markers`, see [`Session::markers_message`]).
    pub fn tick<'a>(&mut self, inputs: impl IntoIterator<Item = &'a Input>, markers: (f64, f64)) -> Tick {
        let applied = inputs.into_iter().map(|i| self.apply(i)).collect();
        let stepped = self.step_and_outputs(markers);
        Tick { applied, stepped }
    }

    fn step_and_outputs(&mut self, markers: (f64, f64)) -> Result<Stepped, SimError> {
        let start = Instant::now();
        let (report, expired) = self.step()?;
        let step_time = start.elapsed();
        let fracture = self.take_fracture_events();
        let released = std::mem::take(&mut self.released);
        let outputs = match self.publish_due() {
            Publish::Nothing => Ok(None),
            due => self
                .outputs((due == Publish::All).then_some(markers))
                .map(Some)
                .ok_or(NonFiniteOutput),
        };
        Ok(Stepped {
            report,
            expired,
            fracture,
            released,
            outputs,
            step_time,
        })
    }

    /// One time step with the held forces. On success, timed forces count down and expire;
    /// returns the step report and the ids of the slots that expired.
    pub fn step(&mut self) -> Result<(StepReport, Vec<u32>), SimError> {
        let ext: &[Vector3<f64>] = if self.slots.is_empty() {
            &[]
        } else {
            self.ext.fill(Vector3::zeros());
            for s in self.slots.values() {
                for &v in &s.vertices {
                    self.ext[v] += s.per_vertex;
                }
            }
            &self.ext
        };
        let report = self.sim.step(&StepInput::forces(ext))?;
        let mut expired = Vec::new();
        for (id, s) in self.slots.iter_mut() {
            if let Some(left) = s.steps_left.as_mut() {
                *left -= 1;
                if *left == 0 {
                    expired.push(*id);
                }
            }
        }
        for id in &expired {
            self.slots.remove(id);
        }
        if !expired.is_empty() {
            self.input_changed = true;
        }
        if !report.splits.is_empty() {
            let (_, pieces) = pieces_by_faces(self.sim.mesh().tets());
            let p = |v: &nalgebra::Vector3<f64>| Point { x: v.x, y: v.y, z: v.z };
            for s in &report.splits {
                self.topology_version += 1;
                self.fracture_events.push(FractureEvent {
                    header: self.header(),
                    tet: s.tet as u32,
                    split_vertex: s.vertex as u32,
                    new_vertex: s.new_vertex as u32,
                    plane_point: p(&s.plane_point),
                    plane_normal: MsgVector3 {
                        x: s.normal.x,
                        y: s.normal.y,
                        z: s.normal.z,
                    },
                    principal_stress: s.principal_stress,
                    topology_version: self.topology_version,
                    pieces: pieces as u32,
                });
            }
            self.release_forces_on_small_pieces();
            self.topology_changed();
        }
        Ok((report, expired))
    }

    /// Removes the forces all of whose vertices are now on pieces smaller than
    /// `fracture.release_fraction` of their object (noted for [`Stepped::released`]).
    fn release_forces_on_small_pieces(&mut self) {
        let fraction = self.sim.params().fracture.release_fraction;
        if self.slots.is_empty() || fraction <= 0.0 {
            return;
        }
        let pieces = self.sim.pieces();
        let released: Vec<ReleasedForce> = self
            .slots
            .iter()
            .filter(|(_, s)| pieces.all_on_small_pieces(&s.vertices, fraction))
            .map(|(&id, s)| {
                let p = s
                    .vertices
                    .iter()
                    .map(|&v| pieces.of_vertex[v] as usize)
                    .max_by(|&a, &b| pieces.volume[a].total_cmp(&pieces.volume[b]))
                    .unwrap_or(0);
                let whole = pieces.object_volume[pieces.object[p] as usize];
                ReleasedForce {
                    id,
                    volume: pieces.volume[p],
                    fraction: pieces.volume[p] / whole,
                }
            })
            .collect();
        for r in &released {
            self.slots.remove(&r.id);
        }
        self.released.extend(released);
    }

    /// The fracture events since the last call, in order.
    pub fn take_fracture_events(&mut self) -> Vec<FractureEvent> {
        std::mem::take(&mut self.fracture_events)
    }

    pub fn topology_version(&self) -> u32 {
        self.topology_version
    }

    /// The mesh changed (fracture, or a reset that restored the unbroken body).
    fn topology_changed(&mut self) {
        self.ext = vec![Vector3::zeros(); self.sim.positions().len()];
        self.input_changed = true;
    }

    /// Back to the rest shape at rest, unbroken; forces and the gripper's colliders are
    /// removed; time keeps running.
    pub fn reset(&mut self) {
        if self.sim.reset() {
            self.topology_version += 1;
            self.topology_changed();
        }
        self.slots.clear();
    }
}
