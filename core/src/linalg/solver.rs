//! Linear solvers for `A = a·M + b·K` on the free dofs: block-Jacobi preconditioned conjugate
//! gradients (warm-started, relative-residual stop, iteration cap, partial result with reason)
//! and a sparse Cholesky (faer) for statics.

use crate::linalg::coarse::{CoarseSpace, Restriction};
use crate::linalg::operator::ShiftedOperator;
use crate::linalg::par;
use crate::linalg::sparse::{BlockCsr, CHUNK, VECTOR_PARALLEL_MIN, as_vec3, as_vec3_mut, chunked_sum, dot};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// CG settings (`solver.cg_tolerance`, `solver.cg_max_iterations`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgParams {
    /// Stop when `‖b − A·x‖ ≤ tolerance·‖b‖`.
    pub tolerance: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Add the two-level coarse correction (`solver.two_level`) to block-Jacobi in the
    /// implicit step on meshes with at least `two_level_min_vertices` free vertices (see
    /// [`crate::linalg::CoarseSpace`]): a third fewer iterations on the 43,740-tet benchmark beam, for a
    /// step time that is the same within this machine's noise; off by default.
    pub two_level: bool,
    /// Also stop when `‖b − A·x‖ ≤ absolute_floor` (0 = never): set by the implicit step to the
    /// residual whose effect on the positions is below round-off, so that a body at rest, whose
    /// right-hand side is round-off noise, costs no iterations.
    pub absolute_floor: f64,
    /// Smallest number of free vertices for the coarse correction of `two_level` (default
    /// 6,000: below that, measured on the benchmark beams at a 1 ms step, block-Jacobi alone
    /// converges in few enough iterations that the correction costs more than it saves).
    pub two_level_min_vertices: usize,
    /// Switch the coarse correction on by itself (`solver.two_level_above`, 0 = never) once the
    /// block-Jacobi solves of five implicit steps in a row need more than this many iterations, on meshes
    /// of at least [`AUTO_TWO_LEVEL_MIN_VERTICES`] free vertices; it stays on until the step's
    /// operator scalings (time step, damping) or the mesh change. Default 40: measured on the
    /// benchmark beams, a step that needs 20–30 block-Jacobi iterations costs the same or less
    /// without the correction (the 43,740-tet beam at a 1 ms step: 30.6 iterations, or 19.9 with
    /// it at the same solve time on one thread and 5–20% more on two); at 110 iterations
    /// (12,960 tets, 5 ms step) the correction cuts them to 30 and halves the solve.
    pub two_level_above: usize,
    /// Which preconditioner the implicit step uses (`solver.preconditioner`).
    pub preconditioner: Preconditioner,
}

/// The implicit step's preconditioner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preconditioner {
    /// Block-Jacobi, with the coarse correction when it is on (see [`CgParams::two_level`]).
    #[default]
    BlockJacobi,
    /// The prefactored scalar preconditioner (see [`crate::linalg::FactoredPreconditioner`]).
    Factored,
}

impl Preconditioner {
    pub const ALL: [Preconditioner; 2] = [Preconditioner::BlockJacobi, Preconditioner::Factored];

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::BlockJacobi => "block_jacobi",
            Self::Factored => "factored",
        }
    }
}

/// Fewest free vertices on which the coarse correction switches itself on (see
/// [`CgParams::two_level_above`]): a few aggregates of [`crate::linalg::coarse::AGGREGATE_SIZE`].
pub const AUTO_TWO_LEVEL_MIN_VERTICES: usize = 500;

impl Default for CgParams {
    fn default() -> Self {
        Self {
            tolerance: 1e-4,
            max_iterations: 200,
            two_level: false,
            absolute_floor: 0.0,
            two_level_min_vertices: 6000,
            two_level_above: 40,
            preconditioner: Preconditioner::default(),
        }
    }
}

