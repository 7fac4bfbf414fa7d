//! Per-tet rest data of the linear (constant-strain) tetrahedron.
//!
//! With rest edge matrix `Dm = [X1−X0, X2−X0, X3−X0]` and current `Ds = [x1−x0, x2−x0, x3−x0]`,
//! the deformation gradient is `F = Ds·Dm⁻¹ = Σ_a x_a ⊗ b_a`, where the shape-function
//! gradients `b_a` are the rows of `Dm⁻¹` for a = 1..3 and `b_0 = −(b_1 + b_2 + b_3)`.
//! The nodal force of a first Piola–Kirchhoff stress `P` is `f_a = V·P·b_a`.

use super::material::Material;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Rest data of one tet, computed once from the rest positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestElement {
    /// `Dm⁻¹`.
    pub dm_inv: Matrix3<f64>,
    /// Rest volume V [m³] (> 0).
    pub volume: f64,
    /// Shape-function gradients `b_a` [1/m].
    pub grads: [Vector3<f64>; 4],
    /// `V·(b_a·b_b)` for the pairs `a ≤ b` in the order of `pair_index` [m]: with `V`, `λ`,
    /// `μ` and the gradients this is all of `Ke` (see [`RestElement::rotated_row`]).
    pub gram: [f64; 10],
}

/// Index of the pair `(a, b)` (either order) in [`RestElement::gram`].
#[inline(always)]
pub const fn pair_index(a: usize, b: usize) -> usize {
    let (i, j) = if a <= b { (a, b) } else { (b, a) };
    // Rows of the upper triangle: (0,0..3) → 0..3, (1,1..3) → 4..6, (2,2..3) → 7..8, (3,3) → 9.
    [0, 4, 7, 9][i] + (j - i)
}

impl RestElement {
    /// Computes rest data; the caller has checked that the volume is positive.
    pub fn new(x: [Vector3<f64>; 4]) -> Self {
        let dm = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
        let volume = dm.determinant() / 6.0;
        let dm_inv = dm.try_inverse().unwrap_or_else(Matrix3::zeros);
        let b1 = dm_inv.row(0).transpose();
        let b2 = dm_inv.row(1).transpose();
        let b3 = dm_inv.row(2).transpose();
        let grads = [-(b1 + b2 + b3), b1, b2, b3];
        let mut gram = [0.0; 10];
        for a in 0..4 {
            for b in a..4 {
                gram[pair_index(a, b)] = volume * grads[a].dot(&grads[b]);
            }
        }
        Self {
            dm_inv,
            volume,
            grads,
            gram,
        }
    }

    /// Deformation gradient `F = Σ_a x_a ⊗ b_a` for current vertex positions.
    #[inline(always)]
    pub fn deformation_gradient(&self, x: &[Vector3<f64>; 4]) -> Matrix3<f64> {
        let ds = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
        ds * self.dm_inv
    }

    /// Strain–displacement matrix `B ∈ R^{6×12}`: Voigt strain `ε = B·u` with engineering
    /// shear, `u = [u0x u0y u0z u1x …]`.
    pub fn b_matrix(&self) -> SMatrix<f64, 6, 12> {
        let mut b = SMatrix::<f64, 6, 12>::zeros();
        for a in 0..4 {
            let g = self.grads[a];
            let c = 3 * a;
            b[(0, c)] = g.x;
            b[(1, c + 1)] = g.y;
            b[(2, c + 2)] = g.z;
            b[(3, c)] = g.y;
            b[(3, c + 1)] = g.x;
            b[(4, c + 1)] = g.z;
            b[(4, c + 2)] = g.y;
            b[(5, c)] = g.z;
            b[(5, c + 2)] = g.x;
        }
        b
    }

    /// Element stiffness `Ke = V·Bᵀ·E·B ∈ R^{12×12}` (symmetric PSD, 6 zero modes).
    pub fn stiffness(&self, material: &Material) -> SMatrix<f64, 12, 12> {
        let b = self.b_matrix();
        b.transpose() * material.hooke_voigt() * b * self.volume
    }

    /// Row `a` of the element stiffness rotated by `R`, blocks `b = 0..3`:
    /// `R·Ke_ab·Rᵀ = V·[λ c_a c_bᵀ + μ c_b c_aᵀ + μ (b_a·b_b) I]` with `c = R·b`.
    /// With `R = I` these are the blocks of [`RestElement::stiffness`].
    #[inline(always)]
    pub fn rotated_row(&self, c: &[Vector3<f64>; 4], a: usize, lambda: f64, mu: f64) -> [Matrix3<f64>; 4] {
        [0, 1, 2, 3].map(|b| self.rotated_block(c, a, b, lambda, mu))
    }

    /// Block `(a, b)` of [`RestElement::rotated_row`].
    #[inline(always)]
    pub fn rotated_block(&self, c: &[Vector3<f64>; 4], a: usize, b: usize, lambda: f64, mu: f64) -> Matrix3<f64> {
        let u = c[a] * (lambda * self.volume);
        let w = c[a] * (mu * self.volume);
        let cb = c[b];
        let d = mu * self.gram[pair_index(a, b)];
        let mut k = Matrix3::zeros();
        for j in 0..3 {
            for i in 0..3 {
                k[(i, j)] = u[i] * cb[j] + cb[i] * w[j];
            }
            k[(j, j)] += d;
        }
        k
    }
}

/// Adds block `(a, b)` of [`RestElement::rotated_row`] of a tet of volume `volume` to `out`
/// (three columns of four lanes, the fourth unused), from the rotated gradients `c = [c_a, c_b]`
/// alone (`b_a·b_b = c_a·c_b`). Each column is `u·c_b[j] + c_b·w[j] + d·e_j`, one vector
/// expression.
#[inline(always)]
pub(crate) fn add_rotated_block(c: &[Vector3<f64>; 2], volume: f64, lambda: f64, mu: f64, out: &mut [[f64; 4]; 3]) {
    let (lv, mv) = (lambda * volume, mu * volume);
    let (ca, cb) = (c[0], c[1]);
    let u = [ca.x * lv, ca.y * lv, ca.z * lv, 0.0];
    let w = [ca.x * mv, ca.y * mv, ca.z * mv];
    let cb = [cb.x, cb.y, cb.z, 0.0];
    let d = mv * (ca.x * cb[0] + ca.y * cb[1] + ca.z * cb[2]);
    for j in 0..3 {
        let mut e = [0.0; 4];
        e[j] = d;
        for l in 0..4 {
            out[j][l] += u[l] * cb[j] + cb[l] * w[j] + e[l];
        }
    }
}
