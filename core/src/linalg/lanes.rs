//! Four `f64` lanes, for element kernels that work on four tets at once (structure of arrays).
//!
//! Each operation is a loop over the lanes, which the compiler turns into one vector
//! instruction where the target has them (the element pass is also compiled for AVX2 and picks
//! it at run time). Every lane goes through the same IEEE operations in the same order as it
//! would alone, with no fused multiply-add: a tet's result depends neither on the other tets of
//! its group nor on the instruction set, so results are the same on every machine and thread
//! count.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// Number of lanes.
pub(crate) const LANES: usize = 4;

/// One value per lane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct L(pub [f64; LANES]);

/// One flag per lane.
pub(crate) type Mask = [bool; LANES];

/// A 3-vector per lane.
pub(crate) type V3 = [L; 3];

/// A 3×3 matrix per lane, `m[i][j]` = row i, column j.
pub(crate) type M3 = [[L; 3]; 3];

impl L {
    #[inline(always)]
    pub(crate) fn splat(v: f64) -> Self {
        L([v; LANES])
    }

    #[inline(always)]
    pub(crate) fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        L([f(0), f(1), f(2), f(3)])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let a = self.0;
        L([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }

    #[inline(always)]
    pub(crate) fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// Per lane `self > o`.
    #[inline(always)]
    pub(crate) fn gt(self, o: Self) -> Mask {
        let (a, b) = (self.0, o.0);
        [a[0] > b[0], a[1] > b[1], a[2] > b[2], a[3] > b[3]]
    }

    /// Per lane `self < o`.
    #[inline(always)]
    pub(crate) fn lt(self, o: Self) -> Mask {
        let (a, b) = (self.0, o.0);
        [a[0] < b[0], a[1] < b[1], a[2] < b[2], a[3] < b[3]]
    }

    /// Per lane whether the value is finite.
    #[inline(always)]
    pub(crate) fn finite(self) -> Mask {
        let a = self.0;
        [a[0].is_finite(), a[1].is_finite(), a[2].is_finite(), a[3].is_finite()]
    }

    /// Per lane `if m { a } else { b }`.
    #[inline(always)]
    pub(crate) fn select(m: Mask, a: Self, b: Self) -> Self {
        let (a, b) = (a.0, b.0);
        L([
            if m[0] { a[0] } else { b[0] },
            if m[1] { a[1] } else { b[1] },
            if m[2] { a[2] } else { b[2] },
            if m[3] { a[3] } else { b[3] },
        ])
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: L) -> L {
                let (a, b) = (self.0, o.0);
                L([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
        impl $tr<f64> for L {
            type Output = L;
            #[inline(always)]
            fn $f(self, o: f64) -> L {
                let a = self.0;
                L([a[0] $op o, a[1] $op o, a[2] $op o, a[3] $op o])
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for L {
    type Output = L;
    #[inline(always)]
    fn neg(self) -> L {
        self.map(|v| -v)
    }
}

impl AddAssign for L {
    #[inline(always)]
    fn add_assign(&mut self, o: L) {
        *self = *self + o;
    }
}

/// Per lane `a && b`.
#[inline(always)]
pub(crate) fn and(a: Mask, b: Mask) -> Mask {
    [a[0] && b[0], a[1] && b[1], a[2] && b[2], a[3] && b[3]]
}

/// Per lane `a || b`.
#[inline(always)]
pub(crate) fn or(a: Mask, b: Mask) -> Mask {
    [a[0] || b[0], a[1] || b[1], a[2] || b[2], a[3] || b[3]]
}

/// Per lane `!a`.
#[inline(always)]
pub(crate) fn not(a: Mask) -> Mask {
    [!a[0], !a[1], !a[2], !a[3]]
}

/// `a·b` (3×3 by 3×3, per lane).
#[inline(always)]
pub(crate) fn mat_mul(a: &M3, b: &M3) -> M3 {
    m3(|i, j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
}

/// The matrix of entries `f(i, j)`.
#[inline(always)]
pub(crate) fn m3(f: impl Fn(usize, usize) -> L) -> M3 {
    [
        [f(0, 0), f(0, 1), f(0, 2)],
        [f(1, 0), f(1, 1), f(1, 2)],
        [f(2, 0), f(2, 1), f(2, 2)],
    ]
}

/// `a·bᵀ`.
#[inline(always)]
pub(crate) fn mat_mul_t(a: &M3, b: &M3) -> M3 {
    m3(|i, j| a[i][0] * b[j][0] + a[i][1] * b[j][1] + a[i][2] * b[j][2])
}

/// `aᵀ·b`.
#[inline(always)]
pub(crate) fn mat_t_mul(a: &M3, b: &M3) -> M3 {
    m3(|i, j| a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j])
}

/// `m·v`.
#[inline(always)]
pub(crate) fn mat_vec(m: &M3, v: &V3) -> V3 {
    let row = |i: usize| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    [row(0), row(1), row(2)]
}

/// A quaternion per lane, `(w, x, y, z)`.
pub(crate) type Q = [L; 4];

/// Hamilton product `a·b`.
#[inline(always)]
pub(crate) fn quat_mul(a: &Q, b: &Q) -> Q {
    let [aw, ax, ay, az] = *a;
    let [bw, bx, by, bz] = *b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The conjugate (the inverse of a unit quaternion).
#[inline(always)]
pub(crate) fn quat_conj(q: &Q) -> Q {
    [q[0], -q[1], -q[2], -q[3]]
}

/// `q/‖q‖`.
#[inline(always)]
pub(crate) fn quat_normalize(q: &Q) -> Q {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// The rotation matrix of a unit quaternion.
#[inline(always)]
pub(crate) fn quat_matrix(q: &Q) -> M3 {
    let [w, x, y, z] = *q;
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    let one = L::splat(1.0);
    [
        [one - (yy + zz) * 2.0, (xy - wz) * 2.0, (xz + wy) * 2.0],
        [(xy + wz) * 2.0, one - (xx + zz) * 2.0, (yz - wx) * 2.0],
        [(xz - wy) * 2.0, (yz + wx) * 2.0, one - (xx + yy) * 2.0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn quaternion_lanes_agree_with_nalgebra() {
        let qs: [UnitQuaternion<f64>; 4] = std::array::from_fn(|i| {
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * i as f64 - 0.4, 1.1, -0.2 * i as f64))
        });
        let lanes: Q = std::array::from_fn(|c| {
            L::from_fn(|l| {
                let q = qs[l].quaternion();
                [q.w, q.i, q.j, q.k][c]
            })
        });
        let m = quat_matrix(&lanes);
        let p = quat_mul(&lanes, &quat_conj(&quat_normalize(&lanes)));
        for l in 0..4 {
            let r = qs[l].to_rotation_matrix().into_inner();
            for i in 0..3 {
                for j in 0..3 {
                    // Same formula up to rounding order: a few ulps of 1.
                    assert!((m[i][j].0[l] - r[(i, j)]).abs() < 1e-15, "{l} {i} {j}");
                }
            }
            // q·q⁻¹ = 1.
            assert!((p[0].0[l] - 1.0).abs() < 1e-15 && p[1..].iter().all(|c| c.0[l].abs() < 1e-15));
        }
    }
}
