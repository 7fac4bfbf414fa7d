//! The operator `a·M + b·(K + E)` of the implicit step: the block-sparse stiffness `K`, the
//! lumped mass, and the blocks `E` that self-contact adds outside `K`'s pattern.

use crate::linalg::par;
use crate::linalg::sparse::{BlockCsr, CHUNK, as_vec3, as_vec3_mut};
use nalgebra::Matrix3;
use rayon::prelude::*;

/// A block of `K` outside its sparsity pattern (self-contact couples vertices that share no
/// tet): `m·x[col]` is added to row `row` of `K·x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtraBlock {
    pub row: u32,
    pub col: u32,
    pub m: Matrix3<f64>,
}

/// The operator `a·diag(m) + b·(K + E)` (mass per free vertex row; `E` the blocks of `extra`).
#[derive(Clone, Copy)]
pub struct ShiftedOperator<'a> {
    pub k: &'a BlockCsr,
    pub mass: &'a [f64],
    pub a: f64,
    pub b: f64,
    pub extra: &'a [ExtraBlock],
}

impl ShiftedOperator<'_> {
    pub fn apply(&self, x: &[f64], y: &mut [f64], scratch: &mut Vec<[f32; 4]>) {
        self.k.mul_shifted(x, y, self.a, self.mass, self.b, scratch);
        self.add_extra(x, y);
    }

    /// `y = A·x`, returning `x·y`; with `x32_ready`, `scratch` already holds `x` in f32.
    pub fn apply_dot(&self, x: &[f64], y: &mut [f64], scratch: &mut Vec<[f32; 4]>, x32_ready: bool) -> f64 {
        self.k
            .mul_shifted_dot(x, y, self.a, self.mass, self.b, scratch, x32_ready)
            + self.add_extra(x, y)
    }

    /// `y += b·E·x`, returning `x·(b·E·x)` (in the blocks' order: deterministic).
    fn add_extra(&self, x: &[f64], y: &mut [f64]) -> f64 {
        let (xv, yv) = (as_vec3(x), as_vec3_mut(y));
        let mut d = 0.0;
        for e in self.extra {
            let add = e.m * xv[e.col as usize] * self.b;
            yv[e.row as usize] += add;
            d += xv[e.row as usize].dot(&add);
        }
        d
    }

    /// Inverses of the 3×3 diagonal blocks (block-Jacobi preconditioner).
    pub fn block_jacobi(&self, out: &mut Vec<Matrix3<f64>>) {
        let n = self.k.num_rows();
        out.resize(n, Matrix3::identity());
        let f = |r: usize| {
            let d = self.k.diag_block(r) * self.b + Matrix3::identity() * (self.a * self.mass[r]);
            d.try_inverse().unwrap_or_else(|| {
                // Singular block: fall back to the inverse of its diagonal (or identity).
                Matrix3::from_diagonal(&d.diagonal().map(|v| if v.abs() > 0.0 { 1.0 / v } else { 1.0 }))
            })
        };
        out.par_iter_mut()
            .enumerate()
            .with_min_len(par::min_len_from(n, CHUNK, 1))
            .for_each(|(r, o)| *o = f(r));
    }
}
