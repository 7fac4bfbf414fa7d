//! The prefactored scalar preconditioner of the implicit step's conjugate gradients.
//!
//! The corotated stiffness of a tet is `R·K₀·Rᵀ` with `K₀ = V·[λ b_a b_bᵀ + μ b_b b_aᵀ + μ (b_a·b_b) I]`.
//! Its last term is a scalar matrix times the identity, which no rotation changes: with the mass
//! term, `P = a·M + b·Σ_t μ̃_t V_t (b_a·b_b)` (one row per free vertex) is the same at every step
//! as long as the time step, the damping, the materials, the clamps and the mesh are. It is
//! factored once by sparse Cholesky (faer's simplicial `LLᵀ` in approximate minimum degree order, kept in single precision
//! when the operator is) and applied to the x, y and z parts of the residual together. `μ̃`
//! (see [`shear_of`]) gives `P` the trace of the exact operator's diagonal blocks, so that `P`
//! and block-Jacobi weigh the stiffness alike. The rotation-dependent rest is left to CG.

use crate::linalg::par;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{SymbolicCholeskyRaw, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Par, Side};

/// The shear modulus `μ̃` of the scalar preconditioner for Lamé parameters `(λ, μ)`:
/// `μ + (λ + μ)/3`. The exact diagonal block of a tet, `V·[(λ + μ) b_a b_aᵀ + μ |b_a|² I]`, has
/// the trace `V|b_a|²·(λ + 4μ)`; `μ̃ |b_a|² V I` has the same.
pub fn shear_of(lambda: f64, mu: f64) -> f64 {
    mu + (lambda + mu) / 3.0
}

/// A number the factor is computed in.
trait Real: Copy + Send + Sync + std::ops::Mul<Output = Self> + std::ops::Sub<Output = Self> + 'static {
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Real for f32 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

/// A factor `LLᵀ` in one precision, column by column (its diagonal inverted, then the rows and
/// values below it), and the permuted right-hand side: one row of x, y, z (and a zero lane) per
/// entry, so that each entry of `L` updates the three parts with one 4-wide operation.
#[derive(Clone)]
struct Part<T> {
    /// The fill-reducing order: row `i` of the factor is row `order[i]` of the matrix.
    order: Vec<u32>,
    col_ptr: Vec<u32>,
    rows: Vec<u32>,
    values: Vec<T>,
    inv_diag: Vec<T>,
    work: Vec<[T; 4]>,
}

impl<T: Real> Part<T> {
    /// Factors `matrix` (lower triangle) in double precision and keeps it in `T`.
    fn new(matrix: &SparseColMat<usize, f64>) -> Result<Self, String> {
        let n = matrix.nrows();
        let params = faer::sparse::linalg::cholesky::CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: faer::sparse::linalg::SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(
            matrix.symbolic(),
            Side::Lower,
            faer::sparse::linalg::cholesky::SymmetricOrdering::Amd,
            params,
        )
        .map_err(|e| format!("{e:?}"))?;
        let mut values = vec![0.0f64; symbolic.len_val()];
        let req = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let mut buf = MemBuffer::try_new(req).map_err(|e| format!("{e:?}"))?;
        symbolic
            .factorize_numeric_llt::<f64>(
                &mut values,
                matrix.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|e| format!("{e:?}"))?;
        let SymbolicCholeskyRaw::Simplicial(simplicial) = symbolic.raw() else {
            return Err("the factor is not simplicial".into());
        };
        let order: Vec<u32> = match symbolic.perm() {
            Some(p) => p.arrays().0.iter().map(|&i| i as u32).collect(),
            None => (0..n as u32).collect(),
        };
        // Each column holds its diagonal first (faer's simplicial layout), then the rows below.
        let (ptr, idx) = (simplicial.col_ptr(), simplicial.row_idx());
        let mut part = Self {
            order,
            col_ptr: Vec::with_capacity(n + 1),
            rows: Vec::with_capacity(values.len() - n),
            values: Vec::with_capacity(values.len() - n),
            inv_diag: Vec::with_capacity(n),
            work: vec![[T::from_f64(0.0); 4]; n],
        };
        part.col_ptr.push(0);
        for j in 0..n {
            let (lo, hi) = (ptr[j], ptr[j + 1]);
            let d = values[lo];
            if idx[lo] != j || !(d > 0.0 && d.is_finite()) {
                return Err(format!("column {j} of the factor has no positive diagonal"));
            }
            part.inv_diag.push(T::from_f64(1.0 / d));
            for k in lo + 1..hi {
                if !values[k].is_finite() {
                    return Err("the factor is not finite".into());
                }
                part.rows.push(idx[k] as u32);
                part.values.push(T::from_f64(values[k]));
            }
            part.col_ptr.push(part.rows.len() as u32);
        }
        Ok(part)
    }

