//! What following a robot costs: the built-in beam (972 tets) with a gripper of three links
//! (a palm and two fingers squeezing its free end), moved in two ways that put the colliders
//! at the same places:
//!
//! - **A**, the gripper path: a `GripperState` of the three colliders' world poses at 100 Hz;
//! - **B**, the robot path: the same colliders from a URDF, following their links, with one
//!   `/tf` message of the three joints at 100 Hz (lookups, the adaptive delay, the colliders'
//!   motion);
//! - **C**, B under a TF flood: five more `/tf` messages every step, what the node takes of a
//!   10 kHz flood at the default `input.max_rate` (5,000 a second).
//!
//! Rounds alternate A, B and C from the same settled state (each 200 steps, one tick timed
//! per step: inputs and step); per round the median step of each; printed: the medians over
//! the rounds with their p10–p90, and the ratios B/A (target ≤ 1.05) and C/B.
//!
//! `cargo bench --bench robot` (env `DUCTILE_BENCH_ROUNDS`, default 15).

#[path = "../core/benches/common/mod.rs"]
mod common;

use common::spread;
use ductile::colliders::{collider, gripper_state};
use ductile::config::{Params, Scene};
use ductile::input::Input;
use ductile::msgs::{SolidPrimitive, StringMsg, TFMessage};
use ductile::session::Session;
use ductile::tf::stamped;
use nalgebra::{Isometry3, Vector3};
use std::time::Instant;

const URDF: &str = r#"<?xml version="1.0"?><robot name="bench_gripper"><link name="hand"/>
<link name="palm"><collision><geometry><box size="0.03 0.09 0.01"/></geometry></collision></link>
<link name="left_finger"><collision><geometry><box size="0.02 0.02 0.03"/></geometry></collision></link>
<link name="right_finger"><collision><geometry><box size="0.02 0.02 0.03"/></geometry></collision></link>
</robot>"#;

/// The three links in the hand (centred on `c` at step `k`), squeezing the tip across y.
fn links(c: Vector3<f64>, k: usize) -> [(&'static str, Isometry3<f64>); 3] {
    let breathe = 0.0005 * (k as f64 * 0.01).sin();
    let side = 0.025 + 0.01 - 0.0008 + breathe;
    [
        ("palm", Isometry3::translation(c.x, c.y, c.z + 0.036)),
        ("left_finger", Isometry3::translation(c.x, c.y - side, c.z)),
        ("right_finger", Isometry3::translation(c.x, c.y + side, c.z)),
    ]
}

fn tf_at(c: Vector3<f64>, k: usize) -> Input {
    let stamp = 7_000_000_000 + k as i64 * 1_000_000;
    Input::Tf(TFMessage {
        transforms: links(c, k).iter().map(|(l, p)| stamped("world", l, stamp, p)).collect(),
    })
}

fn gripper_at(c: Vector3<f64>, k: usize) -> Input {
    let size = |l: &str| {
        if l == "palm" {
            [0.03, 0.09, 0.01]
        } else {
            [0.02, 0.02, 0.03]
        }
    };
    Input::Gripper(gripper_state(
        0.0,
        links(c, k)
            .iter()
            .map(|(l, p)| collider(l, SolidPrimitive::BOX, &size(l), p.translation.vector))
            .collect(),
    ))
}

fn main() {
    let rounds: usize = std::env::var("DUCTILE_BENCH_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let p = Params::defaults();
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    for _ in 0..1000 {
        s.step().unwrap();
    }
    // The settled tip: the mean of the vertices within 1 cm of the free end.
    let tip: Vec<Vector3<f64>> = s.sim().positions().iter().filter(|x| x.x > 0.29).copied().collect();
    let c = tip.iter().sum::<Vector3<f64>>() / tip.len() as f64;
    let mut a0 = s.clone();
    a0.apply(&gripper_at(c, 0)).unwrap();
    let mut b0 = s.clone();
    b0.apply(&Input::RobotDescription(StringMsg { data: URDF.into() }))
        .unwrap();
    b0.apply(&tf_at(c, 0)).unwrap();
    let run = |start: &Session, robot: bool, flood: usize| -> (f64, u32) {
        let mut s = start.clone();
        let mut times = Vec::with_capacity(200);
        let mut contacts = 0;
        for k in 1..=200 {
            let mut inputs = Vec::new();
            if k % 10 == 0 {
                inputs.push(if robot { tf_at(c, k) } else { gripper_at(c, k) });
            }
            for j in 0..flood {
                inputs.push(tf_at(c, k * 10 + j));
            }
            let t = Instant::now();
            let tick = s.tick(&inputs, (0.0, 0.0));
            times.push(t.elapsed().as_secs_f64() * 1e3);
            tick.stepped.expect("a step");
            contacts = s.sim().collider_loads().iter().map(|l| l.count).sum();
        }
        (spread(times).0, contacts)
    };
    let (mut a, mut b, mut f) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ba, mut fb) = (Vec::new(), Vec::new());
    let mut counts = (0, 0);
    for _ in 0..rounds {
        let (ta, na) = run(&a0, false, 0);
        let (tb, nb) = run(&b0, true, 0);
        let (tf, _) = run(&b0, true, 5);
        counts = (na, nb);
        a.push(ta);
        b.push(tb);
        f.push(tf);
        ba.push(tb / ta);
        fb.push(tf / tb);
    }
    let show = |name: &str, v: &[f64], unit: &str| {
        let (m, lo, hi) = spread(v.to_vec());
        println!("{name:<44} {m:>8.4} {unit}  (p10–p90 {lo:.4}–{hi:.4})");
    };
    println!(
        "built-in beam, 972 tets, three-link gripper squeezing its tip ({} / {} contact points at the end); {rounds} rounds of 200 steps",
        counts.0, counts.1
    );
    show("A  gripper path (GripperState, 100 Hz)", &a, "ms a step");
    show("B  robot path (URDF + TF, 100 Hz)", &b, "ms a step");
    show("C  B under a TF flood (5,000 /tf a second)", &f, "ms a step");
    show("B / A  (following TF; target <= 1.05)", &ba, "");
    show("C / B  (the flood)", &fb, "");
}
