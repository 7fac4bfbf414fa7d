//! Same inputs → bit-identical results, whatever the thread count: every parallel sum runs in
//! a fixed order. The mesh is large enough (12,960 tets, 9,261 free dofs) for every stage and
//! vector kernel to take its parallel path, with block-Jacobi, the two-level coarse correction and
//! the factored preconditioner;
//! and two blocks pressed into each other, whose self-contact check (1,204 surface vertices, ten
//! pieces of 128: past the eight from which it runs in parallel) does too.

mod common;
use ductile_core::StepInput;
use ductile_core::{Preconditioner, SimParams, Simulation, TetMesh};
use nalgebra::Vector3;

fn run(threads: usize, preconditioner: Choice) -> (Vec<Vector3<f64>>, Vec<usize>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(1.0, 0.1, 0.1), [60, 6, 6]).unwrap();
        let clamp = common::on_plane(&mesh, 0, 0.0);
        let mut p = SimParams {
            damping: ductile_core::Rayleigh::NONE,
            ..SimParams::default()
        };
        p.cg.two_level = preconditioner == Choice::TwoLevel;
        p.cg.two_level_min_vertices = 1000;
        if preconditioner == Choice::Factored {
            p.cg.preconditioner = Preconditioner::Factored;
        }
        let mut sim = Simulation::new(mesh, &clamp, p).unwrap();
        let mut push = vec![Vector3::zeros(); sim.positions().len()];
        push[sim.positions().len() - 1] = Vector3::new(0.0, 0.5, 0.0);
        let iters = (0..30)
            .map(|k| {
                sim.step(&StepInput::forces(if k < 10 { &push } else { &[] }))
                    .unwrap()
                    .cg
                    .unwrap()
                    .iterations
            })
            .collect();
        (sim.positions().to_vec(), iters)
    })
}

/// The preconditioners the step can use.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Choice {
    BlockJacobi,
    TwoLevel,
    Factored,
}

/// Whether two sets of positions are the same to the bit.
fn bit_identical(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.iter().zip(q.iter()).all(|(x, y)| x.to_bits() == y.to_bits()))
}

#[test]
fn results_are_bit_identical_on_one_and_two_threads() {
    for choice in [Choice::BlockJacobi, Choice::TwoLevel, Choice::Factored] {
        let (a, ia) = run(1, choice);
        let (b, ib) = run(2, choice);
        assert_eq!(ia, ib, "{choice:?}: CG iteration counts differ");
        assert!(
            bit_identical(&a, &b),
            "{choice:?}: positions differ between 1 and 2 threads"
        );
        let (c, _) = run(2, choice);
        assert_eq!(b, c, "{choice:?}: two runs on two threads differ");
    }
}

/// Per step: the number of touching points between the two blocks and their force's bits.
type PairTrace = Vec<(u32, [u64; 3])>;

/// Two 0.1 m blocks of 10³ cells, the upper one sunk 0.5 mm into the lower (sunk 2 mm, it
/// bounces off and the pair stops touching for four steps), on a table: the positions after 20
/// steps and the self-contact load of the pair after each.
fn pressed(threads: usize) -> (Vec<Vector3<f64>>, PairTrace) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let block = |z: f64| common::cube(Vector3::new(-0.05, -0.05, z), 0.1, 10);
        let (mesh, objects) = TetMesh::join(&[block(0.0), block(0.0995)]).unwrap();
        let mut p = SimParams::default();
        p.material.youngs_modulus = 1e5;
        p.contact.self_contact = true;
        let mut sim = Simulation::new(mesh, &[], p).unwrap();
        sim.set_objects(&objects).unwrap();
        sim.set_static_colliders(&[common::table()]).unwrap();
        // More than eight pieces of 128 surface vertices, so the check runs in parallel.
        assert!(
            sim.surface_vertices().len() > 8 * 128,
            "{} surface vertices",
            sim.surface_vertices().len()
        );
        let loads = (0..20)
            .map(|_| {
                sim.step(&StepInput::default()).unwrap();
                let l = sim
                    .pair_loads()
                    .iter()
                    .find(|l| (l.a, l.b) == (0, 1))
                    .copied()
                    .unwrap_or_default();
                (l.count, [l.force.x.to_bits(), l.force.y.to_bits(), l.force.z.to_bits()])
            })
            .collect();
        (sim.positions().to_vec(), loads)
    })
}

#[test]
fn self_contact_is_bit_identical_on_one_and_two_threads() {
    let (a, la) = pressed(1);
    let (b, lb) = pressed(2);
    assert!(
        la.iter().all(|(count, _)| *count > 0),
        "the blocks press on each other: {la:?}"
    );
    assert_eq!(la, lb, "self-contact loads differ between 1 and 2 threads");
    assert!(bit_identical(&a, &b), "positions differ between 1 and 2 threads");
}