    /// `z = P⁻¹·r` (both interleaved, three entries per row); returns `r·z`.
    fn apply(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        let work = &mut self.work;
        for (w, &o) in work.iter_mut().zip(&self.order) {
            let o = 3 * o as usize;
            *w = [
                T::from_f64(r[o]),
                T::from_f64(r[o + 1]),
                T::from_f64(r[o + 2]),
                T::from_f64(0.0),
            ];
        }
        lane_solve(&self.col_ptr, &self.rows, &self.values, &self.inv_diag, work);
        let mut rz = 0.0;
        for (w, &o) in work.iter().zip(&self.order) {
            let o = 3 * o as usize;
            for c in 0..3 {
                z[o + c] = w[c].to_f64();
                rz += z[o + c] * r[o + c];
            }
        }
        rz
    }

    fn nonzeros(&self) -> usize {
        self.values.len() + self.inv_diag.len()
    }
}

/// `L·Lᵀ·y = w` in place, four lanes at a time: the forward substitution column by column
/// (`y_j /= L_jj`, then `y_i −= L_ij·y_j` below it), then the backward one (`y_j −= Σ_i L_ij·y_i`,
/// `y_j /= L_jj`). Compiled for AVX2 too (the same operations in the same order).
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
fn lane_solve<T: Real>(col_ptr: &[u32], rows: &[u32], values: &[T], inv_diag: &[T], w: &mut [[T; 4]]) {
    let n = inv_diag.len();
    for j in 0..n {
        let d = inv_diag[j];
        let yj = w[j].map(|v| v * d);
        w[j] = yj;
        let (lo, hi) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
        for (&i, &l) in rows[lo..hi].iter().zip(&values[lo..hi]) {
            let wi = &mut w[i as usize];
            for c in 0..4 {
                wi[c] = wi[c] - l * yj[c];
            }
        }
    }
    for j in (0..n).rev() {
        let (lo, hi) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
        let mut acc = w[j];
        for (&i, &l) in rows[lo..hi].iter().zip(&values[lo..hi]) {
            let wi = w[i as usize];
            for c in 0..4 {
                acc[c] = acc[c] - l * wi[c];
            }
        }
        let d = inv_diag[j];
        w[j] = acc.map(|v| v * d);
    }
}

#[derive(Clone)]
enum Factor {
    Single(Part<f32>),
    Double(Part<f64>),
}

/// What the factor was made from: when any of it changes, it is made again.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FactorKey {
    /// `a·m` per free row.
    pub diagonal: Vec<f64>,
    /// `b·μ̃` per tet.
    pub shear: Vec<f64>,
    pub single: bool,
}

/// The factored scalar preconditioner (see the module's text).
#[derive(Clone)]
pub struct FactoredPreconditioner {
    factor: Factor,
    /// What it was made from.
    pub key: FactorKey,
    nonzeros: usize,
}

impl std::fmt::Debug for FactoredPreconditioner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FactoredPreconditioner")
            .field("rows", &self.key.diagonal.len())
            .field("nonzeros", &self.nonzeros)
            .field("single", &self.key.single)
            .finish()
    }
}

impl FactoredPreconditioner {
    /// Factors `P = diag(key.diagonal) + Σ_t key.shear[t]·V_t (b_a·b_b)` over the tets' free
    /// rows (`rows[t][a]`, `u32::MAX` for a fixed vertex), with `grads[t]` the tet's shape
    /// gradients `b_a` and `volume[t]` its rest volume. Fails (with faer's reason) only if `P`
    /// is not positive definite, i.e. on non-finite or non-positive input.
    pub fn new(
        key: FactorKey,
        rows: impl Iterator<Item = [u32; 4]>,
        grads: impl Fn(usize) -> [nalgebra::Vector3<f64>; 4],
        volume: impl Fn(usize) -> f64,
    ) -> Result<Self, String> {
        par::sequential_faer();
        let n = key.diagonal.len();
        let mut trip: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(n + 10 * key.shear.len());
        trip.extend(key.diagonal.iter().enumerate().map(|(r, &d)| Triplet::new(r, r, d)));
        for (t, tet_rows) in rows.enumerate() {
            let (b, w) = (grads(t), key.shear[t] * volume(t));
            for i in 0..4 {
                for j in 0..4 {
                    let (ri, rj) = (tet_rows[i], tet_rows[j]);
                    if ri != u32::MAX && rj != u32::MAX && ri >= rj {
                        trip.push(Triplet::new(ri as usize, rj as usize, w * b[i].dot(&b[j])));
                    }
                }
            }
        }
        let matrix = SparseColMat::try_new_from_triplets(n, n, &trip).map_err(|e| format!("{e:?}"))?;
        let factor = if key.single {
            Factor::Single(Part::new(&matrix)?)
        } else {
            Factor::Double(Part::new(&matrix)?)
        };
        let nonzeros = match &factor {
            Factor::Single(p) => p.nonzeros(),
            Factor::Double(p) => p.nonzeros(),
        };
        Ok(Self { factor, key, nonzeros })
    }

    /// The factor's stored entries.
    pub fn nonzeros(&self) -> usize {
        self.nonzeros
    }

    /// `z = P⁻¹·r` for the x, y and z parts of `r` (interleaved, three entries per row); returns
    /// `r·z`. Runs on the calling thread (the same sums at any thread count).
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        match &mut self.factor {
            Factor::Single(p) => p.apply(r, z),
            Factor::Double(p) => p.apply(r, z),
        }
    }
}
