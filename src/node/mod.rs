//! The ROS 2 node: topics, services and parameters around a [`Session`].
//!
//! One thread runs the loop — drain inputs, services and parameter requests → step → publish
//! — so every input and parameter change lands between steps. The ros2-client spinner runs on
//! a second thread (discovery, `/parameter_events`). The node serves the six standard
//! parameter services itself, so that descriptions, ranges and read-only flags are those of
//! the parameter table and a change is applied between steps or refused with a reason.

mod diagnostics;
mod inputs;
mod live;
mod parameters;
mod requests;
mod service;
mod setup;
mod start;

pub use setup::{NodeSetup, domain_id_from_env, qos};

use crate::config::{self, ConfigError, Params};
use crate::input::{Input, InputError, RateLimit, SequenceGaps};
use crate::msgs::{
    AppliedForce, AttachRequest, AttachResponse, Clock, DetachRequest, DetachResponse, DiagnosticArray, GripperState,
    SetBoolRequest, SetBoolResponse, StringMsg, TFMessage, Time, TriggerRequest, TriggerResponse,
};
use crate::record::{Recorder, TopicSpec};
use crate::session::ClockMode;
use crate::session::{self, Applied, NonFiniteOutput, Session};
use crate::topics::{NodeTopic as Io, Topic, scene_topics, topic_index};
use diagnostics::Stats;
use ductile_core::PreconditionerUse;
use parameters::{ParameterServers, to_ros};
use ros2_client::dds::rustdds::mio1;
use ros2_client::log::LogLevel;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, ServiceTypeName,
    Subscription, rosout,
};
use setup::{service_qos, topic_qos};
pub use start::run;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

impl ros2_client::Message for TriggerRequest {}
impl ros2_client::Message for TriggerResponse {}
impl ros2_client::Message for SetBoolRequest {}
impl ros2_client::Message for SetBoolResponse {}
impl ros2_client::Message for AttachRequest {}
impl ros2_client::Message for AttachResponse {}
impl ros2_client::Message for DetachRequest {}
impl ros2_client::Message for DetachResponse {}

/// The input topics counted in `/diagnostics`, in the order of the node's counters.
pub(crate) const INPUT_SOURCES: [&str; 5] = ["applied_force", "gripper", "tf", "tf_static", "robot_description"];

/// ROS time now on the wall clock [ns since the Unix epoch].
fn wall_ros_time() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(i64::MAX as u128) as i64)
}

fn clock_msg(ns: i64) -> Clock {
    Clock {
        clock: Time {
            sec: (ns.div_euclid(1_000_000_000)).clamp(0, i32::MAX as i64) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        },
    }
}

/// Most messages taken from one input queue between two steps.
const MAX_DRAIN: usize = 1000;
/// `/diagnostics` period [s of wall time].
const DIAGNOSTICS_PERIOD: f64 = 1.0;
/// While paused, the outputs are republished this often [s of wall time] for late joiners.
const PAUSED_REPUBLISH: f64 = 1.0;
/// Further behind real time than this, pacing restarts from now instead of catching up [s].
const MAX_LAG: f64 = 0.25;
/// Longest wait of the serving loop [s]: services, diagnostics and signals are served at
/// least this often, whatever the pace.
const MAX_WAIT: f64 = 0.05;

/// The recording and the channel of each recorded topic (by index in the node's topics).
struct Recording {
    recorder: Recorder,
    channels: Vec<Option<usize>>,
    /// The write failure has been logged.
    failure_logged: bool,
}

/// The publishers; the per-object ones by object (`surfaces[k]`: object `k` has a user's
/// surface, or the scene has one unnamed object).
struct Outputs {
    meshes: Vec<Publisher<crate::msgs::DeformedMesh>>,
    surfaces: Vec<Option<Publisher<crate::msgs::DeformedMesh>>>,
    markers: Publisher<crate::msgs::MarkerArray>,
    fractures: Vec<Publisher<crate::msgs::FractureEvent>>,
    contacts: Publisher<crate::msgs::ContactState>,
    diagnostics: Publisher<DiagnosticArray>,
    clock: Option<Publisher<Clock>>,
}

/// Under `clock: wall`, simulation time is the wall clock: it runs at real time.
pub(super) fn wall_clock_pace(mode: ClockMode, real_time_factor: f64) -> Result<(), String> {
    if mode == ClockMode::Wall && real_time_factor != 1.0 {
        return Err(format!(
            "parameter 'real_time_factor' = {real_time_factor}: with clock: wall simulation time is the wall clock, so it must be 1"
        ));
    }
    Ok(())
}

