//! The cost of contact between objects: two 4,800-tet blocks (0.1 × 0.1 × 0.08 m, 10×10×8
//! cells) on a table, one resting on the other, against the same two side by side, apart
//! (target: pressed together at most 1.3× apart). The steps are timed alternately, so the
//! machine's drift falls on both alike. Two stacks, each timed at rest, after 3 s:
//! - the upper block's grid exactly above the lower one's (each vertex on a vertex: the points
//!   that go in lie on the edges between the tets below them);
//! - the upper block shifted by about a third of a cell in x and y (no vertex above a vertex).
//!
//! `cargo bench -p ductile-core --bench self_contact` (medians, with the spread p10–p90).

mod common;

use common::spread;
use ductile_core::{Collider, Rayleigh, Shape, SimParams, Simulation, StepInput, TetMesh};
use nalgebra::{Isometry3, Vector3};
use std::time::Instant;

fn scene(stacked: bool, shift: [f64; 2], settle: usize) -> Simulation {
    let size = Vector3::new(0.1, 0.1, 0.08);
    let block = |o: Vector3<f64>| TetMesh::generate_box(o, size, [10, 10, 8]).unwrap();
    let lower = block(Vector3::new(-0.05, -0.05, 0.0));
    let other = if stacked {
        block(Vector3::new(-0.05 + shift[0], -0.05 + shift[1], 0.0805))
    } else {
        block(Vector3::new(0.1, -0.05, 0.0))
    };
    let (mesh, objects) = TetMesh::join(&[lower, other]).unwrap();
    let mut p = SimParams::default();
    p.material.youngs_modulus = 1e5;
    p.material.density = 500.0;
    p.damping = Rayleigh {
        mass: 10.0,
        stiffness: 0.0,
    };
    let mut sim = Simulation::new(mesh, &[], p).unwrap();
    sim.set_objects(&objects).unwrap();
    let table = Collider {
        name: "table".into(),
        shape: Shape::Box {
            size: Vector3::new(1.0, 1.0, 0.1),
        },
        pose: Isometry3::translation(0.0, 0.0, -0.05),
        friction: -1.0,
    };
    sim.set_static_colliders(&[table]).unwrap();
    for _ in 0..settle {
        sim.step(&StepInput::default()).unwrap();
    }
    sim
}

fn main() {
    let mut first = true;
    for (what, shift, settle) in [
        ("grids aligned, at rest after 3 s", [0.0, 0.0], 3000),
        (
            "upper block shifted by (3.1, 1.7) mm, at rest after 3 s",
            [0.0031, 0.0017],
            3000,
        ),
    ] {
        let (mut pressed, mut apart) = (scene(true, shift, settle), scene(false, shift, settle));
        let pairs = pressed
            .pair_loads()
            .iter()
            .find(|l| (l.a, l.b) == (0, 1))
            .map_or(0, |l| l.count);
        assert!(pairs > 0, "the stacked blocks do not touch");
        assert!(apart.pair_loads().is_empty(), "the blocks side by side touch");
        let speed = |s: &Simulation| s.velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
        let moving = speed(&pressed);
        let (mut tp, mut ta) = (Vec::new(), Vec::new());
        let (mut ip, mut ia) = (0, 0);
        for _ in 0..60 {
            let t = Instant::now();
            ip += pressed.step(&StepInput::default()).unwrap().cg.unwrap().iterations;
            tp.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            ia += apart.step(&StepInput::default()).unwrap().cg.unwrap().iterations;
            ta.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (p, p10, p90) = spread(tp);
        let (a, a10, a90) = spread(ta);
        if first {
            println!(
                "two blocks of {} tets on a table, {} threads",
                pressed.mesh().num_tets() / 2,
                rayon::current_num_threads()
            );
            first = false;
        }
        println!("{what} (fastest vertex of the stack {moving:.1e} m/s):");
        println!(
            "  apart                {a:7.2} ms ({a10:.2}–{a90:.2}), CG {:.1} iterations",
            ia as f64 / 60.0
        );
        println!(
            "  one on the other     {p:7.2} ms ({p10:.2}–{p90:.2}), CG {:.1} iterations, {pairs} contact points between them",
            ip as f64 / 60.0
        );
        println!("  pressed / apart      {:7.2} (target ≤ 1.3)", p / a);
    }
}
