//! A simulation session as the node runs it, without any middleware: input validation (forces
//! and gripper poses), force slots, the tick (inputs, step, fracture events, the outputs due),
//! and the output messages. The node, the headless replay and the tests all drive the same
//! [`Session`] through [`Session::tick`], so what a message does, and the sequence of one step,
//! are defined once.
//!
//! Inputs change state only between steps; a rejected input changes nothing and says which
//! field was wrong and why.

mod attach;
mod follow;
mod forces;
mod frames;
mod messages;

pub use attach::{Held, MAX_ATTACHMENTS, STIFF, attachments_from_params};
pub use frames::{CLOCK_JUMP, ClockMode, FrameStats, Frames, MAX_DELAY, MAX_HELD};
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
    /// A transform or robot description input was taken.
    Frames,
    /// A clock input; `anchored`: it set where simulation time is in ROS time (the first one,
    /// or after a jump), and a recording keeps it.
    Clock {
        anchored: bool,
    },
    /// An attachment holding this many vertices was made.
    Attached {
        vertices: usize,
    },
    /// This many attachments were freed.
    Detached {
        count: usize,
    },
    /// A force or gripper state in a frame whose transform is not there yet: held for up to
    /// `tf.wait`; its outcome comes in a later tick's [`Tick::held`].
    Held,
}

/// One tick: the inputs applied, then one step ([`Session::tick`]).
#[derive(Debug)]
pub struct Tick {
    /// The outcome of inputs held for their transforms that were applied or refused now
    /// (after this tick's inputs, which may have brought their transforms; the node applies
    /// inputs as they arrive, then ticks, in the same order).
    pub held: Vec<(Input, Result<Applied, InputError>)>,
    /// Attachments of the parameters made, and static colliders in frames placed, now
    /// that their frames have transforms (or refused then), by name.
    pub placed: Vec<(String, Result<usize, InputError>)>,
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
    pub fracture: Vec<Fractured>,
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
    /// Per object, in `objects` order: `~/mesh` and `~/surface` (`~/NAME/mesh`,
    /// `~/NAME/surface` in a scene of named objects).
    pub objects: Vec<ObjectOutputs>,
    pub markers: Option<MarkerArray>,
    pub contacts: Option<ContactState>,
}

/// The output messages of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectOutputs {
    pub mesh: DeformedMesh,
    /// The object's user's surface as carried, when it was meshed from one.
    pub surface: Option<DeformedMesh>,
}

impl Outputs {
    /// The first object's `~/mesh` (the one object's in a scene without `objects`).
    pub fn mesh(&self) -> &DeformedMesh {
        &self.objects[0].mesh
    }
    /// The first object's `~/surface`, if it has one.
    pub fn surface(&self) -> Option<&DeformedMesh> {
        self.objects[0].surface.as_ref()
    }
}

