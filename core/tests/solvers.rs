//! Linear and nonlinear solvers: CG against the direct solve, its stop reasons with partial
//! results, Newton with line search on a large-deflection cantilever.

mod common;
use common::{cg_params, quiet_params, traction_loads};
use ductile_core::StepInput;
use ductile_core::linalg::{CgWorkspace, CholeskyFactor, ShiftedOperator, pcg};
use ductile_core::{CgParams, CgStop, ModelKind, Simulation, StaticSolver, Tangent, TetMesh};
use nalgebra::Vector3;

fn beam_system() -> (Simulation, Vec<f64>) {
    let mut sim = common::clamped_beam(Vector3::new(0.5, 0.05, 0.05), [20, 2, 2]);
    sim.assemble_stiffness(Tangent::Warped);
    let m = sim.free_masses().to_vec();
    let b: Vec<f64> = (0..3 * m.len())
        .map(|i| {
            if i % 3 == 2 {
                -9.81e-3 * m[i / 3]
            } else {
                1e-4 * ((i as f64) * 0.7).sin()
            }
        })
        .collect();
    (sim, b)
}

/// The entries of the free rows (in row order) of a per-vertex array of `sim`.
fn free_rows(sim: &Simulation, per_vertex: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    sim.dof_map()
        .vertex_of()
        .iter()
        .map(|&v| per_vertex[v as usize])
        .collect()
}

/// CG to 1e-12 agrees with the sparse Cholesky solution of `(M + h²K)·x = b` to 1e-9 relative
/// (the residual bound times the condition number, ~1e3 here).
#[test]
fn cg_matches_the_direct_solution() {
    let (sim, b) = beam_system();
    let m = sim.free_masses();
    let h2 = 1e-4;
    let direct = CholeskyFactor::new(sim.stiffness(), m, 1.0, h2)
        .unwrap()
        .solve(&b)
        .unwrap();
    let op = ShiftedOperator {
        k: sim.stiffness(),
        mass: m,
        a: 1.0,
        b: h2,
        extra: &[],
    };
    let mut ws = CgWorkspace::default();
    op.block_jacobi(&mut ws.precond);
    let mut x = vec![0.0; b.len()];
    let out = pcg(&op, &b, &mut x, &cg_params(1e-12, 10_000), &mut ws);
    assert!(out.converged() && out.relative_residual <= 1e-12, "{out:?}");
    let err = x.iter().zip(&direct).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let norm = direct.iter().map(|a| a * a).sum::<f64>().sqrt();
    assert!(err <= 1e-9 * norm, "CG vs Cholesky: {:e}", err / norm);
    // Warm start from the solution: converged with no iteration.
    let out2 = pcg(&op, &b, &mut x, &cg_params(1e-9, 10), &mut ws);
    assert_eq!(out2.iterations, 0, "{out2:?}");
}

/// Capped and failing solves return the partial result and the reason.
#[test]
fn cg_reports_partial_results_with_the_reason() {
    let (sim, b) = beam_system();
    let m = sim.free_masses();
    let op = ShiftedOperator {
        k: sim.stiffness(),
        mass: m,
        a: 0.0,
        b: 1.0,
        extra: &[],
    };
    let mut ws = CgWorkspace::default();
    op.block_jacobi(&mut ws.precond);
    let mut x = vec![0.0; b.len()];
    let out = pcg(&op, &b, &mut x, &cg_params(1e-12, 5), &mut ws);
    assert_eq!(out.stop, CgStop::MaxIterations);
    assert_eq!(out.iterations, 5);
    // (CG minimises the error in the A-norm; the residual need not fall monotonically.)
    assert!(
        out.relative_residual.is_finite() && out.relative_residual > 1e-12,
        "{out:?}"
    );
    assert!(x.iter().any(|v| *v != 0.0), "the partial iterate is returned");
    // An indefinite operator (M − K): negative curvature is detected, not hidden.
    let neg = ShiftedOperator {
        k: sim.stiffness(),
        mass: m,
        a: 1.0,
        b: -1.0,
        extra: &[],
    };
    let mut x = vec![0.0; b.len()];
    let out = pcg(&neg, &b, &mut x, &cg_params(1e-12, 1000), &mut ws);
    assert_eq!(out.stop, CgStop::NegativeCurvature, "{out:?}");
    // A NaN right-hand side.
    let mut bad = b.clone();
    bad[4] = f64::NAN;
    let out = pcg(&op, &bad, &mut x, &CgParams::default(), &mut ws);
    assert_eq!(out.stop, CgStop::NonFinite);
}

