//! An exact solve on the rows that self-contact couples, inside the block-Jacobi preconditioner.
//!
//! A self-contact spring joins a surface point to a triangle of another object (or of a distant
//! part of the same one) with a stiffness `h²·k` that is typically ten or more times a vertex's
//! mass and element stiffness. Block-Jacobi sees the spring on each vertex's diagonal block but
//! not the coupling between the two sides, so the mode in which both sides move together is
//! preconditioned as if it were as stiff as the spring: the condition number grows by about the
//! spring-to-mass ratio, and CG needs several times the iterations of the same bodies apart.
//!
//! Here the rows touched by such couplings (`S`: both sides of every contact) take one block of
//! their own: `z_S = A_SS⁻¹·r_S`, with `A_SS` the principal submatrix of the step's operator
//! `a·M + b·(K + E)` on `S` (mass, element blocks between rows of `S`, and the coupling blocks
//! `E`), factorised by sparse Cholesky (the ordering and symbolic factorisation are kept while the coupled
//! rows and their blocks stay the same, and the factor itself while the rows do and CG does not
//! slow down: see [`CoupledRows::update`]). The other rows keep their 3×3 blocks. The
//! preconditioner stays symmetric positive definite (a principal submatrix of an SPD matrix is
//! SPD). `S` is a layer of surface vertices, so its factor is cheap next to the step.

use crate::linalg::operator::ShiftedOperator;
use crate::linalg::sparse::{as_vec3, as_vec3_mut};
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use nalgebra::{Matrix3, Vector3};

/// The block of the coupled rows: its pattern and symbolic factorisation (kept between steps
/// while they fit) and this step's numeric factor.
#[derive(Debug, Clone, Default)]
pub struct CoupledRows {
    /// Global row of each local row, ascending.
    rows: Vec<u32>,
    /// The lower blocks `(c, r)`, `r ≥ c` (local rows), sorted: the pattern.
    pairs: Vec<(u32, u32)>,
    pattern: Option<(SymbolicSparseColMat<usize>, SymbolicLlt<usize>)>,
    vals: Vec<f64>,
    blocks: Vec<(u32, u32, Matrix3<f64>)>,
    factor: Option<Llt<usize, f64>>,
    rs: Vec<f64>,
    /// Solves since the factor was made, and the CG iterations of the first of them.
    age: usize,
    baseline: Option<usize>,
    last_iterations: usize,
}

/// Solves a factor is kept for at most.
const MAX_AGE: usize = 20;

