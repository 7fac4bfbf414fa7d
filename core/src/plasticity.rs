//! The plasticity rule and the Voigt notation it works in.

use nalgebra::Matrix3;

/// The plasticity rule, per tet in its unrotated frame, on strains written as 6-vectors
/// `[εx, εy, εz, γxy, γyz, γzx]` (engineering shear) with the Euclidean norm:
/// `ε_el = ε − ε_pl`; if `‖ε_el‖ > yield_strain`, `ε_pl += min(h·creep, 1)·ε_el`; then if
/// `‖ε_pl‖ > max`, `ε_pl *= max/‖ε_pl‖`. The stress is that of `ε_el`, i.e. the plastic force
/// `R·V·Bᵀ·E·ε_pl` joins the loads. `yield_strain` 0 = off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plasticity {
    /// Elastic strain norm above which the material creeps [-] (0 = no plasticity).
    pub yield_strain: f64,
    /// Creep rate [1/s].
    pub creep: f64,
    /// Largest plastic strain norm [-].
    pub max: f64,
}

impl Default for Plasticity {
    /// Off (`yield_strain` 0), with the creep rate and cap it takes when switched on.
    fn default() -> Self {
        Plasticity {
            yield_strain: 0.0,
            creep: 50.0,
            max: 0.2,
        }
    }
}

impl Plasticity {
    pub fn enabled(&self) -> bool {
        self.yield_strain > 0.0
    }

    /// One update of a tet's plastic strain `pl` given its total strain `eps` (both Voigt).
    pub fn update(&self, h: f64, eps: &[f64; 6], pl: &mut [f64; 6]) {
        let el: [f64; 6] = std::array::from_fn(|k| eps[k] - pl[k]);
        if norm6(&el) > self.yield_strain {
            let c = (h * self.creep).min(1.0);
            for k in 0..6 {
                pl[k] += c * el[k];
            }
        }
        let n = norm6(pl);
        if n > self.max {
            let s = if n > 0.0 { self.max / n } else { 0.0 };
            pl.iter_mut().for_each(|p| *p *= s);
        }
    }
}

fn norm6(v: &[f64; 6]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A symmetric strain tensor as `[εx, εy, εz, γxy, γyz, γzx]` (engineering shear).
pub fn to_voigt(e: &Matrix3<f64>) -> [f64; 6] {
    [
        e[(0, 0)],
        e[(1, 1)],
        e[(2, 2)],
        e[(0, 1)] + e[(1, 0)],
        e[(1, 2)] + e[(2, 1)],
        e[(2, 0)] + e[(0, 2)],
    ]
}

/// The tensor of a Voigt strain (engineering shear halved).
pub fn from_voigt(v: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(
        v[0],
        0.5 * v[3],
        0.5 * v[5],
        0.5 * v[3],
        v[1],
        0.5 * v[4],
        0.5 * v[5],
        0.5 * v[4],
        v[2],
    )
}