/// The preconditioner of an implicit step's solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreconditionerUse {
    BlockJacobi,
    /// Block-Jacobi with the two-level coarse correction.
    TwoLevel,
    /// The prefactored scalar preconditioner; `made` when this step factored it (a cost
    /// of its own: see [`crate::linalg::FactoredPreconditioner`]), with the factor's stored
    /// entries.
    Factored {
        made: bool,
        nonzeros: usize,
    },
}

/// Why CG stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CgStop {
    Converged,
    /// Hit `max_iterations`; the result is the last iterate.
    MaxIterations,
    /// `pᵀA·p ≤ 0`: the matrix is not positive definite along a search direction.
    NegativeCurvature,
    /// A NaN or infinity appeared (bad input or a blown-up state).
    NonFinite,
}

/// Outcome of one CG solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgOutcome {
    pub iterations: usize,
    /// `‖b − A·x‖ / ‖b‖` of the returned `x` (0 when `b = 0`).
    pub relative_residual: f64,
    pub stop: CgStop,
}

impl CgOutcome {
    pub fn converged(&self) -> bool {
        self.stop == CgStop::Converged
    }
}

impl ShiftedOperator<'_> {
    /// Sets up the preconditioner of [`pcg`] in `ws` for this operator: block-Jacobi, and the
    /// joint solve of the rows that `extra` couples (see [`crate::linalg::CoupledRows`]).
    pub fn prepare(&self, ws: &mut CgWorkspace) {
        self.block_jacobi(&mut ws.precond);
        ws.coupled.update(self);
    }
}

/// Scratch vectors of [`pcg`], reused between solves.
#[derive(Debug, Default, Clone)]
pub struct CgWorkspace {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    x32: Vec<[f32; 4]>,
    pub precond: Vec<Matrix3<f64>>,
    /// Optional two-level coarse correction added to the block-Jacobi preconditioner.
    pub coarse: Option<crate::linalg::coarse::CoarseSpace>,
    /// The rows self-contact couples, solved together in place of their 3×3 blocks (when in use).
    pub coupled: crate::linalg::coupled::CoupledRows,
    /// The prefactored scalar preconditioner, used in place of all the others when the
    /// parameters ask for it (`CgParams::preconditioner`).
    pub factored: Option<crate::linalg::factored::FactoredPreconditioner>,
}

