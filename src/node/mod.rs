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
use parameters::{ParameterServers, to_ros};
use ros2_client::dds::rustdds::mio1;
use ros2_client::log::LogLevel;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, ServiceTypeName,
    Subscription, rosout,
};
use setup::{service_qos, topic_qos};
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

/// The DDS context: the domain and, under SROS2, the enclave's security files.
fn context_options(setup: &NodeSetup) -> anyhow::Result<ContextOptions> {
    let options = ContextOptions::new().domain_id(setup.domain_id);
    let Some(security) = &setup.security else {
        return Ok(options);
    };
    #[cfg(feature = "sros2")]
    {
        tracing::info!(
            "SROS2: enclave {} from {} ({})",
            security.enclave,
            security.dir.display(),
            if security.enforce { "Enforce" } else { "Permissive" }
        );
        // SROS2 keys are not encrypted; RustDDS ignores the password.
        Ok(options.enable_security(&security.dir, String::new()))
    }
    #[cfg(not(feature = "sros2"))]
    anyhow::bail!(
        "SROS2 enclave {}: this ductile was built without `--features sros2`",
        security.enclave
    )
}

/// Runs the node until `stop` is set (SIGINT/SIGTERM in the binary), on a worker thread of a
/// pool of all cores (see [`ductile_core::on_workers`]). `serving` is called once the start-up
/// (scene import, DDS, recording) is done and the serving loop, which checks `stop` at least
/// every [`MAX_WAIT`], begins.
pub fn run(setup: NodeSetup, stop: Arc<AtomicBool>, serving: impl FnOnce() + Send + 'static) -> anyhow::Result<()> {
    use anyhow::Context as _;
    return_freed_memory();
    ductile_core::on_workers(None, move || serve(setup, stop, serving)).context("starting the worker threads")?
}

/// Large buffers (meshes, the live view's queued messages) are mapped and unmapped on their
/// own, so what the node frees when a live-view client leaves goes back to the system. (glibc
/// otherwise raises its threshold to 32 MiB once such a buffer is freed, and then keeps them in
/// a heap whose top it cannot trim: 50 stalled clients left 500 MB behind after they closed.)
fn return_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator tunable; it is called before any other thread of
    // the node allocates large buffers, and a refusal (0) leaves the default.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 10);
    }
}

