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
//! The restriction and prolongation work in the world frame with the rotated offsets
//! `d′_i = R_I·d_i` (kept with the rotations): `R_Iᵀ·Σ r_i` and `R_Iᵀ·Σ d′_i × r_i` are the
//! reference-frame sums (`Rᵀ(a × b) = Rᵀa × Rᵀb`), and the correction of a vertex is
//! `R_I·t + (R_I·w) × d′_i`, one cross product per vertex.

use crate::linalg::par;
use crate::linalg::sparse::{BlockCsr, CHUNK, as_vec3, as_vec3_mut, dot};
use crate::model::fit_rotation;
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
    /// The offsets rotated by their aggregate's rotation, `d′_i = R_I·d_i`.
    d_rot: Vec<Vector3<f64>>,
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
    /// The restricted residual before the solve (for `r·z`).
    rc_restricted: Vec<f64>,
    /// The coarse correction per aggregate in the world frame, `(R_I·t, R_I·w)`.
    world: Vec<[Vector3<f64>; 2]>,
    /// The restriction summed in the CG update pass, in pieces: per chunk of
    /// [`crate::linalg::sparse::CHUNK`] entries of `r`, one slot per aggregate the chunk's rows belong
    /// to (slots `chunk_ptr[c]..chunk_ptr[c + 1]`, of aggregates `slot_agg`), and per row its
    /// slot within its chunk.
    chunk_ptr: Vec<usize>,
    slot_agg: Vec<u32>,
    local_slot: Vec<u16>,
    /// `(Σ r_i, Σ d′_i × r_i)` of each slot's rows, written by [`CoarseSpace::restriction_parts`].
    partial: Vec<[f64; 6]>,
}

impl CoarseSpace {
    /// Aggregates the free rows of `k` into balls grown breadth-first from the lowest
    /// unaggregated row (deterministic); aggregates below a quarter of the target size join a
    /// neighbour.
    pub fn new(k: &BlockCsr) -> Self {
        crate::linalg::par::sequential_faer();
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
        // Per chunk of rows, the aggregates of its rows in order of first appearance.
        let rows_per_chunk = CHUNK / 3;
        let (mut chunk_ptr, mut slot_agg, mut local_slot) = (vec![0], Vec::new(), vec![0u16; n]);
        for first in (0..n).step_by(rows_per_chunk) {
            let start = slot_agg.len();
            for (i, slot) in local_slot.iter_mut().enumerate().skip(first).take(rows_per_chunk) {
                let g = agg_of[i];
                let at = slot_agg[start..].iter().position(|&a| a == g).unwrap_or_else(|| {
                    slot_agg.push(g);
                    slot_agg.len() - start - 1
                });
                *slot = at as u16;
            }
            chunk_ptr.push(slot_agg.len());
        }
        let partial = vec![[0.0; 6]; slot_agg.len()];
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
            d_rot: vec![Vector3::zeros(); n],
            rot: vec![Matrix3::identity(); na],
            quat: vec![UnitQuaternion::identity(); na],
            pairs,
            fine_to_pair,
            factor: None,
            scalings: (f64::NAN, f64::NAN),
            baseline_iterations: 0,
            steps_since_rebuild: 0,
            rc: vec![0.0; 6 * na],
            rc_restricted: Vec::new(),
            world: vec![[Vector3::zeros(); 2]; na],
            chunk_ptr,
            slot_agg,
            local_slot,
            partial,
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
        self.d_rot.copy_from_slice(&self.d);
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

    /// Per-aggregate rotations from the reference positions to `x` (warm-started), and the
    /// rotated offsets.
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
        let (agg_of, d, rot) = (&self.agg_of, &self.d, &self.rot);
        self.d_rot
            .par_iter_mut()
            .enumerate()
            .with_min_len(par::grain(CHUNK))
            .for_each(|(i, o)| *o = rot[agg_of[i] as usize] * d[i]);
    }

