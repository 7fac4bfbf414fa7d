//! Corotated two-level coarse correction for the implicit step's conjugate gradients.
//!
//! Block-Jacobi removes the short-wavelength error quickly but the long waves (a beam's
//! bending, a plate's drumming) slowly, which is why its iteration count grows like 1/Δx. The
//! coarse space holds the six rigid motions of each aggregate (a ball of ~`AGGREGATE_SIZE`
//! neighbouring vertices): `P_i = [I | −[d_i]×]` with `d_i` the vertex's offset from its
//! aggregate's centroid. The preconditioner is additive:
//! `z = D⁻¹·r + P_R·A_c⁻¹·P_Rᵀ·r`, with `A_c = Pᵀ·A·P` (Galerkin) factorised by sparse
//! Cholesky at a reference state. Between rebuilds each aggregate's rotation `R_I` (Kabsch:
//! polar rotation of `Σ (x_i − c_I)(X_i − C_I)ᵀ` against the reference positions) turns the
//! residual into the reference frame and the correction back, `P_R = R·P`, so the coarse
//! operator follows rigid rotation of the body (`R·A·Rᵀ` has the coarse operator `A_c`) without
//! refactorisation. Deformation and stiffness changes are picked up at the next rebuild.

use crate::model::fit_rotation;
use crate::par;
use crate::sparse::{BlockCsr, CHUNK, as_vec3, as_vec3_mut, dot};
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Target number of vertices per aggregate.
pub const AGGREGATE_SIZE: usize = 64;
type M6 = SMatrix<f64, 6, 6>;

/// The coarse space, its factorised operator and per-aggregate rotations.
#[derive(Debug, Clone)]
pub struct CoarseSpace {
    agg_of: Vec<u32>,
    agg_ptr: Vec<usize>,
    agg_rows: Vec<u32>,
    /// Reference positions per free row (at the last rebuild).
    x_ref: Vec<Vector3<f64>>,
    /// Reference centroid per aggregate.
    c_ref: Vec<Vector3<f64>>,
    /// Offsets `d_i = X_i − C_I` per free row.
    d: Vec<Vector3<f64>>,
    rot: Vec<Matrix3<f64>>,
    quat: Vec<UnitQuaternion<f64>>,
    /// Coarse block pattern: sorted (I, J) pairs and, per fine block, its coarse pair.
    pairs: Vec<(u32, u32)>,
    fine_to_pair: Vec<u32>,
    factor: Option<faer::sparse::linalg::solvers::Llt<usize, f64>>,
    /// The operator scalings `(a, b)` of `a·M + b·K` the factor was built for.
    pub scalings: (f64, f64),
    /// CG iterations of the first solve after the last rebuild.
    pub baseline_iterations: usize,
    pub steps_since_rebuild: usize,
    rc: Vec<f64>,
}

