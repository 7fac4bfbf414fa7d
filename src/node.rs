//! The ROS 2 node: topics, services and parameters around a [`Session`].
//!
//! One thread runs the loop — drain inputs, services and parameter requests → step → publish
//! — so every input and parameter change lands between steps. The ros2-client spinner runs on
//! a second thread (discovery, `/parameter_events`). The node serves the six standard
//! parameter services itself, so that descriptions, ranges and read-only flags are those of
//! the parameter table and a change is applied between steps or refused with a reason.

use crate::config::{self, ConfigError, Kind, Params, Value, param_specs, spec_of};
use crate::msgs::{
    AppliedForce, Clock, DiagnosticArray, DiagnosticStatus, GripperState, Header, KeyValue, SetBoolRequest,
    SetBoolResponse, Time, TriggerRequest, TriggerResponse,
};
use crate::record::{Recorder, TopicSpec};
use crate::rosargs::RosArgs;
use crate::session::{self, Applied, Input, InputError, Session, TickError};
use crate::topics::NodeTopic as Io;
use ros2_client::dds::rustdds::mio1;
use ros2_client::log::LogLevel;
use ros2_client::parameters::raw;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile,
    Server, ServiceMapping, ServiceTypeName, Subscription, rosout,
};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

impl ros2_client::Message for TriggerRequest {}
impl ros2_client::Message for TriggerResponse {}
impl ros2_client::Message for SetBoolRequest {}
impl ros2_client::Message for SetBoolResponse {}

/// Most messages taken from one input queue between two steps.
const MAX_DRAIN: usize = 1000;
/// `/diagnostics` period [s of wall time].
const DIAGNOSTICS_PERIOD: f64 = 1.0;
/// While paused, the outputs are republished this often [s of wall time] for late joiners.
const PAUSED_REPUBLISH: f64 = 1.0;
/// Further behind real time than this, pacing restarts from now instead of catching up [s].
const MAX_LAG: f64 = 0.25;

/// Everything the node needs to start.
#[derive(Debug, Clone)]
pub struct NodeSetup {
    pub params: Params,
    /// Directory of the parameter file (relative mesh paths are also looked up there).
    pub params_dir: Option<PathBuf>,
    pub name: String,
    pub namespace: String,
    pub domain_id: u16,
    pub remaps: Vec<(String, String)>,
}

/// `ROS_DOMAIN_ID` (unset or empty = 0).
pub fn domain_id_from_env() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => {
            let id: u16 = s
                .trim()
                .parse()
                .map_err(|_| anyhow::anyhow!("ROS_DOMAIN_ID = '{s}' is not a number in 0..=232"))?;
            anyhow::ensure!(id <= 232, "ROS_DOMAIN_ID = {id} is out of range 0..=232");
            Ok(id)
        }
    }
}

impl NodeSetup {
    /// Defaults, the parameter files and `-p` overrides of the ROS arguments, node name and
    /// namespace remaps, `ROS_DOMAIN_ID`.
    pub fn from_ros_args(ros: &RosArgs) -> anyhow::Result<Self> {
        let name = ros.node_name.clone().unwrap_or_else(|| "ductile".into());
        let mut params = Params::defaults();
        for f in &ros.params_files {
            params = params.with_file(f, &name)?;
        }
        for o in &ros.overrides {
            params.apply_override(o)?;
        }
        Ok(NodeSetup {
            params,
            params_dir: ros
                .params_files
                .last()
                .and_then(|f| f.parent().map(|p| p.to_path_buf())),
            name,
            namespace: ros.namespace.clone().unwrap_or_else(|| "/".into()),
            domain_id: domain_id_from_env()?,
            remaps: ros.remaps.clone(),
        })
    }
}

