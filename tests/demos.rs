//! The demo scenes of config/ do what their comments and the README say.
mod common;

/// `config/fracture_demo.yaml` does what its comments and the README say: the pull of its
/// comment breaks the bar, with events numbered by topology version.
#[test]
fn the_fracture_demo_scene_breaks_when_pulled() {
    let mut s = common::scene_session("config/fracture_demo.yaml");
    s.apply_force(&common::tip_push([50.0, 0.0, 0.0], 0.04, 0.0)).unwrap();
    let mut events = Vec::new();
    for _ in 0..1000 {
        s.step().unwrap();
        events.extend(s.take_fracture_events());
    }
    assert!(!events.is_empty(), "the pull did not break the bar");
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e.topology_version, i as u32 + 1);
        assert!(e.principal_stress > 1e4 && e.pieces >= 1);
        let n = (e.plane_normal.x.powi(2) + e.plane_normal.y.powi(2) + e.plane_normal.z.powi(2)).sqrt();
        assert!((n - 1.0).abs() < 1e-9);
    }
    // The mesh message carries the new topology; reset brings the whole bar back.
    let vm = s.vertex_von_mises();
    let m = s.mesh_message(&vm);
    assert_eq!(m.topology_version, events.len() as u32);
    assert_eq!(m.positions.len(), 3 * s.sim().positions().len());
    s.reset();
    assert_eq!(s.sim().positions().len(), 304);
    assert!(s.topology_version() > events.len() as u32);
    eprintln!(
        "{} splits, last: {} pieces",
        events.len(),
        events.last().unwrap().pieces
    );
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
