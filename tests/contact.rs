//! Gripper contact: penalty springs in the implicit step, Coulomb friction, wrenches.
mod common;

use common::scene_session;
use nalgebra::Vector3;

#[test]
fn block_rests_on_table() {
    let mut s = scene_session("config/grasp_demo.yaml");
    let mass: f64 = s.sim().masses().iter().sum();
    for step in 0..3000 {
        s.step().unwrap();
        if step % 250 == 0 {
            let c = s.contact_message().unwrap();
            let t = &c.colliders[0];
            eprintln!("t {:.3} fz {:.6} w {:.6} n {} pen {:.3e}", s.time(), t.wrench.force.z, mass*9.81, t.contact_count, t.max_penetration);
        }
    }
}

fn finger(name: &str, x: f64, z: f64) -> ductile::msgs::Collider {
    use ductile::msgs::*;
    Collider {
        name: name.into(),
        shape: SolidPrimitive {
            r#type: SolidPrimitive::BOX,
            dimensions: vec![0.02, 0.03, 0.03],
            ..Default::default()
        },
        pose: Pose {
            position: Point { x, y: 0.0, z },
            orientation: Quaternion { w: 1.0, ..Default::default() },
        },
        friction: -1.0,
    }
}

fn gripper(stamp: f64, opening: f64, z: f64) -> ductile::msgs::GripperState {
    ductile::msgs::GripperState {
        header: ductile::msgs::Header {
            stamp: ductile::msgs::Time::from_seconds(stamp),
            frame_id: String::new(),
        },
        colliders: vec![finger("left", -0.5 * opening - 0.01, z), finger("right", 0.5 * opening + 0.01, z)],
    }
}

fn centroid(s: &ductile::session::Session) -> Vector3<f64> {
    let m = s.sim().masses();
    let total: f64 = m.iter().sum();
    s.sim().positions().iter().zip(m).map(|(p, m)| p * *m).sum::<Vector3<f64>>() / total
}

#[test]
fn grasp_and_lift() {
    let mut s = scene_session("config/grasp_demo.yaml");
    for _ in 0..500 { s.step().unwrap(); }
    let t0 = s.time();
    let c0 = centroid(&s);
    let squeeze = 0.0006;
    s.apply_gripper(&gripper(0.0, 0.05, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.2, 0.05 - squeeze, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.7, 0.05 - squeeze, 0.07)).unwrap();
    for step in 0..1500 {
        s.step().unwrap();
        if step % 100 == 0 {
            let c = s.contact_message().unwrap();
            let f: Vec<String> = c.colliders.iter().map(|c| format!("{} f=({:.3},{:.3},{:.3}) n={} pen={:.2e}", c.name, c.wrench.force.x, c.wrench.force.y, c.wrench.force.z, c.contact_count, c.max_penetration)).collect();
            let fz = s.contacts().pose_at("left", s.time()).unwrap().translation.vector.z;
            eprintln!("t {:.3} dz {:.5} finger {:.5} | {}", s.time() - t0, centroid(&s).z - c0.z, fz - 0.02, f.join(" | "));
        }
    }
}
#[test]
#[allow(dead_code)]
fn dbg() {
    let mut s = scene_session("config/grasp_demo.yaml");
    for _ in 0..500 { s.step().unwrap(); }
    let t0 = s.time();
    let squeeze = 0.0006;
    s.apply_gripper(&gripper(0.0, 0.05, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.2, 0.05 - squeeze, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.7, 0.05 - squeeze, 0.07)).unwrap();
    for step in 0..400 {
        if step % 50 == 0 { unsafe { std::env::set_var("DUCTILE_DEBUG", "1"); } eprintln!("--- t {}", s.time()-t0); }
        s.step().unwrap();
        unsafe { std::env::remove_var("DUCTILE_DEBUG"); }
    }
}
#[test]
fn dbg2() {
    let mut s = scene_session("config/grasp_demo.yaml");
    for _ in 0..500 { s.step().unwrap(); }
    let t0 = s.time();
    let squeeze = 0.0006;
    s.apply_gripper(&gripper(0.0, 0.05, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.2, 0.05 - squeeze, 0.02)).unwrap();
    s.apply_gripper(&gripper(t0 + 0.7, 0.05 - squeeze, 0.07)).unwrap();
    let m = s.sim().masses().to_vec();
    let total: f64 = m.iter().sum();
    for step in 0..320 {
        s.step().unwrap();
        if step >= 195 && step % 3 == 0 {
            let vz: f64 = s.sim().velocities().iter().zip(&m).map(|(v, m)| v.z * m).sum::<f64>() / total;
            let wz: f64 = s.sim().velocities().iter().zip(&m).map(|(v, m)| v.y * m).sum::<f64>() / total;
            let c = s.contact_message().unwrap();
            let fz: f64 = c.colliders.iter().map(|c| -c.wrench.force.z).sum();
            let ty: f64 = c.colliders.iter().map(|c| -c.wrench.torque.z).sum();
            eprintln!("step {step} vz {vz:.4} vy {wz:.5} f_on_block_z {fz:.3} tz {ty:.4} dz {:.5}", centroid(&s).z - 0.02);
        }
    }
}
