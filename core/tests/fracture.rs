//! Brittle fracture physics: a bar pulled along x cracks across x; below the
//! toughness nothing breaks; a broken body stays stable; the same inputs give the same cracks;
//! mass is conserved through the splits.

mod common;

use common::traction_loads;
use ductile_core::StepInput;
use ductile_core::{Fracture, SimParams, Simulation, Split, TetMesh};
use nalgebra::Vector3;

/// The default beam (0.3 × 0.05 × 0.05 m, 18×3×3 cells, E = 1 MPa), clamped at x = 0, no
/// gravity, damped near critically, pulled along +x by a uniform traction `t` [Pa] on its
/// free end; fracture at 10 kPa.
fn pulled(t: f64, max_splits: usize) -> (Simulation, Vec<Vector3<f64>>) {
    let mesh = TetMesh::generate_box(
        Vector3::new(0.0, -0.025, 0.5),
        Vector3::new(0.3, 0.05, 0.05),
        [18, 3, 3],
    )
    .unwrap();
    let clamp = mesh.vertices_in_box(&Vector3::new(-1e-6, -1.0, -1.0), &Vector3::new(1e-6, 1.0, 2.0));
    let load = traction_loads(&mesh, Vector3::new(t, 0.0, 0.0), |p| (p.x - 0.3).abs() < 1e-9);
    let mut p = SimParams {
        gravity: Vector3::zeros(),
        fracture: Fracture {
            enabled: true,
            toughness: 1e4,
            max_splits_per_step: max_splits,
            ..Fracture::default()
        },
        damping: ductile_core::Rayleigh::NONE,
        ..Default::default()
    };
    p.damping.mass = 30.0;
    (Simulation::new(mesh, &clamp, p).unwrap(), load)
}

/// Steps with the load (resized as vertices are added) until `n` splits or `steps` steps.
fn run(sim: &mut Simulation, load: &[Vector3<f64>], steps: usize, n: usize) -> Vec<Split> {
    let mut splits = Vec::new();
    for _ in 0..steps {
        let mut ext = load.to_vec();
        ext.resize(sim.positions().len(), Vector3::zeros());
        splits.extend(sim.step(&StepInput::forces(&ext)).unwrap().splits);
        if splits.len() >= n {
            break;
        }
    }
    splits
}

#[test]
fn a_bar_pulled_along_x_cracks_across_x() {
    // 20 kPa on the end: twice the toughness in the bar's uniform tension.
    let (mut sim, load) = pulled(2e4, 1);
    let mass0: f64 = sim.masses().iter().sum();
    let splits = run(&mut sim, &load, 500, 1);
    assert_eq!(splits.len(), 1, "no crack within 0.5 s");
    let s = &splits[0];
    let angle = s.normal.x.abs().min(1.0).acos().to_degrees();
    eprintln!(
        "first crack: tet {} at {:.4e} Pa, normal {:.1}° off x",
        s.tet, s.principal_stress, angle
    );
    assert!(angle < 10.0, "crack normal {:?} is {angle:.1}° off x", s.normal);
    assert!(s.principal_stress > 1e4);
    assert_eq!(sim.positions().len(), 304 + 1 + s.separated.len());
    // The new vertex starts where the split one is; mass is redistributed, not created.
    assert_eq!(sim.positions()[s.new_vertex], sim.positions()[s.vertex]);
    let mass: f64 = sim.masses().iter().sum();
    assert!((mass - mass0).abs() < 1e-12 * mass0, "mass {mass} vs {mass0}");
}

#[test]
fn below_the_toughness_nothing_breaks() {
    // 2.5 kPa: even doubled by the sudden load and by the clamp's corners, below 10 kPa.
    let (mut sim, load) = pulled(2.5e3, 1);
    assert!(run(&mut sim, &load, 1000, 1).is_empty());
    assert_eq!(sim.positions().len(), 304);
}

#[test]
fn a_broken_body_stays_stable() {
    let (mut sim, load) = pulled(2e4, 4);
    // The crack relieves the bar after a few splits (4 measured in 2 s).
    let splits = run(&mut sim, &load, 2000, 12);
    assert!(splits.len() >= 2, "only {} splits", splits.len());
    // No more cracking and no load: 1,000 damped steps must not gain energy.
    let mut p = *sim.params();
    p.fracture.enabled = false;
    sim.set_params(p).unwrap();
    let energy = |sim: &mut Simulation| {
        let e = sim.energy();
        e.kinetic + e.elastic
    };
    let mut last = energy(&mut sim);
    let first = last;
    for step in 0..1000 {
        sim.step(&StepInput::default()).unwrap();
        let e = energy(&mut sim);
        // Backward Euler with damping dissipates; 1e-9 of the start is round-off headroom.
        assert!(e <= last + 1e-9 * first, "step {step}: energy rose from {last} to {e}");
        last = e;
    }
    assert!(last < first, "no dissipation: {first} → {last}");
    assert!(sim.positions().iter().all(|x| x.iter().all(|c| c.is_finite())));
}

#[test]
fn the_same_inputs_give_the_same_cracks() {
    let crack = || {
        let (mut sim, load) = pulled(3e4, 3);
        let splits = run(&mut sim, &load, 400, 30);
        (splits, sim.positions().to_vec())
    };
    let (a, xa) = crack();
    let (b, xb) = crack();
    eprintln!("{} splits, {} vertices", a.len(), xa.len());
    assert!(a.len() >= 2, "{} splits", a.len());
    assert_eq!(a, b);
    assert_eq!(xa, xb);
}
