//! Contact of a body with itself: objects on each other, a fold held apart, a dropped ball.

mod common;
use common::{cube, table};

use ductile_core::{Collider, ContactParams, Rayleigh, Shape, SimParams, Simulation, StepInput, TetMesh};
use nalgebra::{Isometry3, Vector3};

const G: f64 = 9.81;

fn settled_params() -> SimParams {
    let mut p = SimParams::default();
    p.material.youngs_modulus = 1e5;
    p.material.density = 500.0;
    // Light mass damping: the blocks settle within the run.
    p.damping = Rayleigh {
        mass: 10.0,
        stiffness: 0.0,
    };
    p
}

/// Two 0.1 m blocks (0.5 kg each) stacked on a table, the upper one dropped from 1 mm.
fn stack(self_contact: bool) -> Simulation {
    let lower = cube(Vector3::new(-0.05, -0.05, 0.0), 0.1, 4);
    let upper = cube(Vector3::new(-0.05, -0.05, 0.101), 0.1, 4);
    let (mesh, objects) = TetMesh::join(&[lower, upper]).unwrap();
    let mut p = settled_params();
    p.contact.self_contact = self_contact;
    let mut sim = Simulation::new(mesh, &[], p).unwrap();
    sim.set_objects(&objects).unwrap();
    sim.set_static_colliders(&[table()]).unwrap();
    sim
}

#[test]
fn stacked_blocks_carry_each_others_weight() {
    let mut sim = stack(true);
    let half = sim.masses().iter().sum::<f64>() / 2.0;
    // The load over the last 0.2 s of 1.5 s, averaged (the stack rings faintly after landing).
    let (mut table_z, mut pair_z, mut pen, mut points, mut n) = (0.0, 0.0, 0.0f64, 0u32, 0);
    for step in 0..1500 {
        sim.step(&StepInput::default()).unwrap();
        if step >= 1300 {
            table_z += sim.collider_loads()[0].force.z;
            let pair = sim
                .pair_loads()
                .iter()
                .find(|l| (l.a, l.b) == (0, 1))
                .expect("the blocks touch");
            pair_z += pair.force.z;
            pen = pen.max(pair.max_penetration);
            points = points.max(pair.count);
            n += 1;
        }
    }
    let (table_z, pair_z) = (table_z / n as f64, pair_z / n as f64);
    let w = half * G;
    println!(
        "table {table_z:.5} N (weights {:.5}), on the lower block {pair_z:.5} N (upper weight {w:.5}), max penetration {pen:.3e} m over {points} points",
        2.0 * w
    );
    // At rest the table carries both weights and the lower block the upper one's; 1% allows
    // the residual ringing averaged over 0.2 s and the mass damping of what still moves.
    assert!((-table_z - 2.0 * w).abs() < 0.01 * 2.0 * w, "table carries {table_z}");
    assert!((-pair_z - w).abs() < 0.01 * w, "the lower block carries {pair_z}");
    // Each contact point carries k·δ and together they carry the upper weight W, so no point is
    // deeper than W/k (all of it on one point); the mean depth is W/(N·k).
    let k = sim.params().contact.stiffness;
    println!("mean depth W/(N·k) = {:.3e} m", w / (points as f64 * k));
    assert!(pen < w / k, "penetration {pen} ≥ W/k = {}", w / k);
    // No vertex of the upper block is inside the lower block (or on its tets' faces, within
    // round-off: the grids are aligned, so a vertex that went in straight down lies on the
    // edges between the tets below it) deeper than W/k below the lower block's highest point
    // (the vertices of its bottom edges may hang beside the lower block's bulged top edges:
    // those are outside it, and not checked).
    let objects = sim.vertex_objects();
    let x = sim.positions();
    let top = (0..objects.len())
        .filter(|&v| objects[v] == 0)
        .map(|v| x[v].z)
        .fold(f64::NEG_INFINITY, f64::max);
    let lower_tets: Vec<[usize; 4]> = sim
        .mesh()
        .tets()
        .iter()
        .copied()
        .filter(|t| objects[t[0]] == 0)
        .collect();
    let inside = |p: &Vector3<f64>, t: &[usize; 4]| {
        let c = t.map(|i| x[i]);
        let vol = |a: &Vector3<f64>, b: &Vector3<f64>, cc: &Vector3<f64>, d: &Vector3<f64>| {
            (b - a).cross(&(cc - a)).dot(&(d - a))
        };
        let whole = vol(&c[0], &c[1], &c[2], &c[3]);
        [
            vol(p, &c[1], &c[2], &c[3]),
            vol(&c[0], p, &c[2], &c[3]),
            vol(&c[0], &c[1], p, &c[3]),
            vol(&c[0], &c[1], &c[2], p),
        ]
        .iter()
        .all(|v| v / whole >= -1e-9)
    };
    for v in (0..objects.len()).filter(|&v| objects[v] == 1) {
        if lower_tets.iter().any(|t| inside(&x[v], t)) {
            assert!(
                x[v].z > top - w / k,
                "upper vertex {v} at z = {} inside the lower block (top {top})",
                x[v].z
            );
        }
    }
}

