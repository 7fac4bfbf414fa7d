//! Gripper contact (config/grasp_demo.yaml: an 80 g soft block on a static table): penalty
//! springs in the implicit step, Coulomb stick and slip, and the wrenches of `~/contacts`.
mod common;

use common::{GRASP_CENTRE, GraspRun, grasp_gripper, grasp_session, run_grasp, weight};
use ductile::colliders::{collider, gripper_state};
use ductile::msgs::{GripperState, SolidPrimitive, Time};
use ductile::session::Session;
use nalgebra::Vector3;

fn table(s: &Session) -> &ductile_core::ColliderLoad {
    let i = s.sim().collider_names().position(|n| n == "table").unwrap();
    &s.sim().collider_loads()[i]
}

#[test]
fn a_block_on_the_table_presses_with_its_weight() {
    let mut s = grasp_session();
    let w = weight(&s);
    for _ in 0..1500 {
        s.step().unwrap();
    }
    let t = *table(&s);
    // Settled (1.5 s at 5/s mass damping): the table carries the weight. 1% is the bar;
    // the residual motion after 1.5 s and the CG tolerance (1e-6) leave ~2e-4 here.
    assert!(
        ((-t.force.z) - w).abs() < 0.01 * w,
        "table force {:?} vs weight {w}",
        t.force
    );
    assert!(t.force.xy().norm() < 1e-3 * w, "horizontal force {:?}", t.force);
    // The block is centred over the table's origin: the contact forces have no net moment
    // about it beyond round-off of the symmetric mesh (lever arms of 2.5 cm at most).
    assert!(t.torque.norm() < 1e-4 * w * 0.025, "torque {:?}", t.torque);
    // Every bottom vertex (6 × 5) touches, none deeper than weight/(k·30) × a few.
    assert_eq!(t.count, 30);
    assert!(
        t.max_penetration > 0.0 && t.max_penetration < 2e-5,
        "{}",
        t.max_penetration
    );
    // The message carries the same numbers.
    let m = s.contact_message().unwrap();
    let e = m.colliders.iter().find(|c| c.name == "table").unwrap();
    assert_eq!(e.wrench.force.z, t.force.z);
    assert_eq!(e.contact_count, 30);
}

#[test]
fn two_fingers_squeeze_and_lift_the_block() {
    let r = run_grasp(-1.0);
    // The block follows the fingers up 5 cm: what it lags behind them is slip (plus the
    // elastic sag of the hanging block, ~0.1 mm here). The bar is 2 mm.
    assert!(r.finger_rise > 0.0499, "fingers rose {}", r.finger_rise);
    assert!(r.slip.abs() < 2e-3, "slip {} m", r.slip);
    // Held and settled: the fingers carry the weight (the table none), 1% as above.
    let w = r.weight;
    assert!(
        ((-r.fingers_fz) - w).abs() < 0.01 * w,
        "fingers {} vs weight {w}",
        r.fingers_fz
    );
    assert_eq!(r.table_count, 0);
    // The squeeze balances: equal and opposite horizontal forces (1% of the squeeze), and each
    // finger's share of the weight is within its Coulomb cone, μ = 0.8 (grasp_demo.yaml).
    assert!(0.5 * w <= 0.8 * r.squeeze, "squeeze {} N cannot hold {w} N", r.squeeze);
    assert!(r.squeeze_imbalance < 0.01 * r.squeeze, "{}", r.squeeze_imbalance);
    // Default stiffness: penetration at most 1 mm over the whole grasp.
    assert!(r.max_penetration < 1e-3, "penetration {} m", r.max_penetration);
    assert!(r.max_penetration > 0.0);
    eprintln!(
        "grasp: slip {:.3} mm, penetration max {:.4} mm, fingers {:.4} N vs weight {:.4} N, squeeze {:.3} N",
        r.slip * 1e3,
        r.max_penetration * 1e3,
        -r.fingers_fz,
        w,
        r.squeeze
    );
}

