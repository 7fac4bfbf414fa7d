//! Isotropic linear-elastic material and the element models built on it.

use nalgebra::{Matrix3, Matrix6};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MaterialError {
    #[error("material.youngs_modulus must be a finite value > 0 Pa, got {0}")]
    YoungsModulus(f64),
    #[error("material.poisson_ratio must be finite with -1 < nu < 0.5, got {0}")]
    PoissonRatio(f64),
    #[error("material.density must be a finite value > 0 kg/m^3, got {0}")]
    Density(f64),
}

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E [Pa].
    pub youngs_modulus: f64,
    /// Poisson ratio ν [-], −1 < ν < 0.5.
    pub poisson_ratio: f64,
    /// Density ρ [kg/m³].
    pub density: f64,
}

impl Default for Material {
    /// A soft rubber-like solid: E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³.
    fn default() -> Self {
        Self {
            youngs_modulus: 1.0e6,
            poisson_ratio: 0.3,
            density: 1000.0,
        }
    }
}

impl Material {
    pub fn validate(&self) -> Result<(), MaterialError> {
        let (e, nu, rho) = (self.youngs_modulus, self.poisson_ratio, self.density);
        if !(e.is_finite() && e > 0.0) {
            return Err(MaterialError::YoungsModulus(e));
        }
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return Err(MaterialError::PoissonRatio(nu));
        }
        if !(rho.is_finite() && rho > 0.0) {
            return Err(MaterialError::Density(rho));
        }
        Ok(())
    }

    /// Lamé parameters `(λ, μ)` [Pa]: `λ = Eν/((1+ν)(1−2ν))`, `μ = E/(2(1+ν))`.
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
    }

    /// Hooke matrix `E ∈ R^{6×6}` for Voigt strain `[εx, εy, εz, γxy, γyz, γzx]`
    /// (engineering shear): `σ = E·ε`.
    pub fn hooke_voigt(&self) -> Matrix6<f64> {
        let (l, m) = self.lame();
        let mut e = Matrix6::zeros();
        for i in 0..3 {
            for j in 0..3 {
                e[(i, j)] = l;
            }
            e[(i, i)] = l + 2.0 * m;
            e[(i + 3, i + 3)] = m;
        }
        e
    }
}

/// `σ = λ tr(ε) I + 2μ ε`.
#[inline(always)]
pub fn hooke(lambda: f64, mu: f64, eps: &Matrix3<f64>) -> Matrix3<f64> {
    let mut s = eps * (2.0 * mu);
    let t = lambda * eps.trace();
    s[(0, 0)] += t;
    s[(1, 1)] += t;
    s[(2, 2)] += t;
    s
}

/// Strain energy density of a small strain: `ψ = μ ε:ε + λ/2 tr(ε)²` [J/m³].
#[inline(always)]
pub fn hooke_energy(lambda: f64, mu: f64, eps: &Matrix3<f64>) -> f64 {
    mu * eps.component_mul(eps).sum() + 0.5 * lambda * eps.trace().powi(2)
}
