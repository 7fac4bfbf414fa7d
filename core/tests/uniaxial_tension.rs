//! Uniaxial tension of a free bar: equal and opposite tractions ±σ on the end faces give the
//! homogeneous solution ε_x = σ/E, ε_y = ε_z = −νσ/E, which linear tets represent exactly.

mod common;
use common::{distorted_box, fitted_strain, quiet_params, traction_loads};
use ductile_core::{ModelKind, Simulation, StaticSolver};
use nalgebra::{Matrix3, Vector3};

const SIGMA: f64 = 1.0e3; // Pa: strain 1e-3, small enough for the linear reference

fn check_strain(eps: &Matrix3<f64>, e: f64, nu: f64, tol: f64, what: &str) {
    let exx = SIGMA / e;
    let lat = -nu * SIGMA / e;
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    assert!(
        rel(eps[(0, 0)], exx) < tol,
        "{what}: axial strain {} vs {exx}",
        eps[(0, 0)]
    );
    assert!(
        rel(eps[(1, 1)], lat) < tol,
        "{what}: lateral y strain {} vs {lat}",
        eps[(1, 1)]
    );
    assert!(
        rel(eps[(2, 2)], lat) < tol,
        "{what}: lateral z strain {} vs {lat}",
        eps[(2, 2)]
    );
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        assert!(
            eps[(i, j)].abs() < tol * exx,
            "{what}: shear strain {i}{j} = {}",
            eps[(i, j)]
        );
    }
}

const SIZE: Vector3<f64> = Vector3::new(0.2, 0.05, 0.04);

/// Free bar, tractions ±σ on both ends, linear model, CG in the complement of the rigid modes.
#[test]
fn free_bar_in_uniaxial_tension_has_exact_axial_and_lateral_strain() {
    let mesh = distorted_box(SIZE, [8, 3, 3], 0.3, 17);
    let tx = |x: f64| move |p: &Vector3<f64>| (p.x - x).abs() < 1e-12;
    let plus = traction_loads(&mesh, Vector3::new(SIGMA, 0.0, 0.0), tx(SIZE.x));
    let minus = traction_loads(&mesh, Vector3::new(-SIGMA, 0.0, 0.0), tx(0.0));
    let f: Vec<_> = plus.iter().zip(&minus).map(|(a, b)| a + b).collect();
    let mut p = quiet_params();
    p.model = ModelKind::Linear;
    // CG on this singular (free-body, consistent) system is run to a relative residual of
    // 1e-10, which bounds the strain error near 1e-9 relative; 1e-7 is the tolerance.
    p.newton.tolerance = 1e-9;
    p.cg.tolerance = 1e-10;
    let (e, nu) = (p.material.youngs_modulus, p.material.poisson_ratio);
    let mut sim = Simulation::new(mesh.clone(), &[], p).unwrap();
    let rep = sim.solve_static(&f, StaticSolver::Cg).unwrap();
    assert!(rep.converged, "{rep:?}");
    check_strain(
        &fitted_strain(mesh.vertices(), sim.positions()),
        e,
        nu,
        1e-7,
        "linear, free bar",
    );
}

/// Every model: the x = 0 face carries the analytic small-strain displacement, σ pulls on
/// x = L, and the strain of the free half (x > L/2) is fitted.
#[test]
fn every_model_reproduces_uniaxial_strain_with_a_prescribed_end() {
    let mesh = distorted_box(SIZE, [8, 3, 3], 0.3, 23);
    let f = traction_loads(&mesh, Vector3::new(SIGMA, 0.0, 0.0), |p| (p.x - SIZE.x).abs() < 1e-12);
    let end = common::on_plane(&mesh, 0, 0.0);
    for (model, tol) in [
        // Linear: the FE solution is the exact homogeneous field; the direct solve leaves
        // round-off only (1e-10 relative on strains of 1e-3).
        (ModelKind::Linear, 1e-8),
        // Corotated/StVK: finite-strain effects change strains by O(ε) = 1e-3 relative.
        (ModelKind::Corotated, 3e-3),
        (ModelKind::Stvk, 3e-3),
    ] {
        let mut p = quiet_params();
        p.model = model;
        p.newton.tolerance = 1e-11;
        let (e, nu) = (p.material.youngs_modulus, p.material.poisson_ratio);
        let lat = -nu * SIGMA / e;
        let mut sim = Simulation::new(mesh.clone(), &end, p).unwrap();
        let mut x = mesh.vertices().to_vec();
        for &i in &end {
            x[i].y += lat * x[i].y;
            x[i].z += lat * x[i].z;
        }
        sim.set_state(&x, &vec![Vector3::zeros(); x.len()]).unwrap();
        let rep = sim.solve_static(&f, StaticSolver::Direct).unwrap();
        assert!(rep.converged, "{model:?}: {rep:?}");
        let half: Vec<usize> = (0..mesh.num_vertices())
            .filter(|&i| mesh.vertices()[i].x > SIZE.x / 2.0)
            .collect();
        let x0: Vec<_> = half.iter().map(|&i| mesh.vertices()[i]).collect();
        let x1: Vec<_> = half.iter().map(|&i| sim.positions()[i]).collect();
        check_strain(&fitted_strain(&x0, &x1), e, nu, tol, model.name());

        // Stress of every tet in the free half: σ_xx = σ, the rest zero; von Mises = σ;
        // principal stresses (σ, 0, 0) with the first direction along x.
        let stresses = sim.tet_stresses();
        let mut checked = 0;
        for (t, st) in stresses.iter().enumerate() {
            let c: Vector3<f64> = mesh.tets()[t].iter().map(|&i| mesh.vertices()[i]).sum::<Vector3<f64>>() / 4.0;
            if c.x < SIZE.x / 2.0 {
                continue;
            }
            checked += 1;
            let what = format!("{} tet {t}", model.name());
            assert!(
                (st.stress[(0, 0)] - SIGMA).abs() < tol * SIGMA,
                "{what}: σxx = {}",
                st.stress[(0, 0)]
            );
            for (i, j) in [(1, 1), (2, 2), (0, 1), (0, 2), (1, 2)] {
                assert!(
                    st.stress[(i, j)].abs() < 2.0 * tol * SIGMA,
                    "{what}: σ{i}{j} = {}",
                    st.stress[(i, j)]
                );
            }
            assert!(
                (st.von_mises - SIGMA).abs() < 2.0 * tol * SIGMA,
                "{what}: von Mises {}",
                st.von_mises
            );
            assert!(
                (st.principal[0] - SIGMA).abs() < tol * SIGMA,
                "{what}: principal {:?}",
                st.principal
            );
            assert!(st.principal[1].abs() < 2.0 * tol * SIGMA && st.principal[2].abs() < 2.0 * tol * SIGMA);
            assert!(
                st.directions[0].x.abs() > 1.0 - tol,
                "{what}: direction {:?}",
                st.directions[0]
            );
        }
        assert!(checked > 100);
        let vm = sim.vertex_von_mises(&stresses);
        for i in (0..mesh.num_vertices()).filter(|&i| mesh.vertices()[i].x > SIZE.x / 2.0) {
            assert!(
                (vm[i] - SIGMA).abs() < 2.0 * tol * SIGMA,
                "vertex {i}: von Mises {}",
                vm[i]
            );
        }
    }
}
