//! The corotated element pass: per tet the rotation of the polar decomposition, the rotated
//! shape gradients `c_a = R·b_a` of the warped refill and, in the same pass, the elastic nodal
//! forces and energy. Four tets go through it at once, one per lane of [`crate::linalg::lanes::L`]; it
//! is compiled for AVX2 as well and picks that at run time.
//!
//! The rotation solve is that of [`crate::extract_rotation`], lane by lane: Newton on
//! `tr(RᵀF)` with Cayley updates, the ascent step where the Hessian is not definite, steps
//! clamped to 1.5 rad, stop at a step below the tolerance or after a Newton step below
//! `NEWTON_FINAL_STEP`. A lane that has stopped keeps its rotation while the others go on.

use super::ByObject;
use crate::element::RestElement;
use crate::linalg::lanes::{
    L, LANES, M3, Mask, Q, V3, and, m3, mat_mul, mat_mul_t, mat_t_mul, mat_vec, not, or, quat_conj, quat_matrix,
    quat_mul, quat_normalize,
};
use crate::model::{NEWTON_FINAL_STEP, ROTATION_MAX_ITERATIONS, ROTATION_TOLERANCE, svd_rotation};
use crate::plasticity::{from_voigt, to_voigt};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Where each tet's rotation comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Rotations {
    /// Solved at the current positions, started from `start`.
    Solve {
        start: Start,
        /// Keep the rotation found before this solve as the previous one (once per time step).
        shift_previous: bool,
    },
    /// The rotations already held (computed at the current positions).
    Given,
}

/// The warm start of the rotation solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Start {
    /// No rotation yet: the rotation factor of an SVD of `F`.
    Svd,
    /// The last rotation.
    Last,
    /// The last rotation advanced by the last increment, `q_n·q_{n−1}⁻¹·q_n`.
    Extrapolated,
}

/// The rest data of the tets in groups of four, one tet per lane (the last group repeats its
/// last tet in the lanes past the end).
#[derive(Debug, Clone, Default)]
pub(super) struct RestLanes {
    pub dm_inv: Vec<M3>,
    pub grads: Vec<[V3; 4]>,
    pub volume: Vec<L>,
}

impl RestLanes {
    pub(super) fn new(rest: &[RestElement]) -> Self {
        let groups = rest.len().div_ceil(LANES);
        let tet = |g: usize, l: usize| &rest[(LANES * g + l).min(rest.len() - 1)];
        Self {
            dm_inv: (0..groups)
                .map(|g| std::array::from_fn(|i| std::array::from_fn(|j| L::from_fn(|l| tet(g, l).dm_inv[(i, j)]))))
                .collect(),
            grads: (0..groups)
                .map(|g| std::array::from_fn(|a| std::array::from_fn(|i| L::from_fn(|l| tet(g, l).grads[a][i]))))
                .collect(),
            volume: (0..groups).map(|g| L::from_fn(|l| tet(g, l).volume)).collect(),
        }
    }
}

/// Per-tet vectors `[Vector3; 4]` in groups of four tets: `v[t / 4][a][i].0[t % 4]`.
pub(super) type CornerLanes = [V3; 4];

/// Component `a` of tet `t` in a [`CornerLanes`] array.
#[inline(always)]
pub(super) fn corner(v: &[CornerLanes], t: usize, a: usize) -> Vector3<f64> {
    let (g, l) = (t / LANES, t % LANES);
    let c = &v[g][a];
    Vector3::new(c[0].0[l], c[1].0[l], c[2].0[l])
}

/// Sets component `a` of tet `t` in a [`CornerLanes`] array.
#[inline(always)]
pub(super) fn set_corner(v: &mut [CornerLanes], t: usize, a: usize, x: &Vector3<f64>) {
    let (g, l) = (t / LANES, t % LANES);
    for i in 0..3 {
        v[g][a][i].0[l] = x[i];
    }
}

/// What the pass reads.
pub(super) struct Inputs<'a> {
    pub tets: &'a [[usize; 4]],
    pub x: &'a [Vector3<f64>],
    pub rest: &'a RestLanes,
    pub by_object: &'a ByObject<'a>,
    /// The material's Lamé parameters when all tets share one (else per tet from `by_object`).
    pub lame: Option<(f64, f64)>,
    pub rotations: Rotations,
    /// Compute forces and energies; `Some(Some(h))` first advances the plastic strains by `h`.
    pub forces: Option<Option<f64>>,
    /// Whether any plastic strain may be non-zero (or is about to be).
    pub plastic_on: bool,
}

/// What the pass writes, for the groups `first..first + c.len()` (tets `4·first..`).
pub(super) struct Outputs<'a> {
    pub first: usize,
    pub q: &'a mut [UnitQuaternion<f64>],
    pub q_prev: &'a mut [UnitQuaternion<f64>],
    /// Rotation matrices (read when the rotations are given).
    pub rot: &'a mut [Matrix3<f64>],
    pub c: &'a mut [CornerLanes],
    pub pv: &'a mut [CornerLanes],
    pub energy: &'a mut [f64],
    pub plastic: &'a mut [[f64; 6]],
}