/// Node-level parameters read from the parameter table.
struct Settings {
    publish_rate: f64,
    real_time_factor: f64,
    paused: bool,
    stress_min: f64,
    stress_max: f64,
    max_input_rate: f64,
}

impl Settings {
    fn from(p: &Params) -> Result<Self, ConfigError> {
        Ok(Settings {
            publish_rate: p.f64("publish_rate")?,
            real_time_factor: p.f64("real_time_factor")?,
            paused: p.bool("paused")?,
            stress_min: p.f64("markers.stress_min")?,
            stress_max: p.f64("markers.stress_max")?,
            max_input_rate: p.f64("input.max_rate")?,
        })
    }
}

struct Runner {
    node: Node,
    session: Session,
    /// The node's topics ([`scene_topics`]).
    topics: Vec<Topic>,
    params: Params,
    settings: Settings,
    outputs: Outputs,
    force_sub: Subscription<AppliedForce>,
    gripper_sub: Subscription<GripperState>,
    /// The robot's transforms and description, and the stack's `/clock` under `use_sim_time`.
    tf_sub: Subscription<TFMessage>,
    tf_static_sub: Subscription<TFMessage>,
    description_sub: Option<Subscription<StringMsg>>,
    clock_sub: Option<Subscription<Clock>>,
    /// The latest `/clock` [ns of ROS time] under `use_sim_time`.
    latest_clock: Option<i64>,
    /// Per input topic ([`INPUT_SOURCES`]): what came in over `input.max_rate`, and the
    /// samples that never reached the node, by publisher.
    input_limits: [RateLimit; INPUT_SOURCES.len()],
    input_gaps: [SequenceGaps<ros2_client::Gid>; INPUT_SOURCES.len()],
    reset_srv: service::Service<TriggerRequest, TriggerResponse>,
    pause_srv: service::Service<SetBoolRequest, SetBoolResponse>,
    attach_srv: service::Service<AttachRequest, AttachResponse>,
    detach_srv: service::Service<DetachRequest, DetachResponse>,
    param_srv: ParameterServers,
    stats: Stats,
    /// Why stepping stopped (a failed step), until reset or resumed.
    halted: Option<String>,
    last_energy: ductile_core::Energy,
    // Pacing: wall instant and simulation time of the anchor.
    anchor: (Instant, f64),
    window_start: Instant,
    last_paused_publish: Instant,
    recording: Option<Recording>,
    /// The Foxglove WebSocket server, when `foxglove_port` is set.
    live: Option<live::LiveView>,
    /// Readiness of the input subscriptions, for waking the pacing wait.
    poll: mio1::Poll,
    events: mio1::Events,
    input_ready: bool,
    /// The DDS participant, asked whether its threads still run (`/diagnostics`).
    participant: ros2_client::dds::rustdds::DomainParticipant,
    dds_stopped_logged: bool,
}

impl Runner {
    /// Records `msg` on `io` (of `object`, for a per-object topic) at the current simulation
    /// time, if that topic is recorded, and sends it to the live view's subscribers, serialized
    /// once for both.
    fn record<T: serde::Serialize>(&mut self, io: Io, object: usize, msg: &T) {
        let Some(index) = topic_index(&self.topics, io, object) else {
            return;
        };
        let t = (self.session.time() * 1e9).round() as u64;
        let live = self.live.as_ref().filter(|l| l.wants(index));
        let channel = self.recording.as_ref().and_then(|r| r.channels[index]);
        if live.is_none() && channel.is_none() {
            return;
        }
        let data = match crate::record::serialize(msg) {
            Ok(d) => d,
            Err(e) => return tracing::warn!("serializing {}: {e}", io.name()),
        };
        if let Some(live) = live {
            live.log(index, &data, t);
        }
        let (Some(rec), Some(ch)) = (&mut self.recording, channel) else {
            return;
        };
        // Not queued: a full queue (counted by the recorder) or a write failure, logged once.
        if !rec.recorder.record_bytes(ch, t, data)
            && !rec.failure_logged
            && let Some(why) = rec.recorder.failure()
        {
            rec.failure_logged = true;
            rosout!(
                self.node,
                LogLevel::Error,
                "recording stopped: {why}; what was written replays; the simulation goes on"
            );
        }
    }