/// Solves `A·x = b` by block-Jacobi preconditioned CG, starting from the given `x` (warm
/// start). The preconditioner must have been set for `op` (see [`ShiftedOperator::prepare`]:
/// block-Jacobi, and on the rows `ws.coupled` holds, when in use, their joint solve);
/// with `params.two_level`, a factorised `ws.coarse` is added to it. On failure `x` holds the last iterate.
pub fn pcg(op: &ShiftedOperator, b: &[f64], x: &mut [f64], params: &CgParams, ws: &mut CgWorkspace) -> CgOutcome {
    let n = b.len();
    for v in [&mut ws.r, &mut ws.z, &mut ws.p, &mut ws.ap] {
        v.resize(n, 0.0);
    }
    let bnorm = dot(b, b).sqrt();
    if !bnorm.is_finite() || x.iter().any(|v| !v.is_finite()) {
        return CgOutcome {
            iterations: 0,
            relative_residual: f64::NAN,
            stop: CgStop::NonFinite,
        };
    }
    if bnorm == 0.0 {
        x.fill(0.0);
        return CgOutcome {
            iterations: 0,
            relative_residual: 0.0,
            stop: CgStop::Converged,
        };
    }
    let CgWorkspace {
        r,
        z,
        p,
        ap,
        x32,
        precond,
        coarse,
        coupled,
        factored,
    } = ws;
    let single = op.k.is_single();
    if let Some(f) = factored
        .as_mut()
        .filter(|_| params.preconditioner == Preconditioner::Factored)
    {
        return pcg_factored(op, b, bnorm, x, params, f, (r, z, p, ap, x32));
    }
    // The coarse correction applies when the parameters ask for it and it has been set up.
    let mut coarse = coarse.as_mut().filter(|c| params.two_level && c.is_factored());
    // r = b − A·x
    op.apply(x, ap, x32);
    r.iter_mut().zip(b).zip(ap.iter()).for_each(|((r, b), a)| *r = b - a);
    let (mut rr, mut rz) = precondition(precond, r, z);
    rz += coupled.apply(r, z);
    if let Some(c) = coarse.as_mut() {
        rz = c.apply_add(r, z);
    }
    p.copy_from_slice(z);
    let target = (params.tolerance * bnorm).max(params.absolute_floor);
    let mut it = 0;
    let stop = loop {
        let pap = match curvature(rr.sqrt() <= target, it, params, op, (p, ap, x32)) {
            Ok(pap) => pap,
            Err(stop) => break stop,
        };
        let alpha = rz / pap;
        let split = coarse.is_some() && rayon::current_num_threads() > 1;
        let (rr_new, mut rz_new, mut coarse_rz) = match coarse.as_deref_mut() {
            Some(c) if split => {
                // r −= α·Ap with r·r and the coarse restriction first; then the coarse solve on
                // one thread while the others do x += αp and z = P⁻¹r (the same sums as below).
                let rr_new = residual_pass(alpha, r, ap, c.restriction_parts());
                let solve = || (rr_new.sqrt() > target).then(|| c.solve_restricted()).flatten();
                let (coarse_rz, rz_new) = rayon::join(solve, || xz_pass(alpha, precond, x, r, z, p));
                (rr_new, rz_new, Some(coarse_rz))
            }
            c => {
                // Fused: x += αp, r −= α·Ap, z = P⁻¹r, with r·r and r·z, and the coarse
                // restriction of r.
                let restriction = c.map(|c| c.restriction_parts());
                let (rr_new, rz_new) = fused_update(alpha, precond, (x, r, z), (p, ap), restriction);
                (rr_new, rz_new, None)
            }
        };
        let going_on = rr_new.sqrt() > target;
        if going_on {
            rz_new += coupled.apply(r, z);
        }
        // The coarse correction is added to z as p is formed.
        let mut correct = None;
        if let Some(c) = coarse.as_deref_mut()
            && going_on
            && let Some(rz_coarse) = coarse_rz.take().unwrap_or_else(|| c.solve_restricted())
        {
            rz_new += rz_coarse;
            correct = Some(&*c);
        }
        it += 1;
        rr = rr_new;
        if let Err(stop) = next_direction(&mut rz, rz_new, (p, z, x32), single, correct) {
            break stop;
        }
    };
    CgOutcome {
        iterations: it,
        relative_residual: rr.sqrt() / bnorm,
        stop,
    }
}

/// [`pcg`] preconditioned by the factored scalar preconditioner alone.
fn pcg_factored(
    op: &ShiftedOperator,
    b: &[f64],
    bnorm: f64,
    x: &mut [f64],
    params: &CgParams,
    f: &mut crate::linalg::factored::FactoredPreconditioner,
    (r, z, p, ap, x32): (&mut [f64], &mut [f64], &mut [f64], &mut [f64], &mut Vec<[f32; 4]>),
) -> CgOutcome {
    let single = op.k.is_single();
    op.apply(x, ap, x32);
    r.iter_mut().zip(b).zip(ap.iter()).for_each(|((r, b), a)| *r = b - a);
    let mut rr = dot(r, r);
    let mut rz = f.apply(r, z);
    p.copy_from_slice(z);
    let target = (params.tolerance * bnorm).max(params.absolute_floor);
    let mut it = 0;
    let stop = loop {
        let pap = match curvature(rr.sqrt() <= target, it, params, op, (p, ap, x32)) {
            Ok(pap) => pap,
            Err(stop) => break stop,
        };
        let alpha = rz / pap;
        rr = xr_pass(alpha, x, r, p, ap);
        it += 1;
        if rr.sqrt() <= target {
            continue;
        }
        let rz_new = f.apply(r, z);
        if let Err(stop) = next_direction(&mut rz, rz_new, (p, z, x32), single, None) {
            break stop;
        }
    };
    CgOutcome {
        iterations: it,
        relative_residual: rr.sqrt() / bnorm,
        stop,
    }
}