impl CoupledRows {
    /// Sets the block up for the rows that `op.extra` couples; returns whether it is in use (not
    /// when nothing is coupled, or if the block did not factorise, which an SPD operator never
    /// does: block-Jacobi then stands alone).
    ///
    /// The factor of an earlier step is kept while the coupled rows are the same, it is younger
    /// than [`MAX_AGE`] solves and the last solve took at most 1.5× (+2) the iterations of the
    /// first solve with it: contact at rest changes the block little from step to step, and any
    /// SPD block is a valid preconditioner, so only the iteration count can suffer, and that
    /// brings a new factor.
    pub fn update(&mut self, op: &ShiftedOperator) -> bool {
        if op.extra.is_empty() {
            self.factor = None;
            return false;
        }
        let mut rows: Vec<u32> = op.extra.iter().flat_map(|e| [e.row, e.col]).collect();
        rows.sort_unstable();
        rows.dedup();
        if self.factor.is_some()
            && rows == self.rows
            && self.age < MAX_AGE
            && self.baseline.is_none_or(|b| self.last_iterations <= b + b / 2 + 2)
        {
            return true;
        }
        self.factor = None;
        self.age = 0;
        self.baseline = None;
        crate::linalg::par::sequential_faer();
        let local = |g: u32| rows.binary_search(&g).ok().map(|l| l as u32);
        // Lower blocks (r, c), r ≥ c: the element blocks between coupled rows (K symmetric:
        // block (r, c) is the transpose of row c's block at column r), the mass, and the
        // coupling blocks; summed where they meet.
        let blocks = &mut self.blocks;
        blocks.clear();
        for (c, &gc) in rows.iter().enumerate() {
            let gc = gc as usize;
            op.k.for_each_in_row(gc, |_, gr, blk| {
                if let Some(r) = local(gr)
                    && r as usize >= c
                {
                    let mut m = blk.transpose() * op.b;
                    if r as usize == c {
                        m += Matrix3::identity() * (op.a * op.mass[gc]);
                    }
                    blocks.push((c as u32, r, m));
                }
            });
        }
        for e in op.extra {
            if let (Some(r), Some(c)) = (local(e.row), local(e.col))
                && r > c
            {
                blocks.push((c, r, e.m * op.b));
            }
        }
        blocks.sort_unstable_by_key(|b| (b.0, b.1));
        blocks.dedup_by(|later, kept| {
            let same = (later.0, later.1) == (kept.0, kept.1);
            if same {
                kept.2 += later.2;
            }
            same
        });
        let same_pattern = self.pattern.is_some()
            && rows == self.rows
            && self.pairs.len() == blocks.len()
            && self.pairs.iter().zip(blocks.iter()).all(|(p, b)| *p == (b.0, b.1));
        // Column by column (dof 3c + j), the rows 3r + i ≥ 3c + j of the blocks of column c,
        // ascending: the traversal that gives both the pattern and the values.
        let n = 3 * rows.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        self.vals.clear();
        col_ptr.push(0usize);
        let mut start = 0;
        while start < blocks.len() {
            let c = blocks[start].0;
            let end = start + blocks[start..].iter().take_while(|b| b.0 == c).count();
            for j in 0..3 {
                let gj = 3 * c as usize + j;
                for &(_, r, m) in &blocks[start..end] {
                    for i in 0..3 {
                        let gi = 3 * r as usize + i;
                        if gi >= gj {
                            if !same_pattern {
                                row_idx.push(gi);
                            }
                            self.vals.push(m[(i, j)]);
                        }
                    }
                }
                col_ptr.push(self.vals.len());
            }
            start = end;
        }
        if !same_pattern {
            let structure = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
            let Ok(symbolic) = SymbolicLlt::try_new(structure.as_ref(), faer::Side::Lower) else {
                self.pattern = None;
                return false;
            };
            self.pattern = Some((structure, symbolic));
            self.pairs = blocks.iter().map(|b| (b.0, b.1)).collect();
            self.rows = rows;
        }
        let (structure, symbolic) = self.pattern.as_ref().expect("set above");
        let a = SparseColMatRef::new(structure.as_ref(), &self.vals);
        self.factor = Llt::try_new_with_symbolic(symbolic.clone(), a, faer::Side::Lower).ok();
        self.rs.resize(n, 0.0);
        self.factor.is_some()
    }

    /// Records the iterations of a solve made with this preconditioner (see
    /// [`CoupledRows::update`]).
    pub fn solved(&mut self, iterations: usize) {
        if self.factor.is_some() {
            self.age += 1;
            self.baseline.get_or_insert(iterations);
            self.last_iterations = iterations;
        }
    }

    /// Number of coupled rows (vertices) in use (0 when none).
    pub fn rows_in_use(&self) -> usize {
        if self.factor.is_some() { self.rows.len() } else { 0 }
    }

    /// Replaces `z` on the coupled rows by `A_SS⁻¹·r_S`; returns the change of `r·z` this makes
    /// (summed in row order: deterministic). Does nothing when not in use.
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        use faer::linalg::solvers::Solve;
        let Some(factor) = &self.factor else { return 0.0 };
        let (rv, zv) = (as_vec3(r), as_vec3_mut(z));
        for (k, &g) in self.rows.iter().enumerate() {
            self.rs[3 * k..3 * k + 3].copy_from_slice(rv[g as usize].as_slice());
        }
        let n = self.rs.len();
        factor.solve_in_place(faer::MatMut::from_column_major_slice_mut(&mut self.rs, n, 1));
        let mut delta = 0.0;
        for (k, &g) in self.rows.iter().enumerate() {
            let g = g as usize;
            let new = Vector3::new(self.rs[3 * k], self.rs[3 * k + 1], self.rs[3 * k + 2]);
            delta += rv[g].dot(&(new - zv[g]));
            zv[g] = new;
        }
        delta
    }
}
