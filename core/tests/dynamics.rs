//! Time integration: backward Euler's exact energy decay on one mode, explicit-step
//! instability detection, inverted-tet recovery, gravity equilibrium of the implicit step.

mod common;
use common::quiet_params;
use ductile_core::StepInput;
use ductile_core::{Integrator, ModelKind, SimError, SimParams, Simulation, Tangent, TetMesh};
use nalgebra::{SymmetricEigen, Vector3};

fn single_tet() -> TetMesh {
    TetMesh::new(
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.0, 0.1, 0.0),
            Vector3::new(0.02, 0.03, 0.1),
        ],
        vec![[0, 1, 2, 3]],
    )
    .unwrap()
}

/// One undamped dof: a tet with three vertices fixed and the fourth displaced along an
/// eigenvector of its 3×3 stiffness block (linear model, so the motion stays on that line).
/// Backward Euler's amplification matrix is `[[1, h], [−hω², 1]] / (1 + (ωh)²)`, so the energy
/// `½mv² + ½kx²` is multiplied by exactly `1/(1 + (ωh)²)` each step. Tolerance 1e-9: CG runs
/// to 1e-12 on a 3×3 system, so the only error is round-off.
#[test]
fn backward_euler_loses_energy_by_exactly_one_over_one_plus_omega_h_squared() {
    let mesh = single_tet();
    let mut p = quiet_params();
    p.model = ModelKind::Linear;
    let mut sim = Simulation::new(mesh.clone(), &[0, 1, 2], p).unwrap();
    let k = sim.assemble_stiffness(Tangent::Warped).to_dense();
    let m = sim.masses()[3];
    let eig = SymmetricEigen::new(k);
    for mode in 0..3 {
        let kk = eig.eigenvalues[mode];
        let col = eig.eigenvectors.column(mode);
        let dir = Vector3::new(col[0], col[1], col[2]);
        let omega = (kk / m).sqrt();
        // Pick h so that ωh = 0.7: a decay of 0.671 per step, far from 0 and 1.
        let h = 0.7 / omega;
        let mut p = *sim.params();
        p.time_step = h;
        sim.set_params(p).unwrap();
        let mut x = mesh.vertices().to_vec();
        x[3] += dir * 1e-3;
        sim.set_state(&x, &[Vector3::zeros(); 4]).unwrap();
        let expected = 1.0 / (1.0 + (omega * h).powi(2));
        let mut e_prev = sim.energy();
        for step in 0..20 {
            sim.step(&StepInput::default()).unwrap();
            let e = sim.energy();
            let ratio = (e.kinetic + e.elastic) / (e_prev.kinetic + e_prev.elastic);
            assert!(
                (ratio / expected - 1.0).abs() < 1e-9,
                "mode {mode} step {step}: ratio {ratio} vs {expected}"
            );
            e_prev = e;
        }
    }
}

fn clamped_bar(integrator: Integrator) -> Simulation {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.2, 0.04, 0.04), [10, 2, 2]).unwrap();
    let clamp = common::on_plane(&mesh, 0, 0.0);
    let mut p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    p.integrator = integrator;
    Simulation::new(mesh, &clamp, p).unwrap()
}

/// Largest ω of the clamped bar: `ω_max² = λ_max(M⁻¹K)` at rest, from a dense eigensolve of
/// `M^{-1/2} K M^{-1/2}`.
fn omega_max(sim: &mut Simulation) -> f64 {
    let k = sim.assemble_stiffness(Tangent::Warped).to_dense();
    let m = sim.free_masses().to_vec();
    let n = k.nrows();
    let s = nalgebra::DMatrix::from_fn(n, n, |i, j| k[(i, j)] / (m[i / 3] * m[j / 3]).sqrt());
    SymmetricEigen::new(s).eigenvalues.max().sqrt()
}

