//! The prefactored scalar preconditioner: it solves the matrix it is made from, the implicit
//! step converges with it to the same motion as with block-Jacobi in fewer iterations, and it is
//! made again exactly when what it depends on changes.

mod common;
use ductile_core::linalg::{FactorKey, FactoredPreconditioner};
use ductile_core::{Preconditioner, PreconditionerUse, SimParams, Simulation, StepInput};
use nalgebra::{DMatrix, DVector, Vector3};

/// `P = diag(key.diagonal) + Σ_t key.shear[t]·V_t (b_a·b_b)` over the free rows, dense,
/// written out from the definition.
fn dense(sim: &Simulation, key: &FactorKey) -> DMatrix<f64> {
    let n = key.diagonal.len();
    let mut p = DMatrix::from_diagonal(&DVector::from_column_slice(&key.diagonal));
    let dofs = sim.dof_map();
    for (t, (tet, re)) in sim.mesh().tets().iter().zip(sim.rest_elements()).enumerate() {
        for a in 0..4 {
            for b in 0..4 {
                if let (Some(i), Some(j)) = (dofs.row_of(tet[a]), dofs.row_of(tet[b])) {
                    p[(i, j)] += key.shear[t] * re.volume * re.grads[a].dot(&re.grads[b]);
                }
            }
        }
    }
    assert_eq!(p.nrows(), n);
    p
}

fn beam() -> Simulation {
    common::clamped_beam(Vector3::new(0.5, 0.05, 0.05), [10, 2, 2])
}

/// A key as the implicit step makes it at h = 1 ms with no damping: `a = 1`, `b = h²`.
fn key(sim: &Simulation, single: bool) -> FactorKey {
    let h = 1e-3;
    let (lambda, mu) = sim.params().material.lame();
    FactorKey {
        diagonal: sim.free_masses().to_vec(),
        shear: vec![h * h * ductile_core::linalg::shear_of(lambda, mu); sim.mesh().num_tets()],
        single,
    }
}

fn factor(sim: &Simulation, key: FactorKey) -> FactoredPreconditioner {
    let rows = sim
        .mesh()
        .tets()
        .iter()
        .map(|t| t.map(|v| sim.dof_map().row_of(v).map_or(u32::MAX, |r| r as u32)));
    let rest = sim.rest_elements();
    FactoredPreconditioner::new(key, rows, |t| rest[t].grads, |t| rest[t].volume).unwrap()
}

/// The x, y and z parts of `z = P⁻¹r` each solve `P·z_c = r_c`: in double precision to
/// round-off (1e-12 of ‖r_c‖: ~1e4 ulps, for a condition number of a few hundred); in single
/// precision to `κ(P)·1e-6`, the forward error of an f32 factor (unit round-off 6e-8, times a
/// growth of ~16 for a factor of this bandwidth).
#[test]
fn the_factor_solves_its_scalar_matrix() {
    let sim = beam();
    for single in [false, true] {
        let key = key(&sim, single);
        let p = dense(&sim, &key);
        let eig = p.clone().symmetric_eigenvalues();
        let kappa = eig.max() / eig.min();
        assert!(eig.min() > 0.0);
        let n = p.nrows();
        let r: Vec<f64> = (0..3 * n).map(|i| (0.37 * i as f64).sin() + 0.1).collect();
        let mut z = vec![0.0; 3 * n];
        let rz = factor(&sim, key).apply(&r, &mut z);
        let bound = if single { kappa * 1e-6 } else { 1e-12 };
        for c in 0..3 {
            let rc = DVector::from_iterator(n, (0..n).map(|i| r[3 * i + c]));
            let zc = DVector::from_iterator(n, (0..n).map(|i| z[3 * i + c]));
            let err = (&p * &zc - &rc).norm() / rc.norm();
            assert!(
                err <= bound,
                "single {single}, part {c}: residual {err:.2e} > {bound:.2e} (κ {kappa:.0})"
            );
        }
        let expected: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        assert!(
            (rz - expected).abs() <= 1e-12 * expected.abs(),
            "r·z {rz} against {expected}"
        );
    }
}

