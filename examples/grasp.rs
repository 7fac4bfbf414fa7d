//! Drives a grasp on a running ductile node: two box fingers close on the object, squeeze it
//! and lift it 5 cm, then hold; prints the contact wrenches from `~/contacts` as it goes.
//!
//! ```text
//! cargo run --release -- --ros-args --params-file config/grasp_demo.yaml   # terminal 1
//! cargo run --release --example grasp                                      # terminal 2
//! cargo run --release --example grasp -- --node /ductile --lift 0.05 --friction 0.0
//! cargo run --release -- --ros-args --params-file config/two_objects_demo.yaml   # two objects:
//! cargo run --release --example grasp -- --object soft                       # pick one
//! ```
//!
//! The fingers are sized and placed from the object's current bounding box — of the user's
//! surface (`~/surface`) when the object was loaded from one (`config/mug_demo.yaml`: add
//! `--squeeze 0.03`), else of `~/mesh` — and face each other along x. The poses are published once, as waypoints stamped on the
//! node's simulation timeline (read from `~/mesh`), so the node moves the fingers smoothly.

use clap::Parser;
use ductile::colliders::{ParallelGripper, mesh_bounds};
use ductile::msgs::{ContactState, DeformedMesh, GripperState};
use ductile::node::qos;
use ductile::topics::NodeTopic;
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};
use std::time::{Duration, Instant};

#[derive(Parser)]
struct Args {
    /// Fully qualified name of the ductile node.
    #[arg(long, default_value = "/ductile")]
    node: String,
    /// How far to lift [m].
    #[arg(long, default_value_t = 0.05)]
    lift: f64,
    /// Finger friction coefficient (negative = the node's contact.friction).
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    friction: f64,
    /// How much the fingers close past touching, as a fraction of the object's width.
    #[arg(long, default_value_t = 0.012)]
    squeeze: f64,
    /// How long to report after the lift [s of simulation time].
    #[arg(long, default_value_t = 2.0)]
    hold: f64,
    /// The object to pick, in a scene of named objects (its `~/NAME/mesh`); empty = the
    /// scene's one object (`~/mesh`).
    #[arg(long, default_value = "")]
    object: String,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let domain = ductile::node::domain_id_from_env()?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow::anyhow!("cannot start DDS on domain {domain}: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", "ductile_grasp_example").map_err(|e| anyhow::anyhow!("{e:?}"))?,
            NodeOptions::new().enable_rosout(false).start_parameter_services(false),
        )
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let spin = std::thread::spawn(move || futures::executor::block_on(spinner.spin()));

    let topic = |node: &ros2_client::Node, t: NodeTopic| -> anyhow::Result<_> {
        let (pkg, ty) = t.package_and_type();
        let q = t.qos();
        let of = if t.per_object() && !args.object.is_empty() {
            format!("{}/", args.object)
        } else {
            String::new()
        };
        let name = format!(
            "{}/{of}{}",
            args.node.trim_end_matches('/'),
            t.name().trim_start_matches("~/")
        );
        let profile = qos(q.reliable, q.transient_local, q.depth);
        let topic = node
            .create_topic(
                &Name::parse(&name).map_err(|e| anyhow::anyhow!("{name}: {e:?}"))?,
                MessageTypeName::new(pkg, ty),
                &profile,
            )
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        Ok((topic, profile))
    };
    let (t, q) = topic(&node, NodeTopic::Mesh)?;
    let mesh = node
        .create_subscription::<DeformedMesh>(&t, Some(q))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let (t, q) = topic(&node, NodeTopic::Surface)?;
    let surface = node
        .create_subscription::<DeformedMesh>(&t, Some(q))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let (t, q) = topic(&node, NodeTopic::Contacts)?;
    let contacts = node
        .create_subscription::<ContactState>(&t, Some(q))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let (t, q) = topic(&node, NodeTopic::Gripper)?;
    let gripper = node
        .create_publisher::<GripperState>(&t, Some(q))
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;

    let of = if args.object.is_empty() {
        String::new()
    } else {
        format!("{}/", args.object)
    };
    println!(
        "waiting for {}/{of}mesh and a subscriber of {}/gripper …",
        args.node, args.node
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    let first = loop {
        if let Ok(Some((m, _))) = mesh.take()
            && gripper.get_subscription_count(&node) > 0
        {
            break m;
        }
        anyhow::ensure!(Instant::now() < deadline, "no ductile node found at {}", args.node);
        std::thread::sleep(Duration::from_millis(10));
    };
    // A node meshing a user's surface publishes it along with ~/mesh: its bounds are the
    // object's real shape (the grid cells stick out of it by up to half a cell).
    let mut shape = None;
    let wait = Instant::now() + Duration::from_millis(500);
    while shape.is_none() && Instant::now() < wait {
        if let Ok(Some((m, _))) = surface.take() {
            shape = Some(m);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let (lo, hi) = mesh_bounds(shape.as_ref().unwrap_or(&first));
    let centre = (lo + hi) / 2.0;
    let size = hi - lo;
    let t0 = first.header.stamp.seconds() + 0.1;
    let (_, plan) = ParallelGripper::grasp(lo, hi, t0, args.lift, args.squeeze, args.friction);
    for state in plan {
        gripper.publish(state).map_err(|e| anyhow::anyhow!("publish: {e:?}"))?;
    }
    println!(
        "object {:.3} x {:.3} x {:.3} m at ({:.3}, {:.3}, {:.3}); closing at t = {:.2} s, lifting {:.3} m by t = {:.2} s",
        size.x,
        size.y,
        size.z,
        centre.x,
        centre.y,
        centre.z,
        t0 + 0.5,
        args.lift,
        t0 + 1.8
    );
    let end = t0 + 1.8 + args.hold;
    let mut next_print = 0.0;
    let mut rise = 0.0;
    let deadline = Instant::now() + Duration::from_secs_f64(60.0 + end);
    loop {
        while let Ok(Some((m, _))) = mesh.take() {
            let (l, h) = mesh_bounds(&m);
            rise = (l.z + h.z) / 2.0 - centre.z;
        }
        if let Ok(Some((c, _))) = contacts.take() {
            let t = c.header.stamp.seconds();
            if t >= next_print {
                next_print = t + 0.25;
                let parts: Vec<String> = c
                    .colliders
                    .iter()
                    .map(|k| {
                        let f = &k.wrench.force;
                        format!(
                            "{} F=({:+.3}, {:+.3}, {:+.3}) N n={} pen={:.3} mm",
                            k.name,
                            f.x,
                            f.y,
                            f.z,
                            k.contact_count,
                            k.max_penetration * 1e3
                        )
                    })
                    .collect();
                println!("t={t:6.2} s  object rise {:+.4} m | {}", rise, parts.join(" | "));
            }
            if t >= end {
                break;
            }
        }
        anyhow::ensure!(Instant::now() < deadline, "the node stopped publishing ~/contacts");
        std::thread::sleep(Duration::from_millis(2));
    }
    node.stop_spinner();
    let _ = spin.join();
    Ok(())
}
