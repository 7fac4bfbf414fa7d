//! Finite-difference checks of every model: the force is the gradient of the elastic energy
//! (`f_el = ∂Ψ/∂x`) and the exact tangent is the derivative of the force (`K = ∂f_el/∂x`),
//! on a deformed box and on a nearly degenerate (sliver) tet. The warped corotated stiffness
//! equals the exact tangent on an unstrained, rotated body.
//!
//! Tolerance: central differences with step `h` have truncation error O(h²·|f'''|) and
//! round-off O(ε·|Ψ|/h). With h = 1e-6 × the tet size these are about 1e-12 and 1e-10
//! relative; 1e-6 leaves room for the sliver's conditioning (its gradients are 1000× larger).

mod common;
use common::{Lcg, distorted_box, quiet_params};
use ductile_core::{ModelKind, Simulation, Tangent, TetMesh};
use nalgebra::{DMatrix, Rotation3, Vector3};

const MODELS: [ModelKind; 3] = [ModelKind::Linear, ModelKind::Corotated, ModelKind::Stvk];

fn sim_for(mesh: TetMesh, model: ModelKind) -> Simulation {
    let mut p = quiet_params();
    p.model = model;
    Simulation::new(mesh, &[], p).unwrap()
}

fn flat(v: &[Vector3<f64>]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// Checks f = ∂Ψ/∂x and K = ∂f/∂x by central differences at positions `x`.
fn check(mesh: TetMesh, model: ModelKind, x: Vec<Vector3<f64>>, h: f64, tol: f64) {
    let n = x.len();
    let mut sim = sim_for(mesh, model);
    let zero = vec![Vector3::zeros(); n];
    sim.set_state(&x, &zero).unwrap();
    let (f, _) = sim.elastic_forces();
    let f = flat(&f);
    let k = sim.assemble_stiffness(Tangent::Exact).to_dense();
    let mut f_fd = vec![0.0; 3 * n];
    let mut k_fd = DMatrix::zeros(3 * n, 3 * n);
    for d in 0..3 * n {
        let mut eval = |s: f64| {
            let mut xp = x.clone();
            xp[d / 3][d % 3] += s;
            sim.set_state(&xp, &zero).unwrap();
            sim.elastic_forces()
        };
        let (fp, ep) = eval(h);
        let (fm, em) = eval(-h);
        f_fd[d] = (ep - em) / (2.0 * h);
        let col: Vec<f64> = flat(&fp)
            .iter()
            .zip(flat(&fm))
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect();
        k_fd.column_mut(d).copy_from_slice(&col);
    }
    let fnorm = f.iter().map(|v| v * v).sum::<f64>().sqrt();
    let ferr = f.iter().zip(&f_fd).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    assert!(fnorm > 0.0, "{model:?}: test state must be strained");
    assert!(
        ferr <= tol * fnorm,
        "{model:?}: force vs dΨ/dx relative error {:e}",
        ferr / fnorm
    );
    let kerr = (&k - &k_fd).norm() / k.norm();
    assert!(kerr <= tol, "{model:?}: exact tangent vs df/dx relative error {kerr:e}");
    let asym = (&k - k.transpose()).norm() / k.norm();
    assert!(asym <= 1e-12, "{model:?}: tangent not symmetric ({asym:e})");
}

#[test]
fn forces_and_tangents_match_finite_differences_on_a_deformed_box() {
    let mesh = distorted_box(Vector3::new(0.2, 0.1, 0.1), [2, 1, 1], 0.0, 1);
    let mut rng = Lcg(7);
    // ~10% random strain plus a 50° rotation: large deformation, no inversion.
    let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)), 0.87);
    let x: Vec<_> = mesh.vertices().iter().map(|p| rot * (p + rng.vec3() * 0.008)).collect();
    for model in MODELS {
        check(mesh.clone(), model, x.clone(), 1e-7, 1e-6);
    }
}

#[test]
fn forces_and_tangents_match_finite_differences_on_a_sliver() {
    // Height 1e-3 of the base size: aspect ratio ~1000.
    let v = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.1, 0.0, 0.0),
        Vector3::new(0.0, 0.1, 0.0),
        Vector3::new(0.03, 0.03, 1e-4),
    ];
    let mesh = TetMesh::new(v.clone(), vec![[0, 1, 2, 3]]).unwrap();
    let mut rng = Lcg(3);
    let x: Vec<_> = v.iter().map(|p| p + rng.vec3() * 2e-5).collect();
    for model in MODELS {
        check(mesh.clone(), model, x.clone(), 1e-10, 1e-6);
    }
}

#[test]
fn warped_stiffness_is_the_exact_tangent_of_an_unstrained_rotated_body() {
    let mesh = distorted_box(Vector3::new(0.2, 0.1, 0.1), [2, 1, 1], 0.0, 1);
    let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(-1.0, 0.5, 2.0)), 2.1);
    let x: Vec<_> = mesh
        .vertices()
        .iter()
        .map(|p| rot * p + Vector3::new(0.3, -0.2, 0.1))
        .collect();
    let mut sim = sim_for(mesh.clone(), ModelKind::Corotated);
    sim.set_state(&x, &vec![Vector3::zeros(); x.len()]).unwrap();
    let warped = sim.assemble_stiffness(Tangent::Warped).to_dense();
    let exact = sim.assemble_stiffness(Tangent::Exact).to_dense();
    // Both are exact here up to the rotation tolerance (1e-13 rad).
    let err = (&warped - &exact).norm() / exact.norm();
    assert!(err < 1e-10, "warped vs exact tangent at zero strain: {err:e}");
}

#[test]
fn linear_forces_equal_element_stiffness_times_displacement() {
    let mesh = distorted_box(Vector3::new(0.1, 0.1, 0.1), [1, 1, 1], 0.0, 1);
    let mut rng = Lcg(11);
    let x: Vec<_> = mesh.vertices().iter().map(|p| p + rng.vec3() * 0.01).collect();
    let mut sim = sim_for(mesh.clone(), ModelKind::Linear);
    sim.set_state(&x, &vec![Vector3::zeros(); x.len()]).unwrap();
    let (f, _) = sim.elastic_forces();
    // Ke = V·Bᵀ·E·B assembled tet by tet, applied to u = x − x0.
    let mut f_ke = vec![Vector3::zeros(); x.len()];
    for (tet, re) in mesh.tets().iter().zip(sim.rest_elements()) {
        let ke = re.stiffness(&sim.params().material);
        let mut u = nalgebra::SVector::<f64, 12>::zeros();
        for a in 0..4 {
            u.fixed_rows_mut::<3>(3 * a)
                .copy_from(&(x[tet[a]] - mesh.vertices()[tet[a]]));
        }
        let fe = ke * u;
        for a in 0..4 {
            f_ke[tet[a]] += fe.fixed_rows::<3>(3 * a);
        }
    }
    let err: f64 = f
        .iter()
        .zip(&f_ke)
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<f64>()
        .sqrt();
    let norm: f64 = f_ke.iter().map(|a| a.norm_squared()).sum::<f64>().sqrt();
    // Same arithmetic in a different order: round-off only.
    assert!(err <= 1e-12 * norm, "P·b force vs Ke·u: {:e}", err / norm);
}
