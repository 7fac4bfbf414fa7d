//! Block-sparse symmetric matrices of 3×3 blocks over the free vertices, the element→slot
//! maps used to refill them, and deterministic parallel vector kernels.
//!
//! Determinism: every reduction sums fixed-size chunks in a fixed order, and assembly gathers
//! per row in a fixed order, so results are bitwise identical for any thread count.

mod product;

use crate::linalg::par;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Entries per chunk of the deterministic reductions and of the parallel kernels (a multiple
/// of 3, so a chunk holds whole vertices): small enough that a 13k-tet body (~9,000 entries)
/// splits evenly over two threads.
pub const CHUNK: usize = 768;
/// Below this many entries the sparse product runs on the calling thread (a product of this
/// size costs several times a fork-join).
const PARALLEL_MIN: usize = 2 * CHUNK;
/// Below this many entries the vector kernels (sums, updates) run on the calling thread: they
/// do a few flops per entry, so they pay for a fork-join only on longer vectors.
pub(crate) const VECTOR_PARALLEL_MIN: usize = 8 * CHUNK;
/// Tets from which the tet-to-slot map is built in parallel.
const PATTERN_PARALLEL_MIN: usize = 1 << 14;

/// Marker for "no slot" (a block coupling a fixed vertex).
pub const NO_SLOT: u32 = u32::MAX;

/// Maps mesh vertices to rows of the reduced system (fixed vertices eliminated).
#[derive(Debug, Clone, PartialEq)]
pub struct DofMap {
    /// Row of each vertex, or `NO_SLOT` when fixed.
    pub(crate) row_of: Vec<u32>,
    /// Vertex of each row.
    pub(crate) vertex_of: Vec<u32>,
}

impl DofMap {
    pub fn new(fixed: &[bool]) -> Self {
        let mut row_of = vec![NO_SLOT; fixed.len()];
        let mut vertex_of = Vec::new();
        for (v, &f) in fixed.iter().enumerate() {
            if !f {
                row_of[v] = vertex_of.len() as u32;
                vertex_of.push(v as u32);
            }
        }
        Self { row_of, vertex_of }
    }

    pub fn num_rows(&self) -> usize {
        self.vertex_of.len()
    }

    /// The vertex of each row.
    pub fn vertex_of(&self) -> &[u32] {
        &self.vertex_of
    }

    /// The row of vertex `v`, or `None` when it is fixed.
    pub fn row_of(&self, v: usize) -> Option<usize> {
        self.row_of.get(v).filter(|&&r| r != NO_SLOT).map(|&r| r as usize)
    }
}

/// Symmetric block-CSR matrix (both triangles stored), rows sorted by column.
#[derive(Debug, Clone)]
pub struct BlockCsr {
    row_ptr: Vec<usize>,
    cols: Vec<u32>,
    /// Position of the diagonal block of each row.
    diag: Vec<usize>,
    /// Block values in double precision (statics, tests, explicit damping).
    vals: Vec<Matrix3<f64>>,
    /// Block values in single precision for the upper triangle only (blocks `(r, c ≥ r)`, row by
    /// row: the values of `vals[diag[r]..row_ptr[r+1]]`), 9 per block column-major, then 3 floats
    /// of padding. This is the implicit step's operator when [`BlockCsr::single`] is set: a
    /// quarter of the memory of the f64 values. A block-vector product loads each column as 4
    /// lanes (the 4th is discarded).
    vals32: Vec<f32>,
    /// The blocks below the diagonal in single precision, row by row in the order of `lower`
    /// (each the transpose of its upper block, copied after every refill): the product reads
    /// every row's blocks in one sweep, as columns, with no gather from the rows above.
    low32: Vec<f32>,
    /// Start of each row's upper blocks in `vals32` (in blocks).
    up_ptr: Vec<usize>,
    /// Per row: its lower blocks `(r, j < r)` as (upper index of block `(j, r)`, j), ascending j.
    lower_ptr: Vec<usize>,
    lower: Vec<(u32, u32)>,
    /// Which of `vals` / `vals32` holds the current values.
    single: bool,
    /// Whether `vals` holds the current values too (not after [`BlockCsr::refill_upper_single`]).
    vals_current: bool,
}

impl BlockCsr {
    /// Builds the pattern from the tets (once per topology), returning the matrix (zeros)
    /// and, per tet, the 16 slots of its blocks `(a, b)` at index `4a + b` (`NO_SLOT` where a
    /// vertex is fixed).
    pub fn from_tets(tets: &[[usize; 4]], dofs: &DofMap) -> (Self, Vec<[u32; 16]>) {
        let n = dofs.num_rows();
        // Each row's columns from the tets around its vertex, sorted, into one buffer.
        let (start, star) = crate::mesh::vertex_incidence(tets, dofs.row_of.len());
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut cols: Vec<u32> = Vec::with_capacity(n * 16);
        let mut diag = Vec::with_capacity(n);
        let mut buf: Vec<u32> = Vec::with_capacity(128);
        row_ptr.push(0);
        for r in 0..n {
            let v = dofs.vertex_of[r] as usize;
            buf.clear();
            buf.push(r as u32);
            for &(t, _) in &star[start[v]..start[v + 1]] {
                buf.extend(
                    tets[t as usize]
                        .iter()
                        .map(|&b| dofs.row_of[b])
                        .filter(|&rb| rb != NO_SLOT),
                );
            }
            buf.sort_unstable();
            buf.dedup();
            diag.push(cols.len() + buf.binary_search(&(r as u32)).unwrap_or(0));
            cols.extend_from_slice(&buf);
            row_ptr.push(cols.len());
        }
        // Upper-triangle index and, per row, the transposed blocks below the diagonal.
        let mut up_ptr = Vec::with_capacity(n + 1);
        up_ptr.push(0);
        let mut lower_count = vec![0usize; n + 1];
        for r in 0..n {
            up_ptr.push(up_ptr[r] + row_ptr[r + 1] - diag[r]);
            for &c in &cols[diag[r] + 1..row_ptr[r + 1]] {
                lower_count[c as usize + 1] += 1;
            }
        }
        for i in 0..n {
            lower_count[i + 1] += lower_count[i];
        }
        let lower_ptr = lower_count.clone();
        let mut fill = lower_count;
        let mut lower = vec![(0u32, 0u32); lower_ptr[n]];
        for r in 0..n {
            for (off, &c) in cols[diag[r]..row_ptr[r + 1]].iter().enumerate().skip(1) {
                let i = c as usize;
                lower[fill[i]] = ((up_ptr[r] + off) as u32, r as u32);
                fill[i] += 1;
            }
        }
        let m = Self {
            vals: vec![Matrix3::zeros(); cols.len()],
            vals32: Vec::new(),
            low32: Vec::new(),
            up_ptr,
            lower_ptr,
            lower,
            single: false,
            vals_current: true,
            row_ptr,
            cols,
            diag,
        };
        let slot_of = |tet: &[usize; 4]| {
            let mut s = [NO_SLOT; 16];
            for a in 0..4 {
                for b in 0..4 {
                    let (ra, rb) = (dofs.row_of[tet[a]], dofs.row_of[tet[b]]);
                    if ra != NO_SLOT && rb != NO_SLOT {
                        s[4 * a + b] = m.slot(ra as usize, rb).expect("pattern contains every tet coupling") as u32;
                    }
                }
            }
            s
        };
        let slots = tets
            .par_iter()
            .with_min_len(par::min_len_from(tets.len(), PATTERN_PARALLEL_MIN, 256))
            .map(slot_of)
            .collect();
        (m, slots)
    }

    pub fn num_rows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    pub fn num_blocks(&self) -> usize {
        self.cols.len()
    }

    fn slot(&self, row: usize, col: u32) -> Option<usize> {
        let r = &self.cols[self.row_ptr[row]..self.row_ptr[row + 1]];
        r.binary_search(&col).ok().map(|i| self.row_ptr[row] + i)
    }

    /// The position of row `r`'s diagonal block among all blocks.
    pub(crate) fn diag_position(&self, r: usize) -> usize {
        self.diag[r]
    }

    /// The columns of row `r`, ascending.
    pub fn row_cols(&self, r: usize) -> &[u32] {
        &self.cols[self.row_ptr[r]..self.row_ptr[r + 1]]
    }

    /// Calls `f(position, column, block)` for row `r`'s blocks in column order, with the
    /// current values (widened from single precision when those are the current ones).
    pub fn for_each_in_row(&self, r: usize, mut f: impl FnMut(usize, u32, Matrix3<f64>)) {
        let (lo, hi) = (self.row_ptr[r], self.row_ptr[r + 1]);
        if self.vals_current {
            for k in lo..hi {
                f(k, self.cols[k], self.vals[k]);
            }
            return;
        }
        // Lower blocks: transposes of the upper blocks of the rows above, ascending column.
        for (k, &(u, j)) in (lo..).zip(&self.lower[self.lower_ptr[r]..self.lower_ptr[r + 1]]) {
            let u = 9 * u as usize;
            f(k, j, widen(&self.vals32[u..u + 9]).transpose());
        }
        let ulo = self.up_ptr[r];
        for (off, k) in (self.diag[r]..hi).enumerate() {
            let u = 9 * (ulo + off);
            f(k, self.cols[k], widen(&self.vals32[u..u + 9]));
        }
    }

    /// Whether the current values are the single-precision copy (the implicit step's operator).
    pub fn is_single(&self) -> bool {
        self.single
    }

    /// Refills every row: `row(r, lo, out)` adds row `r`'s blocks into `out` (zeroed, the
    /// blocks at `lo..` of the value array, in column order). Rows are filled in parallel for
    /// large matrices, each by one call (disjoint writes: the same values on any thread count).
    /// With `single` the values are then also rounded into the single-precision copy (while the
    /// row is in cache), which becomes the current one.
    pub(crate) fn refill_rows(&mut self, single: bool, row: impl Fn(usize, usize, &mut [Matrix3<f64>]) + Sync) {
        self.single = single;
        self.vals_current = true;
        let n = self.num_rows();
        let n_upper = *self.up_ptr.last().unwrap_or(&0);
        if single && self.vals32.len() != 9 * n_upper + 3 {
            self.vals32 = vec![0.0; 9 * n_upper + 3];
        }
        let rows = Rows {
            row_ptr: &self.row_ptr,
            up_ptr: &self.up_ptr,
            diag: &self.diag,
            single,
            grain: par::min_len(n, REFILL_GRAIN),
        };
        let (vals32, _) = self.vals32.split_at_mut(if single { 9 * n_upper } else { 0 });
        rows.fill(0..n, &mut self.vals, vals32, &row);
        if single {
            self.mirror_lower();
        }
    }

    /// Copies every upper single-precision block, transposed, to its place below the diagonal
    /// in `low32` (in parallel on large matrices: each copy is one write, the same on any
    /// thread count).
    fn mirror_lower(&mut self) {
        let n_lower = self.lower.len();
        if self.low32.len() != 9 * n_lower + 3 {
            self.low32 = vec![0.0; 9 * n_lower + 3];
        }
        let up = &self.vals32;
        self.low32
            .par_chunks_mut(9)
            .zip(self.lower.par_iter())
            .with_min_len(par::min_len(n_lower, MIRROR_GRAIN))
            .for_each(|(o, &(k, _))| transpose_into(&up[9 * k as usize..9 * k as usize + 9], o));
    }

    /// Refills the single-precision operator only (which becomes the current one): as
    /// [`BlockCsr::refill_rows`], but `row(r, lo, out)` adds only row `r`'s blocks on and right
    /// of the diagonal (`out` holds the blocks at `lo..`, `lo` being the diagonal's position, as
    /// [`Block4`]s), summed in double precision and then rounded. The double-precision values
    /// are left stale (the implicit step reads only these).
    pub(crate) fn refill_upper_single(&mut self, row: impl Fn(usize, usize, &mut [Block4]) + Sync) {
        self.single = true;
        self.vals_current = false;
        let n = self.num_rows();
        let n_upper = *self.up_ptr.last().unwrap_or(&0);
        if self.vals32.len() != 9 * n_upper + 3 {
            self.vals32 = vec![0.0; 9 * n_upper + 3];
        }
        let (up_ptr, diag) = (&self.up_ptr, &self.diag);
        let widest = (0..n).map(|r| up_ptr[r + 1] - up_ptr[r]).max().unwrap_or(0);
        let grain = par::min_len(n, REFILL_GRAIN);
        fn split<F: Fn(usize, usize, &mut [Block4]) + Sync>(
            rows: std::ops::Range<usize>,
            out32: &mut [f32],
            layout: (&[usize], &[usize], usize),
            grain: usize,
            row: &F,
        ) {
            let up_ptr = layout.0;
            if rows.len() > grain {
                let mid = rows.start + rows.len() / 2;
                let (a, b) = out32.split_at_mut(9 * (up_ptr[mid] - up_ptr[rows.start]));
                rayon::join(
                    || split(rows.start..mid, a, layout, grain, row),
                    || split(mid..rows.end, b, layout, grain, row),
                );
            } else {
                fill_upper_rows(rows, out32, layout, row);
            }
        }
        split(
            0..n,
            &mut self.vals32[..9 * n_upper],
            (up_ptr, diag, widest),
            grain,
            &row,
        );
        self.mirror_lower();
    }

    /// The current diagonal block of row `r` in double precision.
    #[inline]
    pub fn diag_block(&self, r: usize) -> Matrix3<f64> {
        if self.single {
            widen(&self.vals32[9 * self.up_ptr[r]..9 * self.up_ptr[r] + 9])
        } else {
            self.vals[self.diag[r]]
        }
    }

    /// Whether block `(r, c)` is in the pattern.
    pub fn has_block(&self, r: usize, c: usize) -> bool {
        self.slot(r, c as u32).is_some()
    }

    /// Adds `m` to block `(r, c)`, which must be in the pattern (both precisions when the
    /// values are single; the single-precision copy keeps the upper blocks, so a symmetric
    /// update must add to `(r, c)` and `(c, r)`, as the double-precision values do).
    pub fn add_to_block(&mut self, r: usize, c: usize, m: &Matrix3<f64>) {
        let k = self.slot(r, c as u32).expect("block in the sparsity pattern");
        if self.vals_current {
            self.vals[k] += m;
        }
        if self.single && c >= r {
            let at = 9 * (self.up_ptr[r] + (k - self.diag[r]));
            let v = if self.vals_current {
                self.vals[k]
            } else {
                widen(&self.vals32[at..at + 9]) + m
            };
            narrow_into(std::slice::from_ref(&v), &mut self.vals32[at..at + 9]);
            if c > r {
                // Its transposed copy below the diagonal, in row `c`.
                let row = &self.lower[self.lower_ptr[c]..self.lower_ptr[c + 1]];
                let e = self.lower_ptr[c] + row.partition_point(|&(_, j)| (j as usize) < r);
                transpose_into(&self.vals32[at..at + 9], &mut self.low32[9 * e..9 * e + 9]);
            }
        }
    }

    /// `y = a·diag(m)·x + b·(K·x)` for flat vectors of length `3·rows` (`m` per row).
    /// `scratch` holds a single-precision copy of `x` when the values are single.
    pub fn mul_shifted(&self, x: &[f64], y: &mut [f64], a: f64, mass: &[f64], b: f64, scratch: &mut Vec<[f32; 4]>) {
        self.mul_shifted_dot(x, y, a, mass, b, scratch, false);
    }

    /// As [`BlockCsr::mul_shifted`], and returns `x·y` (deterministic chunked sum). With
    /// `x32_ready` the caller has already put `x` rounded to single precision in `scratch`.
    #[allow(clippy::too_many_arguments)]
    pub fn mul_shifted_dot(
        &self,
        x: &[f64],
        y: &mut [f64],
        a: f64,
        mass: &[f64],
        b: f64,
        scratch: &mut Vec<[f32; 4]>,
        x32_ready: bool,
    ) -> f64 {
        let rows = self.num_rows();
        debug_assert_eq!(x.len(), 3 * rows);
        let xv = as_vec3(x);
        let rows_per = CHUNK / 3;
        if self.single && !(x32_ready && scratch.len() == rows) {
            scratch.resize(rows, [0.0; 4]);
            let conv = |(o, v): (&mut [f32; 4], &Vector3<f64>)| *o = [v.x as f32, v.y as f32, v.z as f32, 0.0];
            scratch
                .par_iter_mut()
                .zip(xv.par_iter())
                .with_min_len(par::min_len_from(3 * rows, PARALLEL_MIN, rows_per))
                .for_each(conv);
        }
        let x32: &[[f32; 4]] = scratch;
        let parts: Vec<f64> = y
            .par_chunks_mut(CHUNK)
            .enumerate()
            .with_min_len(par::min_len_from(3 * rows, PARALLEL_MIN, 1))
            .map(|(c, ys)| product::shifted_rows(self, c * rows_per, x32, xv, a, mass, b, ys))
            .collect();
        parts.iter().sum()
    }

    /// Dense copy (for tests and small eigenvalue checks).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        assert!(
            !self.single && self.vals_current,
            "dense copies are made from double-precision values"
        );
        let n = 3 * self.num_rows();
        let mut d = nalgebra::DMatrix::zeros(n, n);
        for r in 0..self.num_rows() {
            for k in self.row_ptr[r]..self.row_ptr[r + 1] {
                let c = self.cols[k] as usize;
                d.fixed_view_mut::<3, 3>(3 * r, 3 * c).copy_from(&self.vals[k]);
            }
        }
        d
    }

    /// `a·diag(m) + b·K` as a faer column-major sparse matrix (lower triangle only, for LLᵀ).
    pub fn to_faer_lower(&self, a: f64, mass: &[f64], b: f64) -> faer::sparse::SparseColMat<usize, f64> {
        use faer::sparse::Triplet;
        assert!(
            !self.single && self.vals_current,
            "factorisations are made from double-precision values"
        );
        let mut trip = Vec::with_capacity(self.vals.len() * 6);
        for r in 0..self.num_rows() {
            for k in self.row_ptr[r]..self.row_ptr[r + 1] {
                let c = self.cols[k] as usize;
                if c > r {
                    continue;
                }
                let blk = self.vals[k];
                for i in 0..3 {
                    for j in 0..3 {
                        let (gi, gj) = (3 * r + i, 3 * c + j);
                        if gj > gi {
                            continue;
                        }
                        let mut v = b * blk[(i, j)];
                        if gi == gj {
                            v += a * mass[r];
                        }
                        trip.push(Triplet::new(gi, gj, v));
                    }
                }
            }
        }
        let n = 3 * self.num_rows();
        faer::sparse::SparseColMat::try_new_from_triplets(n, n, &trip).expect("valid triplets")
    }
}

