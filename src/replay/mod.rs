//! Headless replay of a recorded session: the input topics of a rosbag2 MCAP directory (found by
//! type: `ductile_msgs/msg/AppliedForce` and `ductile_msgs/msg/GripperState`, whatever their
//! names) are fed into a [`Session`] on their recorded timeline, and the inputs and outputs are
//! written to a new bag, with no DDS involved. The same bag and parameters give the same
//! output bytes.
//!
//! Timeline: a ductile recording stores simulation time as log time (metadata record
//! [`TIMELINE_RECORD`]); any other bag (e.g. from `ros2 bag record`) is taken to start at
//! simulation time 0 at its first message. An input with log time `t` takes effect before the
//! first step that starts at or after `t`, as in the node.

use crate::config::{ConfigError, Params, Scene};
use crate::input::Input;
use crate::msgdef::{full_definition, parse_msg};
use crate::msgs::{AppliedForceV1, DeformedMesh, MarkerArray};
use crate::record::{RecordError, Recorder, TIMELINE_RECORD, TopicSpec};
use crate::session::{Outputs, Session};
use crate::topics::{NodeTopic, Topic, scene_topics, topic_index};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

mod read;
pub use read::{InputBag, MAX_RECORD_BYTES, decode, read_inputs, read_mesh};

pub const FORCE_TYPE: &str = NodeTopic::Force.type_name();
pub const GRIPPER_TYPE: &str = NodeTopic::Gripper.type_name();
/// The other input types: transforms (`/tf_static` when the topic's name ends so), the
/// robot's description, the clock (an input under `clock: wall` or `use_sim_time`; a
/// recording of `clock: sim` has its own outputs there, which replay leaves), and the
/// attachment requests (`~/attach`; `~/detach` is a `std_msgs/String` on a topic named so).
const FRAMES_TYPES: [(&str, NodeTopic); 4] = [
    (NodeTopic::Tf.type_name(), NodeTopic::Tf),
    (NodeTopic::RobotDescription.type_name(), NodeTopic::RobotDescription),
    (NodeTopic::Clock.type_name(), NodeTopic::Clock),
    (NodeTopic::Attach.type_name(), NodeTopic::Attach),
];

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}: no metadata.yaml (is this a rosbag2 directory?)")]
    NoMetadata(PathBuf),
    #[error("{path}: {message}")]
    Metadata { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error("{path}: corrupt: {message}")]
    Corrupt { path: PathBuf, message: String },
    #[error("{path}: no {what}")]
    Missing { path: PathBuf, what: String },
    #[error("{path}: no input topic (types {FORCE_TYPE} or {GRIPPER_TYPE}); it has {found}")]
    NoInputs { path: PathBuf, found: String },
    #[error("{path}: topic {topic}: {message}")]
    Schema {
        path: PathBuf,
        topic: String,
        message: String,
    },
    #[error("{path}: message {index} on {topic} (log time {log_time} ns): {message}")]
    Decode {
        path: PathBuf,
        topic: String,
        index: usize,
        log_time: u64,
        message: String,
    },
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("step {step} at t = {time:.6} s: {message}")]
    Step { step: u64, time: f64, message: String },
    #[error(
        "this scene rejected all {inputs} inputs of the recording (the first: {first}), so the replay \
         reproduces none of it (is the scene the recording's?); the outputs are in {out}"
    )]
    AllRejected { inputs: usize, first: String, out: PathBuf },
    #[error("replay rate {0}: must be from {MIN_RATE} to 1e6 simulated seconds per wall-clock second")]
    Rate(f64),
    #[error(
        "the recording's {duration:.3} s at a time step of {time_step:e} s is {steps:.3e} steps, more than \
         {MAX_REPLAY_STEPS:e} (as ductile simulate allows): replay with a longer solver.time_step"
    )]
    TooManySteps { duration: f64, time_step: f64, steps: f64 },
}

/// Most steps one replay takes.
pub const MAX_REPLAY_STEPS: f64 = 1e8;

/// Slowest replay rate (as the node's `real_time_factor`).
pub const MIN_RATE: f64 = 1e-3;

/// How fast to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Simulated seconds per wall-clock second, from [`MIN_RATE`] to 1e6.
    Rate(f64),
    /// As fast as possible.
    Fast,
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    pub steps: u64,
    pub sim_time: f64,
    pub forces: usize,
    pub grippers: usize,
    pub rejected: usize,
    /// Why the first rejected input was rejected.
    pub first_rejection: Option<String>,
    pub outputs: u64,
    pub messages_written: u64,
}

