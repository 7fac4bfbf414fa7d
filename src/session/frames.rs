//! The robot around the objects: the transform tree (`/tf`, `/tf_static`), the robot's
//! colliders from its URDF following their links' frames, the clock that relates simulation
//! time to the stack's ROS time, and inputs given in any frame of the tree (held until their
//! transform is there, for at most `tf.wait`, as tf2's message filter holds them).
//!
//! Everything here is driven by inputs and simulation time only, so a replay of the same
//! inputs does the same.

use super::{Applied, Session};
use crate::config::{ConfigError, Params};
use crate::input::{Input, InputError, reject};
use crate::msgs::{AppliedForce, Clock, GripperState, Pose, StringMsg, TFMessage};
use crate::robot::{self, MeshPaths, RobotModel};
use crate::tf::{Stamp, TfBuffer, TfError, frame_name};
use ductile_core::Collider;
use nalgebra::{Isometry3, Point3, Vector3};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Most inputs held at once waiting for their transform.
pub const MAX_HELD: usize = 1000;
/// Longest the robot's frames may be looked up behind the step [ns]: after the clock jumped
/// forward the delay takes the jump, up to this.
pub const MAX_DELAY: Stamp = 10_000_000_000;
/// A clock message further than this from the simulation's ROS time re-anchors the clock [s]
/// (beyond the one step simulation time may lead or trail it by).
pub const CLOCK_JUMP: f64 = 0.25;

/// What simulation time is, in the stack's ROS time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The node's own clock, from 0 (stamps are simulation time).
    Sim,
    /// Wall-clock ROS time: stamps line up with a real robot's.
    Wall,
    /// An external `/clock` (`use_sim_time`): Gazebo, Isaac Sim.
    External,
}

/// How the robot's colliders followed their frames in the last steps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameStats {
    /// Steps in which the robot's transforms lagged the step by more than `tf.max_lag`.
    pub lagging_steps: u64,
    /// The largest lag seen [s].
    pub worst_lag: f64,
    /// Colliders whose link has no transform in `world_frame` yet (not in the scene).
    pub missing: usize,
    /// Why the last one was missing or lagging.
    pub last_problem: String,
}

/// The frames part of a session.
#[derive(Debug, Clone)]
pub struct Frames {
    pub tf: TfBuffer,
    pub mode: ClockMode,
    /// ROS time of simulation time 0 [ns] (`Some(0)` for [`ClockMode::Sim`]; `None` until the
    /// first clock message otherwise).
    pub origin: Option<Stamp>,
    pub robot: RobotModel,
    /// Per robot collider: whether it is in the scene (its link has a transform).
    pub(super) in_scene: Vec<bool>,
    /// How far the colliders' lookup time trails the step [ns] (see `follow_frames`).
    pub(super) delay: Stamp,
    /// Under the node's own clock: the robot's stamps minus ROS time [ns], once known.
    pub(super) tf_offset: Option<Stamp>,
    /// The robot colliders' poses of a step (kept: no allocation per step).
    pub(super) poses: Vec<Option<Isometry3<f64>>>,
    held: VecDeque<(Input, f64)>,
    pub wait: f64,
    pub max_lag: f64,
    pub links: Vec<String>,
    pub mesh_paths: MeshPaths,
    pub friction: f64,
    pub stats: FrameStats,
}

impl Frames {
    /// The time the robot's frames are looked up for a step ending at ROS time `end` [ns]:
    /// on the robot's timeline, trailing by the adaptive delay (see `follow_frames`).
    pub fn lookup_time(&self, end: Stamp) -> Stamp {
        end + self.tf_offset.unwrap_or(0) - self.delay
    }

    /// How far the robot's frames are looked up behind the step now [s].
    pub fn delay(&self) -> f64 {
        self.delay as f64 * 1e-9
    }
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            tf: TfBuffer::new(10.0),
            mode: ClockMode::Sim,
            origin: Some(0),
            robot: RobotModel::default(),
            in_scene: Vec::new(),
            delay: 0,
            tf_offset: None,
            poses: Vec::new(),
            held: VecDeque::new(),
            wait: 0.1,
            max_lag: 0.1,
            links: vec!["*".into()],
            mesh_paths: MeshPaths::default(),
            friction: -1.0,
            stats: FrameStats::default(),
        }
    }
}