impl CoarseSpace {
    /// Aggregates the free rows of `k` into balls grown breadth-first from the lowest
    /// unaggregated row (deterministic); aggregates below a quarter of the target size join a
    /// neighbour.
    pub fn new(k: &BlockCsr) -> Self {
        crate::par::sequential_faer();
        let n = k.num_rows();
        const NONE: u32 = u32::MAX;
        let mut agg_of = vec![NONE; n];
        let mut count = 0u32;
        let mut queue = std::collections::VecDeque::new();
        let mut sizes = Vec::new();
        for seed in 0..n {
            if agg_of[seed] != NONE {
                continue;
            }
            let mut size = 0;
            queue.clear();
            queue.push_back(seed as u32);
            agg_of[seed] = count;
            while let Some(r) = queue.pop_front() {
                size += 1;
                if size >= AGGREGATE_SIZE {
                    break;
                }
                for &c in k.row_cols(r as usize) {
                    if agg_of[c as usize] == NONE && size + queue.len() < AGGREGATE_SIZE {
                        agg_of[c as usize] = count;
                        queue.push_back(c);
                    }
                }
            }
            // Rows claimed but not expanded still belong to this aggregate.
            size += queue.len();
            sizes.push(size);
            count += 1;
        }
        // Merge small aggregates into the aggregate of their first outside neighbour.
        let mut target: Vec<u32> = (0..count).collect();
        for r in 0..n {
            let a = agg_of[r] as usize;
            if sizes[a] * 4 >= AGGREGATE_SIZE || target[a] != a as u32 {
                continue;
            }
            if let Some(&c) = k.row_cols(r).iter().find(|&&c| {
                agg_of[c as usize] as usize != a && sizes[agg_of[c as usize] as usize] * 4 >= AGGREGATE_SIZE
            }) {
                target[a] = agg_of[c as usize];
            }
        }
        let mut renumber = vec![NONE; count as usize];
        let mut next = 0u32;
        for a in 0..count as usize {
            let t = target[a] as usize;
            if renumber[t] == NONE {
                renumber[t] = next;
                next += 1;
            }
        }
        for a in agg_of.iter_mut() {
            *a = renumber[target[*a as usize] as usize];
        }
        let na = next as usize;
        let mut agg_ptr = vec![0usize; na + 1];
        for &a in &agg_of {
            agg_ptr[a as usize + 1] += 1;
        }
        for i in 0..na {
            agg_ptr[i + 1] += agg_ptr[i];
        }
        let mut fill = agg_ptr.clone();
        let mut agg_rows = vec![0u32; n];
        for (r, &a) in agg_of.iter().enumerate() {
            agg_rows[fill[a as usize]] = r as u32;
            fill[a as usize] += 1;
        }
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for r in 0..n {
            for &c in k.row_cols(r) {
                pairs.push((agg_of[r], agg_of[c as usize]));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut fine_to_pair = Vec::with_capacity(k.num_blocks());
        for r in 0..n {
            for &c in k.row_cols(r) {
                fine_to_pair.push(pairs.binary_search(&(agg_of[r], agg_of[c as usize])).unwrap() as u32);
            }
        }
        Self {
            agg_of,
            agg_ptr,
            agg_rows,
            x_ref: vec![Vector3::zeros(); n],
            c_ref: vec![Vector3::zeros(); na],
            d: vec![Vector3::zeros(); n],
            rot: vec![Matrix3::identity(); na],
            quat: vec![UnitQuaternion::identity(); na],
            pairs,
            fine_to_pair,
            factor: None,
            scalings: (f64::NAN, f64::NAN),
            baseline_iterations: 0,
            steps_since_rebuild: 0,
            rc: vec![0.0; 6 * na],
        }
    }

    pub fn num_aggregates(&self) -> usize {
        self.agg_ptr.len() - 1
    }

    pub fn is_factored(&self) -> bool {
        self.factor.is_some()
    }

    /// Rebuilds the reference state and `A_c = Pᵀ(a·M + b·K)P` from the current double-precision
    /// values of `k` and the free rows' positions `x`. On a failed factorisation the coarse
    /// correction is off until the next rebuild.
    pub fn rebuild(&mut self, k: &BlockCsr, mass: &[f64], a: f64, b: f64, x: &[Vector3<f64>]) {
        let na = self.num_aggregates();
        self.x_ref.copy_from_slice(x);
        for g in 0..na {
            let rows = &self.agg_rows[self.agg_ptr[g]..self.agg_ptr[g + 1]];
            let c = rows.iter().map(|&r| x[r as usize]).sum::<Vector3<f64>>() / rows.len() as f64;
            self.c_ref[g] = c;
            for &r in rows {
                self.d[r as usize] = x[r as usize] - c;
            }
        }
        self.rot.fill(Matrix3::identity());
        self.quat.fill(UnitQuaternion::identity());
        let mut blocks = vec![M6::zeros(); self.pairs.len()];
        let mut max_diag: f64 = 0.0;
        for r in 0..k.num_rows() {
            let di = self.d[r].cross_matrix();
            k.for_each_in_row(r, |kk, c, block| {
                let c = c as usize;
                let dj = self.d[c].cross_matrix();
                let mut kb = block * b;
                if c == r {
                    kb += Matrix3::identity() * (a * mass[r]);
                }
                // P_iᵀ·K·P_j with P = [I | −[d]×]: [[K, −K·D_j], [D_i·K, −D_i·K·D_j]].
                let kdj = kb * dj;
                let dik = di * kb;
                let blk = &mut blocks[self.fine_to_pair[kk] as usize];
                let mut m = M6::zeros();
                m.fixed_view_mut::<3, 3>(0, 0).copy_from(&kb);
                m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-kdj));
                m.fixed_view_mut::<3, 3>(3, 0).copy_from(&dik);
                m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-(di * kdj)));
                *blk += m;
            });
        }
        for (p, blk) in self.pairs.iter().zip(&blocks) {
            if p.0 == p.1 {
                max_diag = (0..6).map(|i| blk[(i, i)]).fold(max_diag, f64::max);
            }
        }
        // Degenerate aggregates (collinear vertices) leave a rotation mode without stiffness;
        // a tiny diagonal shift keeps the factorisation defined (that mode's residual is 0 too).
        let eps = 1e-12 * max_diag;
        let mut trip = Vec::new();
        for (&(ai, aj), blk) in self.pairs.iter().zip(&blocks) {
            if aj > ai {
                continue;
            }
            for i in 0..6 {
                for j in 0..6 {
                    let (gi, gj) = (6 * ai as usize + i, 6 * aj as usize + j);
                    if gj > gi {
                        continue;
                    }
                    let v = blk[(i, j)] + if gi == gj { eps } else { 0.0 };
                    trip.push(faer::sparse::Triplet::new(gi, gj, v));
                }
            }
        }
        let nc = 6 * na;
        self.factor = faer::sparse::SparseColMat::try_new_from_triplets(nc, nc, &trip)
            .ok()
            .and_then(|m| m.sp_cholesky(faer::Side::Lower).ok());
        self.scalings = (a, b);
        self.steps_since_rebuild = 0;
        self.baseline_iterations = 0;
    }

    /// Per-aggregate rotations from the reference positions to `x` (warm-started).
    pub fn update_rotations(&mut self, x: &[Vector3<f64>]) {
        let (ptr, rows, xr, cr) = (&self.agg_ptr, &self.agg_rows, &self.x_ref, &self.c_ref);
        let work = |g: usize, q: &mut UnitQuaternion<f64>, r: &mut Matrix3<f64>| {
            let rs = &rows[ptr[g]..ptr[g + 1]];
            let c = rs.iter().map(|&i| x[i as usize]).sum::<Vector3<f64>>() / rs.len() as f64;
            let nq = fit_rotation(rs.iter().map(|&i| (x[i as usize] - c, xr[i as usize] - cr[g])), *q);
            *q = nq;
            *r = nq.to_rotation_matrix().into_inner();
        };
        self.quat
            .par_iter_mut()
            .zip(self.rot.par_iter_mut())
            .enumerate()
            .with_min_len(par::grain(16))
            .for_each(|(g, (q, r))| work(g, q, r));
    }

    /// `z += R·P·A_c⁻¹·Pᵀ·Rᵀ·r` (`z` unchanged when not factorised); returns `r·z`, summed
    /// as [`crate::sparse::dot`] sums it (the same chunks, in the same order: the same value).
    pub fn apply_add(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        use faer::linalg::solvers::Solve;
        let Some(factor) = &self.factor else { return dot(r, z) };
        let na = self.num_aggregates();
        let rv = as_vec3(r);
        let rc = &mut self.rc;
        rc.resize(6 * na, 0.0);
        let (ptr, rows, d, rot) = (&self.agg_ptr, &self.agg_rows, &self.d, &self.rot);
        rc.par_chunks_mut(6)
            .enumerate()
            .with_min_len(par::grain(8))
            .for_each(|(g, out)| {
                let mut t = Vector3::zeros();
                let mut w = Vector3::zeros();
                let rt = rot[g].transpose();
                for &i in &rows[ptr[g]..ptr[g + 1]] {
                    let s = rt * rv[i as usize];
                    t += s;
                    w += d[i as usize].cross(&s);
                }
                out.copy_from_slice(&[t.x, t.y, t.z, w.x, w.y, w.z]);
            });
        let nc = rc.len();
        factor.solve_in_place(faer::MatMut::from_column_major_slice_mut(rc, nc, 1));
        let rc = &self.rc;
        let agg_of = &self.agg_of;
        // Each chunk of z corrected, then its part of r·z while it is in cache.
        let parts: Vec<f64> = z
            .par_chunks_mut(CHUNK)
            .enumerate()
            .with_min_len(par::grain(1))
            .map(|(c, zc)| {
                let first = c * CHUNK / 3;
                for (j, zi) in as_vec3_mut(zc).iter_mut().enumerate() {
                    let i = first + j;
                    let g = agg_of[i] as usize;
                    let y = &rc[6 * g..6 * g + 6];
                    let (t, w) = (Vector3::new(y[0], y[1], y[2]), Vector3::new(y[3], y[4], y[5]));
                    *zi += rot[g] * (t + w.cross(&d[i]));
                }
                let rs = &r[c * CHUNK..c * CHUNK + zc.len()];
                rs.iter().zip(zc.iter()).map(|(x, y)| x * y).sum::<f64>()
            })
            .collect();
        parts.iter().sum()
    }
}
