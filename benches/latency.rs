//! Input-to-output latency of the node over DDS: an `AppliedForce` is published, and the time
//! until the first `~/mesh` that reflects it arrives is measured, on the 980-tet clamped bar
//! (`data/meshes/clamped_bar.msh`). Without gravity the bar at rest does not move at
//! all, so the first mesh whose positions differ from the rest positions is the first that
//! reflects the force; `~/reset` restores the exact rest state between samples.
//!
//! `cargo bench --bench latency` (env `DUCTILE_BENCH_SAMPLES`, default 200 per run; 3 runs per
//! real-time factor). Prints p50/p90/p99/max per run and the spread of p50 over runs.

#[path = "../tests/common/ros.rs"]
#[allow(dead_code)]
mod ros;

use ductile::config::Params;
use ductile::msgs::*;
use ros::*;
#[path = "../core/benches/common/mod.rs"]
mod common;
use common::Samples;
use std::time::{Duration as StdDuration, Instant};

fn run(rtf: f64, samples: usize, run_index: usize) -> [f64; 4] {
    let mesh = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/clamped_bar.msh");
    let mut params = Params::defaults();
    for o in [
        format!("mesh.file:={mesh}"),
        "mesh.fixed_group:=clamp".into(),
        "mesh.fixed_box_min:=[]".into(),
        "mesh.fixed_box_max:=[]".into(),
        "gravity:=[0.0, 0.0, 0.0]".into(),
        format!("real_time_factor:={rtf}"),
    ] {
        params.apply_override(&o).unwrap();
    }
    let ns = format!("bench_latency_{}_{run_index}", std::process::id());
    let node = TestNode::start_with(&ns, params);
    let mut c = TestClient::new(&ns);
    let meshes = c.subscribe::<DeformedMesh>(
        &format!("{}/mesh", node.fqn),
        "ductile_msgs/DeformedMesh",
        qos(true, false, 1),
    );
    let reset = c.service::<TriggerRequest, TriggerResponse>(&format!("{}/reset", node.fqn), "std_srvs/Trigger");
    let rest = wait_until("a first mesh", StdDuration::from_secs(30), || drain(&meshes).pop());
    assert_eq!(rest.tets.len(), 4 * 980);
    let forces = c.publisher::<AppliedForce>(
        &format!("{}/applied_force", node.fqn),
        "ductile_msgs/AppliedForce",
        qos(true, false, 100),
    );
    let push = AppliedForce {
        vertex: -1,
        point: Point {
            x: 1.0,
            y: 0.01,
            z: 0.01,
        },
        force: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -1.0,
        },
        ..Default::default()
    };
    // Largest coordinate change from rest [m]. At rest, round-off moves vertices by ~1e-17 m;
    // one step under the 1 N push moves the pushed vertex by ~1e-4 m.
    let moved = |m: &DeformedMesh| {
        m.positions
            .iter()
            .zip(&rest.positions)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    };
    let mut lat = Vec::with_capacity(samples);
    for _ in 0..samples {
        drain(&meshes);
        let t0 = Instant::now();
        forces.publish(push.clone()).unwrap();
        wait_until("a mesh that reflects the force", StdDuration::from_secs(10), || {
            drain(&meshes).iter().any(|m| moved(m) > 1e-6).then_some(())
        });
        lat.push(t0.elapsed().as_secs_f64() * 1e3);
        assert!(call(&reset, TriggerRequest::default()).success);
        wait_until("the reset mesh", StdDuration::from_secs(10), || {
            drain(&meshes).iter().any(|m| moved(m) < 1e-9).then_some(())
        });
    }
    drop(c);
    node.stop().unwrap();
    let lat = Samples::new(lat);
    [lat.median(), lat.percentile(0.9), lat.percentile(0.99), lat.max()]
}

fn main() {
    let samples: usize = std::env::var("DUCTILE_BENCH_SAMPLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    println!(
        "force published -> first ~/mesh reflecting it, clamped bar (374 vertices, 980 tets), {samples} samples per run"
    );
    println!(
        "{:>8} {:>4} {:>9} {:>9} {:>9} {:>9}",
        "rtf", "run", "p50 ms", "p90 ms", "p99 ms", "max ms"
    );
    for rtf in [1.0, 0.0] {
        let mut p50s = Vec::new();
        for r in 0..3 {
            let [p50, p90, p99, max] = run(rtf, samples, r);
            println!("{rtf:>8} {r:>4} {p50:>9.3} {p90:>9.3} {p99:>9.3} {max:>9.3}");
            p50s.push(p50);
        }
        let (m, lo, hi) = Samples::new(p50s).range();
        println!("{rtf:>8} p50 median {m:.3} ms, spread over runs {lo:.3}–{hi:.3} ms");
    }
}
