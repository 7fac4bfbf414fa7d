//! In-process node and DDS test client (a separate ros2-client Context on the same domain).
//! Each test gives its node its own namespace, so parallel tests do not see each other.

use ductile::config::Params;
use ductile::msgs::{AppliedForce, GripperState};
use ductile::msgs::{DiagnosticArray, DiagnosticStatus};
pub use ductile::node::qos;
use ductile::node::{NodeSetup, run};
use ros2_client::{
    Client as ServiceClient, Context, ContextOptions, Message, MessageTypeName, Name, Node, NodeName, NodeOptions,
    Publisher, QosProfile, ServiceMapping, ServiceTypeName, Subscription,
};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// DDS domain of the tests (`DUCTILE_TEST_DOMAIN`, default 73, away from a user's domain 0).
pub fn test_domain() -> u16 {
    std::env::var("DUCTILE_TEST_DOMAIN")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(73)
}

/// A node running the loop on its own thread until dropped.
pub struct TestNode {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<anyhow::Result<()>>>,
    /// Fully qualified node name, e.g. `/t_force/ductile`.
    pub fqn: String,
}

impl TestNode {
    /// The default scene with `overrides` (`name:=value`) in namespace `/ns`.
    pub fn start(ns: &str, overrides: &[&str]) -> Self {
        let mut params = Params::defaults();
        for o in overrides {
            params.apply_override(o).unwrap();
        }
        Self::start_with(ns, params)
    }

    pub fn start_with(ns: &str, params: Params) -> Self {
        Self::start_remapped(ns, params, vec![])
    }

    pub fn start_remapped(ns: &str, params: Params, remaps: Vec<(String, String)>) -> Self {
        let setup = NodeSetup {
            params,
            params_dir: None,
            name: "ductile".into(),
            namespace: format!("/{ns}"),
            domain_id: test_domain(),
            remaps,
            security: None,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::spawn(move || run(setup, s, || {}));
        TestNode {
            stop,
            thread: Some(thread),
            fqn: format!("/{ns}/ductile"),
        }
    }

    /// Stops the node and returns what its loop returned.
    pub fn stop(mut self) -> anyhow::Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().expect("node thread panicked")
    }
}

impl Drop for TestNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A DDS participant of its own with a spinning node.
pub struct TestClient {
    pub node: Node,
    spin: Option<JoinHandle<()>>,
    _context: Context,
}

impl TestClient {
    pub fn new(ns: &str) -> Self {
        let context = Context::with_options(ContextOptions::new().domain_id(test_domain())).unwrap();
        let mut node = context
            .new_node(
                NodeName::new(&format!("/{ns}"), "tester").unwrap(),
                NodeOptions::new().enable_rosout(false).start_parameter_services(false),
            )
            .unwrap();
        let spinner = node.spinner().unwrap();
        let spin = std::thread::spawn(move || {
            let _ = futures::executor::block_on(spinner.spin());
        });
        TestClient {
            node,
            spin: Some(spin),
            _context: context,
        }
    }

    fn topic(&mut self, full: &str, ty: &str, q: &QosProfile) -> ros2_client::dds::rustdds::Topic {
        let (pkg, name) = ty.split_once('/').unwrap();
        self.node
            .create_topic(&Name::parse(full).unwrap(), MessageTypeName::new(pkg, name), q)
            .unwrap()
    }

    pub fn subscribe<T: serde::de::DeserializeOwned + 'static>(
        &mut self,
        full: &str,
        ty: &str,
        q: QosProfile,
    ) -> Subscription<T> {
        let t = self.topic(full, ty, &q);
        self.node.create_subscription(&t, Some(q)).unwrap()
    }

    /// A publisher, returned once the node's subscription has matched it.
    pub fn publisher<T: serde::Serialize>(&mut self, full: &str, ty: &str, q: QosProfile) -> Publisher<T> {
        let t = self.topic(full, ty, &q);
        let p: Publisher<T> = self.node.create_publisher(&t, Some(q)).unwrap();
        wait_until(&format!("a subscriber of {full}"), Duration::from_secs(20), || {
            (p.get_subscription_count(&self.node) > 0).then_some(())
        });
        p
    }

    /// Publishers of the node's two inputs, matched.
    pub fn input_publishers(&mut self, fqn: &str) -> (Publisher<AppliedForce>, Publisher<GripperState>) {
        let f = self.publisher(
            &format!("{fqn}/applied_force"),
            "ductile_msgs/AppliedForce",
            qos(true, false, 100),
        );
        let g = self.publisher(
            &format!("{fqn}/gripper"),
            "ductile_msgs/GripperState",
            qos(true, false, 10),
        );
        (f, g)
    }

    pub fn service<Req: Message + Clone + 'static, Resp: Message + 'static>(
        &mut self,
        full: &str,
        ty: &str,
    ) -> ServiceClient<Req, Resp> {
        let (pkg, name) = ty.split_once('/').unwrap();
        let q = qos(true, false, 10);
        let c = self
            .node
            .create_client::<Req, Resp>(
                ServiceMapping::Enhanced,
                &Name::parse(full).unwrap(),
                &ServiceTypeName::new(pkg, name),
                q.clone(),
                q,
            )
            .unwrap();
        let (tx, rx) = futures::channel::oneshot::channel::<()>();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs(20));
            let _ = tx.send(());
        });
        let matched = futures::executor::block_on(async {
            let wait = c.wait_for_service(&self.node);
            futures::pin_mut!(wait);
            matches!(
                futures::future::select(wait, rx).await,
                futures::future::Either::Left(_)
            )
        });
        assert!(matched, "service {full} not found within 20 s");
        c
    }
}

impl Drop for TestClient {
    fn drop(&mut self) {
        self.node.stop_spinner();
        if let Some(s) = self.spin.take() {
            let _ = s.join();
        }
    }
}

/// Calls a service and waits for its response.
pub fn call<Req: Message + Clone + 'static, Resp: Message + 'static>(c: &ServiceClient<Req, Resp>, req: Req) -> Resp {
    let id = c.send_request(req).expect("send request");
    wait_until("a service response", Duration::from_secs(20), || {
        match c.receive_response() {
            Ok(Some((rid, resp))) if rid == id => Some(resp),
            _ => None,
        }
    })
}

/// Polls `f` every 50 µs until it gives a value; panics after `timeout` naming `what`.
pub fn wait_until<T>(what: &str, timeout: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let end = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < end, "timed out after {timeout:?} waiting for {what}");
        std::thread::sleep(Duration::from_micros(50));
    }
}

/// Every message waiting in `sub`, oldest first.
pub fn drain<T: serde::de::DeserializeOwned + 'static>(sub: &Subscription<T>) -> Vec<T> {
    let mut out = Vec::new();
    while let Ok(Some((m, _))) = sub.take() {
        out.push(m);
    }
    out
}

/// The values of the node's `/diagnostics` status in `msg` (`None`: another node's).
pub fn diagnostics_of(msg: &DiagnosticArray, fqn: &str) -> Option<(u8, BTreeMap<String, String>)> {
    let s: &DiagnosticStatus = msg.status.iter().find(|s| s.hardware_id == fqn)?;
    Some((
        s.level,
        s.values.iter().map(|kv| (kv.key.clone(), kv.value.clone())).collect(),
    ))
}
