//! The demo scenes of config/ do what their comments and the README say.
mod common;

/// The crack surface of a body broken in two: the boundary triangles of piece `a` above
/// `above` (rest z) that coincide in the rest shape with boundary triangles of piece `b`
/// (where the two were joined).
/// Returns the normal of the plane fitted to it (least squares through the triangles'
/// centroids, weighted by area, rest frame), its mean x and its area [m²].
fn crack_surface(
    sim: &ductile_core::Simulation,
    pieces: &ductile_core::Pieces,
    a: u32,
    b: u32,
    above: f64,
) -> (nalgebra::Vector3<f64>, f64, f64) {
    use nalgebra::{Matrix3, Vector3};
    let rest = sim.mesh().vertices();
    let centroid = |t: &[usize; 3]| (rest[t[0]] + rest[t[1]] + rest[t[2]]) / 3.0;
    let key = |t: &[usize; 3]| {
        let c = centroid(t);
        [c.x, c.y, c.z].map(|v| (v * 1e7).round() as i64)
    };
    let of = |t: &[usize; 3]| pieces.of_vertex[t[0]];
    let on_b: std::collections::BTreeSet<[i64; 3]> = sim.surface().iter().filter(|t| of(t) == b).map(key).collect();
    let crack: Vec<(Vector3<f64>, f64)> = sim
        .surface()
        .iter()
        .filter(|t| of(t) == a && centroid(t).z > above && on_b.contains(&key(t)))
        .map(|t| {
            (
                centroid(t),
                (rest[t[1]] - rest[t[0]]).cross(&(rest[t[2]] - rest[t[0]])).norm() / 2.0,
            )
        })
        .collect();
    let area: f64 = crack.iter().map(|c| c.1).sum();
    let mean: Vector3<f64> = crack.iter().map(|(c, w)| c * *w).sum::<Vector3<f64>>() / area;
    let cov: Matrix3<f64> = crack
        .iter()
        .map(|(c, w)| (c - mean) * (c - mean).transpose() * *w)
        .sum();
    let eig = nalgebra::SymmetricEigen::new(cov);
    (
        eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned(),
        mean.x,
        area,
    )
}

/// `config/fracture_demo.yaml` does what its comments and the README say: the push of its
/// comment cracks the notched bar from the notch across into exactly two pieces, which come to
/// rest on the table and the supports without passing into each other, and a replay of the
/// session gives the same cracks.
#[test]
fn the_notched_bar_cracks_across_into_two_pieces_that_come_to_rest() {
    // Settle on the supports for 0.1 s, push the top in the middle (10 N for 0.1 s), and run
    // for `steps` steps in all.
    let run = |steps: usize| {
        let mut s = common::scene_session("config/fracture_demo.yaml");
        let push = ductile::msgs::AppliedForce::new(1, -1, [0.105, 0.0, 0.08], 0.012, [0.0, 0.0, -10.0], 0.1);
        let mut events = Vec::new();
        for i in 0..steps {
            if i == 100 {
                s.apply_force(&push).unwrap();
            }
            s.step().unwrap();
            events.extend(s.take_fracture_events().into_iter().map(|f| f.event));
        }
        (s, events)
    };
    let (s, events) = run(1100);
    let sim = s.sim();
    let pieces = sim.pieces();
    let v = sim.velocities();
    let speed = v.iter().map(|v| v.norm()).fold(0.0, f64::max);
    println!(
        "{} splits; {} pieces of {:?} m³; fastest vertex {speed:.2e} m/s",
        events.len(),
        pieces.volume.len(),
        pieces.volume
    );
    assert!(!events.is_empty(), "the push did not break the bar");
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e.topology_version, i as u32 + 1);
        assert!(e.principal_stress > 1e5);
    }
    // Exactly two pieces, of about half the bar each (the notch is in the middle).
    assert_eq!(pieces.volume.len(), 2, "pieces: {:?}", pieces.volume);
    let whole = pieces.object_volume[0];
    assert!(
        pieces.volume.iter().all(|&p| (p / whole - 0.5).abs() < 0.1),
        "{:?}",
        pieces.volume
    );
    // The crack runs from the notch's tip across the bar: its surface above the slit (which
    // the two sides face from the start, up to z = 0.06 m) is within 10° of the notch's plane
    // (x = 0.105 m), lies at it, and spans the 2 × 2 cm ligament above it.
    let (normal, at, area) = crack_surface(sim, &pieces, 0, 1, 0.06 + 1e-6);
    let angle = normal.x.abs().min(1.0).acos().to_degrees();
    println!("crack surface {area:.3e} m² at x = {at:.4} m, plane normal {angle:.1}° off x");
    // A crack along the cube faces of the notch's plane is at 0°; one that strays one 5 mm cell
    // aside over the 2 cm ligament leans by atan(5/20) = 14°. 10° is the bound.
    assert!(
        angle < 10.0,
        "crack normal {normal:?} is {angle:.1}° off the notch plane"
    );
    assert!((at - 0.105).abs() < 0.0025, "crack at x = {at}");
    assert!(area > 0.9 * 0.02 * 0.02, "crack area {area}");
    // At rest 0.9 s after the push: every vertex slower than 1 cm/s.
    assert!(speed < 0.01, "still moving at {speed} m/s");
    // On the table and the supports, never through them, nor through each other: no vertex
    // below the table top by more than the contact bound (the bar's weight on one point over
    // the penalty stiffness, 1.21 N / 1e4 N/m), and the pieces apart by the same bound.
    let k = sim.params().contact.stiffness;
    let weight: f64 = sim.masses().iter().sum::<f64>() * 9.81;
    let bound = weight / k;
    let lowest = sim.positions().iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    assert!(lowest > -bound, "a vertex is {lowest} m into the table (bound {bound})");
    for l in sim.pair_loads() {
        assert!(
            l.max_penetration < bound,
            "pieces overlap by {} (bound {bound})",
            l.max_penetration
        );
    }
    for l in sim.collider_loads() {
        assert!(
            l.max_penetration < bound,
            "{} m into a collider (bound {bound})",
            l.max_penetration
        );
    }
    // The same inputs give the same cracks and the same state (compared once the crack is
    // through, 0.3 s after the push).
    let (a, events_a) = run(400);
    let (b, events_b) = run(400);
    assert_eq!(events_a, events_b);
    assert!(events_a.len() <= events.len() && events_a[..] == events[..events_a.len()]);
    assert_eq!(a.sim().positions(), b.sim().positions());
}