/// The checks that open a CG iteration: converged, at the cap, or `pᵀA·p` (into `ap = A·p`)
/// not finite or not positive; else `pᵀA·p`.
fn curvature(
    converged: bool,
    it: usize,
    params: &CgParams,
    op: &ShiftedOperator,
    (p, ap, x32): (&[f64], &mut [f64], &mut Vec<[f32; 4]>),
) -> Result<f64, CgStop> {
    if converged {
        return Err(CgStop::Converged);
    }
    if it >= params.max_iterations {
        return Err(CgStop::MaxIterations);
    }
    // After the first iteration `p` has been rounded to single precision as it was formed.
    let pap = op.apply_dot(p, ap, x32, it > 0 && op.k.is_single());
    if !pap.is_finite() {
        return Err(CgStop::NonFinite);
    }
    if pap <= 0.0 {
        return Err(CgStop::NegativeCurvature);
    }
    Ok(pap)
}

/// The next search direction `p = z + β·p` with `β = r·z_new / r·z` (and `r·z` moved on),
/// rounded into `x32` in single precision; `correct` adds the coarse correction to `z` first.
fn next_direction(
    rz: &mut f64,
    rz_new: f64,
    (p, z, x32): (&mut [f64], &[f64], &mut Vec<[f32; 4]>),
    single: bool,
    correct: Option<&CoarseSpace>,
) -> Result<(), CgStop> {
    let beta = rz_new / *rz;
    *rz = rz_new;
    if !beta.is_finite() {
        return Err(CgStop::NonFinite);
    }
    axpby_into(p, z, beta, if single { Some(&mut x32[..]) } else { None }, correct);
    Ok(())
}

/// `x += α·p`, `r −= α·Ap`; returns `r·r`.
fn xr_pass(alpha: f64, x: &mut [f64], r: &mut [f64], p: &[f64], ap: &[f64]) -> f64 {
    let n = x.len();
    let parts: Vec<f64> = x
        .par_chunks_mut(CHUNK)
        .zip(r.par_chunks_mut(CHUNK))
        .enumerate()
        .with_min_len(par::min_len_from(n, VECTOR_PARALLEL_MIN, 1))
        .map(|(c, (x, r))| {
            let (off, len) = (c * CHUNK, x.len());
            for (x, p) in x.iter_mut().zip(&p[off..off + len]) {
                *x += alpha * p;
            }
            let mut rr = 0.0;
            for (r, ap) in r.iter_mut().zip(&ap[off..off + len]) {
                *r -= alpha * ap;
                rr += *r * *r;
            }
            rr
        })
        .collect();
    parts.iter().sum()
}

/// `z = P⁻¹·r`; returns `(r·r, r·z)`.
fn precondition(pre: &[Matrix3<f64>], r: &[f64], z: &mut [f64]) -> (f64, f64) {
    let rv = as_vec3(r);
    let zv = as_vec3_mut(z);
    for (i, zi) in zv.iter_mut().enumerate() {
        *zi = pre[i] * rv[i];
    }
    (dot(r, r), dot(r, z))
}