/// Whether a lookup may succeed later (the transform has not arrived yet).
fn may_come(e: &TfError) -> bool {
    matches!(
        e,
        TfError::UnknownFrame(_) | TfError::NotConnected { .. } | TfError::Future { .. }
    )
}

pub(super) fn ns(t: f64) -> Stamp {
    (t * 1e9).round() as Stamp
}

impl Session {
    /// Takes the clock, `tf.*` and `robot.*` parameters, and the URDF of `robot.urdf_file`
    /// (a relative path is looked up in the working directory, then in `params_dir`).
    pub fn configure_frames(&mut self, p: &Params, params_dir: Option<&Path>) -> Result<(), ConfigError> {
        let sim_time = p.bool("use_sim_time")?;
        let mode = match (sim_time, p.string("clock")?) {
            (true, "wall") => {
                return Err(ConfigError::Invalid {
                    key: "use_sim_time".into(),
                    message: "true follows /clock, and clock: wall follows the wall clock: choose one".into(),
                });
            }
            (true, _) => ClockMode::External,
            (false, "wall") => ClockMode::Wall,
            _ => ClockMode::Sim,
        };
        if mode != ClockMode::Sim && p.bool("publish_clock")? {
            return Err(ConfigError::Invalid {
                key: "publish_clock".into(),
                message: "the node publishes its own clock only with clock: sim and use_sim_time false (the stack's clock is the time otherwise)".into(),
            });
        }
        self.set_clock_mode(mode);
        let f = &mut self.frames;
        f.tf.set_duration(p.f64("tf.buffer_duration")?);
        f.wait = p.f64("tf.wait")?;
        f.max_lag = p.f64("tf.max_lag")?;
        f.links = p.string_array("robot.links")?.to_vec();
        f.friction = p.f64("robot.friction")?;
        let file = p.string("robot.urdf_file")?;
        let found = (!file.is_empty()).then(|| {
            let given = PathBuf::from(file);
            match params_dir {
                Some(d) if given.is_relative() && !given.exists() => d.join(given),
                _ => given,
            }
        });
        f.mesh_paths = MeshPaths::from_env(
            p.string_array("robot.package_paths")?,
            found
                .as_ref()
                .and_then(|u| u.parent().map(Path::to_path_buf))
                .or_else(|| params_dir.map(Path::to_path_buf)),
        );
        self.param_attachments = super::attachments_from_params(p)?;
        self.pending_attachments = self.param_attachments.clone();
        let frames = p.string_array("static_colliders.frames")?;
        if !frames.is_empty() {
            let colliders = crate::config::static_colliders(p)?;
            if frames.len() != colliders.len() {
                return Err(ConfigError::Invalid {
                    key: "static_colliders.frames".into(),
                    message: format!(
                        "{} frames for {} colliders; one each, or none",
                        frames.len(),
                        colliders.len()
                    ),
                });
            }
            let world = frame_name(&self.world_frame).to_string();
            let (here, later): (Vec<_>, Vec<_>) = frames
                .iter()
                .zip(colliders)
                .partition(|(f, _)| f.is_empty() || frame_name(f) == world);
            self.placed_statics = here.into_iter().map(|(_, c)| c).collect();
            self.pending_statics = later.into_iter().map(|(f, c)| (frame_name(f).to_string(), c)).collect();
            let placed = self.placed_statics.clone();
            self.sim
                .set_static_colliders(&placed)
                .map_err(|e| ConfigError::Invalid {
                    key: "static_colliders".into(),
                    message: e.to_string(),
                })?;
        }
        if let Some(path) = found {
            let invalid = |message: String| ConfigError::Invalid {
                key: "robot.urdf_file".into(),
                message,
            };
            let meta = std::fs::metadata(&path).map_err(|e| invalid(format!("{}: {e}", path.display())))?;
            if meta.len() > robot::MAX_URDF_BYTES as u64 {
                return Err(invalid(format!(
                    "{}: {} bytes; at most {}",
                    path.display(),
                    meta.len(),
                    robot::MAX_URDF_BYTES
                )));
            }
            let data = std::fs::read_to_string(&path).map_err(|e| invalid(format!("{}: {e}", path.display())))?;
            self.apply_robot_description(&StringMsg { data })
                .map_err(|e| invalid(format!("{}: {}", path.display(), e.reason)))?;
        }
        Ok(())
    }

