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
        Self {
            strain,
            stress: sym,
            von_mises: von_mises(&sym),
            principal,
            directions,
        }
    }
}

/// `σ_vm = sqrt(3/2 · s:s)` with `s` the deviatoric part of `σ`.
pub fn von_mises(s: &Matrix3<f64>) -> f64 {
    let dev = s - Matrix3::identity() * (s.trace() / 3.0);
    (1.5 * dev.component_mul(&dev).sum()).sqrt()
}

/// Volume-weighted average of a per-tet value at each vertex.
pub fn vertex_average(
    tets: &[[usize; 4]],
    volumes: impl IntoIterator<Item = f64>,
    per_tet: &[f64],
    num_vertices: usize,
) -> Vec<f64> {
    let mut sum = vec![0.0; num_vertices];
    let mut w = vec![0.0; num_vertices];
    for ((tet, v), &val) in tets.iter().zip(volumes).zip(per_tet) {
        for &i in tet {
            sum[i] += v * val;
            w[i] += v;
        }
    }
    sum.iter()
        .zip(&w)
        .map(|(s, w)| if *w > 0.0 { s / w } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pure_shear_has_von_mises_sqrt3_tau_and_principal_axes_at_45_degrees() {
        let tau = 2.0e3;
        let s = Matrix3::new(0.0, tau, 0.0, tau, 0.0, 0.0, 0.0, 0.0, 0.0);
        let st = TetStress::new(Matrix3::zeros(), s);
        assert!((st.von_mises - 3f64.sqrt() * tau).abs() < 1e-9 * tau);
        assert!(
            (st.principal[0] - tau).abs() < 1e-9 * tau
                && st.principal[1].abs() < 1e-9 * tau
                && (st.principal[2] + tau).abs() < 1e-9 * tau
        );
        let d = st.directions[0];
        assert!(
            (d.x.abs() - 0.5f64.sqrt()).abs() < 1e-9 && (d.y.abs() - 0.5f64.sqrt()).abs() < 1e-9 && d.z.abs() < 1e-9
        );
        // Hydrostatic stress has no von Mises stress.
        assert!(von_mises(&(Matrix3::identity() * 5.0e4)) < 1e-9);
    }

    #[test]
    fn vertex_average_is_volume_weighted() {
        let tets = [[0, 1, 2, 3], [1, 2, 3, 4]];
        let avg = vertex_average(&tets, [1.0, 3.0], &[10.0, 20.0], 5);
        assert_eq!(avg, vec![10.0, 17.5, 17.5, 17.5, 20.0]);
    }
}