fn fused_update(
    alpha: f64,
    pre: &[Matrix3<f64>],
    (x, r, z): (&mut [f64], &mut [f64], &mut [f64]),
    (p, ap): (&[f64], &[f64]),
    restriction: Option<Restriction>,
) -> (f64, f64) {
    let n = x.len();
    let grain = par::min_len_from(n, VECTOR_PARALLEL_MIN, 1);
    let chunks = x
        .par_chunks_mut(CHUNK)
        .zip(r.par_chunks_mut(CHUNK))
        .zip(z.par_chunks_mut(CHUNK));
    let kernel = |c: usize, x: &mut [f64], r: &mut [f64], z: &mut [f64], part: &mut [[f64; 6]], slots| {
        let (local_slot, d_rot) = slots;
        let rr = residual_chunk(alpha, c, r, ap, part, local_slot, d_rot);
        (rr, xz_chunk(alpha, pre, c, x, r, z, p))
    };
    let parts: Vec<(f64, f64)> = match restriction {
        Some((parts, local_slot, d_rot)) => chunks
            .zip(parts.into_par_iter())
            .enumerate()
            .with_min_len(grain)
            .map(|(c, (((x, r), z), part))| kernel(c, x, r, z, part, (local_slot, d_rot)))
            .collect(),
        None => chunks
            .enumerate()
            .with_min_len(grain)
            .map(|(c, ((x, r), z))| kernel(c, x, r, z, &mut [], (&[], &[])))
            .collect(),
    };
    parts.iter().fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d))
}

/// The first half of [`fused_update`] alone: `r −= α·Ap`, returning `r·r`, with the coarse
/// restriction of `r`.
fn residual_pass(alpha: f64, r: &mut [f64], ap: &[f64], restriction: Restriction) -> f64 {
    let n = r.len();
    let (parts, local_slot, d_rot) = restriction;
    let parts: Vec<f64> = r
        .par_chunks_mut(CHUNK)
        .zip(parts.into_par_iter())
        .enumerate()
        .with_min_len(par::min_len_from(n, VECTOR_PARALLEL_MIN, 1))
        .map(|(c, (r, part))| residual_chunk(alpha, c, r, ap, part, local_slot, d_rot))
        .collect();
    parts.iter().sum()
}

/// The second half of [`fused_update`] alone: `x += α·p` and `z = P⁻¹r`, returning `r·z`.
fn xz_pass(alpha: f64, pre: &[Matrix3<f64>], x: &mut [f64], r: &[f64], z: &mut [f64], p: &[f64]) -> f64 {
    let n = x.len();
    let parts: Vec<f64> = x
        .par_chunks_mut(CHUNK)
        .zip(z.par_chunks_mut(CHUNK))
        .enumerate()
        .with_min_len(par::min_len_from(n, VECTOR_PARALLEL_MIN, 1))
        .map(|(c, (x, z))| xz_chunk(alpha, pre, c, x, &r[c * CHUNK..c * CHUNK + z.len()], z, p))
        .collect();
    parts.iter().sum()
}

/// Chunk `c` (of [`CHUNK`] entries) of `r −= α·Ap`; returns its part of `r·r`, and adds its rows
/// to the coarse restriction's piece `part` (when not empty).
fn residual_chunk(
    alpha: f64,
    c: usize,
    r: &mut [f64],
    ap: &[f64],
    part: &mut [[f64; 6]],
    local_slot: &[u16],
    d_rot: &[Vector3<f64>],
) -> f64 {
    let (off, len) = (c * CHUNK, r.len());
    for (r, ap) in r.iter_mut().zip(&ap[off..off + len]) {
        *r -= alpha * ap;
    }
    let restrict = !part.is_empty();
    part.fill([0.0; 6]);
    let mut rr = 0.0;
    for (j, rj) in as_vec3(r).iter().enumerate() {
        rr += rj.norm_squared();
        if restrict {
            crate::linalg::coarse::add_restriction(part, local_slot, d_rot, off / 3 + j, rj);
        }
    }
    rr
}

/// Chunk `c` of `x += α·p` and `z = P⁻¹r` (`r` that chunk's entries); returns its part of `r·z`.
fn xz_chunk(alpha: f64, pre: &[Matrix3<f64>], c: usize, x: &mut [f64], r: &[f64], z: &mut [f64], p: &[f64]) -> f64 {
    let (off, len) = (c * CHUNK, x.len());
    for (x, p) in x.iter_mut().zip(&p[off..off + len]) {
        *x += alpha * p;
    }
    let mut rz = 0.0;
    for (j, (zj, rj)) in as_vec3_mut(z).iter_mut().zip(as_vec3(r)).enumerate() {
        *zj = pre[off / 3 + j] * rj;
        rz += rj.dot(zj);
    }
    rz
}