    /// Changes `tf.wait` or `tf.max_lag` between steps.
    pub fn set_tf_timing(&mut self, wait: f64, max_lag: f64) {
        self.frames.wait = wait;
        self.frames.max_lag = max_lag;
    }

    pub fn frames(&self) -> &Frames {
        &self.frames
    }
    pub fn frames_mut(&mut self) -> &mut Frames {
        &mut self.frames
    }

    /// Sets the clock mode ([`ClockMode::Sim`]: stamps are simulation time; else the origin
    /// waits for the first clock input).
    pub fn set_clock_mode(&mut self, mode: ClockMode) {
        self.frames.mode = mode;
        self.frames.origin = (mode == ClockMode::Sim).then_some(0);
    }

    /// ROS time of simulation time `t` [ns] (`t` itself until the clock is anchored).
    pub fn ros_time_ns(&self, t: f64) -> Stamp {
        self.frames.origin.unwrap_or(0).saturating_add(ns(t))
    }

    /// Simulation time of a message stamp [s] (0 stays 0: "now").
    fn sim_time_of(&self, stamp: Stamp) -> f64 {
        if stamp == 0 {
            return 0.0;
        }
        (stamp.saturating_sub(self.frames.origin.unwrap_or(0))) as f64 * 1e-9
    }

    /// The stamp a lookup for a message stamped `stamp` uses: the latest transform under the
    /// node's own clock (its stamps and the robot's are not on one timeline) or for stamp 0.
    fn lookup_stamp(&self, stamp: Stamp) -> Option<Stamp> {
        (self.frames.mode != ClockMode::Sim && stamp != 0).then_some(stamp)
    }

    /// The pose of `frame` in the world frame for a message stamped `stamp` (`None` for the
    /// world frame itself).
    fn frame_pose(&self, frame: &str, stamp: Stamp) -> Result<Option<Isometry3<f64>>, TfError> {
        let f = frame_name(frame);
        if f.is_empty() || f == frame_name(&self.world_frame) {
            return Ok(None);
        }
        let (pose, _) = self.frames.tf.lookup(&self.world_frame, f, self.lookup_stamp(stamp))?;
        Ok(Some(pose))
    }

    /// A clock input: anchors simulation time to ROS time when there is no anchor yet or the
    /// clock jumped by more than [`CLOCK_JUMP`] from where simulation time puts it (a paused
    /// node, a restarted simulator); after a jump back the transforms are forgotten, as tf2
    /// does. Returns whether it re-anchored.
    pub(super) fn apply_clock(&mut self, c: &Clock) -> Result<bool, InputError> {
        if self.frames.mode == ClockMode::Sim {
            return reject("clock", "clock is 'sim': the node keeps its own time");
        }
        if c.clock.nanosec >= 1_000_000_000 {
            return reject("clock.nanosec", format!("{} is not below 1e9", c.clock.nanosec));
        }
        let now = c.clock.sec as Stamp * 1_000_000_000 + c.clock.nanosec as Stamp;
        let expected = self.frames.origin.map(|_| self.ros_time_ns(self.time()));
        match expected {
            // One step is no jump: the clock is up to a step ahead of simulation time while it
            // waits to step (use_sim_time), and behind it just after (clock: wall); a time step
            // over 0.25 s once re-anchored at every clock message and never stepped.
            Some(e) if (now - e).abs() as f64 * 1e-9 <= CLOCK_JUMP + self.sim.params().time_step => Ok(false),
            _ => {
                match expected {
                    Some(e) if now < e => self.frames.tf.clear(),
                    // Forward (the node fell behind, or was paused): the robot's frames are
                    // looked up as before, the delay taking the jump, and catch up smoothly.
                    Some(e) => self.frames.delay = (self.frames.delay + (now - e)).min(MAX_DELAY),
                    None => {}
                }
                self.frames.origin = Some(now - ns(self.time()));
                Ok(true)
            }
        }
    }

