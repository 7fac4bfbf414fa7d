//! The cost of fracture on the 12,960-tet beam (1.0 × 0.1 × 0.1 m, 60×6×6 cells, clamped at
//! x = 0, pulled along x): a plain implicit step; a step plus the fracture check that finds
//! nothing to split; a step whose fracture check splits one vertex (rebuilding the body) —
//! target: at most 3 plain steps; and the step after it, with its CG iterations (the crack has
//! changed the stiffness, so the solve has more to do).
//!
//! `cargo bench --bench fracture` (medians over repeated runs, with the spread).

use ductile::sim::{Fracture, SimParams, Simulation, TetMesh};
use nalgebra::Vector3;
use std::time::Instant;

fn beam(toughness: f64) -> (Simulation, Vec<Vector3<f64>>) {
    let mesh = TetMesh::generate_box(Vector3::new(0.0, -0.05, 0.5), Vector3::new(1.0, 0.1, 0.1), [60, 6, 6]).unwrap();
    let clamp = mesh.vertices_in_box(&Vector3::new(-1e-6, -1.0, -1.0), &Vector3::new(1e-6, 1.0, 2.0));
    let tip: Vec<usize> = (0..mesh.num_vertices())
        .filter(|&v| (mesh.vertices()[v].x - 1.0).abs() < 1e-9)
        .collect();
    let mut load = vec![Vector3::zeros(); mesh.num_vertices()];
    for &v in &tip {
        load[v] = Vector3::new(400.0 / tip.len() as f64, 0.0, 0.0); // 40 kPa on the end
    }
    let mut p = SimParams {
        gravity: Vector3::zeros(),
        fracture: Fracture {
            enabled: true,
            toughness,
            max_splits_per_step: 1,
            seed: 1,
        },
        ..Default::default()
    };
    p.damping.mass = 10.0;
    (Simulation::new(mesh, &clamp, p).unwrap(), load)
}

fn median(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[v.len() / 10], v[v.len() * 9 / 10])
}

fn main() {
    // Plain steps and steps with a check that finds nothing (toughness out of reach).
    let (mut sim, load) = beam(1e12);
    for _ in 0..20 {
        sim.step(&load).unwrap();
    }
    let (mut plain, mut checked) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let t = Instant::now();
        sim.step(&load).unwrap();
        plain.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        sim.step(&load).unwrap();
        assert!(sim.fracture().unwrap().is_empty());
        checked.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (p, p10, p90) = median(plain);
    let (c, c10, c90) = median(checked);
    println!("12,960 tets, 2,989 vertices, 2 threads available");
    println!("  plain step                      {p:7.2} ms ({p10:.2}–{p90:.2})");
    println!(
        "  step + check, no split          {c:7.2} ms ({c10:.2}–{c90:.2})  = {:.2} plain steps",
        c / p
    );
    // Split steps: the load breaks the beam; time the step whose check splits, plus the next.
    let (mut split, mut after, mut iters) = (Vec::new(), Vec::new(), Vec::new());
    for run in 0..5 {
        let (mut sim, load) = beam(1.5e4);
        let mut ext = load.clone();
        let mut done = false;
        let mut last_iters = 0;
        for _ in 0..3000 {
            let t = Instant::now();
            let r = sim.step(&ext).unwrap();
            let s = sim.fracture().unwrap();
            if !s.is_empty() {
                split.push(t.elapsed().as_secs_f64() * 1e3);
                ext.resize(sim.positions().len(), Vector3::zeros());
                let t = Instant::now();
                let r2 = sim.step(&ext).unwrap();
                after.push(t.elapsed().as_secs_f64() * 1e3);
                iters.push((last_iters, r2.cg.map(|c| c.iterations).unwrap_or(0)));
                done = true;
                break;
            }
            last_iters = r.cg.map(|c| c.iterations).unwrap_or(0);
        }
        assert!(done, "run {run}: no split");
    }
    let (s, s10, s90) = median(split);
    println!(
        "  step + check + split + rebuild  {s:7.2} ms ({s10:.2}–{s90:.2})  = {:.2} plain steps (target ≤ 3)",
        s / p
    );
    let (a, a10, a90) = median(after);
    println!(
        "  the step after the split        {a:7.2} ms ({a10:.2}–{a90:.2}); CG iterations before → after: {iters:?}"
    );
}