/// `p = z + β·p`, with `correct` first the coarse correction added to `z` (`p = (z + e) +
/// β·p`), and `p` rounded to single precision into `p32` (one vertex per entry) when given, so
/// that the next product need not convert it.
fn axpby_into(p: &mut [f64], z: &[f64], beta: f64, p32: Option<&mut [[f32; 4]]>, correct: Option<&CoarseSpace>) {
    let kernel = |c: usize, p: &mut [f64], z: &[f64], p32: Option<&mut [[f32; 4]]>| {
        match correct {
            Some(cs) => {
                let first = c * CHUNK / 3;
                for (j, (p, z)) in as_vec3_mut(p).iter_mut().zip(as_vec3(z)).enumerate() {
                    *p = (z + cs.correction(first + j)) + *p * beta;
                }
            }
            None => p.iter_mut().zip(z).for_each(|(p, z)| *p = z + beta * *p),
        }
        if let Some(p32) = p32 {
            for (o, v) in p32.iter_mut().zip(p.chunks_exact(3)) {
                *o = [v[0] as f32, v[1] as f32, v[2] as f32, 0.0];
            }
        }
    };
    let grain = par::min_len_from(p.len(), VECTOR_PARALLEL_MIN, 1);
    match p32 {
        Some(p32) => p
            .par_chunks_mut(CHUNK)
            .zip(z.par_chunks(CHUNK))
            .zip(p32.par_chunks_mut(CHUNK / 3))
            .enumerate()
            .with_min_len(grain)
            .for_each(|(c, ((p, z), q))| kernel(c, p, z, Some(q))),
        None => p
            .par_chunks_mut(CHUNK)
            .zip(z.par_chunks(CHUNK))
            .enumerate()
            .with_min_len(grain)
            .for_each(|(c, (p, z))| kernel(c, p, z, None)),
    }
}

/// `‖v‖₂`, deterministic.
pub fn norm(v: &[f64]) -> f64 {
    chunked_sum(v.len(), |r| v[r].iter().map(|x| x * x).sum()).sqrt()
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DirectError {
    #[error("sparse Cholesky failed: the system matrix is not positive definite ({0})")]
    NotPositiveDefinite(String),
}

/// Sparse Cholesky factorisation `LLᵀ` of `a·M + b·K` (faer, fill-reducing ordering).
pub struct CholeskyFactor {
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
}

impl CholeskyFactor {
    pub fn new(k: &BlockCsr, mass: &[f64], a: f64, b: f64) -> Result<Self, DirectError> {
        par::sequential_faer();
        let m = k.to_faer_lower(a, mass, b);
        let llt = m
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| DirectError::NotPositiveDefinite(format!("{e:?}")))?;
        Ok(Self { llt })
    }

    /// Solves for one right-hand side.
    pub fn solve(&self, rhs: &[f64]) -> Result<Vec<f64>, DirectError> {
        use faer::linalg::solvers::Solve;
        let mut x = rhs.to_vec();
        let n = x.len();
        self.llt
            .solve_in_place(faer::MatMut::from_column_major_slice_mut(&mut x, n, 1));
        if x.iter().any(|v| !v.is_finite()) {
            return Err(DirectError::NotPositiveDefinite("non-finite solution".into()));
        }
        Ok(x)
    }
}

/// Solves `(a·M + b·K)·x = rhs` by sparse Cholesky.
pub fn cholesky_solve(k: &BlockCsr, mass: &[f64], a: f64, b: f64, rhs: &[f64]) -> Result<Vec<f64>, DirectError> {
    CholeskyFactor::new(k, mass, a, b)?.solve(rhs)
}