/// A 3×3 block as three columns of four lanes (the fourth unused), for vector arithmetic.
pub(crate) type Block4 = [[f64; 4]; 3];

/// The leaf of [`BlockCsr::refill_upper_single`]: rows `rows`, whose upper blocks start at
/// `out32` (`layout` = upper row pointers, diagonal positions, widest row); compiled for AVX2
/// too, with `row` inlined (the same operations in the same order: the same results).
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
fn fill_upper_rows<F: Fn(usize, usize, &mut [Block4]) + Sync>(
    rows: std::ops::Range<usize>,
    out32: &mut [f32],
    layout: (&[usize], &[usize], usize),
    row: &F,
) {
    let (up_ptr, diag, widest) = layout;
    let mut buf = vec![[[0.0; 4]; 3]; widest];
    let base = 9 * up_ptr[rows.start];
    for r in rows {
        let m = up_ptr[r + 1] - up_ptr[r];
        let out = &mut buf[..m];
        out.fill([[0.0; 4]; 3]);
        row(r, diag[r], out);
        let o32 = &mut out32[9 * up_ptr[r] - base..9 * up_ptr[r + 1] - base];
        for (o, blk) in o32.chunks_exact_mut(9).zip(out.iter()) {
            for j in 0..3 {
                for i in 0..3 {
                    o[3 * j + i] = blk[j][i] as f32;
                }
            }
        }
    }
}