/// The 1,620-tet benchmark beam (1.0 × 0.1 × 0.1 m, h = 1 ms, from rest under gravity, no
/// damping) for `steps` steps: the tip's mean z per step and the CG iterations.
fn tip_history(p: SimParams, steps: usize) -> (Vec<f64>, Vec<usize>, Vec<PreconditionerUse>) {
    let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [30, 3, 3]);
    sim.set_params(p).unwrap();
    let tip = common::on_plane(sim.mesh(), 0, 1.0);
    let (mut z, mut its, mut used) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..steps {
        let r = sim.step(&StepInput::default()).unwrap();
        its.push(r.cg.unwrap().iterations);
        used.push(r.preconditioner.unwrap());
        z.push(tip.iter().map(|&v| sim.positions()[v].z).sum::<f64>() / tip.len() as f64);
    }
    (z, its, used)
}

fn beam_params(tolerance: f64, preconditioner: Preconditioner) -> SimParams {
    let mut p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    p.cg.tolerance = tolerance;
    p.cg.max_iterations = 1000;
    p.cg.preconditioner = preconditioner;
    p
}

/// Over 200 steps (the beam swings down to ~half of its first sag) the tip follows the
/// tolerance-1e-10 run as closely with the factored preconditioner as with block-Jacobi, both at
/// CG 1e-6: its largest departure is within twice block-Jacobi's plus 1e-3 of the peak
/// deflection (two solutions to 1e-6 differ in direction, not in size), and it takes at most
/// 80% of the iterations (measured: 1,311 against 1,937, 68%; block-Jacobi's warm-started
/// solves need only 9.7 a step here). The factor is made at the first step only.
#[test]
fn factored_steps_follow_the_reference_in_fewer_iterations() {
    let steps = 200;
    let (reference, _, _) = tip_history(beam_params(1e-10, Preconditioner::BlockJacobi), steps);
    let (jacobi, jacobi_its, _) = tip_history(beam_params(1e-6, Preconditioner::BlockJacobi), steps);
    let (factored, factored_its, used) = tip_history(beam_params(1e-6, Preconditioner::Factored), steps);
    // The tip starts at rest at mid-height of the section, z = 0.05 m.
    let z0 = 0.05;
    let peak = reference.iter().map(|z| z0 - z).fold(0.0, f64::max);
    let departure = |run: &[f64]| {
        run.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (dj, df) = (departure(&jacobi), departure(&factored));
    assert!(
        df <= 2.0 * dj + 1e-3 * peak,
        "factored departs {df:.3e} m, block-Jacobi {dj:.3e} m (peak {peak:.3e} m)"
    );
    let (sj, sf): (usize, usize) = (jacobi_its.iter().sum(), factored_its.iter().sum());
    assert!(10 * sf <= 8 * sj, "factored {sf} iterations, block-Jacobi {sj}");
    for (k, u) in used.iter().enumerate() {
        assert!(
            matches!(u, PreconditionerUse::Factored { made, .. } if *made == (k == 0)),
            "step {k}: {u:?}"
        );
    }
}

/// The factor depends on the time step, the damping and the material: changing any of them
/// makes it again at the next step, and changing the gravity or the CG tolerance (within single
/// precision) does not.
#[test]
fn the_factor_is_made_again_when_what_it_depends_on_changes() {
    let mut sim = beam();
    let mut p = *sim.params();
    p.cg.preconditioner = Preconditioner::Factored;
    sim.set_params(p).unwrap();
    let made = |sim: &mut Simulation| match sim.step(&StepInput::default()).unwrap().preconditioner {
        Some(PreconditionerUse::Factored { made, .. }) => made,
        other => panic!("{other:?}"),
    };
    assert!(made(&mut sim));
    assert!(!made(&mut sim));
    let changes: [(&str, fn(&mut SimParams), bool); 6] = [
        ("time step", |p| p.time_step *= 0.5, true),
        ("mass damping", |p| p.damping.mass = 2.0, true),
        ("stiffness damping", |p| p.damping.stiffness = 1e-3, true),
        ("Young's modulus", |p| p.material.youngs_modulus *= 2.0, true),
        ("gravity", |p| p.gravity.z = -1.0, false),
        ("CG tolerance", |p| p.cg.tolerance = 2e-6, false),
    ];
    for (what, change, expected) in changes {
        change(&mut p);
        sim.set_params(p).unwrap();
        assert_eq!(made(&mut sim), expected, "after a change of the {what}");
        assert!(!made(&mut sim), "the step after a change of the {what}");
    }
}
