//! Attachments, without DDS: vertices held by a moving frame follow it, the frame carries
//! what they weigh, and once freed they fall as anything does.

mod common;

use ductile::config::{Params, Scene};
use ductile::input::Input;
use ductile::msgs::{Attachment, Pose, Quaternion, StringMsg, TFMessage};
use ductile::session::{Applied, Session};
use ductile::tf::stamped;
use nalgebra::{Isometry3, Vector3};

/// A soft bar 0.3 × 0.02 × 0.02 m (rubber, 1 MPa; 15 × 2 × 2 cells), nothing fixed, damped
/// by `damping` [1/s].
fn bar(damping: f64) -> Session {
    let mut p = Params::defaults();
    for o in [
        "mesh.box_size:=[0.3, 0.02, 0.02]",
        "mesh.box_cells:=[15, 2, 2]",
        "mesh.box_origin:=[0.0, -0.01, 0.5]",
        "mesh.fixed_box_min:=[]",
        "mesh.fixed_box_max:=[]",
        &format!("damping.mass:={damping}"),
    ] {
        p.apply_override(o).unwrap();
    }
    Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap()
}

/// The hand at `y`, at the bar's left end.
fn hand_at(s: &mut Session, stamp: i64, y: f64) {
    let tf = TFMessage {
        transforms: vec![stamped("world", "hand", stamp, &Isometry3::translation(0.0, y, 0.51))],
    };
    assert_eq!(s.apply(&Input::Tf(tf)), Ok(Applied::Frames));
}

/// The bar's left end face (x ≤ 1 cm: its 9 vertices), held by the hand.
fn hold_end(stiffness: f64) -> Attachment {
    Attachment {
        name: "end".into(),
        frame: "hand".into(),
        region: Attachment::BOX,
        pose: Pose {
            orientation: Quaternion {
                w: 1.0,
                ..Default::default()
            },
            ..Default::default()
        },
        dimensions: vec![0.021, 0.1, 0.1],
        stiffness,
        damping: -1.0,
        ..Default::default()
    }
}

/// Hung by one end from a still hand, the bar settles; then the hand carries what it weighs
/// (the reaction of the attachment balances gravity on the whole bar: the only other force),
/// and the held vertices are where the hand holds them.
#[test]
fn a_bar_hung_by_one_end_weighs_on_the_hand() {
    let mut s = bar(5.0);
    hand_at(&mut s, 1, 0.0);
    let r = s.apply(&Input::Attach(hold_end(0.0)));
    assert_eq!(r, Ok(Applied::Attached { vertices: 9 }));
    let rest: Vec<Vector3<f64>> = s.attachments()[0]
        .vertices
        .iter()
        .map(|&v| s.sim().positions()[v])
        .collect();
    for _ in 0..4000 {
        s.step().unwrap();
    }
    let a = &s.attachments()[0];
    let w = common::weight(&s);
    // Settled (damped 5 /s for 4 s: the swing is down by e^-10): the hand carries the weight
    // to 0.5 %, downward.
    assert!(
        (a.load.force.z + w).abs() < 5e-3 * w,
        "{:?} vs weight {w}",
        a.load.force
    );
    assert!(a.load.force.x.abs() < 5e-3 * w && a.load.force.y.abs() < 5e-3 * w);
    // Stiff (k = 100·m/h², about 1e5 N/m here): the held face carries the bar's weight and
    // the bending moment at its root, a couple of a few newtons per vertex, and each vertex
    // sits f/k from its place: held to 0.5 % of the 2 cm face, 0.1 mm.
    assert!(a.load.max_penetration < 1e-4, "{}", a.load.max_penetration);
    for (k, &v) in a.vertices.iter().enumerate() {
        assert!((s.sim().positions()[v] - rest[k]).norm() < 1e-4);
    }
}

/// The hand moves 5 cm sideways in 0.5 s (TF at 100 Hz): the held vertices keep to their
/// places within a millimetre all the way; detached, the bar falls freely: its centroid drops
/// as backward Euler's free fall in the next 0.1 s (undamped).
#[test]
fn held_vertices_follow_the_hand_and_fall_when_freed() {
    let mut s = bar(0.0);
    hand_at(&mut s, 1, 0.0);
    s.apply(&Input::Attach(hold_end(0.0))).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..500 {
        if k % 10 == 0 {
            let y = 0.05 * (k as f64 / 500.0);
            hand_at(&mut s, 1 + k as i64 * 1_000_000, y);
        }
        s.step().unwrap();
        worst = worst.max(s.attachments()[0].load.max_penetration);
    }
    assert!(worst < 1e-3, "a held vertex strayed {worst} m from its place");
    let held = s.attachments()[0].vertices.clone();
    let mean_y = held.iter().map(|&v| s.sim().positions()[v].y).sum::<f64>() / held.len() as f64;
    assert!((mean_y - 0.049).abs() < 2e-3, "the held end went to y = {mean_y}");
    assert_eq!(
        s.apply(&Input::Detach(StringMsg { data: "end".into() })),
        Ok(Applied::Detached { count: 1 })
    );
    let (c0, v0) = (common::centroid(&s), {
        let m = s.sim().masses();
        let total: f64 = m.iter().sum();
        s.sim()
            .velocities()
            .iter()
            .zip(m)
            .map(|(v, m)| v * *m)
            .sum::<Vector3<f64>>()
            / total
    });
    for _ in 0..100 {
        s.step().unwrap();
    }
    let drop = c0.z + v0.z * 0.1 - common::centroid(&s).z;
    // Backward Euler's free fall: v_{k+1} = v_k + h·g, x_{k+1} = x_k + h·v_{k+1}, so after N
    // steps the drop beyond v0·t is g·h²·N(N+1)/2 (½·g·t² times 1 + 1/N); the elastic forces
    // sum to zero. 1e-4: the CG tolerance (1e-6 of a residual that gravity dominates).
    let (h, n) = (1e-3, 100.0);
    let expected = 0.5 * 9.81 * h * h * n * (n + 1.0);
    assert!(
        (drop - expected).abs() < 1e-4 * expected,
        "fell {drop} m, free fall {expected} m"
    );
    assert!(s.contact_message().is_none_or(|c| c.colliders.is_empty()));
}