/// A single-precision block (9 floats, column-major) as a double-precision matrix.
#[inline(always)]
pub fn widen(m: &[f32]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[3 * j + i] as f64)
}

/// Rounds double-precision blocks into the single-precision layout of [`BlockCsr::vals32`].
pub fn narrow_into(vals: &[Matrix3<f64>], out: &mut [f32]) {
    for (m, o) in vals.iter().zip(out.chunks_exact_mut(9)) {
        for (o, v) in o.iter_mut().zip(m.as_slice()) {
            *o = *v as f32;
        }
    }
}

impl BlockCsr {
    /// Switches to single-precision values rounded from the current double-precision ones.
    pub fn make_single(&mut self) {
        assert!(self.vals_current, "rounded from current double-precision values");
        let n = self.num_rows();
        self.vals32.resize(9 * self.up_ptr[n] + 3, 0.0);
        for r in 0..n {
            narrow_into(
                &self.vals[self.diag[r]..self.row_ptr[r + 1]],
                &mut self.vals32[9 * self.up_ptr[r]..9 * self.up_ptr[r + 1]],
            );
        }
        self.mirror_lower();
        self.single = true;
    }
}

/// Views a flat `[x0 y0 z0 x1 …]` slice as 3-vectors.
pub fn as_vec3(x: &[f64]) -> &[Vector3<f64>] {
    bytemuck::cast_slice(x)
}

