//! Writes the robot demo's inputs as a bag, headless, for `ductile replay` (the README's
//! picture): the gripper's URDF on `/robot_description`, its palm joint on `/tf_static` and its
//! moving joints on `/tf` every 10 ms along [`ductile::robot::demo::joints_at`] until OUT_S
//! seconds (default 4.5), stamped with simulation time (replay it with `-p clock:=sim`).
//!
//! ```text
//! cargo run --release --example robot_bag -- /tmp/robot_inputs
//! cargo run --release -- replay /tmp/robot_inputs --params-file config/robot_demo.yaml -p clock:=sim --fast --out /tmp/robot
//! cargo run --release -- render /tmp/robot --out robot.png
//! ```

use ductile::msgs::{GripperState, StringMsg, TFMessage};
use ductile::record::{Recorder, TopicSpec};
use ductile::robot::demo;
use ductile::tf::stamped;
use ductile::topics::NodeTopic;

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args.next().expect("usage: robot_bag OUT [SECONDS]");
    let until: f64 = args.next().map_or(4.5, |s| s.parse().expect("SECONDS: a number"));
    let topic = |t: NodeTopic| TopicSpec {
        name: match t.name().strip_prefix("~/") {
            Some(rel) => format!("/ductile/{rel}"),
            None => t.name().into(),
        },
        type_name: t.type_name().into(),
        qos: t.qos(),
    };
    let kinds = [
        NodeTopic::Gripper,
        NodeTopic::RobotDescription,
        NodeTopic::TfStatic,
        NodeTopic::Tf,
    ];
    let rec = Recorder::start(
        std::path::Path::new(&out),
        kinds.iter().map(|&k| topic(k)).collect(),
        64,
        "ductile robot_bag",
    )
    .expect("a new bag directory")
    .blocking();
    rec.record(
        1,
        0,
        &StringMsg {
            data: demo::URDF.into(),
        },
    )
    .expect("recorded");
    let palm = TFMessage {
        transforms: vec![stamped("hand", "palm", 0, &demo::palm())],
    };
    rec.record(2, 0, &palm).expect("recorded");
    let steps = (until / 0.01).round() as i64;
    for k in 0..=steps {
        let ns = k * 10_000_000;
        let t = ns as f64 * 1e-9;
        let m = TFMessage {
            transforms: demo::joints_at(t)
                .iter()
                .map(|(a, b, p)| stamped(a, b, ns, p))
                .collect(),
        };
        rec.record(3, ns as u64, &m).expect("recorded");
    }
    // The bag's end (an empty gripper: no gripper colliders, as before).
    rec.record(0, (steps * 10_000_000) as u64, &GripperState::default())
        .expect("recorded");
    let summary = rec.finish().expect("finished");
    println!("wrote {} messages to {out}", summary.messages);
}