/// A keep-last QoS profile; a reliable writer fails fast rather than block when its window is full.
pub fn qos(reliable: bool, transient_local: bool, depth: usize) -> QosProfile {
    QosProfile {
        reliability: if reliable {
            // Never block the simulation loop on a slow subscriber: a full window is counted.
            Reliability::Reliable {
                when_full: WhenFull::Fail,
            }
        } else {
            Reliability::BestEffort
        },
        durability: if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        history: History::KeepLast { depth },
        ..QosProfile::publisher_default()
    }
}

/// The rmw default for services: reliable, volatile, depth 10.
fn service_qos() -> QosProfile {
    QosProfile {
        reliability: Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        },
        ..qos(true, false, 10)
    }
}

fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Int(i) => ParameterValue::Integer(*i),
        Value::Double(d) => ParameterValue::Double(*d),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::IntArray(a) => ParameterValue::IntegerArray(a.clone()),
        Value::DoubleArray(a) => ParameterValue::DoubleArray(a.clone()),
        Value::StringArray(a) => ParameterValue::StringArray(a.clone()),
    }
}

fn from_ros(name: &str, v: &ParameterValue) -> Result<Value, String> {
    Ok(match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::Int(*i),
        ParameterValue::Double(d) => Value::Double(*d),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::IntegerArray(a) => Value::IntArray(a.clone()),
        ParameterValue::DoubleArray(a) => Value::DoubleArray(a.clone()),
        ParameterValue::StringArray(a) => Value::StringArray(a.clone()),
        other => {
            return Err(format!(
                "parameter '{name}': value {other:?} has a type no parameter of this node has"
            ));
        }
    })
}

fn ros_type_code(kind: Kind) -> u8 {
    match kind {
        Kind::Bool => raw::ParameterType::BOOL,
        Kind::Int => raw::ParameterType::INTEGER,
        Kind::Double => raw::ParameterType::DOUBLE,
        Kind::String => raw::ParameterType::STRING,
        Kind::IntArray => raw::ParameterType::INTEGER_ARRAY,
        Kind::DoubleArray => raw::ParameterType::DOUBLE_ARRAY,
        Kind::StringArray => raw::ParameterType::STRING_ARRAY,
    }
}

/// Every node has `use_sim_time`; this one is the clock, so it stays false.
const USE_SIM_TIME: &str = "use_sim_time";

/// QoS profile of a topic of the table.
fn topic_qos(t: Io) -> QosProfile {
    let q = t.qos();
    qos(q.reliable, q.transient_local, q.depth)
}

/// The recording and the channel of each recorded topic.
struct Recording {
    recorder: Recorder,
    channels: [Option<usize>; 8],
}

