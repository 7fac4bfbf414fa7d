//! Plays robot_state_publisher for the two-finger gripper of `data/robots/`: publishes its URDF
//! on `/robot_description` (reliable, transient local, depth 1), its fixed joint on
//! `/tf_static` (reliable, transient local) and its moving joints on `/tf` at 100 Hz, stamped
//! with wall-clock ROS time, along a reach–close–lift–carry path
//! ([`ductile::robot::demo`]). The node turns the URDF's collision elements into colliders
//! that follow those frames; this prints what its fingers feel (`~/contacts`) and where the
//! block is (`~/mesh`).
//!
//! ```text
//! cargo run --release -- --ros-args --params-file config/robot_demo.yaml   # terminal 1
//! cargo run --release --example robot                                      # terminal 2
//! cargo run --release -- --ros-args --params-file config/cable_demo.yaml   # or: the cable
//! cargo run --release --example robot -- --swing 6                         # swung by the hand
//! ```

use clap::Parser;
use ductile::msgs::{ContactState, DeformedMesh, StringMsg, TFMessage};
use ductile::node::qos;
use ductile::robot::demo;
use ductile::tf::stamped;
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Parser)]
struct Args {
    /// Fully qualified name of the ductile node (for its ~/contacts and ~/mesh).
    #[arg(long, default_value = "/ductile")]
    node: String,
    /// How long to hold the block after the carry [s].
    #[arg(long, default_value_t = 1.5)]
    hold: f64,
    /// The cable demo instead (`config/cable_demo.yaml`): only the hand frame, swinging the
    /// cable it holds, for this long [s]; no URDF.
    #[arg(long)]
    swing: Option<f64>,
}

