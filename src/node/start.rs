//! Start-up: the scene imported, DDS, the node's topics, services and parameters, the live
//! view and the recording made, then the serving loop run until it is told to stop.

use super::*;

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