/// `config/plastic_demo.yaml` does what its comments and the README say: a 1 s push of 2 N on
/// the free end leaves most of the bend.
#[test]
fn the_plastic_demo_scene_stays_bent() {
    let mut s = common::scene_session("config/plastic_demo.yaml");
    let tip = |s: &ductile::session::Session| {
        let x = s.sim().positions();
        let t: Vec<usize> = (0..x.len())
            .filter(|&v| (s.sim().mesh().vertices()[v].x - 0.3).abs() < 1e-9)
            .collect();
        t.iter().map(|&v| x[v].z - s.sim().mesh().vertices()[v].z).sum::<f64>() / t.len() as f64
    };
    s.apply_force(&common::tip_push([0.0, 0.0, -2.0], 0.03, 1.0)).unwrap();
    for _ in 0..1000 {
        s.step().unwrap();
    }
    let loaded = -tip(&s);
    assert!(s.slots().is_empty(), "the push expired");
    for _ in 0..2000 {
        s.step().unwrap();
    }
    let set = -tip(&s);
    // Measured: 0.109 m under load, 0.085 m two seconds after (beam test above): at least half.
    assert!(loaded > 0.03 && set > 0.5 * loaded, "loaded {loaded} m, set {set} m");
}

/// A force whose vertices all end up on a piece broken off below `fracture.release_fraction`
/// of the object is released, once, and said so; before the break it holds.
#[test]
fn a_force_on_a_broken_off_piece_is_released() {
    use ductile::config::Scene;
    // The pulled beam; with the fraction at 1, any piece broken off the bar counts as small.
    let p = common::brittle_beam(&["fracture.release_fraction:=1.0"]);
    let mut s = ductile::session::Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    s.apply_force(&common::tip_push([50.0, 0.0, 0.0], 0.04, 0.0)).unwrap();
    let mut released = Vec::new();
    let mut steps = 0;
    while released.is_empty() && steps < 3000 {
        let stepped = s.tick([], (0.0, 1.0)).stepped.unwrap();
        let pieces = s.sim().pieces().volume.len();
        if pieces == 1 {
            assert!(stepped.released.is_empty(), "released while the bar is whole");
            assert!(s.slots().contains_key(&1));
        }
        released = stepped.released;
        steps += 1;
    }
    println!("released after {steps} steps: {released:?}");
    assert_eq!(released.len(), 1, "the pull was never released");
    assert_eq!(released[0].id, 1);
    assert!(released[0].fraction > 0.0 && released[0].fraction < 1.0);
    assert!(s.slots().is_empty(), "the slot is gone");
    assert!(s.sim().pieces().volume.len() >= 2);
}