/// Large deflection: a cantilever (L = 0.5 m, 50 mm square, E = 1 MPa) under a 6 N tip load
/// that bends it by about half its length. Newton with line search converges for the corotated and
/// StVK models; the tip moves back towards the clamp (a geometric effect the linear model
/// cannot show: its axial tip displacement is zero to first order), and the nonlinear tip
/// deflection is smaller than the linear one (the load turns relative to the bent beam).
#[test]
fn newton_solves_a_large_deflection_cantilever() {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.5, 0.05, 0.05), [20, 2, 2]).unwrap();
    let clamp = common::on_plane(&mesh, 0, 0.0);
    let load = traction_loads(&mesh, Vector3::new(0.0, 0.0, -6.0 / 0.0025), |p| {
        (p.x - 0.5).abs() < 1e-9
    });
    let tip = common::on_plane(&mesh, 0, 0.5);
    let tip_disp = |sim: &Simulation| -> Vector3<f64> {
        tip.iter()
            .map(|&i| sim.positions()[i] - sim.mesh().vertices()[i])
            .sum::<Vector3<f64>>()
            / tip.len() as f64
    };
    let mut results = Vec::new();
    for model in [ModelKind::Linear, ModelKind::Corotated, ModelKind::Stvk] {
        let mut p = quiet_params();
        p.model = model;
        p.newton.tolerance = 1e-9;
        let mut sim = Simulation::new(mesh.clone(), &clamp, p).unwrap();
        let rep = sim.solve_static(&load, StaticSolver::Direct).unwrap();
        assert!(rep.converged, "{model:?}: {rep:?}");
        let d = tip_disp(&sim);
        println!(
            "{model:?}: tip displacement {d:?}, {} Newton iterations",
            rep.newton_iterations
        );
        results.push((model, d, rep.newton_iterations));
    }
    let (_, lin, lin_it) = results[0];
    assert_eq!(lin_it, 1, "the linear model converges in one Newton step");
    assert!(
        lin.x.abs() < 1e-3 * lin.z.abs(),
        "linear: no axial tip motion to first order"
    );
    for &(model, d, it) in &results[1..] {
        assert!(d.z < -0.1, "{model:?}: large deflection expected, got {}", d.z);
        assert!(
            d.x < -0.1 * d.z.abs().powi(2),
            "{model:?}: the tip must move towards the clamp, u_x = {}",
            d.x
        );
        assert!(
            d.z.abs() < lin.z.abs(),
            "{model:?}: nonlinear deflection below the linear one"
        );
        assert!(it > 1 && it < 30, "{model:?}: {it} Newton iterations");
    }
}

/// The two-level coarse correction (aggregate rigid motions, rotated with the body) solves the
/// implicit step's system to the same tolerance in at least 20% fewer iterations than
/// block-Jacobi alone,
/// and the two solutions agree within the tolerance (1e-8 here; the difference is bounded by
/// the residuals times the condition number, ~1e2 for M + h²K).
#[test]
fn two_level_correction_cuts_iterations_and_gives_the_same_solution() {
    use ductile_core::linalg::CoarseSpace;
    let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [60, 6, 6]);
    for _ in 0..100 {
        sim.step(&StepInput::default()).unwrap(); // swinging: rotated, deformed
    }
    let k = sim.assemble_stiffness(Tangent::Warped).clone();
    let m = sim.free_masses().to_vec();
    let (a, h2) = (1.0, 1e-6);
    let op = ShiftedOperator {
        k: &k,
        mass: &m,
        a,
        b: h2,
        extra: &[],
    };
    let b: Vec<f64> = (0..3 * m.len())
        .map(|i| if i % 3 == 2 { -9.81e-3 * m[i / 3] } else { 0.0 })
        .collect();
    let params = cg_params(1e-10, 10_000);
    let mut plain = CgWorkspace::default();
    op.block_jacobi(&mut plain.precond);
    let mut x1 = vec![0.0; b.len()];
    let o1 = pcg(&op, &b, &mut x1, &params, &mut plain);
    let mut two = CgWorkspace::default();
    op.block_jacobi(&mut two.precond);
    let mut cs = CoarseSpace::new(&k);
    // Reference state at rest, then rotations to the current (swung) positions.
    cs.rebuild(&k, &m, a, h2, &free_rows(&sim, sim.mesh().vertices()));
    cs.update_rotations(&free_rows(&sim, sim.positions()));
    assert!(cs.is_factored() && cs.num_aggregates() > 10);
    two.coarse = Some(cs);
    let mut x2 = vec![0.0; b.len()];
    let o2 = pcg(
        &op,
        &b,
        &mut x2,
        &CgParams {
            two_level: true,
            ..params
        },
        &mut two,
    );
    println!(
        "block-Jacobi: {} iterations; two-level: {} iterations",
        o1.iterations, o2.iterations
    );
    assert!(o1.converged() && o2.converged());
    assert!(
        o2.iterations * 4 < o1.iterations * 3,
        "two-level {} vs {}",
        o2.iterations,
        o1.iterations
    );
    let d = x1.iter().zip(&x2).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt();
    let nx = x1.iter().map(|p| p * p).sum::<f64>().sqrt();
    assert!(d <= 1e-8 * nx, "solutions differ by {:e}", d / nx);
}