/// Bad attachments are refused with the reason and change nothing.
#[test]
fn bad_attachments_are_refused() {
    let mut s = bar(5.0);
    hand_at(&mut s, 1, 0.0);
    let refused = |s: &mut Session, a: Attachment, expected: &str| {
        let e = s.apply(&Input::Attach(a.clone())).unwrap_err().to_string();
        assert!(e.contains(expected), "{:?}: {e}", a.name);
        assert!(s.attachments().iter().all(|h| h.name != "x"));
    };
    let mut a = hold_end(0.0);
    a.name = "x".into();
    refused(
        &mut s,
        Attachment {
            frame: "nowhere".into(),
            ..a.clone()
        },
        "'nowhere' is neither a collider nor a frame",
    );
    refused(
        &mut s,
        Attachment {
            dimensions: vec![0.001, 0.001, 0.001],
            pose: Pose {
                position: ductile::msgs::Point {
                    x: 5.0,
                    ..Default::default()
                },
                ..a.pose.clone()
            },
            ..a.clone()
        },
        "holds no vertex",
    );
    refused(
        &mut s,
        Attachment {
            dimensions: vec![1.0],
            ..a.clone()
        },
        "BOX takes 3 sizes",
    );
    refused(
        &mut s,
        Attachment {
            stiffness: f64::NAN,
            ..a.clone()
        },
        "stiffness",
    );
    refused(
        &mut s,
        Attachment {
            object: "other".into(),
            ..a.clone()
        },
        "one object",
    );
    refused(
        &mut s,
        Attachment {
            region: Attachment::VERTICES,
            vertices: vec![0, 1000],
            ..a.clone()
        },
        "1000 is out of range",
    );
    refused(&mut s, Attachment { region: 7, ..a.clone() }, "is not BOX");
    s.apply(&Input::Attach(hold_end(0.0))).unwrap();
    refused(&mut s, Attachment { ..a.clone() }, "held by attachment 'end' already");
    refused(
        &mut s,
        Attachment {
            name: "end".into(),
            ..a.clone()
        },
        "attached already",
    );
    let e = s.apply(&Input::Detach(StringMsg { data: "nope".into() })).unwrap_err();
    assert!(e.to_string().contains("'nope' is not attached"), "{e}");
    // A region that catches a fixed vertex: the built-in beam's clamped end.
    let mut beam = common::scene_session("config/default.yaml");
    hand_at(&mut beam, 1, 0.0);
    let e = beam.apply(&Input::Attach(hold_end(0.0))).unwrap_err();
    assert!(e.to_string().contains("fixed"), "{e}");
}

/// The cable demo, headless: `config/cable_demo.yaml` attaches the cable's end to the frame
/// `hand` from its parameters once the frame has a transform, and the hand swings it (TF at
/// 100 Hz, as `cargo run --example robot -- --swing` sends). The held end keeps within 1 mm
/// of the hand all the way; the free end swings behind it.
#[test]
fn the_cable_demo_swings_the_cable_by_its_end() {
    use ductile::robot::demo;
    use ductile::session::ClockMode;
    let p = Params::defaults()
        .with_file(std::path::Path::new("config/cable_demo.yaml"), "/ductile")
        .unwrap();
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    s.configure_frames(&p, Some(std::path::Path::new("config"))).unwrap();
    s.set_clock_mode(ClockMode::Sim);
    // Before the frame comes, the attachment waits.
    let tick = s.tick([], (0.0, 0.0));
    assert!(tick.placed.is_empty() && s.attachments().is_empty());
    let (mut worst, mut far_y, mut made): (f64, Vec<f64>, Option<usize>) = (0.0, Vec::new(), None);
    let far = (0..s.sim().positions().len())
        .max_by(|&a, &b| s.sim().positions()[a].x.total_cmp(&s.sim().positions()[b].x))
        .unwrap();
    for k in 0..3500 {
        let mut inputs = Vec::new();
        if k % 10 == 0 {
            let t = k as f64 * 1e-3;
            let tf = TFMessage {
                transforms: vec![stamped(
                    "world",
                    "hand",
                    2_000_000_000 + k * 1_000_000,
                    &demo::swing_at(t),
                )],
            };
            inputs.push(Input::Tf(tf));
        }
        let tick = s.tick(&inputs, (0.0, 0.0));
        for (what, r) in tick.placed {
            assert_eq!(what, "attachment 'end'");
            made = Some(r.unwrap());
        }
        tick.stepped.unwrap();
        if let Some(a) = s.attachments().first() {
            worst = worst.max(a.load.max_penetration);
        }
        far_y.push(s.sim().positions()[far].y);
    }
    // The end's two cross-sections: 2 × 9 vertices.
    assert_eq!(made, Some(18));
    assert!(worst < 1e-3, "a held vertex strayed {worst} m");
    // The free end swings: 40 cm of soft rubber behind a hand going ±10 cm at 0.5 Hz.
    let (lo, hi) = far_y
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &y| (l.min(y), h.max(y)));
    assert!(hi - lo > 0.05, "the far end moved {:.3} m across", hi - lo);
}