/// Runs the pass over the groups of `out`.
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
pub(super) fn run(inp: &Inputs, out: Outputs) {
    let mut out = out;
    for k in 0..out.c.len() {
        group(inp, &mut out, k);
    }
}

/// Group `out.first + k`: lanes `0..len` are its tets (local index `4k + l` in the per-tet
/// outputs); the others repeat the last one and are dropped.
#[inline(always)]
fn group(inp: &Inputs, out: &mut Outputs, k: usize) {
    let g = out.first + k;
    let at = LANES * k;
    let len = out.q.len().saturating_sub(at).min(LANES);
    let local = |l: usize| at + l.min(len - 1);
    let tet = |l: usize| LANES * out.first + local(l);
    let idx = [inp.tets[tet(0)], inp.tets[tet(1)], inp.tets[tet(2)], inp.tets[tet(3)]];
    let corner_x = |c: usize| -> V3 {
        let p = [inp.x[idx[0][c]], inp.x[idx[1][c]], inp.x[idx[2][c]], inp.x[idx[3][c]]];
        [L::from_fn(|l| p[l].x), L::from_fn(|l| p[l].y), L::from_fn(|l| p[l].z)]
    };
    // F = Ds·Dm⁻¹, Ds = [x1 − x0, x2 − x0, x3 − x0].
    let x0 = corner_x(0);
    let (x1, x2, x3) = (corner_x(1), corner_x(2), corner_x(3));
    let ds = m3(|i, j| [x1, x2, x3][j][i] - x0[i]);
    let f = mat_mul(&ds, &inp.rest.dm_inv[g]);
    let grads = &inp.rest.grads[g];

    let r = match inp.rotations {
        Rotations::Given => {
            let m = [0, 1, 2, 3].map(|l| out.rot[local(l)]);
            m3(|i, j| L::from_fn(|l| m[l][(i, j)]))
        }
        Rotations::Solve { start, shift_previous } => {
            let lanes = |v: [&Quaternion<f64>; LANES]| -> Q {
                [
                    L::from_fn(|l| v[l].w),
                    L::from_fn(|l| v[l].i),
                    L::from_fn(|l| v[l].j),
                    L::from_fn(|l| v[l].k),
                ]
            };
            let last = lanes([0, 1, 2, 3].map(|l| out.q[local(l)].quaternion()));
            let guess = match start {
                Start::Last => last,
                Start::Extrapolated => {
                    let prev = lanes([0, 1, 2, 3].map(|l| out.q_prev[local(l)].quaternion()));
                    quat_mul(&quat_mul(&last, &quat_conj(&prev)), &last)
                }
                Start::Svd => {
                    let q = [0, 1, 2, 3].map(|l| svd_rotation(&Matrix3::from_fn(|i, j| f[i][j].0[l])).into_inner());
                    lanes([&q[0], &q[1], &q[2], &q[3]])
                }
            };
            let q = solve_rotation(&f, guess);
            let r = quat_matrix(&q);
            for l in 0..len {
                let t = at + l;
                if shift_previous {
                    out.q_prev[t] = out.q[t];
                }
                out.q[t] = UnitQuaternion::new_unchecked(Quaternion::new(q[0].0[l], q[1].0[l], q[2].0[l], q[3].0[l]));
                out.rot[t] = Matrix3::from_fn(|i, j| r[i][j].0[l]);
            }
            out.c[k] = [
                mat_vec(&r, &grads[0]),
                mat_vec(&r, &grads[1]),
                mat_vec(&r, &grads[2]),
                mat_vec(&r, &grads[3]),
            ];
            r
        }
    };

    let Some(plastic_step) = inp.forces else { return };
    // ε = sym(RᵀF) − I, less the plastic strain.
    let s = mat_t_mul(&r, &f);
    let half = |a: L, b: L| (a + b) * 0.5;
    let mut e = [
        s[0][0] - 1.0,
        s[1][1] - 1.0,
        s[2][2] - 1.0,
        half(s[0][1], s[1][0]),
        half(s[1][2], s[2][1]),
        half(s[0][2], s[2][0]),
    ];
    let object = |l: usize| inp.by_object.tet(tet(l));
    if inp.plastic_on {
        for l in 0..len {
            let t = at + l;
            let [e00, e11, e22, e01, e12, e02] = e.map(|c| c.0[l]);
            let eps = Matrix3::new(e00, e01, e02, e01, e11, e12, e02, e12, e22);
            let plasticity = object(l).plasticity;
            if let Some(h) = plastic_step.filter(|_| plasticity.enabled()) {
                plasticity.update(h, &to_voigt(&eps), &mut out.plastic[t]);
            }
            let el = eps - from_voigt(&out.plastic[t]);
            for (c, (i, j)) in e.iter_mut().zip([(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)]) {
                c.0[l] = el[(i, j)];
            }
        }
    }
    let (lambda, mu) = match inp.lame {
        Some((lambda, mu)) => (L::splat(lambda), L::splat(mu)),
        None => {
            let lame = [0, 1, 2, 3].map(|l| object(l).material.lame());
            (L::from_fn(|l| lame[l].0), L::from_fn(|l| lame[l].1))
        }
    };
    let [e00, e11, e22, e01, e12, e02] = e;
    let tr = e00 + e11 + e22;
    let (mu2, ltr) = (mu * 2.0, lambda * tr);
    let sigma: M3 = [
        [mu2 * e00 + ltr, mu2 * e01, mu2 * e02],
        [mu2 * e01, mu2 * e11 + ltr, mu2 * e12],
        [mu2 * e02, mu2 * e12, mu2 * e22 + ltr],
    ];
    let sq = e00 * e00 + e11 * e11 + e22 * e22 + (e01 * e01 + e12 * e12 + e02 * e02) * 2.0;
    let psi = mu * sq + lambda * 0.5 * (tr * tr);
    let volume = inp.rest.volume[g];
    let rs = mat_mul(&r, &sigma);
    let p = m3(|i, j| rs[i][j] * volume);
    out.pv[k] = [
        mat_vec(&p, &grads[0]),
        mat_vec(&p, &grads[1]),
        mat_vec(&p, &grads[2]),
        mat_vec(&p, &grads[3]),
    ];
    let energy = psi * volume;
    for l in 0..len {
        out.energy[at + l] = energy.0[l];
    }
}