/// Symplectic Euler is stable for `h < 2/ω_max`. Below (0.9×) the bar swings under gravity for
/// 3,000 steps with bounded energy; above (1.1×) the step is refused with `Unstable` within 300
/// steps, the state is left as it was before the refused step, and it is finite.
#[test]
fn explicit_integration_past_its_stable_step_is_detected() {
    let mut sim = clamped_bar(Integrator::ExplicitEuler);
    let h_crit = 2.0 / omega_max(&mut sim);
    let estimate = sim.estimate_stable_time_step();
    assert!(
        estimate <= h_crit,
        "the element estimate {estimate:e} must be conservative (≤ {h_crit:e})"
    );
    assert!(
        estimate > 0.2 * h_crit,
        "the element estimate {estimate:e} should not be far below {h_crit:e}"
    );

    let mut p = *sim.params();
    p.time_step = 0.9 * h_crit;
    sim.set_params(p).unwrap();
    for _ in 0..3000 {
        sim.step(&StepInput::default()).expect("stable below the limit");
    }
    let x_ok = sim.positions().iter().all(|x| x.iter().all(|c| c.is_finite()));
    assert!(x_ok);

    sim.reset();
    p.time_step = 1.1 * h_crit;
    sim.set_params(p).unwrap();
    let mut detected = None;
    for n in 0..300 {
        let before = sim.positions().to_vec();
        match sim.step(&StepInput::default()) {
            Ok(_) => {}
            Err(SimError::Unstable { .. }) => {
                assert_eq!(before, sim.positions(), "a refused step must not change the state");
                detected = Some(n);
                break;
            }
            Err(e) => panic!("unexpected error {e}"),
        }
    }
    let n = detected.expect("instability must be detected within 300 steps");
    println!("h_crit {h_crit:e} s, element estimate {estimate:e} s, instability detected at step {n}");
    assert!(n > 0, "the first steps from rest are harmless");
    assert!(
        sim.positions()
            .iter()
            .chain(sim.velocities())
            .all(|x| x.iter().all(|c| c.is_finite()))
    );
    // Still refused on the next call: the state has not been corrupted into something new.
    assert!(matches!(
        sim.step(&StepInput::default()),
        Err(SimError::Unstable { .. })
    ));
}

/// A tet turned inside out (its apex pushed through the base) gets a restoring force from the
/// corotated model, and backward Euler brings it back to its rest volume. With damping α = 20/s
/// over 2 s the residual motion is e^{-20} ≈ 2e-9 of the start; 1e-6 relative is the tolerance.
#[test]
fn inverted_tet_is_pushed_back_to_positive_volume() {
    let mesh = single_tet();
    let v0 = mesh.rest_volume(0);
    let mut p = quiet_params();
    p.model = ModelKind::Corotated;
    p.damping.mass = 20.0;
    p.time_step = 1e-3;
    let mut sim = Simulation::new(mesh.clone(), &[0, 1, 2], p).unwrap();
    let mut x = mesh.vertices().to_vec();
    x[3].z = -0.05;
    sim.set_state(&x, &[Vector3::zeros(); 4]).unwrap();
    let vol = |s: &Simulation| {
        let q = s.positions();
        ductile_core::signed_volume(&q[0], &q[1], &q[2], &q[3])
    };
    assert!(vol(&sim) < 0.0);
    // The force on the apex points back up (f_el is the internal force: motion is along −f_el).
    let (f, _) = sim.elastic_forces();
    assert!(f[3].z < 0.0, "restoring force must push the apex up, f_el = {:?}", f[3]);
    for _ in 0..2000 {
        sim.step(&StepInput::default()).unwrap();
    }
    let v = vol(&sim);
    assert!(((v - v0) / v0).abs() < 1e-6, "volume {v:e} vs rest {v0:e}");
    assert!((sim.positions()[3] - mesh.vertices()[3]).norm() < 1e-6 * 0.1);
}