/// The coarse correction `C = R·P·A_c⁻¹·Pᵀ·Rᵀ` of a body whose aggregates have turned (a
/// swung beam, then the whole of it turned by 1.2 rad): symmetric and positive, as CG needs
/// of its preconditioner, and turning the body and the residual together turns the correction
/// (`C_Q·(Q·r) = Q·(C·r)`), which holds only if the restriction and the prolongation use the
/// same frames. Tolerances: the two sides go through the same coarse solve with rounded
/// right-hand sides, so they differ by about cond(A_c)·1e-16 relative (A_c's condition number
/// is below 1e7 here: mass against h²K of 64-vertex aggregates); 1e-8 leaves room and is far
/// below the O(1) error of a wrong frame.
#[test]
fn coarse_correction_is_symmetric_positive_and_turns_with_the_body() {
    use ductile_core::linalg::CoarseSpace;
    use nalgebra::{Rotation3, Unit};
    let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [40, 4, 4]);
    for _ in 0..120 {
        sim.step(&StepInput::default()).unwrap();
    }
    let k = sim.assemble_stiffness(Tangent::Warped).clone();
    let m = sim.free_masses().to_vec();
    let (rest, swung) = (free_rows(&sim, sim.mesh().vertices()), free_rows(&sim, sim.positions()));
    let q = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)), 1.2);
    let turned: Vec<Vector3<f64>> = swung.iter().map(|x| q * x).collect();
    let space = |x: &[Vector3<f64>]| {
        let mut cs = CoarseSpace::new(&k);
        cs.rebuild(&k, &m, 1.0, 1e-6, &rest);
        cs.update_rotations(x);
        assert!(cs.is_factored() && cs.num_aggregates() > 5);
        cs
    };
    let (mut cs, mut cs_turned) = (space(&swung), space(&turned));
    let n = 3 * m.len();
    let u: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let v: Vec<f64> = (0..n).map(|i| (i as f64 * 1.13 + 0.5).cos()).collect();
    let apply = |cs: &mut CoarseSpace, r: &[f64]| {
        let mut z = vec![0.0; r.len()];
        let rz = cs.apply_add(r, &mut z);
        (z, rz)
    };
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let norm = |a: &[f64]| dot(a, a).sqrt();
    let (cu, ucu) = apply(&mut cs, &u);
    let (cv, _) = apply(&mut cs, &v);
    let asym = (dot(&u, &cv) - dot(&v, &cu)).abs() / (norm(&u) * norm(&cv));
    println!(
        "u·Cv = {:e}, v·Cu = {:e}, relative difference {asym:e}",
        dot(&u, &cv),
        dot(&v, &cu)
    );
    assert!(asym <= 1e-8, "not symmetric: {asym:e}");
    assert!(ucu > 0.0 && (ucu - dot(&u, &cu)).abs() <= 1e-12 * ucu, "u·Cu = {ucu:e}");
    let turn = |r: &[f64]| -> Vec<f64> {
        r.chunks(3)
            .flat_map(|c| (q * Vector3::new(c[0], c[1], c[2])).data.0[0])
            .collect()
    };
    let (c_turned, _) = apply(&mut cs_turned, &turn(&u));
    let expected = turn(&cu);
    let diff: Vec<f64> = c_turned.iter().zip(&expected).map(|(a, b)| a - b).collect();
    let rel = norm(&diff) / norm(&expected);
    println!("turned body: correction differs from the turned correction by {rel:e}");
    assert!(rel <= 1e-8, "the correction does not turn with the body: {rel:e}");
}