    fn info(&self, msg: &str) {
        rosout!(self.node, LogLevel::Info, "{msg}");
    }

    fn reject(&mut self, source: &'static str, reason: String) {
        *self.stats.rejected.entry(source).or_default() += 1;
        rosout!(self.node, LogLevel::Warn, "rejected {source}: {reason}");
        self.stats.last_rejection = format!("{source}: {reason}");
    }

    fn run(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        // Under clock: wall the first outputs carry wall-clock stamps already.
        if self.session.frames().mode == ClockMode::Wall {
            self.clock_allows_step();
        }
        self.publish_outputs(true);
        while !stop.load(Ordering::Relaxed) {
            self.drain_inputs();
            self.serve();
            let now = Instant::now();
            if now.duration_since(self.window_start).as_secs_f64() >= DIAGNOSTICS_PERIOD {
                self.publish_diagnostics(now);
            }
            if self.settings.paused || self.halted.is_some() {
                if now.duration_since(self.last_paused_publish).as_secs_f64() >= PAUSED_REPUBLISH {
                    self.publish_outputs(true);
                }
                std::thread::sleep(Duration::from_millis(2));
                self.anchor = (Instant::now(), self.session.time());
                continue;
            }
            if !self.clock_allows_step() || !self.step_due() {
                continue;
            }
            self.input_ready = false;
            self.tick();
        }
        Ok(())
    }

    /// Applies an input; a rejected one is counted and logged.
    fn apply(&mut self, input: Input) {
        let result: Result<Applied, InputError> = self.session.apply(&input);
        if let Err(e) = result {
            self.reject(input.source(), e.to_string());
        }
    }

    /// One tick of the session (its inputs were applied as they arrived), and what it
    /// produced sent out.
    fn tick(&mut self) {
        let range = (self.settings.stress_min, self.settings.stress_max);
        let tick = self.session.tick([], range);
        for (input, r) in tick.held {
            if let Err(e) = r {
                self.reject(input.source(), e.to_string());
            }
        }
        for (what, r) in tick.placed {
            match r {
                Ok(n) => self.info(&format!("{what}: made now that its frame has a transform ({n})")),
                Err(e) => self.reject("attach", format!("{what}: {e}")),
            }
        }
        let stepped = match tick.stepped {
            Ok(s) => s,
            Err(e) => {
                let msg = format!("simulation halted at t = {:.6} s: {e}", self.session.time());
                rosout!(
                    self.node,
                    LogLevel::Error,
                    "{msg}; call ~/reset (or change parameters and unpause)"
                );
                self.halted = Some(msg);
                return;
            }
        };
        for r in &stepped.released {
            rosout!(
                self.node,
                LogLevel::Warn,
                "force {} released: fracture left all its vertices on pieces of at most {:.3e} m³ ({:.2}% of the object, below fracture.release_fraction)",
                r.id,
                r.volume,
                100.0 * r.fraction
            );
        }
        for f in stepped.fracture {
            let (k, e) = (f.object, f.event);
            let of = match self.session.object_names().nth(k) {
                Some(name) if !name.is_empty() => format!(" of '{name}'"),
                _ => String::new(),
            };
            self.info(&format!(
                "fracture{of}: tet {} split vertex {} (new {}) at {:.3e} Pa; {} pieces",
                e.tet, e.split_vertex, e.new_vertex, e.principal_stress, e.pieces
            ));
            self.record(Io::Fracture, k, &e);
            if self.outputs.fractures.get(k).is_some_and(|p| p.publish(e).is_err()) {
                self.stats.publish_failures += 1;
            }
        }
        self.stats.step_ms.push(stepped.step_time.as_secs_f64() * 1e3);
        self.stats.steps += 1;
        self.last_energy = stepped.report.energy;
        self.stats.contacts_dropped = self
            .stats
            .contacts_dropped
            .saturating_add(stepped.report.contacts_dropped as u64);
        if let Some(r) = stepped.report.linearization_residual.filter(|r| r.is_finite()) {
            self.stats.linearization_residual_max = self.stats.linearization_residual_max.max(r);
        }
        if let Some(p) = stepped.report.preconditioner {
            self.stats.preconditioner = match p {
                PreconditionerUse::BlockJacobi => "block_jacobi",
                PreconditionerUse::TwoLevel => "block_jacobi+coarse",
                PreconditionerUse::Factored { made, .. } => {
                    if made {
                        self.stats.factors_made += 1;
                        self.stats.factor_made_at_step = Some(self.stats.steps);
                    }
                    "factored"
                }
            };
        }
        if let Some(cg) = stepped.report.cg {
            self.stats.cg_iterations.push(cg.iterations);
            if !cg.converged() {
                self.stats.cg_capped += 1;
            }
        }
        if self.outputs.clock.is_some() {
            let c = Clock {
                clock: Time::from_seconds(self.session.time()),
            };
            self.record(Io::Clock, 0, &c);
            if let Some(clock) = &self.outputs.clock
                && clock.publish(c).is_err()
            {
                self.stats.publish_failures += 1;
            }
        }
        match stepped.outputs {
            Ok(Some(out)) => self.send_outputs(out),
            Ok(None) => {}
            Err(e) => self.halt_on(e),
        }
    }

