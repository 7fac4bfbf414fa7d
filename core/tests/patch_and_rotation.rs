//! Patch test, rigid-body modes and rotation invariance.

mod common;
use common::{distorted_box, quiet_params};
use ductile_core::{ModelKind, Simulation, StaticSolver, Tangent};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};

/// An affine displacement prescribed on the boundary of a distorted mesh is reproduced
/// exactly inside (linear tets represent linear fields). For every model a homogeneous
/// deformation is an equilibrium, so the check holds for all three. Tolerance: Newton stops at
/// a relative residual of 1e-12, which bounds the position error near 1e-12 of the motion.
#[test]
fn patch_test_reproduces_affine_displacement_exactly() {
    let size = Vector3::new(0.3, 0.2, 0.25);
    let mesh = distorted_box(size, [3, 3, 3], 0.3, 42);
    let boundary = mesh.boundary_vertices();
    // 3% stretch/shear plus a translation.
    let a = Matrix3::new(0.03, 0.01, -0.02, 0.005, -0.01, 0.015, -0.01, 0.02, 0.025);
    let c = Vector3::new(0.001, -0.002, 0.0005);
    let target: Vec<_> = mesh.vertices().iter().map(|p| p + a * p + c).collect();
    for model in [ModelKind::Linear, ModelKind::Corotated, ModelKind::Stvk] {
        let mut p = quiet_params();
        p.model = model;
        p.newton.tolerance = 1e-12;
        let mut sim = Simulation::new(mesh.clone(), &boundary, p).unwrap();
        let mut x0 = mesh.vertices().to_vec();
        for &b in &boundary {
            x0[b] = target[b];
        }
        sim.set_state(&x0, &vec![Vector3::zeros(); x0.len()]).unwrap();
        let rep = sim.solve_static(&[], StaticSolver::Direct).unwrap();
        assert!(rep.converged, "{model:?}: {rep:?}");
        let interior = mesh.num_vertices() - boundary.len();
        assert!(interior >= 8);
        let err = sim
            .positions()
            .iter()
            .zip(&target)
            .map(|(x, t)| (x - t).norm())
            .fold(0.0, f64::max);
        let motion = 0.04 * size.norm();
        assert!(
            err <= 1e-10 * motion,
            "{model:?}: max deviation from affine field {err:e} m"
        );
    }
}

/// The free stiffness of a distorted mesh has exactly six zero eigenvalues (3 translations,
/// 3 rotations). Zero means below 1e-10 × the largest eigenvalue (round-off of a 81×81
/// symmetric eigensolve is ~1e-14 relative); the seventh must be a real stiffness (> 1e-4).
#[test]
fn free_stiffness_has_six_zero_eigenvalues() {
    let mesh = distorted_box(Vector3::new(0.2, 0.2, 0.2), [2, 2, 2], 0.3, 5);
    let mut sim = Simulation::new(mesh, &[], quiet_params()).unwrap();
    let k = sim.assemble_stiffness(Tangent::Warped).to_dense();
    let eig = SymmetricEigen::new(k);
    let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    let max = *ev.last().unwrap();
    let zeros = ev.iter().filter(|e| e.abs() < 1e-10 * max).count();
    assert_eq!(zeros, 6, "eigenvalues {:?}", &ev[..8]);
    assert!(ev[6] > 1e-4 * max, "seventh eigenvalue {:e} of {max:e}", ev[6]);
}

/// A rigid rotation produces no corotated (or StVK) force; the linear model's force is of the
/// order of E·L² (it sees the rotation as strain). Zero means below 1e-10 × E·L², the
/// round-off of the rotation extraction (converged to 1e-13 rad).
#[test]
fn rigid_rotation_gives_zero_corotated_force_but_not_linear() {
    let size = Vector3::new(0.2, 0.1, 0.1);
    let mesh = distorted_box(size, [4, 2, 2], 0.25, 9);
    for angle in [0.3, 1.57, 3.0] {
        let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::new(1.0, -2.0, 0.5)), angle);
        let x: Vec<_> = mesh
            .vertices()
            .iter()
            .map(|p| rot * p + Vector3::new(1.0, 2.0, 3.0))
            .collect();
        let p = quiet_params();
        let scale = p.material.youngs_modulus * size.norm_squared();
        let max_force = |model| {
            let mut p = quiet_params();
            p.model = model;
            let mut sim = Simulation::new(mesh.clone(), &[], p).unwrap();
            sim.set_state(&x, &vec![Vector3::zeros(); x.len()]).unwrap();
            sim.elastic_forces().0.iter().map(|f| f.norm()).fold(0.0, f64::max)
        };
        let corot = max_force(ModelKind::Corotated);
        let stvk = max_force(ModelKind::Stvk);
        let linear = max_force(ModelKind::Linear);
        assert!(corot < 1e-10 * scale, "angle {angle}: corotated force {corot:e} N");
        assert!(stvk < 1e-10 * scale, "angle {angle}: stvk force {stvk:e} N");
        assert!(
            linear > 1e-3 * scale,
            "angle {angle}: linear force {linear:e} N should be large"
        );
    }
}