struct ParameterServers {
    get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    get_types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

struct Outputs {
    mesh: Publisher<crate::msgs::DeformedMesh>,
    markers: Publisher<crate::msgs::MarkerArray>,
    fracture: Publisher<crate::msgs::FractureEvent>,
    contacts: Publisher<crate::msgs::ContactState>,
    diagnostics: Publisher<DiagnosticArray>,
    clock: Option<Publisher<Clock>>,
}

/// Counters and timing windows reported on `/diagnostics`.
#[derive(Default)]
struct Stats {
    step_ms: Vec<f64>,
    cg_iterations: Vec<usize>,
    cg_capped: u64,
    window_sim: f64,
    rejected: BTreeMap<&'static str, u64>,
    last_rejection: String,
    publish_failures: u64,
    steps: u64,
}

/// Node-level parameters read from the parameter table.
struct Settings {
    publish_rate: f64,
    real_time_factor: f64,
    paused: bool,
    stress_min: f64,
    stress_max: f64,
}

impl Settings {
    fn from(p: &Params) -> Result<Self, ConfigError> {
        Ok(Settings {
            publish_rate: p.f64("publish_rate")?,
            real_time_factor: p.f64("real_time_factor")?,
            paused: p.bool("paused")?,
            stress_min: p.f64("markers.stress_min")?,
            stress_max: p.f64("markers.stress_max")?,
        })
    }
}

struct Runner {
    node: Node,
    session: Session,
    params: Params,
    settings: Settings,
    outputs: Outputs,
    force_sub: Subscription<AppliedForce>,
    gripper_sub: Subscription<GripperState>,
    reset_srv: Server<TriggerRequest, TriggerResponse>,
    pause_srv: Server<SetBoolRequest, SetBoolResponse>,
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
    /// Readiness of the input subscriptions, for waking the pacing wait.
    poll: mio1::Poll,
    events: mio1::Events,
    input_ready: bool,
}

/// Runs the node until `stop` is set (SIGINT/SIGTERM in the binary).
pub fn run(setup: NodeSetup, stop: Arc<AtomicBool>) -> anyhow::Result<()> {
    let scene = config::Scene::from_params(&setup.params)?;
    let max_force = setup.params.f64("input.max_force")?;
    let mut session = Session::from_scene(&scene, setup.params_dir.as_deref(), max_force)?;
    let settings = Settings::from(&setup.params)?;
    session.set_publish_rate(settings.publish_rate);

    let context = Context::with_options(ContextOptions::new().domain_id(setup.domain_id))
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
            node.create_server(
                ServiceMapping::Enhanced,
                &resolve($rel)?,
                &ServiceTypeName::new($pkg, $ty),
                service_qos(),
                service_qos(),
            )
            .map_err(|e| anyhow::anyhow!("service {}: {e:?}", $rel))?
        }};
    }

    macro_rules! io {
        ($kind:ident, $io:expr) => {{
            let io: Io = $io;
            let (pkg, ty) = io.package_and_type();
            $kind!(io.name(), pkg, ty, topic_qos(io))
        }};
    }
    let publish_clock = setup.params.bool("publish_clock")?;
    let outputs = Outputs {
        mesh: io!(publisher, Io::Mesh),
        markers: io!(publisher, Io::Markers),
        fracture: io!(publisher, Io::Fracture),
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
    let recording = start_recording(&setup.params, publish_clock, &fqn, &resolve)?;
    let reset_srv = server!("~/reset", "std_srvs", "Trigger");
    let pause_srv = server!("~/pause", "std_srvs", "SetBool");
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
    poll.registry()
        .register(&mut force_sub, mio1::Token(0), mio1::Interest::READABLE)?;
    poll.registry()
        .register(&mut gripper_sub, mio1::Token(1), mio1::Interest::READABLE)?;
    let now = Instant::now();
    let mut runner = Runner {
        node,
        session,
        params: setup.params.clone(),
        settings,
        outputs,
        force_sub,
        gripper_sub,
        reset_srv,
        pause_srv,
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
        recording,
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
    let result = runner.run(&stop);
    runner.info("shutting down");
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
    /// Records `msg` on `io` at the current simulation time, if that topic is recorded.
    fn record<T: serde::Serialize>(&mut self, io: Io, msg: &T) {
        let Some(rec) = &self.recording else { return };
        let Some(ch) = rec.channels[io as usize] else { return };
        let t = (self.session.time() * 1e9).round() as u64;
        if let Err(e) = rec.recorder.record(ch, t, msg) {
            tracing::warn!("recording: {e}");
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
        self.publish_outputs(true);
        while !stop.load(Ordering::Relaxed) {
            let inputs = self.drain_inputs();
            self.serve();
            let now = Instant::now();
            if now.duration_since(self.window_start).as_secs_f64() >= DIAGNOSTICS_PERIOD {
                self.publish_diagnostics(now);
            }
            if self.settings.paused || self.halted.is_some() {
                for input in &inputs {
                    let r = self.session.apply(input);
                    self.note_input(input, r);
                }
                if now.duration_since(self.last_paused_publish).as_secs_f64() >= PAUSED_REPUBLISH {
                    self.publish_outputs(true);
                }
                std::thread::sleep(Duration::from_millis(2));
                self.anchor = (Instant::now(), self.session.time());
                continue;
            }
            self.tick(&inputs);
            self.pace();
        }
        Ok(())
    }

    /// Counts and logs a rejected input.
    fn note_input(&mut self, input: &Input, result: Result<Applied, InputError>) {
        if let Err(e) = result {
            let source = match input {
                Input::Force(_) => "applied_force",
                Input::Gripper(_) => "gripper",
            };
            self.reject(source, e.to_string());
        }
    }

    /// One tick of the session with the inputs received, and what it produced sent out.
    fn tick(&mut self, inputs: &[Input]) {
        let range = (self.settings.stress_min, self.settings.stress_max);
        let tick = self.session.tick(inputs, range);
        for (input, r) in inputs.iter().zip(tick.applied) {
            self.note_input(input, r);
        }
        let stepped = match tick.stepped {
            Ok(s) => s,
            Err(TickError::NonFinite) => {
                self.halted = Some(TickError::NonFinite.to_string());
                return;
            }
            Err(TickError::Step(e)) => {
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
        for e in stepped.fracture {
            self.info(&format!(
                "fracture: tet {} split vertex {} (new {}) at {:.3e} Pa; {} pieces",
                e.tet, e.split_vertex, e.new_vertex, e.principal_stress, e.pieces
            ));
            self.record(Io::Fracture, &e);
            if self.outputs.fracture.publish(e).is_err() {
                self.stats.publish_failures += 1;
            }
        }
        self.stats.step_ms.push(stepped.step_time.as_secs_f64() * 1e3);
        self.stats.steps += 1;
        self.last_energy = stepped.report.energy;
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
            self.record(Io::Clock, &c);
            if let Some(clock) = &self.outputs.clock
                && clock.publish(c).is_err()
            {
                self.stats.publish_failures += 1;
            }
        }
        if let Some(out) = stepped.outputs {
            self.send_outputs(out);
        }
    }

    /// Waits until the wall clock catches up with simulation time. An input that arrives
    /// while waiting is taken at once (the next step starts early) as long as that puts the
    /// simulation at most one step ahead of the wall clock: a reaction is one step away,
    /// and the average rate stays the requested one.
    fn pace(&mut self) {
        let rtf = self.settings.real_time_factor;
        if rtf <= 0.0 {
            return;
        }
        let period = self.session.sim().params().time_step / rtf;
        let (wall0, sim0) = self.anchor;
        let target = wall0 + Duration::from_secs_f64(((self.session.time() - sim0) / rtf).max(0.0));
        loop {
            let now = Instant::now();
            if now >= target {
                if (now - target).as_secs_f64() > MAX_LAG {
                    self.anchor = (now, self.session.time());
                }
                return;
            }
            let lead = (target - now).as_secs_f64();
            if self.input_ready && lead <= period {
                return;
            }
            // Sleep until the input may be taken (one period before the target) or the target.
            let wait = if self.input_ready { lead - period } else { lead };
            self.events.clear();
            let _ = self.poll.poll(&mut self.events, Some(Duration::from_secs_f64(wait)));
            if !self.events.is_empty() {
                self.input_ready = true;
            }
        }
    }

    /// Publishes `~/mesh`, and `~/stress_markers` too when `markers`.
    fn publish_outputs(&mut self, markers: bool) {
        self.last_paused_publish = Instant::now();
        let range = markers.then_some((self.settings.stress_min, self.settings.stress_max));
        match self.session.outputs(range) {
            Some(out) => self.send_outputs(out),
            None => self.halted = Some(TickError::NonFinite.to_string()),
        }
    }

    /// Records and publishes outputs; each message that cannot be published is counted.
    fn send_outputs(&mut self, out: session::Outputs) {
        self.last_paused_publish = Instant::now();
        self.record(Io::Mesh, &out.mesh);
        let mut failed = u64::from(self.outputs.mesh.publish(out.mesh).is_err());
        if let Some(m) = out.markers {
            self.record(Io::Markers, &m);
            failed += u64::from(self.outputs.markers.publish(m).is_err());
        }
        if let Some(c) = out.contacts {
            self.record(Io::Contacts, &c);
            failed += u64::from(self.outputs.contacts.publish(c).is_err());
        }
        self.stats.publish_failures += failed;
    }

    /// Takes the messages waiting on the input topics, each recorded as received (accepted or
    /// not: a replay rejects it the same way).
    fn drain_inputs(&mut self) -> Vec<Input> {
        self.input_ready = false;
        let mut inputs = Vec::new();
        for _ in 0..MAX_DRAIN {
            match self.force_sub.take() {
                Ok(Some((msg, _))) => {
                    self.record(Io::Force, &msg);
                    inputs.push(Input::Force(msg));
                }
                Ok(None) => break,
                Err(e) => self.reject("applied_force", format!("undecodable message: {e:?}")),
            }
        }
        for _ in 0..MAX_DRAIN {
            match self.gripper_sub.take() {
                Ok(Some((msg, _))) => {
                    self.record(Io::Gripper, &msg);
                    inputs.push(Input::Gripper(msg));
                }
                Ok(None) => break,
                Err(e) => self.reject("gripper", format!("undecodable message: {e:?}")),
            }
        }
        inputs
    }

    fn serve(&mut self) {
        while let Ok(Some((id, _))) = self.reset_srv.receive_request() {
            self.session.reset();
            self.halted = None;
            self.publish_outputs(true);
            let message = format!("back to the rest shape at t = {:.6} s", self.session.time());
            self.info(&format!("reset: {message}"));
            let _ = self
                .reset_srv
                .send_response(id, TriggerResponse { success: true, message });
        }
        while let Ok(Some((id, req))) = self.pause_srv.receive_request() {
            let r = self.set_parameters(&[("paused".to_string(), ParameterValue::Boolean(req.data))]);
            let resp = match r {
                Ok(()) => SetBoolResponse {
                    success: true,
                    message: if req.data { "paused" } else { "running" }.into(),
                },
                Err(reason) => SetBoolResponse {
                    success: false,
                    message: reason,
                },
            };
            let _ = self.pause_srv.send_response(id, resp);
        }
        while let Ok(Some((id, req))) = self.param_srv.get.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| raw::ParameterValue::from(self.value_of(n)))
                .collect();
            let _ = self
                .param_srv
                .get
                .send_response(id, rcl::GetParametersResponse { values });
        }
        while let Ok(Some((id, req))) = self.param_srv.get_types.receive_request() {
            let values = req
                .names
                .iter()
                .map(|n| ParameterValue::to_parameter_type_raw(&self.value_of(n)))
                .collect();
            let _ = self
                .param_srv
                .get_types
                .send_response(id, rcl::GetParameterTypesResponse { values });
        }
        while let Ok(Some((id, req))) = self.param_srv.set.receive_request() {
            let results = req
                .parameter
                .into_iter()
                .map(|p| {
                    let p = ros2_client::Parameter::from(p);
                    raw::SetParametersResult::from(self.set_parameters(&[(p.name, p.value)]))
                })
                .collect();
            let _ = self
                .param_srv
                .set
                .send_response(id, rcl::SetParametersResponse { results });
        }
        while let Ok(Some((id, req))) = self.param_srv.set_atomically.receive_request() {
            let changes: Vec<(String, ParameterValue)> = req
                .parameter
                .into_iter()
                .map(|p| {
                    let p = ros2_client::Parameter::from(p);
                    (p.name, p.value)
                })
                .collect();
            let result = raw::SetParametersResult::from(self.set_parameters(&changes));
            let _ = self
                .param_srv
                .set_atomically
                .send_response(id, rcl::SetParametersAtomicallyResponse { result });
        }
        while let Ok(Some((id, req))) = self.param_srv.list.receive_request() {
            let result = list_parameters(&req.prefixes, req.depth);
            let _ = self
                .param_srv
                .list
                .send_response(id, rcl::ListParametersResponse { result });
        }
        while let Ok(Some((id, req))) = self.param_srv.describe.receive_request() {
            let values = req.names.iter().map(|n| describe(n)).collect();
            let _ = self
                .param_srv
                .describe
                .send_response(id, rcl::DescribeParametersResponse { values });
        }
    }

    fn value_of(&self, name: &str) -> ParameterValue {
        if name == USE_SIM_TIME {
            return ParameterValue::Boolean(false);
        }
        self.params.get(name).map(to_ros).unwrap_or(ParameterValue::NotSet)
    }

    /// Applies parameter changes all together, or none with the reason.
    fn set_parameters(&mut self, changes: &[(String, ParameterValue)]) -> Result<(), String> {
        let r = self.try_set_parameters(changes);
        if let Err(reason) = &r {
            self.reject("parameters", reason.clone());
        }
        r
    }

    fn try_set_parameters(&mut self, changes: &[(String, ParameterValue)]) -> Result<(), String> {
        let mut p = self.params.clone();
        for (name, value) in changes {
            if name == USE_SIM_TIME {
                return Err(format!(
                    "'{USE_SIM_TIME}' is read-only: this node is the clock (see publish_clock)"
                ));
            }
            let spec = spec_of(name).map_err(|e| e.to_string())?;
            let v = from_ros(name, value)?;
            p.set_value(name, v).map_err(|e| e.to_string())?;
            if !spec.runtime && p.get(name) != self.params.get(name) {
                return Err(format!(
                    "'{name}' cannot change while the node runs; restart it with -p {name}:=<value> or a parameter file"
                ));
            }
        }
        let sim = config::sim_params(&p).map_err(|e| e.to_string())?;
        let settings = Settings::from(&p).map_err(|e| e.to_string())?;
        self.session.sim_mut().set_params(sim).map_err(|e| e.to_string())?;
        self.session.max_force = p.f64("input.max_force").map_err(|e| e.to_string())?;
        if settings.real_time_factor != self.settings.real_time_factor || settings.paused != self.settings.paused {
            self.anchor = (Instant::now(), self.session.time());
        }
        if settings.publish_rate != self.settings.publish_rate {
            self.session.set_publish_rate(settings.publish_rate);
        }
        if !settings.paused && self.halted.is_some() {
            // Resuming after a failed step: try again (e.g. with a smaller time step).
            self.halted = None;
        }
        self.settings = settings;
        for (name, _) in changes {
            let v = to_ros(p.get(name).expect("just set"));
            if let Err(e) = self.node.set_parameter(name, v) {
                tracing::debug!("parameter mirror {name}: {e}");
            }
        }
        self.params = p;
        self.info(&format!(
            "parameters set: {}",
            changes.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
        ));
        Ok(())
    }

    fn publish_diagnostics(&mut self, now: Instant) {
        let wall = now.duration_since(self.window_start).as_secs_f64();
        let sim_dt = self.session.time() - self.stats.window_sim;
        let mut step_ms = std::mem::take(&mut self.stats.step_ms);
        step_ms.sort_by(f64::total_cmp);
        let median = step_ms.get(step_ms.len() / 2).copied().unwrap_or(0.0);
        let max = step_ms.last().copied().unwrap_or(0.0);
        let cg = std::mem::take(&mut self.stats.cg_iterations);
        let cg_mean = if cg.is_empty() {
            0.0
        } else {
            cg.iter().sum::<usize>() as f64 / cg.len() as f64
        };
        let rtf = sim_dt / wall;
        let target = self.settings.real_time_factor;
        let rejected_total: u64 = self.stats.rejected.values().sum();
        let (level, message) = if let Some(h) = &self.halted {
            (DiagnosticStatus::ERROR, h.clone())
        } else if self.settings.paused {
            (DiagnosticStatus::OK, "paused".to_string())
        } else if target > 0.0 && rtf < 0.9 * target {
            (
                DiagnosticStatus::WARN,
                format!("slower than requested: real-time factor {rtf:.3} of {target}"),
            )
        } else if let Some(n) = self.recording.as_ref().map(|r| r.recorder.dropped()).filter(|n| *n > 0) {
            (
                DiagnosticStatus::WARN,
                format!("the recorder fell behind: {n} messages were not recorded"),
            )
        } else if self.stats.cg_capped > 0 {
            (
                DiagnosticStatus::WARN,
                format!("{} steps hit solver.cg_max_iterations", self.stats.cg_capped),
            )
        } else {
            (DiagnosticStatus::OK, "running".to_string())
        };
        let sim = self.session.sim();
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        let mut values = vec![
            kv("sim_time_s", format!("{:.6}", self.session.time())),
            kv("steps", self.stats.steps.to_string()),
            kv("step_time_median_ms", format!("{median:.4}")),
            kv("step_time_max_ms", format!("{max:.4}")),
            kv("steps_in_window", step_ms.len().to_string()),
            kv("cg_iterations_mean", format!("{cg_mean:.2}")),
            kv("cg_iterations_max", cg.iter().max().copied().unwrap_or(0).to_string()),
            kv("cg_capped_steps", self.stats.cg_capped.to_string()),
            kv("real_time_factor", format!("{rtf:.4}")),
            kv("real_time_factor_target", format!("{target}")),
            kv("kinetic_energy_J", format!("{:.6e}", self.last_energy.kinetic)),
            kv("elastic_energy_J", format!("{:.6e}", self.last_energy.elastic)),
            kv("vertices", sim.positions().len().to_string()),
            kv("tets", sim.mesh().num_tets().to_string()),
            kv("force_slots", self.session.slots().len().to_string()),
            kv("colliders", sim.collider_names().count().to_string()),
            kv(
                "contact_vertices",
                sim.collider_loads().iter().map(|l| l.count).sum::<u32>().to_string(),
            ),
            kv(
                "max_penetration_m",
                format!(
                    "{:.3e}",
                    sim.collider_loads()
                        .iter()
                        .map(|l| l.max_penetration)
                        .fold(0.0, f64::max)
                ),
            ),
            kv("paused", self.settings.paused.to_string()),
            kv("rejected_inputs", rejected_total.to_string()),
        ];
        for source in ["applied_force", "gripper", "parameters"] {
            values.push(kv(
                &format!("rejected_{source}"),
                self.stats.rejected.get(source).copied().unwrap_or(0).to_string(),
            ));
        }
        values.push(kv("last_rejection", self.stats.last_rejection.clone()));
        values.push(kv("publish_failures", self.stats.publish_failures.to_string()));
        if let Some(rec) = &self.recording {
            values.push(kv("record_dropped", rec.recorder.dropped().to_string()));
        }
        let msg = DiagnosticArray {
            header: Header {
                stamp: Time::from_seconds(self.session.time()),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: format!("{}: simulation", ros2_client::rosout::RosoutRaw::base_name(&self.node)),
                message,
                hardware_id: self.node.fully_qualified_name(),
                values,
            }],
        };
        self.record(Io::Diagnostics, &msg);
        if self.outputs.diagnostics.publish(msg).is_err() {
            self.stats.publish_failures += 1;
        }
        self.stats.cg_capped = 0;
        self.stats.window_sim = self.session.time();
        self.window_start = now;
    }
}