/// Stiff springs between vertices that share no tet (as self-contact makes: blocks outside the
/// pattern, `extra`): block-Jacobi alone needs many iterations, the joint solve of the coupled
/// rows few, and both reach the dense solution of `M + h²(K + S)`.
#[test]
fn coupled_rows_cut_the_iterations_of_stiff_springs_outside_the_pattern() {
    use ductile_core::linalg::ExtraBlock;
    let (sim, b) = beam_system();
    let m = sim.free_masses().to_vec();
    let h2 = 1e-4;
    let mut k = sim.stiffness().clone();
    let n = m.len();
    // Springs of 100× the largest diagonal stiffness from each of the first 40 rows to the row
    // 90 further on (about four cells apart along the beam: no shared tet), with a direction
    // that differs per spring.
    let kmax = (0..n).map(|r| k.diag_block(r).norm()).fold(0.0, f64::max);
    let mut extra = Vec::new();
    for r in 0..40 {
        let c = r + 90;
        assert!(!k.has_block(r, c));
        let d = Vector3::new(1.0, (r as f64 * 0.37).sin(), (r as f64 * 0.91).cos()).normalize();
        let s = (d * d.transpose() + nalgebra::Matrix3::identity() * 0.1) * (100.0 * kmax);
        k.add_to_block(r, r, &s);
        k.add_to_block(c, c, &s);
        extra.push(ExtraBlock {
            row: r as u32,
            col: c as u32,
            m: -s,
        });
        extra.push(ExtraBlock {
            row: c as u32,
            col: r as u32,
            m: -s,
        });
    }
    let op = ShiftedOperator {
        k: &k,
        mass: &m,
        a: 1.0,
        b: h2,
        extra: &extra,
    };
    // The dense reference: a·M + b·(K + E).
    let mut dense = k.to_dense() * h2;
    for (r, &mr) in m.iter().enumerate() {
        for i in 0..3 {
            dense[(3 * r + i, 3 * r + i)] += mr;
        }
    }
    for e in &extra {
        for i in 0..3 {
            for j in 0..3 {
                dense[(3 * e.row as usize + i, 3 * e.col as usize + j)] += h2 * e.m[(i, j)];
            }
        }
    }
    let reference = dense
        .clone()
        .cholesky()
        .expect("SPD")
        .solve(&nalgebra::DVector::from_column_slice(&b));
    let solve = |joint: bool| {
        let mut ws = CgWorkspace::default();
        if joint {
            op.prepare(&mut ws);
            assert_eq!(ws.coupled.rows_in_use(), 80, "both ends of the 40 springs");
        } else {
            op.block_jacobi(&mut ws.precond);
        }
        let mut x = vec![0.0; b.len()];
        let out = pcg(&op, &b, &mut x, &cg_params(1e-12, 10_000), &mut ws);
        assert!(out.converged(), "{out:?}");
        // A residual of 1e-12 relative bounds the error by 1e-12 × the condition number: 1e-8
        // allows up to 1e4.
        let err = x
            .iter()
            .zip(reference.iter())
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            err <= 1e-8 * reference.norm(),
            "joint {joint}: {:e}",
            err / reference.norm()
        );
        out.iterations
    };
    // The joint solve itself: on the coupled rows, z = A_SS⁻¹·r_S exactly (the element blocks
    // between neighbouring coupled rows are not symmetric one by one, so their orientation
    // counts), and the other rows keep what block-Jacobi put there.
    let mut ws = CgWorkspace::default();
    op.prepare(&mut ws);
    let rows: Vec<usize> = (0..40).chain(90..130).collect();
    let r: Vec<f64> = (0..b.len()).map(|i| ((i as f64) * 1.3).sin()).collect();
    let mut z = vec![7.0; b.len()];
    ws.coupled.apply(&r, &mut z);
    let ns = 3 * rows.len();
    let dof = |k: usize| 3 * rows[k / 3] + k % 3;
    let a_ss = nalgebra::DMatrix::from_fn(ns, ns, |i, j| dense[(dof(i), dof(j))]);
    let r_s = nalgebra::DVector::from_fn(ns, |i, _| r[dof(i)]);
    let want = a_ss.cholesky().expect("SPD").solve(&r_s);
    let got = nalgebra::DVector::from_fn(ns, |i, _| z[dof(i)]);
    assert!(
        (&got - &want).norm() <= 1e-10 * want.norm(),
        "{:e}",
        (&got - &want).norm() / want.norm()
    );
    assert_eq!(z[3 * 50], 7.0, "a row outside the coupled ones is left alone");
    let (plain, joint) = (solve(false), solve(true));
    eprintln!("block-Jacobi {plain} iterations, with the coupled rows solved together {joint}");
    assert!(2 * joint <= plain, "{joint} vs {plain} iterations");
}

