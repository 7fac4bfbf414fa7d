//! The implicit step's default solve (CG to a relative residual of 1e-6 on the single-precision
//! operator, block-Jacobi; and with the two-level coarse correction) against the same run solved
//! to 1e-10 in double precision: the tip's deflection over 1 s of the swinging benchmark beam
//! (1.0 × 0.1 × 0.1 m clamped at x = 0, E = 1 MPa, ν = 0.3, ρ = 1000, h = 1 ms, no damping).
//!
//! Tolerance: 1e-4 of the largest deflection over the run. Each step's solve leaves a relative
//! error of about its residual (1e-6) times the condition number of M + h²K after
//! preconditioning (~10² here) in Δv, and backward Euler damps rather than amplifies such errors:
//! over 1,000 steps they add up to ~1e-5 of the deflection at most; 1e-4 is the bound a user
//! comparing trajectories would ask for.

mod common;
use ductile_core::{SimParams, Simulation, StepInput, TetMesh};
use nalgebra::Vector3;

fn tip_trajectory(tolerance: f64, two_level: bool) -> Vec<f64> {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(1.0, 0.1, 0.1), [30, 3, 3]).unwrap();
    let clamp = common::on_plane(&mesh, 0, 0.0);
    let tip: Vec<usize> = common::on_plane(&mesh, 0, 1.0);
    let mut p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    p.time_step = 1e-3;
    p.cg.tolerance = tolerance;
    p.cg.max_iterations = 10_000;
    p.cg.two_level = two_level;
    p.cg.two_level_min_vertices = 0;
    let mut sim = Simulation::new(mesh, &clamp, p).unwrap();
    (0..1000)
        .map(|_| {
            let r = sim.step(&StepInput::default()).unwrap();
            assert!(r.cg.unwrap().converged());
            let x0 = sim.mesh().vertices();
            tip.iter().map(|&i| sim.positions()[i].z - x0[i].z).sum::<f64>() / tip.len() as f64
        })
        .collect()
}

#[test]
fn the_default_solve_follows_the_tip_of_a_tight_double_precision_solve() {
    let reference = tip_trajectory(1e-10, false);
    let peak = reference.iter().fold(0.0f64, |m, z| m.max(z.abs()));
    assert!(peak > 0.05, "the beam must swing: {peak} m");
    for two_level in [false, true] {
        let run = tip_trajectory(1e-6, two_level);
        let worst = run
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!(
            "two_level {two_level}: largest difference {:.2e} of the peak deflection {peak:.4} m",
            worst / peak
        );
        assert!(
            worst <= 1e-4 * peak,
            "two_level {two_level}: {:.2e} of the peak",
            worst / peak
        );
    }
}