fn ros_now() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let domain = ductile::node::domain_id_from_env()?;
    let context = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow::anyhow!("cannot start DDS on domain {domain}: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", "robot_state_publisher").map_err(|e| anyhow::anyhow!("{e:?}"))?,
            NodeOptions::new().enable_rosout(false).start_parameter_services(false),
        )
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let spin = std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    let e = |e| anyhow::anyhow!("{e:?}");
    let topic = |node: &mut ros2_client::Node, name: &str, pkg: &str, ty: &str, q: &ros2_client::QosProfile| {
        node.create_topic(
            &Name::parse(name).map_err(|x| anyhow::anyhow!("{name}: {x:?}"))?,
            MessageTypeName::new(pkg, ty),
            q,
        )
        .map_err(|x| anyhow::anyhow!("{x:?}"))
    };
    let latched = qos(true, true, 1);
    let t = topic(&mut node, "/robot_description", "std_msgs", "String", &latched)?;
    let description = node
        .create_publisher::<StringMsg>(&t, Some(latched.clone()))
        .map_err(e)?;
    let t = topic(&mut node, "/tf_static", "tf2_msgs", "TFMessage", &latched)?;
    let tf_static = node
        .create_publisher::<TFMessage>(&t, Some(latched.clone()))
        .map_err(e)?;
    let dynamic = qos(true, false, 100);
    let t = topic(&mut node, "/tf", "tf2_msgs", "TFMessage", &dynamic)?;
    let tf = node.create_publisher::<TFMessage>(&t, Some(dynamic)).map_err(e)?;
    let base = args.node.trim_end_matches('/');
    let q = qos(true, false, 10);
    let t = topic(
        &mut node,
        &format!("{base}/contacts"),
        "ductile_msgs",
        "ContactState",
        &q,
    )?;
    let contacts = node.create_subscription::<ContactState>(&t, Some(q)).map_err(e)?;
    let q = qos(true, false, 1);
    let t = topic(&mut node, &format!("{base}/mesh"), "ductile_msgs", "DeformedMesh", &q)?;
    let mesh = node.create_subscription::<DeformedMesh>(&t, Some(q)).map_err(e)?;

    if args.swing.is_none() {
        description
            .publish(StringMsg {
                data: demo::URDF.into(),
            })
            .map_err(|x| anyhow::anyhow!("{x:?}"))?;
    }
    tf_static
        .publish(TFMessage {
            transforms: vec![stamped("hand", "palm", ros_now(), &demo::palm())],
        })
        .map_err(|x| anyhow::anyhow!("{x:?}"))?;
    println!("waiting for a subscriber of /tf (the node) …");
    let deadline = Instant::now() + Duration::from_secs(30);
    while tf.get_subscription_count(&node) == 0 {
        anyhow::ensure!(Instant::now() < deadline, "no node subscribes to /tf");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Past the first samples after matching, which a new reader may miss.
    std::thread::sleep(Duration::from_millis(300));
    let start = Instant::now();
    let end = args.swing.unwrap_or(3.5 + args.hold);
    let (mut bottom0, mut next_print) = (None, 0.0);
    let mut next = start;
    loop {
        let t = start.elapsed().as_secs_f64();
        if t > end {
            break;
        }
        let now = ros_now();
        let transforms = match args.swing {
            Some(_) => vec![stamped("world", "hand", now, &demo::swing_at(t))],
            None => demo::joints_at(t)
                .iter()
                .map(|(a, b, p)| stamped(a, b, now, p))
                .collect(),
        };
        tf.publish(TFMessage { transforms })
            .map_err(|x| anyhow::anyhow!("{x:?}"))?;
        let mut last_mesh = None;
        while let Ok(Some((m, _))) = mesh.take() {
            last_mesh = Some(m);
        }
        let mut last_contacts = None;
        while let Ok(Some((c, _))) = contacts.take() {
            last_contacts = Some(c);
        }
        if let (Some(m), Some(c)) = (&last_mesh, &last_contacts)
            && args.swing.is_some()
            && t >= next_print
        {
            next_print = t + 0.25;
            let n = m.positions.len() / 3;
            let far = (0..n)
                .max_by(|&a, &b| m.positions[3 * a].total_cmp(&m.positions[3 * b]))
                .unwrap_or(0);
            let held = c.colliders.iter().find(|c| c.name.starts_with("attachment/"));
            println!(
                "t={t:5.2} s  hand y {:+.4} m | far end y {:+.4} z {:+.4} m | {}",
                demo::swing_at(t).translation.vector.y,
                m.positions[3 * far + 1],
                m.positions[3 * far + 2],
                held.map_or("not attached yet".into(), |h| format!(
                    "{} F=({:+.2}, {:+.2}, {:+.2}) N, {} vertices, farthest {:.3} mm from its place",
                    h.name,
                    h.wrench.force.x,
                    h.wrench.force.y,
                    h.wrench.force.z,
                    h.contact_count,
                    h.max_penetration * 1e3
                ))
            );
        }
        if let (Some(m), Some(c)) = (last_mesh, last_contacts)
            && args.swing.is_none()
            && t >= next_print
        {
            next_print = t + 0.25;
            // The mean of the vertices: the block's middle, whatever way it tilts in the grasp.
            let n = (m.positions.len() / 3).max(1) as f64;
            let mean = |k: usize| m.positions.iter().skip(k).step_by(3).map(|&x| x as f64).sum::<f64>() / n;
            let (z, y) = (mean(2), mean(1));
            let z0 = *bottom0.get_or_insert(z);
            let fingers: Vec<String> = c
                .colliders
                .iter()
                .filter(|c| c.name.ends_with("finger"))
                .map(|c| {
                    let f = &c.wrench.force;
                    format!(
                        "{} F=({:+.2}, {:+.2}, {:+.2}) N n={}",
                        c.name, f.x, f.y, f.z, c.contact_count
                    )
                })
                .collect();
            println!(
                "t={t:5.2} s  block rise {:+.4} m, y {y:+.4} m | {}",
                z - z0,
                fingers.join(" | ")
            );
        }
        next += Duration::from_millis(10);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    node.stop_spinner();
    let _ = spin.join();
    Ok(())
}