#[test]
fn without_friction_the_fingers_slide_off_and_the_block_stays_down() {
    let r: GraspRun = run_grasp(0.0);
    assert!(r.finger_rise > 0.0499);
    // The block stays on the table (it rose < 1 mm: only its bulge relaxing) and the fingers
    // feel no vertical force (frictionless contact is normal to their vertical faces).
    assert!(r.block_rise.abs() < 1e-3, "block rose {} m", r.block_rise);
    assert!(r.fingers_fz.abs() < 1e-3 * r.weight, "{}", r.fingers_fz);
    assert!(r.table_count > 0);
}

/// The 1 cm probe sphere centred on `centre`, for the time `stamp`.
fn sphere(stamp: f64, centre: Vector3<f64>) -> GripperState {
    gripper_state(stamp, vec![collider("probe", SolidPrimitive::SPHERE, &[0.01], centre)])
}

/// A 1 cm sphere lowered onto the top face (z = 4 cm) of the settled block at `(x, 0)`, in
/// 0.25 mm increments, each reached in 0.1 s and held 0.2 s: `(depth, force on the sphere)` at
/// the end of each hold, and the table's load at the end.
fn press(x: f64) -> (Vec<(f64, Vector3<f64>)>, ductile_core::ColliderLoad, f64) {
    let mut s = grasp_session();
    for _ in 0..500 {
        s.step().unwrap();
    }
    let top = GRASP_CENTRE.z + 0.02;
    let mut forces = Vec::new();
    for k in 1..=8 {
        let depth = 0.25e-3 * k as f64;
        let t = s.time();
        s.apply_gripper(&sphere(t + 0.1, Vector3::new(x, 0.0, top + 0.01 - depth)))
            .unwrap();
        for _ in 0..300 {
            s.step().unwrap();
        }
        forces.push((depth, s.sim().collider_loads()[0].force));
    }
    (forces, *table(&s), weight(&s))
}

#[test]
fn a_sphere_pressed_deeper_pushes_back_harder() {
    // Above a surface vertex (5 mm, 0) and between vertices (0, 0): the mesh has vertices every
    // 1 cm, so there the sphere meets the surface inside triangles, which contact handles too.
    for x in [0.005, 0.0] {
        let (forces, table, weight) = press(x);
        let mut last = 0.0;
        for &(depth, f) in &forces {
            // Pressed down, the block pushes the sphere up, harder at every depth; what is
            // sideways is friction (the mesh is not symmetric about the point), inside the
            // cone μ = 0.8.
            assert!(f.z > last, "x {x}, depth {depth}: {} N after {last} N", f.z);
            assert!(f.xy().norm() <= 0.8 * f.z, "{f:?}");
            last = f.z;
        }
        eprintln!(
            "sphere at x = {x}: force z vs depth {:?}",
            forces.iter().map(|(d, f)| (*d, f.z)).collect::<Vec<_>>()
        );
        // The table below carries the block's weight plus the push.
        assert!(((-table.force.z) - (weight + last)).abs() < 0.01 * (weight + last));
    }
}