/// Starts the recording of `record` (a directory; empty = none) with the topics of
/// `record_topics` (empty = all; names as `mesh`, `~/mesh` or fully qualified).
fn start_recording(
    params: &Params,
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
    let mut channels = [None; 8];
    let mut matched = vec![false; wanted.len()];
    for io in Io::ALL {
        if io == Io::Clock && !publish_clock {
            continue;
        }
        let rel = io.name();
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
        channels[io as usize] = Some(specs.len());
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
            Io::ALL.map(|io| io.name()).join(", ")
        );
    }
    let recorder = Recorder::start(
        std::path::Path::new(dir),
        specs,
        crate::record::QUEUE_CAPACITY,
        &format!("ductile {}", env!("CARGO_PKG_VERSION")),
    )
    .map_err(|e| anyhow::anyhow!("parameter 'record': {e}"))?;
    Ok(Some(Recording { recorder, channels }))
}

/// `list_parameters` with rclcpp's semantics (prefixes, depth; 0 = unlimited).
fn list_parameters(prefixes: &[String], depth: u64) -> rcl::ListParametersResult {
    let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
    let mut result = rcl::ListParametersResult {
        names: vec![],
        prefixes: vec![],
    };
    let names = std::iter::once(USE_SIM_TIME).chain(param_specs().iter().map(|s| s.name));
    for name in names {
        let all = prefixes.is_empty() && within(name);
        let matched = prefixes.iter().any(|prefix| {
            name == prefix
                || name
                    .strip_prefix(prefix.as_str())
                    .and_then(|rest| rest.strip_prefix('.'))
                    .is_some_and(|rest| within(&format!(".{rest}")))
        });
        if all || matched {
            result.names.push(name.to_string());
            if let Some((ns, _)) = name.rsplit_once('.')
                && !result.prefixes.iter().any(|p| p == ns)
            {
                result.prefixes.push(ns.to_string());
            }
        }
    }
    result
}