    fn apply_tf(&mut self, msg: &TFMessage, is_static: bool) -> Result<(), InputError> {
        let mut refused = Vec::new();
        for (i, t) in msg.transforms.iter().enumerate() {
            if let Err(e) = self.frames.tf.insert(t, is_static) {
                refused.push((i, e));
            }
        }
        match refused.first() {
            None => Ok(()),
            Some((i, e)) => reject(
                format!("transforms[{i}]"),
                format!(
                    "{e}{}",
                    if refused.len() > 1 {
                        format!(
                            " ({} of {} transforms refused; the others were taken)",
                            refused.len(),
                            msg.transforms.len()
                        )
                    } else {
                        String::new()
                    }
                ),
            ),
        }
    }

    /// A robot description: replaces the robot's colliders, or is refused whole (the old ones
    /// stay).
    pub fn apply_robot_description(&mut self, msg: &StringMsg) -> Result<(), InputError> {
        let f = &self.frames;
        let model = robot::parse(&msg.data, &f.links, &f.mesh_paths).map_err(|e| InputError {
            field: "data".into(),
            reason: e.to_string(),
        })?;
        // Names must not clash with the gripper's or the static colliders: checked by the core
        // on an empty robot set first, so that a refusal leaves the old set.
        let probe: Vec<Collider> = model
            .colliders
            .iter()
            .map(|c| self.robot_collider(c, Isometry3::identity()))
            .collect();
        let taken: Vec<String> = self
            .sim
            .colliders_now()
            .filter(|(_, _, _, g)| *g != ductile_core::ColliderGroup::Robot)
            .map(|(n, ..)| n.to_string())
            .collect();
        if let Some(c) = probe.iter().find(|c| taken.contains(&c.name)) {
            return reject(
                "data",
                format!("URDF collider '{}' has the name of another collider", c.name),
            );
        }
        Collider::validate(&probe)?;
        self.sim.set_robot_colliders(&[])?;
        self.frames.in_scene = vec![false; model.colliders.len()];
        self.frames.robot = model;
        self.input_changed = true;
        Ok(())
    }

    pub(super) fn robot_collider(&self, c: &robot::LinkCollider, link: Isometry3<f64>) -> Collider {
        Collider {
            name: c.name.clone(),
            shape: c.shape.clone(),
            pose: link * c.origin,
            friction: self.frames.friction,
        }
    }

    /// An input named in another frame, put into the world frame; `Ok(None)` when its
    /// transform is not there yet (hold it).
    fn in_world(&self, input: &Input) -> Result<Option<Input>, InputError> {
        let (frame, stamp) = match input {
            Input::Force(f) => (&f.header.frame_id, &f.header.stamp),
            Input::Gripper(g) => (&g.header.frame_id, &g.header.stamp),
            other => return Ok(Some(other.clone())),
        };
        if stamp.nanosec >= 1_000_000_000 {
            return reject("header.stamp.nanosec", format!("{} is not below 1e9", stamp.nanosec));
        }
        let stamp_ns = stamp.sec as Stamp * 1_000_000_000 + stamp.nanosec as Stamp;
        let pose = match self.frame_pose(frame, stamp_ns) {
            Ok(None) => return Ok(Some(self.stamped_in_sim_time(input.clone(), stamp_ns))),
            Ok(Some(p)) => p,
            Err(e) if may_come(&e) => return Ok(None),
            Err(e) => return reject("header.frame_id", e.to_string()),
        };
        let world = self.world_frame.clone();
        Ok(Some(self.stamped_in_sim_time(
            match input {
                Input::Force(f) => Input::Force(force_in(f, &pose, world)),
                Input::Gripper(g) => Input::Gripper(gripper_in(g, &pose, world)),
                other => other.clone(),
            },
            stamp_ns,
        )))
    }

    /// The input with its stamp in simulation time (the core's timeline).
    fn stamped_in_sim_time(&self, mut input: Input, stamp: Stamp) -> Input {
        if self.frames.mode == ClockMode::Sim {
            return input;
        }
        if let Input::Gripper(g) = &mut input {
            g.header.stamp = crate::msgs::Time::from_seconds(self.sim_time_of(stamp).max(0.0));
        }
        input
    }

