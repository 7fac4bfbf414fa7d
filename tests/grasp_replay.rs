//! The grasp recorded from a live node (`tests/data/grasp_demo`: the example program
//! `examples/grasp.rs` driving `config/grasp_demo.yaml`, topics `~/gripper` and `~/contacts`)
//! replays headless to the same grasp, and repeatably.
//!
//! Re-record (after a change of the contact model) with, in two terminals:
//! `cargo run --release -- --ros-args --params-file config/grasp_demo.yaml -p record:=tests/data/grasp_demo -p "record_topics:=[gripper, contacts]"`
//! and `cargo run --release --example grasp -- --hold 1.0`, then Ctrl-C the node.
#![cfg(feature = "record")]
mod common;

use ductile::config::Params;
use ductile::msgs::{ContactState, DeformedMesh};
use ductile::replay::{Pace, decode, read_inputs, replay};
use std::path::Path;

/// `(topic, log time, bytes)` of a bag's messages on topics ending with `suffix`.
fn messages(bag: &Path, suffix: &str) -> Vec<(String, u64, Vec<u8>)> {
    let name = bag.file_name().unwrap().to_string_lossy().into_owned();
    let buf = std::fs::read(bag.join(format!("{name}_0.mcap"))).unwrap();
    mcap::MessageStream::new(&buf)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic.ends_with(suffix))
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
        .collect()
}

fn contacts(bag: &Path) -> Vec<ContactState> {
    messages(bag, "/contacts")
        .iter()
        .map(|m| decode(&m.2).unwrap())
        .collect()
}

#[test]
fn the_recorded_grasp_replays_to_the_same_grasp() {
    let recorded = Path::new("tests/data/grasp_demo");
    let bag = read_inputs(recorded).unwrap();
    assert!(bag.simulation_timeline && bag.truncated.is_none());
    assert_eq!(bag.inputs.len(), 4, "the example sends four waypoints");
    let p = Params::defaults()
        .with_file(Path::new("config/grasp_demo.yaml"), "ductile")
        .unwrap();
    let dir = std::env::temp_dir().join(format!("ductile_grasp_replay_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    let s = replay(&bag, &p, None, &a, Pace::Fast, |_, _| {}).unwrap();
    assert_eq!((s.grippers, s.rejected), (4, 0));

    // The replay holds the block as the live node did: its last ~/contacts agrees with the
    // live one (same inputs at the same steps; 1e-3 of the weight allows a rebuild on another
    // machine's rounding, not another grasp), and the fingers carry the weight within 1%.
    let weight = common::weight(&common::grasp_session());
    let (live, replayed) = (contacts(recorded), contacts(&a));
    let (l, r) = (live.last().unwrap(), replayed.last().unwrap());
    assert_eq!(l.header.stamp, r.header.stamp);
    for (x, y) in l.colliders.iter().zip(&r.colliders) {
        assert_eq!(x.name, y.name);
        let (fx, fy) = (&x.wrench.force, &y.wrench.force);
        let d = ((fx.x - fy.x).powi(2) + (fx.y - fy.y).powi(2) + (fx.z - fy.z).powi(2)).sqrt();
        assert!(d < 1e-3 * weight, "{}: live {fx:?}, replayed {fy:?}", x.name);
        assert_eq!(x.contact_count, y.contact_count);
    }
    let fingers: f64 = r.colliders[..2].iter().map(|c| c.wrench.force.z).sum();
    assert!(
        (-fingers - weight).abs() < 0.01 * weight,
        "fingers {fingers} N, weight {weight} N"
    );
    assert_eq!(r.colliders[2].contact_count, 0, "the table still touches");

    // The replayed mesh shows the block lifted by the example's 5 cm, less slip (≤ 2 mm).
    let meshes = messages(&a, "/mesh");
    let mean_z = |m: &DeformedMesh| {
        m.positions.chunks_exact(3).map(|p| p[2] as f64).sum::<f64>() / (m.positions.len() / 3) as f64
    };
    let first: DeformedMesh = decode(&meshes[0].2).unwrap();
    let last: DeformedMesh = decode(&meshes.last().unwrap().2).unwrap();
    let rise = mean_z(&last) - mean_z(&first);
    assert!((rise - 0.05).abs() < 2e-3, "the block rose {rise} m");

    // Repeatable: a second replay writes the same bytes.
    replay(&bag, &p, None, &b, Pace::Fast, |_, _| {}).unwrap();
    for topic in ["/mesh", "/stress_markers", "/contacts"] {
        assert!(
            messages(&a, topic) == messages(&b, topic),
            "{topic} differs between replays"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}
