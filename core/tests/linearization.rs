//! The backward-Euler residual a step leaves by linearising the elastic forces
//! (`StepReport::linearization_residual`): round-off for the linear model, first order in the time
//! step for the corotated one (its warped stiffness leaves out how the rotations turn with the
//! positions), second order for StVK (exact tangent), and reported only for a state an implicit
//! step just left.

mod common;
use ductile_core::{ModelKind, Simulation, StepInput};
use nalgebra::Vector3;

/// The benchmark cantilever (1.0 × 0.1 × 0.1 m, 30×3×3 cells, no damping, CG 1e-10 in double
/// precision) falling from rest under gravity: the residuals of the steps up to `t` [s].
fn residuals(model: ModelKind, h: f64, t: f64) -> Vec<Option<f64>> {
    let mut sim = common::clamped_beam(Vector3::new(1.0, 0.1, 0.1), [30, 3, 3]);
    let mut p = *sim.params();
    p.model = model;
    p.time_step = h;
    p.cg.tolerance = 1e-10;
    p.cg.max_iterations = 10_000;
    sim.set_params(p).unwrap();
    (0..(t / h).round() as usize)
        .map(|_| sim.step(&StepInput::default()).unwrap().linearization_residual)
        .collect()
}

/// The linear model's forces are linear in the positions: what the step left is round-off. The
/// forces are `K·(x − x₀)` summed over a vertex's tets from terms of `|K|·|x| ~ 1e6 N` each,
/// against a right-hand side of `h·m·g ~ 1e-5 N·s` a vertex: 1e-16 of the terms is 1e-10 of it;
/// bound 1e-9 (measured 1e-11), against the corotated model's 1e-2.
#[test]
fn the_linear_model_leaves_no_linearisation_residual() {
    let r = residuals(ModelKind::Linear, 1e-3, 0.05);
    assert_eq!(r[0], None, "the first step has no step before it");
    for (k, r) in r.iter().enumerate().skip(1) {
        let r = r.expect("a residual after an implicit step");
        assert!(r <= 1e-9, "step {k}: {r:.3e}");
    }
}

/// The residual at t = 0.1 s (the tip moving fastest) with a 2 ms and a 1 ms step. For StVK,
/// whose tangent is exact, it is `h·‖½ f″·Δx·Δx‖ / ‖b‖` to leading order, with `Δx ∝ h` and
/// `‖b‖ ∝ h`: it scales as `h²`, a ratio in [3, 5] (the two runs are at slightly different
/// states: their time discretisations differ by O(h)). The corotated model's warped stiffness
/// `R·K₀·Rᵀ` leaves out the turning of `R` with the positions, a term of the size of the stress
/// times the rotation increment: first order, a ratio in [1.6, 2.5].
#[test]
fn the_residual_is_of_the_order_of_the_tangent() {
    let at = |model, h: f64| residuals(model, h, 0.1).last().copied().flatten().unwrap();
    for (model, lo, hi) in [(ModelKind::Stvk, 3.0, 5.0), (ModelKind::Corotated, 1.6, 2.5)] {
        let (coarse, fine) = (at(model, 2e-3), at(model, 1e-3));
        assert!(
            coarse > 1e-9,
            "{model:?}: a bending beam's forces are not linear: {coarse:.3e}"
        );
        let ratio = coarse / fine;
        assert!(
            (lo..=hi).contains(&ratio),
            "{model:?}: h 2 ms {coarse:.3e}, 1 ms {fine:.3e}: ratio {ratio:.2}"
        );
    }
}

/// A state that no implicit step just left has no residual: after `set_state`, a reset or a
/// parameter change, the next step reports none, and the one after it again does.
#[test]
fn a_residual_is_reported_only_after_an_implicit_step_on_the_same_state() {
    let mut sim = common::clamped_beam(Vector3::new(0.5, 0.05, 0.05), [10, 2, 2]);
    let step = |sim: &mut Simulation| sim.step(&StepInput::default()).unwrap().linearization_residual;
    assert_eq!(step(&mut sim), None);
    assert!(step(&mut sim).is_some());
    let (x, v) = (sim.positions().to_vec(), sim.velocities().to_vec());
    sim.set_state(&x, &v).unwrap();
    assert_eq!(step(&mut sim), None, "after set_state");
    assert!(step(&mut sim).is_some());
    let p = *sim.params();
    sim.set_params(p).unwrap();
    assert_eq!(step(&mut sim), None, "after set_params");
    assert!(step(&mut sim).is_some());
    sim.reset();
    assert_eq!(step(&mut sim), None, "after a reset");
}

/// A static solve, and a change of an object's parameters, leave a state no implicit step left:
/// the next step reports no residual. A body at rest (its right-hand side round-off) reads 0.
#[test]
fn a_static_solve_or_an_object_change_leaves_no_residual() {
    let mut sim = common::clamped_beam(Vector3::new(0.5, 0.05, 0.05), [10, 2, 2]);
    let step = |sim: &mut Simulation| sim.step(&StepInput::default()).unwrap().linearization_residual;
    step(&mut sim);
    assert!(step(&mut sim).is_some());
    sim.solve_static(&[], ductile_core::StaticSolver::Direct).unwrap();
    assert_eq!(step(&mut sim), None, "after a static solve");
    // At the static equilibrium the body stays at rest: what the step leaves is round-off.
    let at_rest = step(&mut sim).expect("a residual after an implicit step");
    assert!(at_rest <= 1e-6, "at rest: {at_rest:.3e}");
    sim.set_objects(&vec![0; sim.mesh().num_tets()]).unwrap();
    assert_eq!(step(&mut sim), None, "after set_objects");
}
