//! Writes an input bag that `ductile replay` can play on a scene: one `~/applied_force` at time
//! 0, and an empty `~/gripper` state at `--until` that sets how long the replay runs. This is
//! how the README's pictures of a push were made, with no ROS 2 running:
//!
//! ```sh
//! cargo run --release --example push_bag -- /tmp/push --force 0,0,-2 --duration 1 --until 3
//! target/release/ductile replay /tmp/push --params-file config/plastic_demo.yaml --fast --out /tmp/plastic
//! target/release/ductile render /tmp/plastic --out plastic.png
//! ```

use ductile::msgs::{AppliedForce, GripperState};
use ductile::record::{Recorder, TopicSpec};
use ductile::topics::NodeTopic;

fn triple(s: &str) -> [f64; 3] {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse().expect("a number")).collect();
    assert_eq!(v.len(), 3, "three comma-separated numbers: {s}");
    [v[0], v[1], v[2]]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .expect("usage: push_bag OUT [--force FX,FY,FZ] [--point X,Y,Z] [--radius R] [--duration S] [--until S]");
    let (mut force, mut point) = ([0.0, 0.0, -2.0], [0.3, 0.0, 0.525]);
    let (mut radius, mut duration, mut until): (f64, f64, f64) = (0.03, 1.0, 3.0);
    while let Some(flag) = args.next() {
        let value = args.next().expect("a value after each flag");
        match flag.as_str() {
            "--force" => force = triple(&value),
            "--point" => point = triple(&value),
            "--radius" => radius = value.parse().expect("--radius: a number"),
            "--duration" => duration = value.parse().expect("--duration: a number"),
            "--until" => until = value.parse().expect("--until: a number"),
            other => panic!("unknown flag {other}"),
        }
    }
    let topic = |t: NodeTopic| TopicSpec {
        name: format!("/ductile/{}", t.name().trim_start_matches("~/")),
        type_name: t.type_name().into(),
        qos: t.qos(),
    };
    let rec = Recorder::start(
        std::path::Path::new(&out),
        vec![topic(NodeTopic::Force), topic(NodeTopic::Gripper)],
        16,
        "ductile push_bag",
    )
    .expect("a new bag directory")
    .blocking();
    let mut push = AppliedForce::new(1, -1, point, radius, force, duration);
    push.header.frame_id = "world".into();
    rec.record(0, 0, &push).expect("recorded");
    rec.record(1, (until * 1e9).round() as u64, &GripperState::default())
        .expect("recorded");
    let summary = rec.finish().expect("finished");
    println!("wrote {} messages to {out}", summary.messages);
}
