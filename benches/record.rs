//! Recorder throughput and replay speed.
//!
//! 1. `~/mesh` of the 12,960-tet benchmark beam (60×6×6 hex cells, 2,989 vertices), recorded
//!    as fast as the writer thread takes it (zstd chunks): messages/s and MB/s against the 60 Hz
//!    a live session needs; also the caller's cost per message (CDR serialization + queueing).
//! 2. `ductile replay --fast` speed in steps/s: a 2 s session with a held and a timed force, on
//!    the default 972-tet scene and on the 12,960-tet beam.
//!
//! `cargo bench --bench record` (3 runs each; medians and the spread).

use ductile::config::Params;
use ductile::input::Input;
use ductile::msgs::AppliedForce;
use ductile::record::{Recorder, TopicSpec};
use ductile::replay::{InputBag, Pace, replay};
use ductile::session::Session;
use ductile::topics::NodeTopic;
use std::time::Instant;

#[path = "../core/benches/common/mod.rs"]
mod common;
use common::Samples;

/// `(median, min, max)`.
fn median_spread(v: Vec<f64>) -> (f64, f64, f64) {
    Samples::new(v).range()
}

fn beam() -> Params {
    let mut p = Params::defaults();
    for o in [
        "mesh.box_size:=[1.0, 0.1, 0.1]",
        "mesh.box_cells:=[60, 6, 6]",
        "mesh.box_origin:=[0.0, -0.05, 0.5]",
        "mesh.fixed_box_max:=[0.001, 1.0, 2.0]",
    ] {
        p.apply_override(o).unwrap();
    }
    p
}

fn main() {
    let tmp = std::env::temp_dir().join(format!("ductile_bench_record_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let p = beam();
    let scene = ductile::config::Scene::from_params(&p).unwrap();
    let mut s = Session::from_scene(&scene, None, 1000.0).unwrap();
    for _ in 0..200 {
        s.step().unwrap();
    }
    let vm = s.vertex_von_mises();
    let mesh = s.mesh_message(&vm);
    let bytes = ductile::record::serialize(&mesh).unwrap().len();
    let n = 600; // 10 s at 60 Hz
    let (mut rates, mut caller) = (Vec::new(), Vec::new());
    for run in 0..3 {
        let dir = tmp.join(format!("mesh{run}"));
        let rec = Recorder::start(
            &dir,
            vec![TopicSpec {
                name: "/ductile/mesh".into(),
                type_name: NodeTopic::Mesh.type_name().into(),
                qos: NodeTopic::Mesh.qos(),
            }],
            n,
            "bench",
        )
        .unwrap()
        .blocking();
        let t0 = Instant::now();
        for i in 0..n {
            rec.record(0, i as u64 * 16_666_667, &mesh).unwrap();
        }
        let queued = t0.elapsed().as_secs_f64();
        let sum = rec.finish().unwrap();
        let total = t0.elapsed().as_secs_f64();
        assert_eq!(sum.messages, n as u64);
        rates.push(n as f64 / total);
        caller.push(queued / n as f64 * 1e3);
    }
    let (r, rlo, rhi) = median_spread(rates);
    let (c, clo, chi) = median_spread(caller);
    println!(
        "recorder: ~/mesh of {} vertices / {} tets = {:.1} kB per message",
        s.sim().positions().len(),
        s.sim().mesh().num_tets(),
        bytes as f64 / 1e3
    );
    println!(
        "  throughput {r:.0} messages/s ({rlo:.0}–{rhi:.0}), {:.1} MB/s = {:.1}x the 60 Hz a live session needs",
        r * bytes as f64 / 1e6,
        r / 60.0
    );
    println!("  caller cost {c:.3} ms/message ({clo:.3}–{chi:.3}) for serialization and queueing");

    for (name, params) in [
        ("default scene, 972 tets", Params::defaults()),
        ("beam, 12,960 tets", p),
    ] {
        let force = |id, z: f64, ns| {
            Input::Force(AppliedForce {
                id,
                vertex: 300,
                force: ductile::msgs::Vector3 { x: 0.0, y: 0.0, z },
                duration: ductile::msgs::Duration { sec: 0, nanosec: ns },
                ..Default::default()
            })
        };
        let bag = InputBag {
            inputs: vec![(0, force(1, -1.0, 0)), (500_000_000, force(2, 2.0, 300_000_000))],
            end_time: 2_000_000_000,
            force_topic: Some("/ductile/applied_force".into()),
            gripper_topic: None,
            truncated: None,
            simulation_timeline: true,
        };
        let mut sps = Vec::new();
        for run in 0..3 {
            let out = tmp.join(format!("replay_{}_{run}", sps.len() + name.len()));
            let t0 = Instant::now();
            let sum = replay(&bag, &params, None, &out, Pace::Fast, |_, _| {}).unwrap();
            sps.push(sum.steps as f64 / t0.elapsed().as_secs_f64());
        }
        let (m, lo, hi) = median_spread(sps);
        println!(
            "replay --fast, {name}: {m:.0} steps/s ({lo:.0}–{hi:.0}) = {:.1}x real time at h = 1 ms",
            m / 1000.0
        );
    }
    std::fs::remove_dir_all(&tmp).ok();
}
