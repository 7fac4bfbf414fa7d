//! The corotated element pass (four tets per vector lane) against the scalar formulas of the
//! model, tet by tet: `R` from [`extract_rotation`] started from the same SVD, `P = R·σ(sym(RᵀF) − I)`,
//! `f_a = V·P·b_a` summed per vertex, `Ψ = Σ V·(μ ε:ε + λ/2 tr(ε)²)`. The mesh has a tet count
//! that is not a multiple of four (the last group is partly empty), a large rotation, strains of
//! ~10% and tets turned inside out.
//!
//! Tolerance: both run the same iteration from the same start, so they differ by rounding
//! (different but equivalent orders of the same operations: ~1e-15 relative per operation, a
//! few hundred operations); should a lane stop one Newton step apart from the scalar solve
//! (a step size on the 1e-5 threshold), the rotations still agree to the square of that step,
//! 1e-10 rad, which moves the stresses by ~1e-10·‖σ‖/ε ≈ 1e-9 at these strains.

mod common;
use common::{Lcg, quiet_params};
use ductile_core::{Simulation, TetMesh, extract_rotation, hooke};
use nalgebra::{Matrix3, Rotation3, Vector3};

#[test]
fn the_four_lane_pass_gives_the_forces_and_energy_of_the_scalar_formulas() {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.3, 0.1, 0.1), [3, 1, 2]).unwrap();
    assert_eq!(mesh.num_tets() % 4, 0, "6·3·1·2 = 36 tets");
    // One tet fewer than a multiple of four: drop the last tet.
    let tets: Vec<[usize; 4]> = mesh.tets()[..mesh.num_tets() - 1].to_vec();
    let mesh = TetMesh::new(mesh.vertices().to_vec(), tets).unwrap();
    let n = mesh.num_vertices();
    let mut rng = Lcg(7);
    let rot = Rotation3::from_scaled_axis(Vector3::new(0.7, -1.9, 0.4));
    let mut x: Vec<Vector3<f64>> = mesh.vertices().iter().map(|p| rot * (p + rng.vec3() * 0.005)).collect();
    // Push two vertices through their tets' opposite faces.
    for v in [3, n / 2] {
        x[v] = rot * (mesh.vertices()[v] + Vector3::new(0.0, -0.15, 0.12));
    }
    let p = quiet_params();
    let (lambda, mu) = p.material.lame();
    let mut sim = Simulation::new(mesh.clone(), &[], p).unwrap();
    sim.set_state(&x, &vec![Vector3::zeros(); n]).unwrap();
    let (f, energy) = sim.elastic_forces();

    let mut f_ref = vec![Vector3::zeros(); n];
    let mut e_ref = 0.0;
    let mut inverted = 0;
    for (tet, rest) in mesh.tets().iter().zip(sim.rest_elements()) {
        let fm = rest.deformation_gradient(&tet.map(|i| x[i]));
        inverted += usize::from(fm.determinant() < 0.0);
        let r = extract_rotation(&fm, None).0.to_rotation_matrix().into_inner();
        let s = r.transpose() * fm;
        let eps = (s + s.transpose()) * 0.5 - Matrix3::identity();
        let pk = r * hooke(lambda, mu, &eps) * rest.volume;
        for (a, &i) in tet.iter().enumerate() {
            f_ref[i] += pk * rest.grads[a];
        }
        e_ref += rest.volume * (mu * eps.component_mul(&eps).sum() + 0.5 * lambda * eps.trace().powi(2));
    }
    assert!(inverted >= 2, "the state must turn tets inside out ({inverted})");
    let scale = f_ref.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(scale > 0.0);
    for (i, (a, b)) in f.iter().zip(&f_ref).enumerate() {
        assert!((a - b).norm() <= 1e-9 * scale, "vertex {i}: {a} vs {b}");
    }
    assert!((energy - e_ref).abs() <= 1e-9 * e_ref, "{energy} vs {e_ref}");
}