#[test]
fn bad_colliders_are_rejected_with_a_reason_and_change_nothing() {
    let mut s = grasp_session();
    let g = grasp_gripper(-1.0);
    s.apply_gripper(&g.state(0.0, GRASP_CENTRE + Vector3::z() * 0.03, 0.06))
        .unwrap();
    for _ in 0..10 {
        s.step().unwrap();
    }
    let before = s.sim().positions().to_vec();
    let pose = s.sim().collider_pose("left_finger", s.time()).unwrap();
    let good = g.state(0.0, GRASP_CENTRE, 0.05);
    type Spoil = Box<dyn Fn(&mut GripperState)>;
    let cases: Vec<(&str, Spoil)> = vec![
        (
            "shape.type",
            Box::new(|m| m.colliders[0].shape.r#type = SolidPrimitive::CONE),
        ),
        ("shape.type", Box::new(|m| m.colliders[0].shape.r#type = 42)),
        (
            "shape.dimensions[1]",
            Box::new(|m| m.colliders[0].shape.dimensions[1] = 0.0),
        ),
        (
            "shape.dimensions[0]",
            Box::new(|m| m.colliders[1].shape.dimensions[0] = -0.01),
        ),
        (
            "shape.dimensions",
            Box::new(|m| m.colliders[0].shape.dimensions.pop().map(|_| ()).unwrap()),
        ),
        ("pose.position", Box::new(|m| m.colliders[0].pose.position.y = f64::NAN)),
        ("pose.position", Box::new(|m| m.colliders[0].pose.position.x = 1.7e9)),
        (
            "shape.dimensions[2]",
            Box::new(|m| m.colliders[0].shape.dimensions[2] = 1e300),
        ),
        (
            "pose.orientation",
            Box::new(|m| m.colliders[1].pose.orientation.w = 0.9),
        ),
        (
            "pose.orientation",
            Box::new(|m| m.colliders[1].pose.orientation.x = f64::INFINITY),
        ),
        ("friction", Box::new(|m| m.colliders[0].friction = f64::NAN)),
        ("name", Box::new(|m| m.colliders[1].name = "left_finger".into())),
        ("name", Box::new(|m| m.colliders[0].name = "table".into())),
        // A 1 MB name was echoed in every ~/contacts (30 MB/s from one message).
        ("name", Box::new(|m| m.colliders[0].name = "x".repeat(1 << 20))),
        ("header.stamp", Box::new(|m| m.header.stamp = Time::from_seconds(1.7e9))),
        (
            "header.stamp.nanosec",
            Box::new(|m| m.header.stamp.nanosec = 1_000_000_000),
        ),
        ("header.frame_id", Box::new(|m| m.header.frame_id = "base_link".into())),
    ];
    for (field, spoil) in &cases {
        let mut m = good.clone();
        spoil(&mut m);
        let e = s.apply_gripper(&m).expect_err(field);
        assert!(e.field.ends_with(field), "{field}: got {e}");
        assert!(!e.reason.is_empty());
    }
    // Nothing changed: same colliders, same poses, and the next step is the one the good
    // state would have had before the rejections.
    assert_eq!(
        s.sim().collider_names().collect::<Vec<_>>(),
        ["left_finger", "right_finger", "table"]
    );
    assert_eq!(s.sim().collider_pose("left_finger", s.time()).unwrap(), pose);
    assert_eq!(s.sim().positions(), &before[..]);
}

#[test]
fn poses_stamped_ahead_are_waypoints_on_the_simulation_timeline() {
    let mut s = grasp_session();
    let g = grasp_gripper(-1.0);
    let high = GRASP_CENTRE + Vector3::z() * 0.1;
    s.apply_gripper(&g.state(0.0, high, 0.08)).unwrap();
    let t0 = s.time();
    let x0 = s.sim().collider_pose("left_finger", t0).unwrap().translation.vector;
    // Two waypoints sent at once: up 2 cm by t0 + 0.1 s, then 2 cm along y by t0 + 0.3 s.
    s.apply_gripper(&g.state(t0 + 0.1, high + Vector3::z() * 0.02, 0.08))
        .unwrap();
    s.apply_gripper(&g.state(t0 + 0.3, high + Vector3::new(0.0, 0.02, 0.02), 0.08))
        .unwrap();
    let at = |s: &Session, t: f64| s.sim().collider_pose("left_finger", t).unwrap().translation.vector - x0;
    let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-12;
    assert!(close(at(&s, t0), Vector3::zeros()));
    assert!(close(at(&s, t0 + 0.05), Vector3::new(0.0, 0.0, 0.01)));
    assert!(close(at(&s, t0 + 0.1), Vector3::new(0.0, 0.0, 0.02)));
    assert!(close(at(&s, t0 + 0.2), Vector3::new(0.0, 0.01, 0.02)));
    assert!(close(at(&s, t0 + 5.0), Vector3::new(0.0, 0.02, 0.02)));
    // A pose stamped 0 (for now: later than the last pose given, t0 + 0.3, it is not) replaces
    // the plan and applies at once.
    s.apply_gripper(&g.state(0.0, high, 0.08)).unwrap();
    assert!(close(at(&s, t0 + 0.2), Vector3::zeros()));
    // A stream of unstamped current poses every 20 ms, each 1 mm higher: the collider follows
    // one interval behind, linearly in between (0.05 mm per 1 ms step, no jumps).
    for k in 1..=5 {
        while s.time() < t0 + 0.02 * k as f64 - 1e-9 {
            s.step().unwrap();
        }
        let tk = s.time();
        s.apply_gripper(&g.state(0.0, high + Vector3::z() * (0.001 * k as f64), 0.08))
            .unwrap();
        if k >= 2 {
            let dz = |t: f64| at(&s, t).z;
            assert!((dz(tk) - 0.001 * (k - 1) as f64).abs() < 1e-9, "k {k}: {}", dz(tk));
            assert!((dz(tk + 0.01) - 0.001 * (k as f64 - 0.5)).abs() < 1e-9);
            assert!((dz(tk + 0.02) - 0.001 * k as f64).abs() < 1e-9);
        }
    }
    // A one-off pose after a pause is reached in STREAM_SMOOTHING (0.1 s).
    for _ in 0..500 {
        s.step().unwrap();
    }
    let t1 = s.time();
    s.apply_gripper(&g.state(0.0, high, 0.08)).unwrap();
    assert!(close(at(&s, t1 + 0.05), Vector3::z() * 0.0025));
    assert!(close(at(&s, t1 + ductile_core::STREAM_SMOOTHING), Vector3::zeros()));
    // A reset removes the gripper (the static table stays).
    s.reset();
    assert_eq!(s.sim().collider_names().collect::<Vec<_>>(), ["table"]);
}

#[test]
fn a_blade_thinner_than_the_mesh_spacing_is_felt_between_vertices() {
    // A 2 mm blade across the top face at x = 0, where the nearest vertices are 5 mm away on
    // either side: only the surface triangles can feel it.
    let mut s = grasp_session();
    for _ in 0..500 {
        s.step().unwrap();
    }
    let blade = |stamp: f64, depth: f64| {
        let centre = Vector3::new(0.0, 0.0, 0.04 + 0.005 - depth);
        gripper_state(
            stamp,
            vec![collider("blade", SolidPrimitive::BOX, &[0.002, 0.06, 0.01], centre)],
        )
    };
    let mut last = 0.0;
    for depth in [0.25e-3, 0.5e-3, 1e-3] {
        let t = s.time();
        s.apply_gripper(&blade(t + 0.1, depth)).unwrap();
        for _ in 0..300 {
            s.step().unwrap();
        }
        let l = s.sim().collider_loads()[0];
        assert!(l.count > 0, "depth {depth}: no contact");
        assert!(l.force.z > last, "depth {depth}: {} N after {last} N", l.force.z);
        // The blade's edge sinks into the triangles no deeper than it was pushed (the block
        // gives way under it).
        assert!(
            l.max_penetration > 0.0 && l.max_penetration < depth,
            "{}",
            l.max_penetration
        );
        last = l.force.z;
    }
}

#[test]
fn the_explicit_step_applies_contact_too() {
    // Symplectic Euler at h = 0.1 ms, below the element limit and the contact spring's
    // 2·sqrt(m/k) ≈ 0.13 ms for the lightest bottom vertex (a corner with one tet, 4e-5 kg):
    // the table carries the weight (same 1% bar as the implicit step).
    use ductile::config::{Params, Scene};
    let mut p = Params::defaults()
        .with_file(std::path::Path::new("config/grasp_demo.yaml"), "ductile")
        .unwrap();
    for o in [
        "solver.integrator:=explicit_euler",
        "solver.time_step:=0.0001",
        "damping.mass:=20.0",
    ] {
        p.apply_override(o).unwrap();
    }
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    let w = weight(&s);
    for _ in 0..10000 {
        s.step().unwrap();
    }
    let t = *table(&s);
    eprintln!("explicit: table {:?} weight {w}", t.force);
    assert!(
        ((-t.force.z) - w).abs() < 0.01 * w,
        "table force {:?} vs weight {w}",
        t.force
    );
}

#[test]
fn the_readme_shelf_raises_the_beam_tip() {
    // README, "Push on it": a box appears just below the settled free end of the default beam
    // and rises 3 cm within 2 s; the beam rests on it.
    let mut s = common::scene_session("config/default.yaml");
    for _ in 0..4000 {
        s.step().unwrap();
    }
    let tip = |s: &Session| {
        let x = s.sim().positions();
        x.iter()
            .filter(|p| p.x > 0.29)
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min)
    };
    let settled = tip(&s);
    let shelf = |stamp: f64, z: f64| {
        let centre = Vector3::new(0.27, 0.0, z);
        gripper_state(
            stamp,
            vec![collider("shelf", SolidPrimitive::BOX, &[0.06, 0.1, 0.02], centre)],
        )
    };
    assert!(settled > 0.465, "the shelf would start inside the beam: {settled}");
    s.apply_gripper(&shelf(0.0, 0.455)).unwrap();
    let t = s.time();
    s.apply_gripper(&shelf(t.floor() + 2.0, 0.485)).unwrap();
    let mut max_pen: f64 = 0.0;
    for _ in 0..4000 {
        s.step().unwrap();
        max_pen = max_pen.max(s.sim().collider_loads()[0].max_penetration);
    }
    let l = s.sim().collider_loads()[0];
    // Raised by the shelf: its top ends at 0.495 m, the tip's lowest point rests on it.
    assert!((tip(&s) - 0.495).abs() < 2e-3, "tip bottom at {}", tip(&s));
    assert!(l.count > 0 && l.force.z < 0.0, "{l:?}");
    assert!(max_pen < 1e-3, "penetration {max_pen}");
}

/// What went wrong: 64 boxes of 100 m engulfing the beam made 5,312 contact points a step and
/// cut the real-time factor to 0.11. Now a step keeps at most `contact.max_points`, the deepest
/// (ties: the earlier), and reports how many it left out.
#[test]
fn a_step_keeps_the_deepest_contact_points_up_to_the_limit() {
    let mut s = grasp_session();
    for _ in 0..50 {
        s.step().unwrap();
    }
    // A box over the block's upper half, reaching 5 mm below its top: many points at
    // several depths (the vertices of the top face, a layer under it, the sides).
    let top = GRASP_CENTRE.z + 0.02;
    let t = s.time();
    let lid = gripper_state(
        t,
        vec![collider(
            "lid",
            SolidPrimitive::BOX,
            &[0.2, 0.2, 0.1],
            GRASP_CENTRE.xy().push(top + 0.05 - 0.005),
        )],
    );
    s.apply_gripper(&lid).unwrap();
    let mut capped = s.clone();
    let (all, _) = s.step().unwrap();
    let n = all.springs.len();
    assert_eq!(all.contacts_dropped, 0);
    let max = n / 3;
    let mut p = *capped.sim().params();
    p.contact.max_points = max;
    capped.sim_mut().set_params(p).unwrap();
    let (kept, _) = capped.step().unwrap();
    assert_eq!((kept.springs.len(), kept.contacts_dropped), (max, n - max));
    // At the first step in contact the spring force is k·depth along the normal (the anchor is
    // the surface point): the kept points are the `max` largest forces of the uncapped step,
    // in its order, with the same values (same state, same detection).
    let mut order: Vec<usize> = (0..n).collect();
    let f = |i: usize| all.springs[i].force.norm();
    order.sort_by(|&a, &b| f(b).total_cmp(&f(a)).then(a.cmp(&b)));
    let mut top_max = order[..max].to_vec();
    top_max.sort_unstable();
    let expected: Vec<_> = top_max
        .iter()
        .map(|&i| (all.springs[i].vertices, all.springs[i].force))
        .collect();
    let got: Vec<_> = kept.springs.iter().map(|sp| (sp.vertices, sp.force)).collect();
    assert_eq!(got, expected);
    println!("{n} contact points; {max} kept");
}

/// What went wrong: RViz showed the object but not the fingers or the table it touches. Now
/// `~/stress_markers` carries one translucent marker per collider (namespace `colliders`) at its
/// pose and size, with a stable id, and a DELETE when it goes.
#[test]
fn stress_markers_show_every_collider_and_delete_the_ones_gone() {
    use ductile::msgs::Marker;
    let mut s = grasp_session();
    let centre = GRASP_CENTRE + Vector3::new(0.0, 0.0, 0.05);
    s.apply_gripper(&gripper_state(
        0.0,
        vec![
            collider("probe", SolidPrimitive::SPHERE, &[0.01], centre),
            collider(
                "rod",
                SolidPrimitive::CYLINDER,
                &[0.08, 0.005],
                centre + Vector3::new(0.1, 0.0, 0.0),
            ),
        ],
    ))
    .unwrap();
    s.step().unwrap();
    let colliders = |s: &mut Session| -> Vec<Marker> {
        let out = s.outputs(Some((0.0, 0.0))).unwrap();
        let m = out.markers.unwrap().markers;
        assert_eq!((m[0].ns.as_str(), m[0].r#type), ("stress", Marker::TRIANGLE_LIST));
        m.into_iter().filter(|m| m.ns == "colliders").collect()
    };
    let shown = colliders(&mut s);
    // The gripper's in message order, then the static table.
    let kinds: Vec<_> = shown.iter().map(|m| (m.r#type, m.action)).collect();
    assert_eq!(
        kinds,
        [
            (Marker::SPHERE, Marker::ADD),
            (Marker::CYLINDER, Marker::ADD),
            (Marker::CUBE, Marker::ADD)
        ]
    );
    let scale = |m: &Marker| [m.scale.x, m.scale.y, m.scale.z];
    assert_eq!(scale(&shown[0]), [0.02; 3], "a sphere's scale is its diameter");
    assert_eq!(
        scale(&shown[1]),
        [0.01, 0.01, 0.08],
        "a cylinder: diameter, diameter, height"
    );
    assert_eq!(scale(&shown[2]), [0.4, 0.4, 0.02], "a box: its full sizes");
    let p = &shown[0].pose.position;
    assert_eq!([p.x, p.y, p.z], [centre.x, centre.y, centre.z]);
    assert_eq!(shown[2].pose.position.z, -0.01);
    assert!(
        shown
            .iter()
            .all(|m| m.color.a > 0.0 && m.color.a < 1.0 && m.header.frame_id == "world")
    );
    let ids: Vec<i32> = shown.iter().map(|m| m.id).collect();
    // The rod goes: its id is deleted, the others keep theirs.
    s.apply_gripper(&gripper_state(
        0.0,
        vec![collider("probe", SolidPrimitive::SPHERE, &[0.01], centre)],
    ))
    .unwrap();
    s.step().unwrap();
    let next = colliders(&mut s);
    let got: Vec<_> = next.iter().map(|m| (m.id, m.action)).collect();
    assert_eq!(
        got,
        [(ids[1], Marker::DELETE), (ids[0], Marker::ADD), (ids[2], Marker::ADD)]
    );
    // Once deleted, it is not deleted again.
    s.step().unwrap();
    assert_eq!(colliders(&mut s).len(), 2);
}

/// What went wrong: after the last collider went, steps went on reporting the contact points the
/// last capped step had left out.
#[test]
fn left_out_contact_points_are_counted_per_step() {
    use ductile::config::{Params, Scene};
    let scene = Scene::from_params(&Params::defaults()).unwrap();
    let mut s = Session::from_scene(&scene, None, 1e3).unwrap();
    let mut p = *s.sim().params();
    p.contact.max_points = 10;
    s.sim_mut().set_params(p).unwrap();
    let lid = collider(
        "lid",
        SolidPrimitive::BOX,
        &[1.0, 1.0, 1.0],
        Vector3::new(0.15, 0.0, 0.525),
    );
    s.apply_gripper(&gripper_state(0.0, vec![lid])).unwrap();
    let (r, _) = s.step().unwrap();
    assert!(
        r.springs.len() == 10 && r.contacts_dropped > 0,
        "{} / {}",
        r.springs.len(),
        r.contacts_dropped
    );
    s.reset();
    let (r, _) = s.step().unwrap();
    assert_eq!((r.springs.len(), r.contacts_dropped), (0, 0));
}