    /// The pieces of the restriction for the CG update pass to fill: per chunk of `r` its
    /// slots, with each row's slot in its chunk and the rotated offsets (see
    /// [`add_restriction`]). [`CoarseSpace::solve_restricted`] then sums them.
    pub(crate) fn restriction_parts(&mut self) -> Restriction<'_> {
        let mut parts = Vec::with_capacity(self.chunk_ptr.len() - 1);
        let mut rest = &mut self.partial[..];
        for w in self.chunk_ptr.windows(2) {
            let (head, tail) = rest.split_at_mut(w[1] - w[0]);
            parts.push(head);
            rest = tail;
        }
        (parts, &self.local_slot, &self.d_rot)
    }

    /// Sums the restriction from the pieces the update pass filled (chunk by chunk, in order:
    /// the same on any number of threads), solves the coarse system and keeps the correction
    /// for [`CoarseSpace::correction`]; returns `r·z` of the correction, `(Pᵀr)·A_c⁻¹(Pᵀr)`.
    /// `None` when not factorised.
    pub(crate) fn solve_restricted(&mut self) -> Option<f64> {
        use faer::linalg::solvers::Solve;
        let factor = self.factor.as_ref()?;
        let na = self.num_aggregates();
        // The world-frame sums go through `world`, which the solve's correction then replaces.
        let sums = &mut self.world;
        sums.fill([Vector3::zeros(); 2]);
        for (p, &g) in self.partial.iter().zip(&self.slot_agg) {
            let s = &mut sums[g as usize];
            s[0] += Vector3::new(p[0], p[1], p[2]);
            s[1] += Vector3::new(p[3], p[4], p[5]);
        }
        let rc = &mut self.rc;
        rc.resize(6 * na, 0.0);
        for ((out, [t, w]), rot) in rc.chunks_exact_mut(6).zip(sums.iter()).zip(&self.rot) {
            let rt = rot.transpose();
            let (t, w) = (rt * t, rt * w);
            out.copy_from_slice(&[t.x, t.y, t.z, w.x, w.y, w.z]);
        }
        self.rc_restricted.clone_from(rc);
        let nc = rc.len();
        factor.solve_in_place(faer::MatMut::from_column_major_slice_mut(rc, nc, 1));
        let rz = self.rc_restricted.iter().zip(rc.iter()).map(|(a, b)| a * b).sum();
        for ((o, y), rot) in self.world.iter_mut().zip(rc.chunks_exact(6)).zip(&self.rot) {
            *o = [
                rot * Vector3::new(y[0], y[1], y[2]),
                rot * Vector3::new(y[3], y[4], y[5]),
            ];
        }
        Some(rz)
    }

    /// The coarse correction of free row `i` from the last [`CoarseSpace::solve_restricted`].
    #[inline(always)]
    pub(crate) fn correction(&self, i: usize) -> Vector3<f64> {
        let [t, w] = &self.world[self.agg_of[i] as usize];
        t + w.cross(&self.d_rot[i])
    }

    /// `z += R·P·A_c⁻¹·Pᵀ·Rᵀ·r` (`z` unchanged when not factorised); returns `r·z`, summed
    /// as [`crate::linalg::sparse::dot`] sums it.
    pub fn apply_add(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        if !self.is_factored() {
            return dot(r, z);
        }
        let rv = as_vec3(r);
        let (mut parts, local_slot, d_rot) = self.restriction_parts();
        parts
            .par_iter_mut()
            .enumerate()
            .with_min_len(par::grain(1))
            .for_each(|(c, part)| {
                part.fill([0.0; 6]);
                let first = c * CHUNK / 3;
                for (i, s) in rv.iter().enumerate().skip(first).take(CHUNK / 3) {
                    add_restriction(part, local_slot, d_rot, i, s);
                }
            });
        self.solve_restricted();
        let this = &*self;
        as_vec3_mut(z)
            .par_iter_mut()
            .enumerate()
            .with_min_len(par::grain(CHUNK / 3))
            .for_each(|(i, zi)| *zi += this.correction(i));
        dot(r, z)
    }
}

/// The restriction's pieces for the CG update pass to fill, one per chunk of `r`, with each
/// row's slot in its chunk's piece and the rotated offsets (see
/// [`CoarseSpace::restriction_parts`]).
pub(crate) type Restriction<'a> = (Vec<&'a mut [[f64; 6]]>, &'a [u16], &'a [Vector3<f64>]);

/// Adds row `i`'s residual `s` to its slot of the restriction pieces (see
/// [`CoarseSpace::restriction_parts`]).
#[inline(always)]
pub(crate) fn add_restriction(
    part: &mut [[f64; 6]],
    local_slot: &[u16],
    d_rot: &[Vector3<f64>],
    i: usize,
    s: &Vector3<f64>,
) {
    let q = d_rot[i].cross(s);
    let p = &mut part[local_slot[i] as usize];
    p[0] += s.x;
    p[1] += s.y;
    p[2] += s.z;
    p[3] += q.x;
    p[4] += q.y;
    p[5] += q.z;
}