/// Replays `bag` on the scene of `params` and writes the inputs and outputs to `out` (a new
/// rosbag2 directory). `progress` is called with the simulation time and the end time [s].
pub fn replay(
    bag: &InputBag,
    params: &Params,
    params_dir: Option<&Path>,
    out: &Path,
    pace: Pace,
    mut progress: impl FnMut(f64, f64),
) -> Result<ReplaySummary, ReplayError> {
    if let Pace::Rate(r) = pace
        && !(MIN_RATE..=1e6).contains(&r)
    {
        return Err(ReplayError::Rate(r));
    }
    let (duration, time_step) = (bag.end_time as f64 * 1e-9, params.f64("solver.time_step")?);
    if duration / time_step > MAX_REPLAY_STEPS {
        return Err(ReplayError::TooManySteps {
            duration,
            time_step,
            steps: duration / time_step,
        });
    }
    let scene = Scene::from_params(params)?;
    let mut session = Session::from_scene(&scene, params_dir, params.f64("input.max_force")?)?;
    session.set_publish_rate(params.f64("publish_rate")?);
    session.configure_frames(params, params_dir)?;
    let own_clock = session.frames().mode == crate::session::ClockMode::Sim;
    let base = bag
        .force_topic
        .as_deref()
        .and_then(|t| t.strip_suffix("/applied_force"))
        .or_else(|| bag.gripper_topic.as_deref().and_then(|t| t.strip_suffix("/gripper")))
        .unwrap_or("/ductile")
        .to_string();
    // Inputs (as applied) and the outputs replay makes, under the node's names and QoS: the
    // node's topics up to ~/contacts, and ~/surface when the object is a user's surface; the
    // channel of each its index in this list.
    let objects: Vec<(&str, bool)> = session
        .object_names()
        .enumerate()
        .map(|(k, n)| (n, session.surface_of(k).is_some()))
        .collect();
    let recorded: Vec<Topic> = scene_topics(&objects)
        .into_iter()
        .filter(|t| match t.kind {
            NodeTopic::Diagnostics => false,
            NodeTopic::Clock => !own_clock,
            NodeTopic::Surface => objects[t.object].1,
            _ => true,
        })
        .collect();
    let channel_of = recorded.clone();
    let ch = move |t: NodeTopic, object: usize| topic_index(&channel_of, t, object).expect("a recorded topic");
    let recorder = Recorder::start(
        out,
        recorded
            .iter()
            .map(|t| TopicSpec {
                name: if t.name.starts_with('/') {
                    t.name.clone()
                } else {
                    format!("{base}/{}", t.name.trim_start_matches("~/"))
                },
                type_name: t.kind.type_name().into(),
                qos: t.kind.qos(),
            })
            .collect(),
        crate::record::QUEUE_CAPACITY,
        &format!("ductile {} replay", env!("CARGO_PKG_VERSION")),
    )?
    .blocking();
    let (lo, hi) = (params.f64("markers.stress_min")?, params.f64("markers.stress_max")?);
    let mut summary = ReplaySummary {
        steps: 0,
        sim_time: 0.0,
        forces: 0,
        grippers: 0,
        rejected: 0,
        first_rejection: None,
        outputs: 0,
        messages_written: 0,
    };
    let ns = |t: f64| (t * 1e9).round() as u64;
    let record_outputs = |t: u64, out: &Outputs, summary: &mut ReplaySummary| -> Result<(), ReplayError> {
        for (k, o) in out.objects.iter().enumerate() {
            recorder.record(ch(NodeTopic::Mesh, k), t, &o.mesh)?;
            summary.outputs += 1;
            if let Some(s) = &o.surface {
                recorder.record(ch(NodeTopic::Surface, k), t, s)?;
                summary.outputs += 1;
            }
        }
        if let Some(m) = &out.markers {
            recorder.record(ch(NodeTopic::Markers, 0), t, m)?;
            summary.outputs += 1;
        }
        if let Some(c) = &out.contacts {
            recorder.record(ch(NodeTopic::Contacts, 0), t, c)?;
            summary.outputs += 1;
        }
        Ok(())
    };
    // The clock inputs at time 0 anchor the stamps before the first outputs, as in the node.
    let mut next = 0;
    while !own_clock && let Some((0, Input::Clock(c))) = bag.inputs.get(next) {
        session.apply(&Input::Clock(c.clone())).map_err(|e| ReplayError::Step {
            step: 0,
            time: 0.0,
            message: e.to_string(),
        })?;
        recorder.record(ch(NodeTopic::Clock, 0), 0, c)?;
        next += 1;
    }
    let first = session.outputs(Some((lo, hi))).ok_or_else(|| ReplayError::Step {
        step: 0,
        time: session.time(),
        message: "non-finite output".into(),
    })?;
    record_outputs(ns(session.time()), &first, &mut summary)?;
    let end = bag.end_time as f64 * 1e-9;
    let start = std::time::Instant::now();
    while next < bag.inputs.len() || ns(session.time()) < bag.end_time {
        // The inputs due now, recorded as applied (at the step they take effect).
        let now = ns(session.time());
        let first_due = next;
        while next < bag.inputs.len() && bag.inputs[next].0 <= now {
            match &bag.inputs[next].1 {
                Input::Force(f) => {
                    recorder.record(ch(NodeTopic::Force, 0), now, f)?;
                    summary.forces += 1;
                }
                Input::Gripper(g) => {
                    recorder.record(ch(NodeTopic::Gripper, 0), now, g)?;
                    summary.grippers += 1;
                }
                Input::Tf(m) => {
                    recorder.record(ch(NodeTopic::Tf, 0), now, m)?;
                }
                Input::TfStatic(m) => {
                    recorder.record(ch(NodeTopic::TfStatic, 0), now, m)?;
                }
                Input::RobotDescription(m) => {
                    recorder.record(ch(NodeTopic::RobotDescription, 0), now, m)?;
                }
                Input::Clock(c) if !own_clock => {
                    recorder.record(ch(NodeTopic::Clock, 0), now, c)?;
                }
                Input::Clock(_) => {}
                Input::Attach(a) => {
                    recorder.record(ch(NodeTopic::Attach, 0), now, a)?;
                }
                Input::Detach(d) => {
                    recorder.record(ch(NodeTopic::Detach, 0), now, d)?;
                }
            }
            next += 1;
        }
        let due = bag.inputs[first_due..next]
            .iter()
            .map(|(_, i)| i)
            .filter(|i| !(own_clock && matches!(i, Input::Clock(_))));
        let tick = session.tick(due, (lo, hi));
        let held = tick.held.iter().map(|(_, r)| r);
        for e in tick.applied.iter().chain(held).filter_map(|a| a.as_ref().err()) {
            summary.rejected += 1;
            summary.first_rejection.get_or_insert_with(|| e.to_string());
        }
        for (what, e) in tick.placed.iter().filter_map(|(w, r)| r.as_ref().err().map(|e| (w, e))) {
            summary.rejected += 1;
            summary.first_rejection.get_or_insert_with(|| format!("{what}: {e}"));
        }
        let stepped = tick.stepped.map_err(|e| ReplayError::Step {
            step: summary.steps + 1,
            time: session.time(),
            message: e.to_string(),
        })?;
        summary.steps += 1;
        let t = ns(session.time());
        for f in &stepped.fracture {
            recorder.record(ch(NodeTopic::Fracture, f.object), t, &f.event)?;
            summary.outputs += 1;
        }
        let due = stepped.outputs.map_err(|e| ReplayError::Step {
            step: summary.steps,
            time: session.time(),
            message: e.to_string(),
        })?;
        if let Some(out) = &due {
            record_outputs(t, out, &mut summary)?;
        }
        if let Pace::Rate(r) = pace {
            // r is bounded (checked above), so the wait is a finite duration.
            let wait = session.time() / r - start.elapsed().as_secs_f64();
            if wait > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(wait));
            }
        }
        if summary.steps.is_multiple_of(100) {
            progress(session.time(), end);
        }
    }
    progress(session.time(), end);
    summary.sim_time = session.time();
    let written = recorder.finish()?;
    summary.messages_written = written.messages;
    let inputs = summary.forces + summary.grippers;
    if let Some(first) = summary.first_rejection.clone().filter(|_| summary.rejected == inputs) {
        return Err(ReplayError::AllRejected {
            inputs,
            first,
            out: out.to_path_buf(),
        });
    }
    Ok(summary)
}