    /// Halts on outputs that cannot be published, and says so in the log as well as in
    /// `/diagnostics` (a halt with neither a log line nor a mesh looks like a dead node).
    fn halt_on(&mut self, e: NonFiniteOutput) {
        let msg = format!(
            "simulation halted at t = {:.6} s: {e}; nothing was published",
            self.session.time()
        );
        rosout!(
            self.node,
            LogLevel::Error,
            "{msg}; call ~/reset (or change parameters and unpause)"
        );
        self.halted = Some(msg);
    }

    /// Whether the next step is due: the wall clock has caught up with simulation time, or an
    /// input arrived while waiting and taking it puts the simulation at most one step ahead of
    /// the wall clock (a reaction is one step away, and the average rate stays the requested
    /// one). Otherwise it waits for an input or for the time, at most [`MAX_WAIT`], and says
    /// no: the loop serves services, diagnostics and signals between waits, whatever the pace.
    fn step_due(&mut self) -> bool {
        let rtf = self.settings.real_time_factor;
        if rtf <= 0.0 || self.session.frames().mode == ClockMode::External {
            return true;
        }
        // In seconds, as f64: total for every real_time_factor in range and any run length
        // (an Instant or a Duration computed from a tiny factor would overflow).
        let period = self.session.sim().params().time_step / rtf;
        let (wall0, sim0) = self.anchor;
        let lead = (self.session.time() - sim0) / rtf - wall0.elapsed().as_secs_f64();
        if lead <= 0.0 {
            if -lead > MAX_LAG {
                self.anchor = (Instant::now(), self.session.time());
            }
            return true;
        }
        if self.input_ready && lead <= period {
            return true;
        }
        // Sleep until the input may be taken (one period before the target) or the target.
        let wait = if self.input_ready { lead - period } else { lead };
        self.events.clear();
        let _ = self
            .poll
            .poll(&mut self.events, Some(Duration::from_secs_f64(wait.min(MAX_WAIT))));
        if !self.events.is_empty() {
            self.input_ready = true;
        }
        false
    }

    /// Publishes `~/mesh`, and `~/stress_markers` too when `markers`.
    fn publish_outputs(&mut self, markers: bool) {
        self.last_paused_publish = Instant::now();
        if self.session.frames().origin.is_none() {
            // use_sim_time before the first /clock: no stamp can be given yet.
            return;
        }
        let range = markers.then_some((self.settings.stress_min, self.settings.stress_max));
        match self.session.outputs(range) {
            Some(out) => self.send_outputs(out),
            None => self.halt_on(NonFiniteOutput),
        }
    }

    /// Records and publishes outputs; each message that cannot be published is counted.
    fn send_outputs(&mut self, out: session::Outputs) {
        self.last_paused_publish = Instant::now();
        let mut failed = 0;
        for (k, o) in out.objects.into_iter().enumerate() {
            self.record(Io::Mesh, k, &o.mesh);
            failed += u64::from(self.outputs.meshes.get(k).is_some_and(|p| p.publish(o.mesh).is_err()));
            if let Some(s) = o.surface {
                self.record(Io::Surface, k, &s);
                if let Some(Some(p)) = self.outputs.surfaces.get(k) {
                    failed += u64::from(p.publish(s).is_err());
                }
            }
        }
        if let Some(m) = out.markers {
            self.record(Io::Markers, 0, &m);
            failed += u64::from(self.outputs.markers.publish(m).is_err());
        }
        if let Some(c) = out.contacts {
            self.record(Io::Contacts, 0, &c);
            failed += u64::from(self.outputs.contacts.publish(c).is_err());
        }
        self.stats.publish_failures += failed;
    }
}
