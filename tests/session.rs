//! What an input does to a session, without DDS: force slots, sharing, expiry, rejection.

use ductile::config::{Params, Scene};
use ductile::msgs::{AppliedForce, Duration};
use ductile::session::{ForceChange, Session};

fn session() -> Session {
    let mut p = Params::defaults();
    p.apply_override("gravity:=[0.0, 0.0, 0.0]").unwrap();
    let scene = Scene::from_params(&p).unwrap();
    Session::from_scene(&scene, None, 1000.0).unwrap()
}

fn push(id: u32, vertex: i32, point: [f64; 3], radius: f64, force: [f64; 3], duration: Duration) -> AppliedForce {
    AppliedForce {
        duration,
        ..AppliedForce::new(id, vertex, point, radius, force, 0.0)
    }
}

#[test]
fn a_force_is_shared_by_the_free_surface_vertices_within_its_radius() {
    let mut s = session();
    // The tip face x = 0.3 m is 0.05 m square with 4x4 vertices; a 0.03 m radius around its
    // centre holds the 12 that are not corners (corners are 0.0354 m away).
    let c = s
        .apply_force(&push(
            1,
            -1,
            [0.3, 0.0, 0.525],
            0.03,
            [0.0, 1.2, 0.0],
            Duration::default(),
        ))
        .unwrap();
    let ForceChange::Set { vertices, replaced, .. } = c else {
        panic!("{c:?}")
    };
    assert!(!replaced);
    assert_eq!(vertices.len(), 12);
    let x = s.sim().positions().to_vec();
    assert!(vertices.iter().all(|&v| (x[v].x - 0.3).abs() < 1e-12));
    let slot = &s.slots()[&1];
    // Shares are equal and add up to the force.
    assert!((slot.per_vertex.y * 12.0 - 1.2).abs() < 1e-15);
    // Radius 0: the nearest surface vertex alone (the tip corner at y = z = max).
    let c = s
        .apply_force(&push(
            1,
            -1,
            [0.31, 0.03, 0.56],
            0.0,
            [0.0, 0.0, 1.0],
            Duration::default(),
        ))
        .unwrap();
    let ForceChange::Set { vertices, replaced, .. } = c else {
        panic!("{c:?}")
    };
    assert!(replaced, "same id replaces");
    assert_eq!(vertices.len(), 1);
    let v = vertices[0];
    assert!((x[v] - nalgebra::Vector3::new(0.3, 0.025, 0.55)).norm() < 1e-12);
    assert_eq!(s.slots().len(), 1);
    // An all-zero force removes the slot.
    let c = s
        .apply_force(&push(1, 5, [0.0; 3], 0.0, [0.0; 3], Duration::default()))
        .unwrap();
    assert_eq!(c, ForceChange::Removed { id: 1, existed: true });
    assert!(s.slots().is_empty());
}

#[test]
fn a_timed_force_acts_on_whole_steps_then_expires() {
    let mut s = session();
    // 2.5 ms at h = 1 ms: three steps (a force acts on every step it overlaps).
    let d = Duration {
        sec: 0,
        nanosec: 2_500_000,
    };
    s.apply_force(&push(4, -1, [0.3, 0.0, 0.525], 0.0, [0.0, 0.0, 1.0], d))
        .unwrap();
    for step in 1..=3 {
        let (_, expired) = s.step().unwrap();
        assert_eq!(expired.is_empty(), step < 3, "step {step}");
    }
    assert!(s.slots().is_empty());
    // A 1 ms duration at h = 1 ms acts on exactly one step.
    s.apply_force(&push(
        4,
        -1,
        [0.3, 0.0, 0.525],
        0.0,
        [0.0, 0.0, 1.0],
        Duration {
            sec: 0,
            nanosec: 1_000_000,
        },
    ))
    .unwrap();
    assert_eq!(s.step().unwrap().1, vec![4]);
}

#[test]
fn rejected_forces_change_nothing_and_name_the_field() {
    let mut s = session();
    s.apply_force(&push(
        2,
        -1,
        [0.3, 0.0, 0.525],
        0.0,
        [0.0, 0.0, 1.0],
        Duration::default(),
    ))
    .unwrap();
    let before = s.slots().clone();
    let x0 = s.sim().positions().to_vec();
    let cases = [
        (
            push(2, 10_000, [0.0; 3], 0.0, [1.0, 0.0, 0.0], Duration::default()),
            "vertex",
        ),
        (
            push(2, -1, [f64::NAN, 0.0, 0.0], 0.0, [1.0, 0.0, 0.0], Duration::default()),
            "point",
        ),
        (
            push(
                2,
                -1,
                [0.3, 0.0, 0.5],
                f64::INFINITY,
                [1.0, 0.0, 0.0],
                Duration::default(),
            ),
            "radius",
        ),
        (
            push(2, -1, [0.3, 0.0, 0.5], 0.0, [2000.0, 0.0, 0.0], Duration::default()),
            "force",
        ),
        (
            push(
                2,
                -1,
                [0.3, 0.0, 0.5],
                0.0,
                [1.0, 0.0, 0.0],
                Duration { sec: -3, nanosec: 0 },
            ),
            "duration",
        ),
    ];
    for (msg, field) in cases {
        let e = s.apply_force(&msg).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert_eq!(s.slots(), &before, "{e} changed the slots");
    }
    assert_eq!(s.sim().positions(), &x0[..]);
}