fn serve(setup: NodeSetup, stop: Arc<AtomicBool>, serving: impl FnOnce()) -> anyhow::Result<()> {
    let scene = config::Scene::from_params(&setup.params)?;
    let max_force = setup.params.f64("input.max_force")?;
    let mut session = Session::from_scene(&scene, setup.params_dir.as_deref(), max_force)?;
    session.configure_frames(&setup.params, setup.params_dir.as_deref())?;
    let settings = Settings::from(&setup.params)?;
    wall_clock_pace(session.frames().mode, settings.real_time_factor).map_err(|m| anyhow::anyhow!("{m}"))?;
    let max_input_rate = settings.max_input_rate;
    session.set_publish_rate(settings.publish_rate);

    let context = Context::with_options(context_options(&setup)?)
        .map_err(|e| anyhow::anyhow!("cannot start DDS on domain {}: {e:?}", setup.domain_id))?;
    let node_name = NodeName::new(&setup.namespace, &setup.name)
        .map_err(|e| anyhow::anyhow!("node name '{}' in '{}': {e:?}", setup.name, setup.namespace))?;
    let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(false);
    for (k, v) in setup.params.iter() {
        options = options.declare_parameter(k, to_ros(v));
    }
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| anyhow::anyhow!("cannot create node: {e:?}"))?;
    let fqn = node.fully_qualified_name();

    let resolve = |rel: &str| -> anyhow::Result<Name> {
        let (local, full) = match rel.strip_prefix("~/") {
            Some(r) => (r.to_string(), format!("{}/{r}", fqn.trim_end_matches('/'))),
            None => (rel.trim_start_matches('/').to_string(), rel.to_string()),
        };
        let target = setup
            .remaps
            .iter()
            .find(|(from, _)| *from == rel || *from == local || *from == full)
            .map(|(_, to)| to.clone())
            .unwrap_or(full);
        let target = match target.strip_prefix("~/") {
            Some(r) => format!("{}/{r}", fqn.trim_end_matches('/')),
            None => target,
        };
        Name::parse(&target).map_err(|e| anyhow::anyhow!("topic name '{target}': {e:?}"))
    };

    macro_rules! topic {
        ($rel:expr, $pkg:expr, $ty:expr, $qos:expr) => {{
            let q = $qos;
            let t = node
                .create_topic(&resolve($rel)?, MessageTypeName::new($pkg, $ty), &q)
                .map_err(|e| anyhow::anyhow!("topic {}: {e:?}", $rel))?;
            (t, q)
        }};
    }
    macro_rules! publisher {
        ($rel:expr, $pkg:expr, $ty:expr, $qos:expr) => {{
            let (t, q) = topic!($rel, $pkg, $ty, $qos);
            node.create_publisher(&t, Some(q))
                .map_err(|e| anyhow::anyhow!("publisher {}: {e:?}", $rel))?
        }};
    }
    macro_rules! subscription {
        ($rel:expr, $pkg:expr, $ty:expr, $qos:expr) => {{
            let (t, q) = topic!($rel, $pkg, $ty, $qos);
            node.create_subscription(&t, Some(q))
                .map_err(|e| anyhow::anyhow!("subscription {}: {e:?}", $rel))?
        }};
    }
    macro_rules! server {
        ($rel:expr, $pkg:expr, $ty:expr) => {{
            service::Service::new(
                &mut node,
                &resolve($rel)?,
                &ServiceTypeName::new($pkg, $ty),
                service_qos(),
            )?
        }};
    }

    macro_rules! io {
        ($kind:ident, $io:expr) => {{
            let io: Io = $io;
            let (pkg, ty) = io.package_and_type();
            $kind!(io.name(), pkg, ty, topic_qos(io))
        }};
        ($kind:ident, $topic:expr, per object) => {{
            let t: &Topic = $topic;
            let (pkg, ty) = t.kind.package_and_type();
            $kind!(&t.name, pkg, ty, topic_qos(t.kind))
        }};
    }
    let objects: Vec<(&str, bool)> = session
        .object_names()
        .enumerate()
        .map(|(k, n)| (n, session.surface_of(k).is_some()))
        .collect();
    let topics = scene_topics(&objects);
    let n_objects = objects.len();
    let publish_clock = setup.params.bool("publish_clock")?;
    let per_object = |kind: Io| topics.iter().filter(move |t| t.kind == kind);
    let mut surfaces: Vec<Option<Publisher<crate::msgs::DeformedMesh>>> = (0..n_objects).map(|_| None).collect();
    for t in per_object(Io::Surface) {
        surfaces[t.object] = Some(io!(publisher, t, per object));
    }
    let outputs = Outputs {
        meshes: per_object(Io::Mesh)
            .map(|t| Ok(io!(publisher, t, per object)))
            .collect::<anyhow::Result<_>>()?,
        surfaces,
        markers: io!(publisher, Io::Markers),
        fractures: per_object(Io::Fracture)
            .map(|t| Ok(io!(publisher, t, per object)))
            .collect::<anyhow::Result<_>>()?,
        contacts: io!(publisher, Io::Contacts),
        diagnostics: io!(publisher, Io::Diagnostics),
        clock: if publish_clock {
            Some(io!(publisher, Io::Clock))
        } else {
            None
        },
    };
    let force_sub = io!(subscription, Io::Force);
    let gripper_sub = io!(subscription, Io::Gripper);
    let tf_sub = io!(subscription, Io::Tf);
    let tf_static_sub = io!(subscription, Io::TfStatic);
    let description = setup.params.string("robot.description_topic")?.to_string();
    let description_sub = if description.is_empty() {
        None
    } else {
        Some(subscription!(
            &description,
            "std_msgs",
            "String",
            topic_qos(Io::RobotDescription)
        ))
    };
    let clock_sub = if session.frames().mode == ClockMode::External {
        Some(subscription!("/clock", "rosgraph_msgs", "Clock", topic_qos(Io::Clock)))
    } else {
        None
    };
    // /clock is recorded when the node publishes it, or, under clock: wall or use_sim_time, for
    // the clock inputs that anchor simulation time (a replay needs them).
    let clock_recorded = publish_clock || session.frames().mode != ClockMode::Sim;
    let recording = start_recording(&setup.params, &topics, clock_recorded, &fqn, &resolve)?;
    let live = match setup.params.i64("foxglove_port")? {
        0 => None,
        port => {
            let names = topics
                .iter()
                .map(|t| {
                    let served = t.kind != Io::Clock || publish_clock;
                    served
                        .then(|| resolve(&t.name).map(|n| (t.kind.type_name(), n.to_string())))
                        .transpose()
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let address = setup.params.string("foxglove_address")?;
            Some(live::LiveView::start(address, port as u16, &fqn, &names)?)
        }
    };
    let reset_srv = server!("~/reset", "std_srvs", "Trigger");
    let pause_srv = server!("~/pause", "std_srvs", "SetBool");
    let attach_srv = server!("~/attach", "ductile_msgs", "Attach");
    let detach_srv = server!("~/detach", "ductile_msgs", "Detach");
    let param_srv = ParameterServers {
        get: server!("~/get_parameters", "rcl_interfaces", "GetParameters"),
        get_types: server!("~/get_parameter_types", "rcl_interfaces", "GetParameterTypes"),
        set: server!("~/set_parameters", "rcl_interfaces", "SetParameters"),
        set_atomically: server!(
            "~/set_parameters_atomically",
            "rcl_interfaces",
            "SetParametersAtomically"
        ),
        list: server!("~/list_parameters", "rcl_interfaces", "ListParameters"),
        describe: server!("~/describe_parameters", "rcl_interfaces", "DescribeParameters"),
    };

    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("spinner: {e:?}"))?;
    let spin_thread = std::thread::Builder::new().name("ros-spinner".into()).spawn(move || {
        if let Err(e) = futures::executor::block_on(spinner.spin()) {
            tracing::error!("ROS spinner stopped: {e:?}");
        }
    })?;

    let poll = mio1::Poll::new()?;
    let mut force_sub = force_sub;
    let mut gripper_sub = gripper_sub;
    let mut clock_sub = clock_sub;
    poll.registry()
        .register(&mut force_sub, mio1::Token(0), mio1::Interest::READABLE)?;
    poll.registry()
        .register(&mut gripper_sub, mio1::Token(1), mio1::Interest::READABLE)?;
    if let Some(c) = &mut clock_sub {
        poll.registry().register(c, mio1::Token(2), mio1::Interest::READABLE)?;
    }
    let now = Instant::now();
    let mut runner = Runner {
        node,
        session,
        topics,
        params: setup.params.clone(),
        settings,
        outputs,
        force_sub,
        gripper_sub,
        tf_sub,
        tf_static_sub,
        description_sub,
        clock_sub,
        latest_clock: None,
        input_limits: INPUT_SOURCES.map(|_| RateLimit::new(max_input_rate)),
        input_gaps: Default::default(),
        reset_srv,
        pause_srv,
        attach_srv,
        detach_srv,
        param_srv,
        stats: Stats::default(),
        halted: None,
        last_energy: ductile_core::Energy::default(),
        anchor: (now, 0.0),
        window_start: now,
        last_paused_publish: now,
        poll,
        events: mio1::Events::with_capacity(16),
        input_ready: false,
        participant: context.domain_participant(),
        dds_stopped_logged: false,
        recording,
        live,
    };
    let sim = runner.session.sim();
    runner.info(&format!(
        "{fqn} on ROS domain {}: {} vertices ({} fixed), {} tets, time step {} s, real_time_factor {}, publishing at {} Hz",
        setup.domain_id,
        sim.positions().len(),
        sim.fixed().iter().filter(|f| **f).count(),
        sim.mesh().num_tets(),
        sim.params().time_step,
        runner.settings.real_time_factor,
        runner.settings.publish_rate
    ));
    let surfaces: Vec<(String, String, bool)> = runner
        .session
        .object_names()
        .enumerate()
        .filter_map(|(k, name)| {
            let s = runner.session.surface_of(k)?;
            let topic = topic_index(&runner.topics, Io::Surface, k).map_or("~/surface", |i| &runner.topics[i].name);
            let warn = !s.warnings().is_empty();
            let of = if name.is_empty() {
                String::new()
            } else {
                format!("object '{name}': ")
            };
            Some((of, format!("{}; published on {topic}", s.summary()), warn))
        })
        .collect();
    for (of, text, warn) in surfaces {
        if warn {
            rosout!(runner.node, LogLevel::Warn, "{of}{text}");
        } else {
            runner.info(&format!("{of}{text}"));
        }
    }
    if runner.session.named() {
        let names: Vec<String> = runner.session.object_names().map(str::to_string).collect();
        runner.info(&format!(
            "objects: {} (topics ~/NAME/mesh, ~/NAME/fracture; AppliedForce.object names one)",
            names.join(", ")
        ));
    }
    if let Some(live) = &runner.live {
        let address = runner
            .params
            .string("foxglove_address")
            .unwrap_or("127.0.0.1")
            .to_string();
        runner.info(&format!(
            "live view for Foxglove at ws://{address}:{} (open a connection in the Foxglove app)",
            live.port()
        ));
    }
    serving();
    let result = runner.run(&stop);
    runner.info("shutting down");
    drop(runner.live.take());
    if let Some(rec) = runner.recording.take() {
        match rec.recorder.finish() {
            Ok(sum) if sum.dropped == 0 => {
                runner.info(&format!("recorded {} messages to {}", sum.messages, sum.dir.display()))
            }
            Ok(sum) => rosout!(
                runner.node,
                LogLevel::Warn,
                "recorded {} messages to {}; {} more were not recorded (the writer fell behind)",
                sum.messages,
                sum.dir.display(),
                sum.dropped
            ),
            Err(e) => rosout!(runner.node, LogLevel::Error, "recording: {e}"),
        }
    }
    runner.node.stop_spinner();
    let _ = spin_thread.join();
    drop(runner);
    result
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

/// Starts the recording of `record` (a directory; empty = none) with the topics of
/// `record_topics` (empty = all; names as `mesh`, `~/mesh` or fully qualified).
fn start_recording(
    params: &Params,
    topics: &[Topic],
    publish_clock: bool,
    fqn: &str,
    resolve: &dyn Fn(&str) -> anyhow::Result<Name>,
) -> anyhow::Result<Option<Recording>> {
    let dir = params.string("record")?;
    if dir.is_empty() {
        return Ok(None);
    }
    let wanted = params.string_array("record_topics")?;
    let mut specs = Vec::new();
    let mut channels = vec![None; topics.len()];
    let mut matched = vec![false; wanted.len()];
    for (index, topic) in topics.iter().enumerate() {
        let io = topic.kind;
        if io == Io::Clock && !publish_clock {
            continue;
        }
        let rel = topic.name.as_str();
        let full = resolve(rel)?.to_string();
        let local = rel.trim_start_matches("~/").trim_start_matches('/');
        let hit = wanted
            .iter()
            .position(|w| w == rel || w == local || *w == full || *w == format!("{fqn}/{local}"));
        if !wanted.is_empty() && hit.is_none() {
            continue;
        }
        if let Some(i) = hit {
            matched[i] = true;
        }
        channels[index] = Some(specs.len());
        specs.push(TopicSpec {
            name: full,
            type_name: io.type_name().into(),
            qos: io.qos(),
        });
    }
    if let Some(i) = matched.iter().position(|m| !m) {
        anyhow::bail!(
            "parameter 'record_topics': '{}' is not a topic of this node (topics: {})",
            wanted[i],
            topics.iter().map(|t| t.name.as_str()).collect::<Vec<_>>().join(", ")
        );
    }
    let recorder = Recorder::start(
        std::path::Path::new(dir),
        specs,
        crate::record::QUEUE_CAPACITY,
        &format!("ductile {}", env!("CARGO_PKG_VERSION")),
    )
    .map_err(|e| anyhow::anyhow!("parameter 'record': {e}"))?;
    Ok(Some(Recording {
        recorder,
        channels,
        failure_logged: false,
    }))
}
