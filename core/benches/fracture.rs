//! The cost of fracture on the 12,960-tet beam (1.0 × 0.1 × 0.1 m, 60×6×6 cells, clamped at
//! x = 0, pulled along x): a plain implicit step; a step plus the fracture check that finds
//! nothing to split; and, from the state just before the first crack, that step alone against
//! the same step with the check that splits one vertex and rebuilds the body (target: the split
//! step costs at most 3 plain steps).
//!
//! `cargo bench --bench fracture` (medians over repeated runs, with the spread).

use ductile_core::StepInput;
use ductile_core::{Fracture, SimParams, Simulation, TetMesh};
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
        damping: ductile_core::Rayleigh::NONE,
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
        sim.step(&StepInput::forces(&load)).unwrap();
    }
    let (mut plain, mut checked) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let t = Instant::now();
        sim.step(&StepInput::forces(&load)).unwrap();
        plain.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        sim.step(&StepInput::forces(&load)).unwrap();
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
    // Split steps, compared with plain steps from the same state: run until the check first
    // splits, keeping the state before that step; from clones of it, time the step alone and
    // the step with the check that splits (and the rebuild).
    let (mut sim, load) = beam(1.5e4);
    let before = loop {
        let saved = sim.clone();
        sim.step(&StepInput::forces(&load)).unwrap();
        if !sim.fracture().unwrap().is_empty() {
            break saved;
        }
        assert!(sim.time() < 3.0, "no split within 3 s");
    };
    let (mut same_plain, mut split, mut rebuild) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..7 {
        let mut a = before.clone();
        let t = Instant::now();
        a.step(&StepInput::forces(&load)).unwrap();
        same_plain.push(t.elapsed().as_secs_f64() * 1e3);
        let mut b = before.clone();
        let t = Instant::now();
        b.step(&StepInput::forces(&load)).unwrap();
        let t2 = Instant::now();
        assert_eq!(b.fracture().unwrap().len(), 1);
        rebuild.push(t2.elapsed().as_secs_f64() * 1e3);
        split.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (q, q10, q90) = median(same_plain);
    let (s, s10, s90) = median(split);
    let (r, r10, r90) = median(rebuild);
    println!("  from the state before the first split (7 clones each):");
    println!("    that step, no check            {q:7.2} ms ({q10:.2}–{q90:.2})");
    println!(
        "    that step + check that splits  {s:7.2} ms ({s10:.2}–{s90:.2})  = {:.2} of that step (target ≤ 3); the check with its split and rebuild {r:.2} ms ({r10:.2}–{r90:.2}) = {:.2} plain steps",
        s / q,
        r / p
    );
}