/// Two blocks of 8 × 8 × 4 cells (0.1 × 0.1 × 0.05 m) stacked with their grids aligned, the
/// upper one dropped from 0.5 mm: each vertex of the upper block's bottom lands on a vertex of
/// the lower block's top, and each one that goes in lies on the edges between the tets below it.
#[test]
fn a_stack_with_aligned_grids_pushes_out_every_point_that_went_in() {
    let block =
        |z: f64| TetMesh::generate_box(Vector3::new(-0.05, -0.05, z), Vector3::new(0.1, 0.1, 0.05), [8, 8, 4]).unwrap();
    let (mesh, objects) = TetMesh::join(&[block(0.0), block(0.0505)]).unwrap();
    let mut sim = Simulation::new(mesh, &[], settled_params()).unwrap();
    sim.set_objects(&objects).unwrap();
    sim.set_static_colliders(&[table()]).unwrap();
    for _ in 0..1000 {
        sim.step(&StepInput::default()).unwrap();
    }
    let pair = *sim
        .pair_loads()
        .iter()
        .find(|l| (l.a, l.b) == (0, 1))
        .expect("the blocks touch");
    // How deep each upper vertex is in the lower block: the grids are aligned, so each vertex
    // of the upper block's bottom was (at rest) on a vertex of the lower block's top; the depth
    // is how far it is below that vertex now.
    let objects = sim.vertex_objects();
    let (x, rest) = (sim.positions(), sim.mesh().vertices());
    let key = |v: usize| [rest[v].x, rest[v].y].map(|c| (c * 1e6).round() as i64);
    let lower_top: std::collections::BTreeMap<[i64; 2], usize> = (0..objects.len())
        .filter(|&v| objects[v] == 0 && (rest[v].z - 0.05).abs() < 1e-9)
        .map(|v| (key(v), v))
        .collect();
    let (mut deepest, mut inside) = (0.0f64, 0);
    for v in (0..objects.len()).filter(|&v| objects[v] == 1 && (rest[v].z - 0.0505).abs() < 1e-9) {
        let depth = x[lower_top[&key(v)]].z - x[v].z;
        if depth > 0.0 {
            inside += 1;
            deepest = deepest.max(depth);
        }
    }
    let w = sim.masses().iter().sum::<f64>() / 2.0 * G;
    println!(
        "{inside} upper vertices below the lower ones they landed on, the deepest by {deepest:.3e} m; {} contact points, deepest {:.3e} m; they carry {:.5} N (upper weight {w:.5})",
        pair.count, pair.max_penetration, -pair.force.z
    );
    // Every vertex that went in is caught and pushed out: none lies deeper than the deepest
    // contact the step reported (its depth is measured to the triangle's plane, which the
    // vertex below spans up to the tilt of the lower top: 10% covers it).
    assert!(inside > 0, "no upper vertex went into the lower block");
    assert!(
        deepest <= 1.1 * pair.max_penetration,
        "a vertex is {deepest} m in the lower block, the deepest contact {}",
        pair.max_penetration
    );
    // At rest the contact carries the upper weight (1%, as for the stack above).
    assert!(
        (-pair.force.z - w).abs() < 0.01 * w,
        "the lower block carries {}",
        pair.force.z
    );
}

#[test]
fn without_self_contact_the_upper_block_falls_through() {
    let mut sim = stack(false);
    for _ in 0..600 {
        sim.step(&StepInput::default()).unwrap();
    }
    let objects = sim.vertex_objects();
    let upper_mean: f64 = (0..objects.len())
        .filter(|&v| objects[v] == 1)
        .map(|v| sim.positions()[v].z)
        .sum::<f64>()
        / objects.iter().filter(|&&o| o == 1).count() as f64;
    // Its centre started at 0.151 m; through the lower block it sinks towards the table.
    assert!(upper_mean < 0.1, "upper block centre at {upper_mean}");
    assert!(sim.pair_loads().is_empty());
}

/// A U of 1 cm cells: a lower arm clamped along its bottom, an upper arm 2 cm above it, joined
/// at x = 0; 20 cm long, 2 cm wide, arms 2 cm thick.
fn hairpin(self_contact: bool) -> Simulation {
    let mesh = TetMesh::generate_cells(Vector3::zeros(), 0.01, [20, 2, 6], |i, _, k| {
        i < 2 || !(2..4).contains(&k)
    })
    .unwrap();
    let clamp = common::on_plane(&mesh, 2, 0.0);
    let mut p = settled_params();
    p.material.youngs_modulus = 1e6;
    p.gravity = Vector3::zeros();
    p.contact = ContactParams {
        self_contact,
        ..ContactParams::default()
    };
    Simulation::new(mesh, &clamp, p).unwrap()
}