/// The implicit step comes to rest at the static equilibrium under gravity: with damping the
/// dynamic solution after 3 s equals `solve_static` to 1e-4 of the deflection (the damped
/// transient e^{-αt/2}·… is below that, and CG is at 1e-10).
#[test]
fn damped_implicit_dynamics_settles_at_static_equilibrium() {
    let mut dynamic = clamped_bar(Integrator::ImplicitEuler);
    let mut p = *dynamic.params();
    p.damping.mass = 10.0;
    p.time_step = 2e-3;
    p.cg.tolerance = 1e-10;
    dynamic.set_params(p).unwrap();
    for _ in 0..1500 {
        let r = dynamic.step(&StepInput::default()).unwrap();
        assert!(r.cg.unwrap().converged());
    }
    let mut stat = clamped_bar(Integrator::ImplicitEuler);
    stat.set_params(p).unwrap();
    let rep = stat.solve_static(&[], ductile_core::StaticSolver::Direct).unwrap();
    assert!(rep.converged);
    let x0 = stat.mesh().vertices();
    let defl = stat
        .positions()
        .iter()
        .zip(x0)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let diff = stat
        .positions()
        .iter()
        .zip(dynamic.positions())
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(defl > 1e-3, "the bar must sag visibly ({defl:e} m)");
    assert!(
        diff < 1e-4 * defl,
        "dynamic rest {diff:e} m away from the static solution (deflection {defl:e} m)"
    );
}

/// The implicit step's single-precision operator (used for CG tolerances ≥ 1e-6) keeps the
/// true double-precision residual within the requested tolerance: solve `(M + h²K)·x = b` with
/// the f32 matrix as the step does (to 0.7 × 1e-6) and measure `‖b − A·x‖/‖b‖` with the f64
/// matrix: it must be below the requested 1e-6.
#[test]
fn single_precision_operator_meets_the_double_precision_residual() {
    use ductile_core::linalg::{CgWorkspace, ShiftedOperator, pcg};
    let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [60, 6, 6]);
    for _ in 0..50 {
        sim.step(&StepInput::default()).unwrap(); // a swinging, rotated state
    }
    let k64 = sim.assemble_stiffness(Tangent::Warped).clone();
    let mut k32 = k64.clone();
    k32.make_single();
    let m = sim.free_masses().to_vec();
    let h = 1e-3;
    let n = 3 * m.len();
    let mut rng = common::Lcg(99);
    // A smooth right-hand side (gravity-like) plus a rough part.
    let b: Vec<f64> = (0..n)
        .map(|i| if i % 3 == 2 { -9.81e-3 * m[i / 3] } else { 0.0 } + 1e-4 * m[i / 3] * rng.next())
        .collect();
    for (k, label) in [(&k32, "f32"), (&k64, "f64")] {
        let op = ShiftedOperator {
            k,
            mass: &m,
            a: 1.0,
            b: h * h,
            extra: &[],
        };
        let mut ws = CgWorkspace::default();
        op.block_jacobi(&mut ws.precond);
        let mut x = vec![0.0; n];
        let factor = if label == "f32" {
            ductile_core::linalg::SINGLE_PRECISION_TOLERANCE_FACTOR
        } else {
            1.0
        };
        let params = common::cg_params(1e-6 * factor, 1000);
        let out = pcg(&op, &b, &mut x, &params, &mut ws);
        assert!(out.converged(), "{label}: {out:?}");
        let exact = ShiftedOperator {
            k: &k64,
            mass: &m,
            a: 1.0,
            b: h * h,
            extra: &[],
        };
        let mut ax = vec![0.0; n];
        exact.apply(&x, &mut ax, &mut Vec::new());
        let r: f64 = b.iter().zip(&ax).map(|(b, a)| (b - a).powi(2)).sum::<f64>().sqrt();
        let bn: f64 = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        println!(
            "{label}: CG {} iterations, true relative residual {:.3e}",
            out.iterations,
            r / bn
        );
        assert!(r / bn < 1e-6, "{label}: true residual {:e}", r / bn);
    }
}
