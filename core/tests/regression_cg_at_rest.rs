//! Regression: a body at rest cost ~80 CG iterations per step. Its right-hand side is
//! round-off noise, and CG chased a relative residual of that noise; the implicit step now
//! stops at the residual whose effect on the positions is below round-off
//! (`linalg::POSITION_ROUND_OFF`).

use ductile_core::{Rayleigh, SimParams, Simulation, StaticSolver, StepInput, TetMesh};
use nalgebra::Vector3;

/// The 12,960-tet beam (60×6×6 cells, 1.0 × 0.1 × 0.1 m) clamped at x = 0.
fn beam(p: SimParams) -> Simulation {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(1.0, 0.1, 0.1), [60, 6, 6]).unwrap();
    let clamp = mesh.vertices_in_box(&Vector3::repeat(-1e-9), &Vector3::new(1e-9, 1.0, 1.0));
    Simulation::new(mesh, &clamp, p).unwrap()
}

#[test]
fn a_body_at_rest_costs_no_cg_iterations() {
    // Without gravity or load the rest shape is the equilibrium: every step's right-hand side
    // is exactly or nearly zero, so CG has nothing to do and the body does not move.
    let mut sim = beam(SimParams {
        gravity: Vector3::zeros(),
        damping: Rayleigh::NONE,
        ..SimParams::default()
    });
    for _ in 0..20 {
        let cg = sim.step(&StepInput::default()).unwrap().cg.unwrap();
        assert!(cg.converged());
        assert_eq!(cg.iterations, 0, "{cg:?}");
    }
    assert_eq!(sim.positions(), sim.mesh().vertices());
}

#[test]
fn a_settled_body_costs_almost_no_cg_iterations() {
    // Settled under gravity (static equilibrium to a relative residual of 1e-10, then at rest):
    // the step's right-hand side is the equilibrium's round-off, far below what moves the
    // vertices by 1e-12 of the mesh size. Without the floor each such step takes 33–43
    // iterations here (measured; ~80 on the node's default scene); with it a few (the statics'
    // residual, 1e-10 of the weight, is real but tiny: measured 88 in 20 steps). The bound, 10
    // per step, is a quarter of the cost without the floor.
    let mut p = SimParams::default();
    p.newton.tolerance = 1e-10;
    let mut sim = beam(p);
    let report = sim.solve_static(&[], StaticSolver::Direct).unwrap();
    assert!(report.converged, "{report:?}");
    let settled = sim.positions().to_vec();
    let mut per_step = Vec::new();
    for _ in 0..20 {
        let cg = sim.step(&StepInput::default()).unwrap().cg.unwrap();
        assert!(cg.converged());
        per_step.push(cg.iterations);
    }
    let total: usize = per_step.iter().sum();
    assert!(
        total <= 10 * 20,
        "{total} CG iterations in 20 steps at rest: {per_step:?}"
    );
    // And it stays where it settled: within 1e-9 of the 1 m beam's length.
    let drift = sim
        .positions()
        .iter()
        .zip(&settled)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(drift < 1e-9, "drifted {drift} m");
}