/// A fracture event and the object it split (its index in `objects`).
#[derive(Debug, Clone, PartialEq)]
pub struct Fractured {
    pub object: usize,
    /// Vertex and tet indices are the object's own (those of its `~/mesh`).
    pub event: FractureEvent,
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

/// One object of a session.
#[derive(Clone)]
struct Object {
    /// "" for the one object of a scene without `objects`.
    name: String,
    /// The user's surface, when the object was meshed from one.
    surface: Option<EmbeddedSurface>,
}

/// Which body vertices and tets are each object's, in ascending order (an object's own index
/// of a vertex or tet is its rank here).
pub struct ObjectIndex {
    pub vertices: Vec<Vec<usize>>,
    pub tets: Vec<Vec<usize>>,
    /// The object of each body vertex and its index within it.
    pub local: Vec<(u32, u32)>,
}

/// The objects being simulated, with their inputs.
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
    fracture_events: Vec<Fractured>,
    released: Vec<ReleasedForce>,
    /// The marker id of each collider shown in `~/stress_markers` (ids are never reused), and
    /// the last id given.
    collider_markers: BTreeMap<String, i32>,
    last_marker_id: i32,
    objects: Vec<Object>,
    /// The transform tree, the robot's colliders, the clock.
    frames: Frames,
    /// Vertices held by moving frames.
    attachments: Vec<attach::Held>,
    /// Attachments of the parameters, and static colliders given in frames, waiting for
    /// their frames' transforms; the static colliders placed.
    pending_attachments: Vec<crate::msgs::Attachment>,
    /// The attachments of the parameters, made again after a reset.
    param_attachments: Vec<crate::msgs::Attachment>,
    pending_statics: Vec<(String, ductile_core::Collider)>,
    placed_statics: Vec<ductile_core::Collider>,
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
        let (sim, surfaces) = scene.simulation(params_dir)?;
        let mut s = Self::with_simulation(sim, &scene.world_frame, max_force);
        s.objects = scene
            .objects
            .iter()
            .zip(surfaces)
            .map(|(o, surface)| Object {
                name: o.name.clone(),
                surface,
            })
            .collect();
        Ok(s)
    }

    /// The objects' names, in `objects` order (one "" in a scene without `objects`).
    pub fn object_names(&self) -> impl Iterator<Item = &str> {
        self.objects.iter().map(|o| o.name.as_str())
    }

    /// Whether the objects are named (a scene with `objects`): per-object topics.
    pub fn named(&self) -> bool {
        self.objects.iter().any(|o| !o.name.is_empty())
    }

    /// The vertices and tets of each object, and each vertex's object and index within it.
    pub fn object_index(&self) -> ObjectIndex {
        let n = self.objects.len().max(1);
        let of_vertex = self.sim.vertex_objects();
        let mut vertices = vec![Vec::new(); n];
        let mut local = Vec::with_capacity(of_vertex.len());
        for (v, &o) in of_vertex.iter().enumerate() {
            let o = (o as usize).min(n - 1);
            local.push((o as u32, vertices[o].len() as u32));
            vertices[o].push(v);
        }
        let mut tets = vec![Vec::new(); n];
        for (t, tet) in self.sim.mesh().tets().iter().enumerate() {
            tets[local[tet[0]].0 as usize].push(t);
        }
        ObjectIndex { vertices, tets, local }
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
        Ok(Self::with_simulation(
            Simulation::new(mesh, fixed, params)?,
            world_frame,
            max_force,
        ))
    }

    fn with_simulation(sim: Simulation, world_frame: &str, max_force: f64) -> Self {
        let n = sim.positions().len();
        Session {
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
            objects: vec![Object {
                name: String::new(),
                surface: None,
            }],
            frames: Frames::default(),
            attachments: Vec::new(),
            pending_attachments: Vec::new(),
            param_attachments: Vec::new(),
            pending_statics: Vec::new(),
            placed_statics: Vec::new(),
        }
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

    /// Validates and stores a `GripperState` (its contact physics is applied by the contact model).
    pub fn apply_gripper(&mut self, msg: &GripperState) -> Result<(), InputError> {
        let (colliders, stamp) = gripper_from_msg(msg, &self.world_frame)?;
        self.sim.set_gripper(&colliders, stamp)?;
        self.input_changed = true;
        Ok(())
    }

    /// Applies an input between steps: a transform, robot description or clock at once; a
    /// force or gripper state put into the world frame first (held while its frame's
    /// transform is not there, [`Applied::Held`]). A force that removes an empty slot is
    /// refused too.
    pub fn apply(&mut self, input: &Input) -> Result<Applied, InputError> {
        if let Input::Clock(c) = input {
            return self.apply_clock(c).map(|anchored| Applied::Clock { anchored });
        }
        match self.apply_framed(input)? {
            frames::Framed::Taken => Ok(Applied::Frames),
            frames::Framed::World(world) => self.apply_world(&world),
            frames::Framed::Held => Ok(Applied::Held),
        }
    }

    /// Applies a force or gripper input given in the world frame.
    fn apply_world(&mut self, input: &Input) -> Result<Applied, InputError> {
        match input {
            Input::Force(f) => match self.apply_force(f)? {
                ForceChange::Removed { id, existed: false } => {
                    reject("id", format!("slot {id} holds no force to remove"))
                }
                change => Ok(Applied::Force(change)),
            },
            Input::Gripper(g) => self.apply_gripper(g).map(|()| Applied::Gripper),
            Input::Attach(a) => self.attach(a).map(|vertices| Applied::Attached { vertices }),
            Input::Detach(d) => self.detach(&d.data).map(|count| Applied::Detached { count }),
            _ => unreachable!("frames inputs are applied by apply_framed"),
        }
    }

    /// One tick, as the node and replay run it: applies `inputs` in order, retries the inputs
    /// held for their transforms, takes one step, and
    /// makes the outputs that are due after it (`markers`: the colormap range of
    /// `~/stress_markers`, see [`Session::markers_message`]).
    pub fn tick<'a>(&mut self, inputs: impl IntoIterator<Item = &'a Input>, markers: (f64, f64)) -> Tick {
        let applied = inputs.into_iter().map(|i| self.apply(i)).collect();
        let held = self.retry_held();
        let placed = self.place_pending();
        let stepped = self.step_and_outputs(markers);
        Tick {
            held,
            placed,
            applied,
            stepped,
        }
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
        self.follow_frames();
        let held = self.attachment_springs();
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
        let report = self.sim.step(&StepInput::with_springs(ext, &held))?;
        if !held.is_empty() {
            self.attachment_loads(&held);
        }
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
            let (piece_of_tet, _) = pieces_by_faces(self.sim.mesh().tets());
            let index = self.object_index();
            let pieces: Vec<usize> = index
                .tets
                .iter()
                .map(|tets| {
                    tets.iter()
                        .map(|&t| piece_of_tet[t])
                        .collect::<std::collections::BTreeSet<_>>()
                        .len()
                })
                .collect();
            let p = |v: &nalgebra::Vector3<f64>| Point { x: v.x, y: v.y, z: v.z };
            for s in &report.splits {
                self.topology_version += 1;
                let (object, split_vertex) = index.local[s.vertex];
                let object = object as usize;
                let tet = index.tets[object].binary_search(&s.tet).unwrap_or(s.tet);
                let event = FractureEvent {
                    header: self.header(),
                    tet: tet as u32,
                    split_vertex,
                    new_vertex: index.local[s.new_vertex].1,
                    plane_point: p(&s.plane_point),
                    plane_normal: MsgVector3 {
                        x: s.normal.x,
                        y: s.normal.y,
                        z: s.normal.z,
                    },
                    principal_stress: s.principal_stress,
                    topology_version: self.topology_version,
                    pieces: pieces[object] as u32,
                };
                self.fracture_events.push(Fractured { object, event });
            }
            self.release_forces_on_small_pieces();
            self.topology_changed();
        }
        Ok((report, expired))
    }

    /// The fracture events since the last call, in order.
    pub fn take_fracture_events(&mut self) -> Vec<Fractured> {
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

    /// Back to the rest shape at rest, unbroken; forces, the gripper's colliders and the
    /// attachments are removed; time keeps running.
    pub fn reset(&mut self) {
        if self.sim.reset() {
            self.topology_version += 1;
            self.topology_changed();
        }
        self.slots.clear();
        self.attachments.clear();
        self.pending_attachments = self.param_attachments.clone();
    }
}