/// Presses the upper arm's tip down 2.5 cm over 0.5 s with a finger (0.5 cm past the gap),
/// holds for 0.3 s; returns the smallest gap between the arms over the run and the finger's
/// force at the end.
fn fold(self_contact: bool) -> (f64, f64) {
    let mut sim = hairpin(self_contact);
    let finger = |z: f64| Collider {
        name: "finger".into(),
        shape: Shape::Box {
            size: Vector3::new(0.03, 0.1, 0.02),
        },
        pose: Isometry3::translation(0.185, 0.01, z + 0.01),
        friction: 0.0,
    };
    sim.set_gripper(&[finger(0.0605)], 0.0).unwrap();
    sim.set_gripper(&[finger(0.0355)], 0.5).unwrap();
    // Facing vertices of the arms (the upper arm's bottom over the lower arm's top), paired by
    // their rest x and y.
    let rest = sim.mesh().vertices().to_vec();
    let face = |z: f64| -> Vec<usize> {
        (0..rest.len())
            .filter(|&v| rest[v].x > 0.025 && (rest[v].z - z).abs() < 1e-9)
            .collect()
    };
    let (upper, lower) = (face(0.04), face(0.02));
    let pairs: Vec<(usize, usize)> = upper
        .iter()
        .flat_map(|&u| lower.iter().map(move |&l| (u, l)))
        .filter(|&(u, l)| (rest[u].x - rest[l].x).abs() < 1e-9 && (rest[u].y - rest[l].y).abs() < 1e-9)
        .collect();
    assert_eq!(pairs.len(), 18 * 3);
    let mut gap = f64::INFINITY;
    for _ in 0..800 {
        sim.step(&StepInput::default()).unwrap();
        let x = sim.positions();
        gap = pairs.iter().map(|&(u, l)| x[u].z - x[l].z).fold(gap, f64::min);
    }
    (gap, sim.collider_loads()[0].force.z)
}

#[test]
fn a_fold_is_held_apart_by_self_contact() {
    let (gap, pushed) = fold(true);
    let k = ContactParams::default().stiffness;
    println!("smallest gap {gap:.3e} m, finger force {pushed:.3} N");
    // The finger's push reaches the lower arm through the contact points, each taking k·δ: no
    // point goes deeper than F/k (all of it on one point).
    assert!(pushed > 0.0);
    assert!(gap > -pushed / k, "the arms overlap by {gap} m (F/k = {})", pushed / k);
    // Without self-contact the same push drives the upper arm's tip 0.5 cm into the lower arm.
    let (through, _) = fold(false);
    assert!(through < -0.003, "without self-contact the gap is {through}");
}

/// A ball of radius 3 cm in 1 cm cells, dropped from 5 cm above a clamped block onto it.
#[test]
fn a_ball_dropped_on_a_block_never_passes_through_and_gains_no_energy() {
    let block =
        TetMesh::generate_box(Vector3::new(-0.05, -0.05, 0.0), Vector3::new(0.1, 0.1, 0.04), [5, 5, 2]).unwrap();
    let c = 3.0;
    let ball = TetMesh::generate_cells(Vector3::new(-0.03, -0.03, 0.09), 0.01, [6, 6, 6], |i, j, k| {
        let d = Vector3::new(i as f64 + 0.5 - c, j as f64 + 0.5 - c, k as f64 + 0.5 - c);
        d.norm() < c
    })
    .unwrap();
    let nb = block.num_vertices();
    let (mesh, objects) = TetMesh::join(&[block, ball]).unwrap();
    let clamp = common::on_plane(&mesh, 2, 0.0);
    let mut p = SimParams::default();
    p.material.youngs_modulus = 2e5;
    p.material.density = 1000.0;
    p.damping = Rayleigh::NONE;
    let mut sim = Simulation::new(mesh, &clamp, p).unwrap();
    sim.set_objects(&objects).unwrap();
    let e0 = sim.energy().total();
    let mut lowest = f64::INFINITY;
    let mut touched = false;
    for _ in 0..600 {
        sim.step(&StepInput::default()).unwrap();
        let e = sim.energy().total();
        // Backward Euler and the contact damping only remove energy; the penalty's stored
        // energy (≥ 0) is left out of `e`, so e ≤ e0 holds throughout (1e-9 J of round-off).
        assert!(e <= e0 + 1e-9, "energy grew from {e0} to {e}");
        let x = sim.positions();
        lowest = lowest.min((nb..x.len()).map(|v| x[v].z).fold(f64::INFINITY, f64::min));
        touched |= sim.pair_loads().iter().any(|l| (l.a, l.b) == (0, 1));
    }
    assert!(touched, "the ball reached the block");
    // The block's top is at 0.04 m; the ball's weight and its landing push its surface at
    // most a few mm into it (k·δ balances the impact), never through (0 m).
    println!("lowest ball point {lowest:.5} m");
    assert!(lowest > 0.035, "the ball went into the block to {lowest}");
}
