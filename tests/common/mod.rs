//! Helpers shared by the shell tests.
#![allow(dead_code)]

use nalgebra::Vector3;

/// A session on the built-in scene overlaid with the parameter file `file` (e.g.
/// `config/plastic_demo.yaml`).
pub fn scene_session(file: &str) -> ductile::session::Session {
    use ductile::config::{Params, Scene};
    let p = Params::defaults()
        .with_file(std::path::Path::new(file), "ductile")
        .unwrap();
    ductile::session::Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap()
}

/// The built-in scene's beam made brittle (10 kPa, two splits a step), without gravity and damped
/// (α = 30 /s), with `more` overrides (`name:=value`): the pulled-beam fracture scene.
pub fn brittle_beam(more: &[&str]) -> ductile::config::Params {
    let mut p = ductile::config::Params::defaults();
    let base = [
        "gravity:=[0.0, 0.0, 0.0]",
        "damping.mass:=30.0",
        "fracture.enabled:=true",
        "fracture.max_splits_per_step:=2",
    ];
    for o in base.iter().chain(more) {
        p.apply_override(o).unwrap();
    }
    p
}

/// A force `f` [N] on the default beam's free end (the surface vertices within `radius` of the
/// tip face's centre), for `duration` [s] (0 = until replaced).
pub fn tip_push(f: [f64; 3], radius: f64, duration: f64) -> ductile::msgs::AppliedForce {
    ductile::msgs::AppliedForce::new(1, -1, [0.3, 0.0, 0.525], radius, f, duration)
}

/// Centre of the block of `config/grasp_demo.yaml` at rest [m].
pub const GRASP_CENTRE: Vector3<f64> = Vector3::new(0.0, 0.0, 0.02);

/// A session on `config/grasp_demo.yaml` (a 5 × 4 × 4 cm block on a static table).
pub fn grasp_session() -> ductile::session::Session {
    scene_session("config/grasp_demo.yaml")
}

/// The body's weight [N] (|g| = 9.81).
pub fn weight(s: &ductile::session::Session) -> f64 {
    s.sim().masses().iter().sum::<f64>() * s.sim().params().gravity.norm()
}

/// Mass-weighted mean position.
pub fn centroid(s: &ductile::session::Session) -> Vector3<f64> {
    let m = s.sim().masses();
    let total: f64 = m.iter().sum();
    s.sim()
        .positions()
        .iter()
        .zip(m)
        .map(|(p, m)| p * *m)
        .sum::<Vector3<f64>>()
        / total
}

/// The grasp of [`grasp_plan`]: two 2 × 3 × 3 cm box fingers.
pub fn grasp_gripper(friction: f64) -> ductile::colliders::ParallelGripper {
    ductile::colliders::ParallelGripper {
        finger: Vector3::new(0.02, 0.03, 0.03),
        friction,
    }
}

/// The grasp as waypoints from time `t0`: fingers touching the block's sides (opening 5 cm)
/// at once, closed by 0.6 mm by `t0 + 0.2 s`, lifted 5 cm by `t0 + 0.7 s`.
pub fn grasp_plan(t0: f64, friction: f64) -> Vec<ductile::msgs::GripperState> {
    let g = grasp_gripper(friction);
    let closed = 0.05 - 0.0006;
    vec![
        g.state(0.0, GRASP_CENTRE, 0.05),
        g.state(t0 + 0.2, GRASP_CENTRE, closed),
        g.state(t0 + 0.7, GRASP_CENTRE + Vector3::z() * 0.05, closed),
    ]
}

/// What a grasp-and-lift did.
#[derive(Debug, Clone, Copy)]
pub struct GraspRun {
    pub weight: f64,
    pub finger_rise: f64,
    pub block_rise: f64,
    /// finger rise − block rise [m]
    pub slip: f64,
    /// Sum of the fingers' vertical forces at the end (the object's pull on them) [N].
    pub fingers_fz: f64,
    /// Mean of |fx| of the two fingers, and |fx_left + fx_right| [N].
    pub squeeze: f64,
    pub squeeze_imbalance: f64,
    pub table_count: u32,
    /// Largest penetration of any finger over the whole run [m].
    pub max_penetration: f64,
}

/// Settles the grasp-demo block 0.5 s, runs [`grasp_plan`] and holds 0.8 s after the lift.
pub fn run_grasp(friction: f64) -> GraspRun {
    let mut s = grasp_session();
    for _ in 0..500 {
        s.step().unwrap();
    }
    let (t0, c0) = (s.time(), centroid(&s));
    for g in grasp_plan(t0, friction) {
        s.apply_gripper(&g).unwrap();
    }
    let f0 = s.sim().collider_pose("left_finger", t0).unwrap().translation.vector;
    let mut max_penetration: f64 = 0.0;
    for _ in 0..1500 {
        s.step().unwrap();
        for l in &s.sim().collider_loads()[..2] {
            max_penetration = max_penetration.max(l.max_penetration);
        }
    }
    let l = s.sim().collider_loads();
    let finger_rise = s
        .sim()
        .collider_pose("left_finger", s.time())
        .unwrap()
        .translation
        .vector
        .z
        - f0.z;
    let block_rise = centroid(&s).z - c0.z;
    GraspRun {
        weight: weight(&s),
        finger_rise,
        block_rise,
        slip: finger_rise - block_rise,
        fingers_fz: l[0].force.z + l[1].force.z,
        squeeze: 0.5 * (l[0].force.x.abs() + l[1].force.x.abs()),
        squeeze_imbalance: (l[0].force.x + l[1].force.x).abs(),
        table_count: l[2].count,
        max_penetration,
    }
}