/// The descriptor of a parameter: description with unit, range, constraints, read-only flag.
fn describe(name: &str) -> raw::ParameterDescriptor {
    let empty = |name: &str, ty: u8, description: &str, read_only: bool| raw::ParameterDescriptor {
        name: name.into(),
        r#type: ty,
        description: description.into(),
        additional_constraints: String::new(),
        read_only,
        dynamic_typing: false,
        floating_point_range: vec![],
        integer_range: vec![],
    };
    if name == USE_SIM_TIME {
        return empty(
            name,
            raw::ParameterType::BOOL,
            "this node is the clock: it publishes simulation time itself (publish_clock)",
            true,
        );
    }
    let Ok(spec) = spec_of(name) else {
        return empty(name, raw::ParameterType::NOT_SET, "unknown parameter", true);
    };
    let mut d = empty(name, ros_type_code(spec.kind()), &spec.described(), !spec.runtime);
    let mut constraints = Vec::new();
    if let Some((lo, hi)) = spec.range {
        match spec.kind() {
            Kind::Int | Kind::IntArray => d.integer_range.push(raw::IntegerRange {
                from_value: lo as i64,
                to_value: hi as i64,
                step: 0,
            }),
            _ => d.floating_point_range.push(raw::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            }),
        }
    }
    if let Some(n) = spec.len {
        constraints.push(format!("exactly {n} elements"));
    }
    if !spec.choices.is_empty() {
        constraints.push(format!("one of: {}", spec.choices.join(", ")));
    }
    if !spec.runtime {
        constraints.push("fixed while the node runs: set it in the parameter file or with -p".into());
    } else {
        constraints.push("takes effect between two steps".into());
    }
    d.additional_constraints = constraints.join("; ");
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_listed_and_described() {
        let all = list_parameters(&[], 0);
        assert_eq!(all.names.len(), param_specs().len() + 1);
        // rclcpp counts the separator after the prefix: depth 2 = the prefix's direct children.
        let solver = list_parameters(&["solver".into()], 2);
        assert!(
            solver.names.iter().all(|n| n.starts_with("solver.")),
            "{:?}",
            solver.names
        );
        assert!(solver.names.contains(&"solver.time_step".to_string()));
        let d = describe("material.poisson_ratio");
        assert!(!d.read_only && d.floating_point_range.len() == 1);
        assert!(describe("mesh.file").read_only);
        assert_eq!(describe("nonexistent").r#type, raw::ParameterType::NOT_SET);
    }
}
