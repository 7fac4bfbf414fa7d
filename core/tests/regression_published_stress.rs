//! Regression: the published stress (`~/mesh` von Mises, the markers, `tet_stresses`) was that
//! of the total strain, while the element and the fracture check used the elastic strain
//! `ε − ε_pl`; a plastically deformed body showed stress where it had none.

mod common;

use common::{L, hand_case, one_step};
use ductile_core::{Integrator, ModelKind};
use nalgebra::Vector3;

#[test]
fn the_published_stress_is_that_of_the_elastic_strain() {
    // The corner tet (linear) after one plastic update, ε_pl = 0.1·ε (see above): the stress
    // that the mesh and markers report is Hooke's law of ε − ε_pl at the current positions,
    // not of the total strain (which would be ~10% higher here).
    let (d, pl) = hand_case();
    let (sim, p) = one_step(ModelKind::Linear, Integrator::ImplicitEuler, pl, d);
    let u = sim.positions()[3] - sim.mesh().vertices()[3];
    // ∇u = u ⊗ e_z / L: the apex moves, the base does not.
    let grad = u * Vector3::z().transpose() / L;
    let eps = (grad + grad.transpose()) * 0.5;
    let elastic = eps - ductile_core::from_voigt(&p);
    let (lambda, mu) = sim.params().material.lame();
    let expected = ductile_core::hooke(lambda, mu, &elastic);
    let got = sim.tet_stresses()[0];
    // Same formulas in another order: round-off, 1e-12 of the stress.
    assert!(
        (got.stress - expected).norm() < 1e-12 * expected.norm(),
        "{} vs {expected}",
        got.stress
    );
    assert!(
        (got.strain - eps).norm() < 1e-12 * eps.norm(),
        "the strain reported is the total one"
    );
    let vm = sim.tet_von_mises()[0];
    assert!((vm - got.von_mises).abs() < 1e-12 * vm);
    let total = ductile_core::hooke(lambda, mu, &eps);
    assert!((got.stress - total).norm() > 0.05 * total.norm());
}