    /// Applies a TF or robot-description input, or puts a force or gripper input into the
    /// world frame (held while its transform is not there).
    pub(super) fn apply_framed(&mut self, input: &Input) -> Result<Framed, InputError> {
        match input {
            Input::Tf(m) => self.apply_tf(m, false).map(|()| Framed::Taken),
            Input::TfStatic(m) => self.apply_tf(m, true).map(|()| Framed::Taken),
            Input::RobotDescription(m) => self.apply_robot_description(m).map(|()| Framed::Taken),
            _ => match self.in_world(input)? {
                Some(i) => Ok(Framed::World(i)),
                None if self.frames.wait <= 0.0 => Err(self.why_not_yet(input)),
                None if self.frames.held.len() >= MAX_HELD => reject(
                    "header.frame_id",
                    format!("{MAX_HELD} inputs are waiting for their transforms already"),
                ),
                None => {
                    let deadline = self.time() + self.frames.wait;
                    self.frames.held.push_back((input.clone(), deadline));
                    Ok(Framed::Held)
                }
            },
        }
    }

    fn why_not_yet(&self, input: &Input) -> InputError {
        let (frame, stamp) = match input {
            Input::Force(f) => (&f.header.frame_id, &f.header.stamp),
            Input::Gripper(g) => (&g.header.frame_id, &g.header.stamp),
            _ => unreachable!("only forces and gripper states are held"),
        };
        let stamp = stamp.sec as Stamp * 1_000_000_000 + stamp.nanosec as Stamp;
        let reason = match self.frame_pose(frame, stamp) {
            Err(e) => e.to_string(),
            Ok(_) => "the transform came too late".into(),
        };
        InputError {
            field: "header.frame_id".into(),
            reason: format!(
                "no transform from '{frame}' to '{}' within tf.wait = {} s: {reason}",
                self.world_frame, self.frames.wait
            ),
        }
    }

    /// Retries the held inputs, in order: those whose transform has come are applied; those
    /// past `tf.wait` are refused. Each outcome with its input.
    pub(super) fn retry_held(&mut self) -> Vec<(Input, Result<Applied, InputError>)> {
        let mut out = Vec::new();
        let now = self.time();
        let held = std::mem::take(&mut self.frames.held);
        for (input, deadline) in held {
            match self.in_world(&input) {
                Ok(Some(world)) => {
                    let r = self.apply_world(&world);
                    out.push((input, r));
                }
                Ok(None) if now < deadline - 1e-12 => self.frames.held.push_back((input, deadline)),
                Ok(None) => {
                    let e = self.why_not_yet(&input);
                    out.push((input, Err(e)));
                }
                Err(e) => out.push((input, Err(e))),
            }
        }
        out
    }

    /// Inputs waiting for their transforms.
    pub fn held(&self) -> usize {
        self.frames.held.len()
    }
}

/// What [`Session::apply_framed`] did with an input.
pub(super) enum Framed {
    /// A transform or robot description, taken.
    Taken,
    /// A force or gripper input, now in the world frame, to apply.
    World(Input),
    /// Held until its transform comes (or `tf.wait` passes).
    Held,
}

fn force_in(f: &AppliedForce, pose: &Isometry3<f64>, world: String) -> AppliedForce {
    let v = pose.rotation * Vector3::new(f.force.x, f.force.y, f.force.z);
    let p = pose * Point3::new(f.point.x, f.point.y, f.point.z);
    let mut out = f.clone();
    out.header.frame_id = world;
    out.force = crate::msgs::Vector3 { x: v.x, y: v.y, z: v.z };
    out.point = crate::msgs::Point { x: p.x, y: p.y, z: p.z };
    out
}

fn gripper_in(g: &GripperState, pose: &Isometry3<f64>, world: String) -> GripperState {
    let mut out = g.clone();
    out.header.frame_id = world;
    for c in &mut out.colliders {
        // A quaternion far from unit is refused later by the gripper checks: keep it as given.
        let Ok(local) = crate::colliders::pose_from_msg(&c.pose) else {
            continue;
        };
        let w = pose * local;
        let (t, r) = (w.translation.vector, w.rotation);
        c.pose = Pose {
            position: crate::msgs::Point { x: t.x, y: t.y, z: t.z },
            orientation: crate::msgs::Quaternion {
                x: r.i,
                y: r.j,
                z: r.k,
                w: r.w,
            },
        };
    }
    out
}
