//! Per-tet strain and stress, von Mises, principal stresses; per-vertex averages.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Stress state of one tet, in the world frame.
///
/// `linear`: small strain and stress. `corotated`: `R·ε·Rᵀ` and `R·σ·Rᵀ` (the corotated
/// strain and stress turned back into the world frame). `stvk`: Green strain (material frame)
/// and Cauchy stress `σ = P·Fᵀ / det F`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetStress {
    /// Strain tensor [-].
    pub strain: Matrix3<f64>,
    /// Stress tensor [Pa].
    pub stress: Matrix3<f64>,
    /// Von Mises stress [Pa].
    pub von_mises: f64,
    /// Principal stresses [Pa], descending.
    pub principal: [f64; 3],
    /// Unit principal directions, matching `principal`.
    pub directions: [Vector3<f64>; 3],
}

impl TetStress {
    pub fn new(strain: Matrix3<f64>, stress: Matrix3<f64>) -> Self {
        let sym = (stress + stress.transpose()) * 0.5;
        let eig = SymmetricEigen::new(sym);
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let principal = idx.map(|i| eig.eigenvalues[i]);
        let directions = idx.map(|i| eig.eigenvectors.column(i).into_owned());
        Self { strain, stress: sym, von_mises: von_mises(&sym), principal, directions }
    }
}

/// `σ_vm = sqrt(3/2 · s:s)` with `s` the deviatoric part of `σ`.
pub fn von_mises(s: &Matrix3<f64>) -> f64 {
    let dev = s - Matrix3::identity() * (s.trace() / 3.0);
    (1.5 * dev.component_mul(&dev).sum()).sqrt()
}

/// Volume-weighted average of a per-tet value at each vertex.
pub fn vertex_average(tets: &[[usize; 4]], volumes: &[f64], per_tet: &[f64], num_vertices: usize) -> Vec<f64> {
    let mut sum = vec![0.0; num_vertices];
    let mut w = vec![0.0; num_vertices];
    for ((tet, &v), &val) in tets.iter().zip(volumes).zip(per_tet) {
        for &i in tet {
            sum[i] += v * val;
            w[i] += v;
        }
    }
    sum.iter().zip(&w).map(|(s, w)| if *w > 0.0 { s / w } else { 0.0 }).collect()
}
