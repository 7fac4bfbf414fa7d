//! Element force models: first Piola–Kirchhoff stress `P(F)`, energy density `ψ(F)` and
//! tangents `∂P/∂F` for the three models of `solver.model`.
//!
//! Sign convention (Vega's): `f_el = ∂Ψ/∂x` is the internal elastic force that appears as
//! `M·ẍ + C·ẋ + f_el(x) = f_ext`; per tet `f_a = V·P·b_a` and `K_ab = ∂f_a/∂x_b`.
//!
//! - `Linear`: `ε = sym(F) − I`, `P = σ(ε) = λ tr(ε) I + 2μ ε`. Equals `Ke·(x − x0)`.
//! - `Corotated`: `F = R·S` (polar), `ε = S − I`, `P = R·σ(ε) = 2μ(F − R) + λ tr(S − I) R`,
//!   which is `R·Ke·(Rᵀx − x0)`; warped stiffness `R·Ke·Rᵀ`. A rotation `R` with det +1 is
//!   used for inverted tets too, so `S` then has a negative eigenvalue and pushes back.
//! - `Stvk`: Green strain `E = ½(FᵀF − I)`, `P = F·σ(E)`.

use super::element::RestElement;
use super::material::{hooke, hooke_energy};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Constitutive model (`solver.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ModelKind {
    /// Small-strain linear elasticity: cheap, inflates under large rotation.
    Linear,
    /// Corotated linear elasticity (rotation by polar decomposition).
    #[default]
    Corotated,
    /// St. Venant–Kirchhoff (Green–Saint-Venant strain).
    Stvk,
}

impl ModelKind {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "linear" => Some(Self::Linear),
            "corotated" => Some(Self::Corotated),
            "stvk" => Some(Self::Stvk),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Corotated => "corotated",
            Self::Stvk => "stvk",
        }
    }
}

/// Which stiffness to assemble.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Tangent {
    /// For `Corotated`: the warped stiffness `R·Ke·Rᵀ` (SPD, ignores `∂R/∂x`). Exact for the others.
    #[default]
    Warped,
    /// The exact derivative `∂f/∂x` (may be indefinite under large compression).
    Exact,
}

/// Convergence settings of the rotation extraction.
pub const ROTATION_TOLERANCE: f64 = 1e-13;
pub const ROTATION_MAX_ITERATIONS: usize = 40;
pub(crate) const NEWTON_FINAL_STEP: f64 = 1e-5;

/// Rotation of the polar decomposition of `F`, robust to inversion: the proper rotation `R`
/// that maximises `tr(RᵀF)`, started from `guess` (the last step's rotation) and refined by
/// updates `R ← exp([ω]×)·R`. With `B = F·Rᵀ`, the gradient of `tr(RᵀF)` in `ω` is
/// `b = axial(B − Bᵀ)` and its Hessian is `−(tr(B)·I − sym(B))`; where that is definite the
/// update is the Newton step `ω = (tr(B)·I − sym(B))⁻¹·b` (quadratic convergence), elsewhere
/// the ascent step `ω = b/|tr B|` of Müller et al. (2016), "A robust method to extract the
/// rotational part of deformations". Without a guess the start is `U·Vᵀ` from an SVD, with the
/// column of the smallest singular value flipped when `det F < 0`. For an inverted tet the
/// maximiser has `S = RᵀF` with one negative eigenvalue, which pushes the tet back.
/// Returns the rotation and the number of updates.
pub fn extract_rotation(f: &Matrix3<f64>, guess: Option<UnitQuaternion<f64>>) -> (UnitQuaternion<f64>, usize) {
    let mut q = match guess {
        Some(q) => q,
        None => svd_rotation(f),
    };
    let scale = f.norm().max(1e-300);
    for it in 0..ROTATION_MAX_ITERATIONS {
        let r = q.to_rotation_matrix();
        let b = f * r.matrix().transpose();
        let g = Vector3::new(b[(2, 1)] - b[(1, 2)], b[(0, 2)] - b[(2, 0)], b[(1, 0)] - b[(0, 1)]);
        let tr = b.trace();
        let h = Matrix3::identity() * tr - (b + b.transpose()) * 0.5;
        let (omega, newton) = match solve_spd3(&h, &g) {
            Some(w) => (w, true),
            None => (g / (tr.abs() + 1e-9 * scale), false),
        };
        let w = omega.norm();
        if !w.is_finite() || w < ROTATION_TOLERANCE {
            return (q, it);
        }
        // Clamp huge steps (far from the maximum) to a quarter turn.
        let omega = if w > 1.5 { omega * (1.5 / w) } else { omega };
        // Cayley update: the unit quaternion (1, ω/2)/‖·‖ rotates by 2·atan(|ω|/2) = |ω| + O(|ω|³)
        // about ω, which keeps Newton's quadratic convergence without trigonometry.
        let dq = nalgebra::Quaternion::new(1.0, 0.5 * omega.x, 0.5 * omega.y, 0.5 * omega.z);
        q = UnitQuaternion::new_normalize(dq * q.into_inner());
        // Newton converges quadratically: after a step of w < 1e-5 rad the error is ~w² ≈ 1e-10
        // rad, which changes stresses by 1e-10/ε relative (1e-7 at a strain of 1e-3, below the
        // CG tolerance), so the check iteration is skipped. Static perturbations (finite
        // differences, Newton statics) take steps of 1e-7 or less and end near 1e-14.
        if newton && w < NEWTON_FINAL_STEP {
            return (q, it + 1);
        }
    }
    (q, ROTATION_MAX_ITERATIONS)
}

/// The rotation that maps a set of reference offsets `Xᵢ − C` best onto the current ones
/// `xᵢ − c` (given as pairs `(xᵢ − c, Xᵢ − C)`): the polar rotation of `Σ (xᵢ − c)(Xᵢ − C)ᵀ`
/// (Kabsch), by [`extract_rotation`] from `guess`.
pub(crate) fn fit_rotation(
    offsets: impl Iterator<Item = (Vector3<f64>, Vector3<f64>)>,
    guess: UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    let mut h = Matrix3::zeros();
    for (now, then) in offsets {
        h += now * then.transpose();
    }
    extract_rotation(&h, Some(guess)).0
}

/// Solves `H·w = g` for a symmetric 3×3 `H` if it is positive definite (Sylvester's criterion).
#[inline(always)]
fn solve_spd3(h: &Matrix3<f64>, g: &Vector3<f64>) -> Option<Vector3<f64>> {
    let (a, b, c) = (h[(0, 0)], h[(0, 1)], h[(0, 2)]);
    let (d, e, f) = (h[(1, 1)], h[(1, 2)], h[(2, 2)]);
    // Cofactors of the symmetric matrix [[a b c] [b d e] [c e f]].
    let (c00, c01, c02) = (d * f - e * e, c * e - b * f, b * e - c * d);
    let det = a * c00 + b * c01 + c * c02;
    if !(a > 0.0 && a * d - b * b > 0.0 && det > 0.0) {
        return None;
    }
    let (c11, c12, c22) = (a * f - c * c, b * c - a * e, a * d - b * b);
    let inv = 1.0 / det;
    Some(Vector3::new(
        (c00 * g.x + c01 * g.y + c02 * g.z) * inv,
        (c01 * g.x + c11 * g.y + c12 * g.z) * inv,
        (c02 * g.x + c12 * g.y + c22 * g.z) * inv,
    ))
}

pub(crate) fn svd_rotation(f: &Matrix3<f64>) -> UnitQuaternion<f64> {
    if !f.iter().all(|v| v.is_finite()) {
        return UnitQuaternion::identity();
    }
    let svd = f.svd(true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return UnitQuaternion::identity();
    };
    if (u * v_t).determinant() < 0.0 {
        let k = svd.singular_values.imin();
        let mut col = u.column_mut(k);
        col *= -1.0;
    }
    UnitQuaternion::from_matrix(&(u * v_t))
}

/// Per-tet kinematics needed by every model.
#[derive(Debug, Clone, Copy)]
pub struct TetState {
    pub f: Matrix3<f64>,
    /// Rotation (identity for `Linear` and `Stvk`).
    pub r: Matrix3<f64>,
}

/// Strain measure of the model: `sym(F) − I`, `sym(RᵀF) − I` or `½(FᵀF − I)`.
#[inline(always)]
pub fn strain(model: ModelKind, s: &TetState) -> Matrix3<f64> {
    match model {
        ModelKind::Linear => (s.f + s.f.transpose()) * 0.5 - Matrix3::identity(),
        ModelKind::Corotated => {
            let rf = s.r.transpose() * s.f;
            (rf + rf.transpose()) * 0.5 - Matrix3::identity()
        }
        ModelKind::Stvk => (s.f.transpose() * s.f - Matrix3::identity()) * 0.5,
    }
}

/// First Piola–Kirchhoff stress `P` [Pa] and energy density `ψ` [J/m³] of a state whose
/// (plastic-corrected) model strain is `eps`.
#[inline(always)]
pub fn piola(model: ModelKind, lambda: f64, mu: f64, s: &TetState, eps: &Matrix3<f64>) -> (Matrix3<f64>, f64) {
    let sigma = hooke(lambda, mu, eps);
    let psi = hooke_energy(lambda, mu, eps);
    let p = match model {
        ModelKind::Linear => sigma,
        ModelKind::Corotated => s.r * sigma,
        ModelKind::Stvk => s.f * sigma,
    };
    (p, psi)
}

/// Directional derivative `dP = (∂P/∂F)[dF]` (exact, elastic part only).
pub fn piola_differential(model: ModelKind, lambda: f64, mu: f64, s: &TetState, df: &Matrix3<f64>) -> Matrix3<f64> {
    match model {
        ModelKind::Linear => hooke(lambda, mu, &((df + df.transpose()) * 0.5)),
        ModelKind::Stvk => {
            let e = (s.f.transpose() * s.f - Matrix3::identity()) * 0.5;
            let fdf = s.f.transpose() * df;
            let de = (fdf + fdf.transpose()) * 0.5;
            df * hooke(lambda, mu, &e) + s.f * hooke(lambda, mu, &de)
        }
        ModelKind::Corotated => {
            // P = 2μ(F − R) + λ tr(S − I) R, so dP = 2μ dF + λ tr(RᵀdF) R + (λ tr(S − I) − 2μ) dR,
            // with dR = R [w]× and (tr(S) I − S) w = axial(RᵀdF − dFᵀR).
            let rt = s.r.transpose();
            let sm = rt * s.f;
            let sm = (sm + sm.transpose()) * 0.5;
            let a = rt * df;
            let skew = a - a.transpose();
            let rhs = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
            let mut g = Matrix3::identity() * sm.trace() - sm;
            // tr(S)I − S is singular only when two singular values sum to zero (a tet flattened
            // onto a line); regularise there, where the rotation itself is undefined.
            let reg = 1e-12 * sm.norm().max(1.0);
            g += Matrix3::identity() * reg;
            let w = g.try_inverse().map(|gi| gi * rhs).unwrap_or_else(Vector3::zeros);
            let dr = s.r * w.cross_matrix();
            df * (2.0 * mu) + s.r * (lambda * a.trace()) + dr * (lambda * (sm.trace() - 3.0) - 2.0 * mu)
        }
    }
}

/// Element tangent blocks `K_ab = ∂f_a/∂x_b = V·(∂P/∂F)[e_m ⊗ b_b]·b_a` (column m).
pub fn tangent_blocks(
    model: ModelKind,
    tangent: Tangent,
    lambda: f64,
    mu: f64,
    rest: &RestElement,
    s: &TetState,
) -> [[Matrix3<f64>; 4]; 4] {
    let mut k = [[Matrix3::zeros(); 4]; 4];
    let fast = match model {
        ModelKind::Linear => Some(Matrix3::identity()),
        ModelKind::Corotated if tangent == Tangent::Warped => Some(s.r),
        _ => None,
    };
    if let Some(r) = fast {
        let c = rest.grads.map(|g| r * g);
        return std::array::from_fn(|a| rest.rotated_row(&c, a, lambda, mu));
    }
    for b in 0..4 {
        for m in 0..3 {
            let mut df = Matrix3::zeros();
            for l in 0..3 {
                df[(m, l)] = rest.grads[b][l];
            }
            let dp = piola_differential(model, lambda, mu, s, &df) * rest.volume;
            for a in 0..4 {
                let col = dp * rest.grads[a];
                for i in 0..3 {
                    k[a][b][(i, m)] = col[i];
                }
            }
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    fn is_symmetric(m: &Matrix3<f64>) -> bool {
        (m - m.transpose()).norm() < 1e-12 * m.norm().max(1.0)
    }

    #[test]
    fn rotation_of_stretch_times_rotation_is_recovered() {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -1.0, 0.2)), 2.9);
        let s = Matrix3::new(1.2, 0.1, 0.0, 0.1, 0.9, 0.05, 0.0, 0.05, 1.1);
        let f = r.matrix() * s;
        let (q, _) = extract_rotation(&f, None);
        assert!((q.to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-12);
        // Warm start from a nearby rotation converges in a few Newton steps.
        let near = UnitQuaternion::from_rotation_matrix(&r)
            * UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.02, 0.005));
        let (q2, it) = extract_rotation(&f, Some(near));
        assert!(it <= 3, "{it} iterations");
        assert!(q2.angle_to(&q) < 1e-12);
    }

    #[test]
    fn inverted_deformation_gives_proper_rotation_and_negative_stretch() {
        // A reflection through z composed with a stretch: det F < 0.
        let f = Matrix3::new(1.1, 0.05, 0.0, 0.0, 0.95, 0.1, 0.0, 0.0, -0.3);
        let (q, _) = extract_rotation(&f, None);
        let r = q.to_rotation_matrix().into_inner();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let s = r.transpose() * f;
        assert!(is_symmetric(&s), "RᵀF must be symmetric at the maximum: {s}");
        let ev = s.symmetric_eigenvalues();
        assert_eq!(ev.iter().filter(|&&e| e < 0.0).count(), 1, "one negative stretch: {ev}");
    }
}