/// The rotation maximising `tr(RᵀF)` per lane, from `q` (see the module notes).
#[inline(always)]
fn solve_rotation(f: &M3, mut q: Q) -> Q {
    let norm2 = f.iter().flatten().fold(L::splat(0.0), |s, &v| s + v * v);
    let scale = L::from_fn(|l| norm2.0[l].sqrt().max(1e-300));
    let mut done: Mask = [false; LANES];
    for _ in 0..ROTATION_MAX_ITERATIONS {
        let r = quat_matrix(&q);
        let b = mat_mul_t(f, &r);
        let g: V3 = [b[2][1] - b[1][2], b[0][2] - b[2][0], b[1][0] - b[0][1]];
        let tr = b[0][0] + b[1][1] + b[2][2];
        // H = tr(B)·I − sym(B): Newton where it is definite (Sylvester), ascent elsewhere.
        let (h00, h11, h22) = (tr - b[0][0], tr - b[1][1], tr - b[2][2]);
        let h01 = -((b[0][1] + b[1][0]) * 0.5);
        let h02 = -((b[0][2] + b[2][0]) * 0.5);
        let h12 = -((b[1][2] + b[2][1]) * 0.5);
        let (c00, c01, c02) = (h11 * h22 - h12 * h12, h02 * h12 - h01 * h22, h01 * h12 - h02 * h11);
        let minor = h00 * h11 - h01 * h01;
        let det = h00 * c00 + h01 * c01 + h02 * c02;
        let zero = L::splat(0.0);
        let newton = and(and(h00.gt(zero), minor.gt(zero)), det.gt(zero));
        let (c11, c12, c22) = (h00 * h22 - h02 * h02, h01 * h02 - h00 * h12, minor);
        let inv = L::splat(1.0) / det;
        let wn: V3 = [
            (c00 * g[0] + c01 * g[1] + c02 * g[2]) * inv,
            (c01 * g[0] + c11 * g[1] + c12 * g[2]) * inv,
            (c02 * g[0] + c12 * g[1] + c22 * g[2]) * inv,
        ];
        let ascent = tr.abs() + scale * 1e-9;
        let omega: V3 = [
            L::select(newton, wn[0], g[0] / ascent),
            L::select(newton, wn[1], g[1] / ascent),
            L::select(newton, wn[2], g[2] / ascent),
        ];
        let w = (omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2]).sqrt();
        // Stopped before this update: converged, or nothing finite to do.
        let stop = or(not(w.finite()), w.lt(L::splat(ROTATION_TOLERANCE)));
        done = or(done, stop);
        if done.iter().all(|&d| d) {
            break;
        }
        let clamp = L::select(w.gt(L::splat(1.5)), L::splat(1.5) / w, L::splat(1.0));
        let half = clamp * 0.5;
        let dq: Q = [L::splat(1.0), omega[0] * half, omega[1] * half, omega[2] * half];
        let next = quat_normalize(&quat_mul(&dq, &q));
        for c in 0..4 {
            q[c] = L::select(done, q[c], next[c]);
        }
        done = or(done, and(newton, w.lt(L::splat(NEWTON_FINAL_STEP))));
        if done.iter().all(|&d| d) {
            break;
        }
    }
    q
}