/// With a long time step the implicit step's block-Jacobi CG needs many iterations (the wave
/// crosses many cells per step); after five such steps past the warm-up the coarse correction
/// switches itself on, the iterations drop, and the motion is that of the run without it:
/// every step is solved to the same relative residual (1e-8 here), so the two trajectories
/// differ by the solve errors, ~1e-8 × the condition number (~1e3 at this step) per step,
/// far below the 1e-4 of the tip deflection asserted. Setting the threshold to 0 keeps it off.
#[test]
fn slow_block_jacobi_solves_switch_the_coarse_correction_on() {
    let run = |above: usize| {
        let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [40, 4, 4]);
        let mut p = *sim.params();
        p.time_step = 0.01;
        p.cg.tolerance = 1e-8;
        p.cg.max_iterations = 10_000;
        p.cg.two_level_above = above;
        sim.set_params(p).unwrap();
        let its: Vec<usize> = (0..30)
            .map(|_| sim.step(&StepInput::default()).unwrap().cg.unwrap().iterations)
            .collect();
        let tip = sim
            .positions()
            .iter()
            .zip(sim.mesh().vertices())
            .filter(|(_, x0)| (x0.x - 1.0).abs() < 1e-9)
            .map(|(x, x0)| x.z - x0.z)
            .sum::<f64>();
        (its, tip)
    };
    let (off, tip_off) = run(0);
    let (auto, tip_auto) = run(40);
    println!("block-Jacobi {off:?}\nswitched {auto:?}");
    // The same solves until the switch (5 warm-up steps, then 5 slow ones), fewer after.
    assert_eq!(off[..10], auto[..10]);
    assert!(
        off[10..].iter().all(|&i| i > 40),
        "the step must be slow without it: {off:?}"
    );
    let (a, b): (usize, usize) = (auto[15..].iter().sum(), off[15..].iter().sum());
    assert!(a * 2 < b, "switched on: {a} iterations against {b}");
    assert!(tip_off < -1e-3, "the beam sags: {tip_off}");
    assert!(
        (tip_auto - tip_off).abs() <= 1e-4 * tip_off.abs(),
        "{tip_auto} vs {tip_off}"
    );
}

/// The single-precision operator (the blocks on and right of the diagonal, and their transposed
/// copy below it) multiplies as the double-precision matrix does, within single-precision
/// rounding, also after blocks off the diagonal are added to it as self-contact springs inside
/// the pattern are (`(r, c)` and `(c, r)` each).
#[test]
fn single_precision_product_follows_blocks_added_off_the_diagonal() {
    let (sim, _) = beam_system();
    let m = sim.free_masses().to_vec();
    let h2 = 1e-4;
    let mut k64 = sim.stiffness().clone();
    let mut k32 = k64.clone();
    k32.make_single();
    let n = m.len();
    let kmax = (0..n).map(|r| k64.diag_block(r).norm()).fold(0.0, f64::max);
    let mut rng = common::Lcg(7);
    let mut added = 0;
    for r in (0..n).step_by(5) {
        let Some(&c) = k64.row_cols(r).iter().find(|&&c| c as usize > r) else {
            continue;
        };
        let s = nalgebra::Matrix3::from_fn(|_, _| rng.next()) * (10.0 * kmax);
        for k in [&mut k64, &mut k32] {
            k.add_to_block(r, c as usize, &s);
            k.add_to_block(c as usize, r, &s.transpose());
        }
        added += 1;
    }
    assert!(added > 10, "{added} blocks added");
    let x: Vec<f64> = (0..3 * n).map(|_| rng.next()).collect();
    let (mut y32, mut y64) = (vec![0.0; 3 * n], vec![0.0; 3 * n]);
    k32.mul_shifted(&x, &mut y32, 1.0, &m, h2, &mut Vec::new());
    k64.mul_shifted(&x, &mut y64, 1.0, &m, h2, &mut Vec::new());
    // Per row, the scale Σ_j ‖B_rj‖·‖x_j‖ of the stiffness part: each block entry and each
    // entry of x is rounded to single precision (relative 2⁻²⁴ ≈ 6e-8 each) and each block
    // product adds two more roundings, so the error is below ~4·6e-8 = 2.4e-7 of it; 1e-6
    // leaves a factor of 4.
    for r in 0..n {
        let mut scale = 0.0;
        k64.for_each_in_row(r, |_, c, b| {
            let c = c as usize;
            scale += b.norm() * Vector3::new(x[3 * c], x[3 * c + 1], x[3 * c + 2]).norm();
        });
        let d = (0..3)
            .map(|i| (y32[3 * r + i] - y64[3 * r + i]).abs())
            .fold(0.0, f64::max);
        assert!(
            d <= 1e-6 * h2 * scale,
            "row {r}: {d:e} against the scale {:e}",
            h2 * scale
        );
    }
}