/// Mutable version of [`as_vec3`].
pub fn as_vec3_mut(x: &mut [f64]) -> &mut [Vector3<f64>] {
    bytemuck::cast_slice_mut(x)
}

/// Rows refilled per parallel task at least.
const REFILL_GRAIN: usize = 128;
/// Parallel grain of the copy of the upper blocks below the diagonal (blocks).
const MIRROR_GRAIN: usize = 2048;

/// Writes the transpose of the column-major 3×3 block `b` into `o`.
#[inline]
fn transpose_into(b: &[f32], o: &mut [f32]) {
    for j in 0..3 {
        for i in 0..3 {
            o[3 * j + i] = b[3 * i + j];
        }
    }
}

/// The row layout of a [`BlockCsr`] for [`BlockCsr::refill_rows`]: a range of rows owns the
/// value ranges `row_ptr[first]..row_ptr[end]` (and `9·up_ptr[first]..9·up_ptr[end]` of the
/// single-precision copy), so ranges are split into disjoint slices and filled in parallel.
struct Rows<'a> {
    row_ptr: &'a [usize],
    up_ptr: &'a [usize],
    diag: &'a [usize],
    single: bool,
    grain: usize,
}

impl Rows<'_> {
    /// Fills `rows`, whose values are `vals` (from `row_ptr[rows.start]`) and `vals32` (from
    /// `9·up_ptr[rows.start]`, empty unless single).
    fn fill(
        &self,
        rows: std::ops::Range<usize>,
        vals: &mut [Matrix3<f64>],
        vals32: &mut [f32],
        row: &(impl Fn(usize, usize, &mut [Matrix3<f64>]) + Sync),
    ) {
        if rows.len() > self.grain {
            let mid = rows.start + rows.len() / 2;
            let (va, vb) = vals.split_at_mut(self.row_ptr[mid] - self.row_ptr[rows.start]);
            let split32 = if self.single {
                9 * (self.up_ptr[mid] - self.up_ptr[rows.start])
            } else {
                0
            };
            let (wa, wb) = vals32.split_at_mut(split32);
            rayon::join(
                || self.fill(rows.start..mid, va, wa, row),
                || self.fill(mid..rows.end, vb, wb, row),
            );
            return;
        }
        let (mut vals, mut vals32) = (vals, vals32);
        for r in rows {
            let lo = self.row_ptr[r];
            let (out, rest) = std::mem::take(&mut vals).split_at_mut(self.row_ptr[r + 1] - lo);
            vals = rest;
            out.fill(Matrix3::zeros());
            row(r, lo, out);
            if self.single {
                let (out32, rest32) =
                    std::mem::take(&mut vals32).split_at_mut(9 * (self.up_ptr[r + 1] - self.up_ptr[r]));
                vals32 = rest32;
                narrow_into(&out[self.diag[r] - lo..], out32);
            }
        }
    }
}

/// Deterministic `Σ a_i·b_i` (fixed chunking, sequential sum of chunk sums).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    chunked_sum(a.len(), |r| a[r.clone()].iter().zip(&b[r]).map(|(x, y)| x * y).sum())
}

/// Deterministic sum of `part(range)` over fixed chunks of `0..n`.
pub fn chunked_sum(n: usize, part: impl Fn(std::ops::Range<usize>) -> f64 + Sync) -> f64 {
    let nchunks = n.div_ceil(CHUNK);
    let range = |c: usize| c * CHUNK..((c + 1) * CHUNK).min(n);
    let parts: Vec<f64> = (0..nchunks)
        .into_par_iter()
        .with_min_len(par::min_len_from(n, VECTOR_PARALLEL_MIN, 1))
        .map(|c| part(range(c)))
        .collect();
    parts.iter().sum()
}
