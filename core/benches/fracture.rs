//! The cost of fracture on the 12,960-tet beam (1.0 × 0.1 × 0.1 m, 60×6×6 cells, clamped at
//! x = 0, pulled along x): a plain implicit step; a step plus the fracture check that finds
//! nothing to split; and, from the state just before the first crack, that step alone against
//! the same step with the check that splits one vertex and rebuilds the body (target: the split
//! step costs at most 3 plain steps).
//!
//! `cargo bench -p ductile-core --bench fracture` (medians over repeated runs, with the spread).

mod common;

use common::spread;
use ductile_core::{Fracture, SimParams, Simulation, Stage, StepInput, TetMesh};
use nalgebra::Vector3;
use std::cell::Cell;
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
            ..Fracture::default()
        },
        damping: ductile_core::Rayleigh::NONE,
        ..Default::default()
    };
    p.damping.mass = 10.0;
    (Simulation::new(mesh, &clamp, p).unwrap(), load)
}

/// The same simulation with the fracture check off.
fn without_check(sim: &Simulation) -> Simulation {
    let mut plain = sim.clone();
    let mut p = *plain.params();
    p.fracture.enabled = false;
    plain.set_params(p).unwrap();
    plain
}

fn main() {
    // Plain steps and steps with a check that finds nothing (toughness out of reach).
    let (mut checked_sim, load) = beam(1e12);
    let step = |sim: &mut Simulation| sim.step(&StepInput::forces(&load)).unwrap();
    for _ in 0..20 {
        step(&mut checked_sim);
    }
    let mut plain_sim = without_check(&checked_sim);
    let (mut plain, mut checked) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let t = Instant::now();
        step(&mut plain_sim);
        plain.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        assert!(step(&mut checked_sim).splits.is_empty());
        checked.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (p, p10, p90) = spread(plain);
    let (c, c10, c90) = spread(checked);
    println!("12,960 tets, 2,989 vertices, 2 threads available");
    println!("  plain step                      {p:7.2} ms ({p10:.2}–{p90:.2})");
    println!(
        "  step + check, no split          {c:7.2} ms ({c10:.2}–{c90:.2})  = {:.2} plain steps",
        c / p
    );
    // Split steps, compared with plain steps from the same state: run until the check first
    // splits, keeping the state before that step; from clones of it, time the step without
    // the check, and the step with the check that splits (and the rebuild, from the end of
    // the update to the end of the fracture stage).
    let (mut sim, load) = beam(1.5e4);
    let before = loop {
        let saved = sim.clone();
        if !sim.step(&StepInput::forces(&load)).unwrap().splits.is_empty() {
            break saved;
        }
        assert!(sim.time() < 3.0, "no split within 3 s");
    };
    let (mut same_plain, mut split, mut rebuild) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..7 {
        let mut a = without_check(&before);
        let t = Instant::now();
        a.step(&StepInput::forces(&load)).unwrap();
        same_plain.push(t.elapsed().as_secs_f64() * 1e3);
        let mut b = before.clone();
        let updated = Cell::new(None);
        let observer = |stage: Stage| {
            if stage == Stage::Update {
                updated.set(Some(Instant::now()));
            }
        };
        let t = Instant::now();
        let r = b
            .step(&StepInput {
                forces: &load,
                springs: &[],
                observer: Some(&observer),
            })
            .unwrap();
        split.push(t.elapsed().as_secs_f64() * 1e3);
        rebuild.push(updated.get().unwrap().elapsed().as_secs_f64() * 1e3);
        assert_eq!(r.splits.len(), 1);
    }
    let (q, q10, q90) = spread(same_plain);
    let (s, s10, s90) = spread(split);
    let (r, r10, r90) = spread(rebuild);
    println!("  from the state before the first split (7 clones each):");
    println!("    that step, no check            {q:7.2} ms ({q10:.2}–{q90:.2})");
    println!(
        "    that step + check that splits  {s:7.2} ms ({s10:.2}–{s90:.2})  = {:.2} of that step (target ≤ 3); the check with its split and rebuild {r:.2} ms ({r10:.2}–{r90:.2}) = {:.2} plain steps",
        s / q,
        r / p
    );
}
