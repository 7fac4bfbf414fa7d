//! Symplectic Euler, with an energy monitor that refuses a step that is blowing up.

use super::step::{Stage, StepReport, VertexSpring, notify};
use super::{Simulation, external_force};
use crate::linalg::sparse::as_vec3;
use crate::model::Tangent;
use crate::params::SimError;
use nalgebra::Vector3;

/// Monitors explicit integration: the mechanical energy `KE + Ψ` may not exceed
/// `ENERGY_GROWTH_LIMIT ×` its budget, the initial mechanical energy plus the largest work done so
/// far by external forces and gravity. A stable symplectic Euler run stays within a factor
/// `1/(1 − (hω/2)²)` of the budget (about 10 at `hω = 1.9`, near the limit of 2); an unstable
/// one grows geometrically and crosses the limit within a few steps.
pub const ENERGY_GROWTH_LIMIT: f64 = 10.0;

#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ExplicitMonitor {
    initial: Option<f64>,
    work: f64,
    max_work: f64,
}

impl Simulation {
    /// Symplectic Euler: `v += h·M⁻¹(f_ext + Mg − f_el − C·v)`, `x += h·v`.
    pub(super) fn step_explicit(
        &mut self,
        ext: &[Vector3<f64>],
        springs: &[VertexSpring],
        observe: Option<&dyn Fn(Stage)>,
    ) -> Result<StepReport, SimError> {
        let h = self.params.time_step;
        let (alpha, beta) = (self.params.damping.mass, self.params.damping.stiffness);
        let g = self.params.gravity;
        let energy = self.element_stages(true, observe);
        let mech = energy.kinetic + energy.elastic;
        let monitor = &mut self.state.monitor;
        let initial = *monitor.initial.get_or_insert(mech);
        let limit = ENERGY_GROWTH_LIMIT * (initial + monitor.max_work) + 1e-300;
        if !mech.is_finite() || mech > limit {
            return Err(SimError::Unstable {
                step: self.state.steps,
                time_step: h,
                energy: mech,
                limit,
                stable: self.estimate_stable_time_step(),
            });
        }
        // Objects of their own damping: α per vertex, and β per tet folded into K (so that K·v
        // is Σ_t β_t·K_t·v and takes the factor 1).
        let by_object = self.damping_by_object();
        let beta = match by_object {
            true if self.ws.damp_beta.iter().any(|&b| b > 0.0) => 1.0,
            true => 0.0,
            false => beta,
        };
        if beta > 0.0 {
            let scale = std::mem::take(&mut self.ws.damp_beta);
            self.refill(Tangent::Warped, false, if by_object { &scale } else { &[] });
            self.ws.damp_beta = scale;
            // Stiffness damping acts through the elastic K alone (the springs damp themselves
            // below): no spring blocks from an earlier implicit step.
            self.ws.extra.clear();
            self.gather_velocity_and_kv();
            notify(observe, Stage::Refill);
        }
        let (body, s, ws) = (&self.body, &mut self.state, &mut self.ws);
        ws.backup_x.clone_from(&s.x);
        ws.backup_v.clone_from(&s.v);
        if !springs.is_empty() {
            ws.spring_forces.clear();
            ws.spring_forces.resize(s.x.len(), Vector3::zeros());
            for sp in springs {
                let f = sp.force - sp.damping * (sp.point_velocity(&s.v) - sp.velocity);
                for a in 0..4 {
                    ws.spring_forces[sp.vertices[a]] += f * sp.weights[a];
                }
            }
        }
        let mut work = 0.0;
        for (r, &vi) in body.dofs.vertex_of.iter().enumerate() {
            let i = vi as usize;
            let m = body.mass[i];
            let fe = external_force(ext, i);
            let fs = if springs.is_empty() {
                Vector3::zeros()
            } else {
                ws.spring_forces[i]
            };
            let fload = fe + g * m + fs;
            let damp = if beta > 0.0 {
                as_vec3(&ws.kv)[r] * beta
            } else {
                Vector3::zeros()
            };
            let alpha = if by_object { ws.damp_alpha[i] } else { alpha };
            let acc = (fload - ws.forces[i] - damp) / m - s.v[i] * alpha;
            s.v[i] += acc * h;
            s.x[i] += s.v[i] * h;
            work += fload.dot(&(s.v[i] * h));
        }
        if !work.is_finite() || s.x.iter().chain(&s.v).any(|p| !p.iter().all(|c| c.is_finite())) {
            s.x.clone_from(&ws.backup_x);
            s.v.clone_from(&ws.backup_v);
            return Err(SimError::NonFinite("explicit update"));
        }
        s.monitor.work += work;
        s.monitor.max_work = s.monitor.max_work.max(s.monitor.work);
        s.time += h;
        s.steps += 1;
        notify(observe, Stage::Update);
        Ok(StepReport {
            cg: None,
            energy,
            ..StepReport::default()
        })
    }

    /// Estimated largest stable explicit time step `2/ω_max` [s], never above the true one.
    /// With `K = Σ K_e` and `M = Σ M_e`, every Rayleigh quotient of `(K, M)` is bounded by the
    /// largest element quotient, and `λ_max(K_e) ≤ tr(K_e) = V(λ + 4μ)Σ_a|b_a|²` with
    /// `M_e = ρV/4` per vertex, so `ω_max² ≤ max_e 4(λ + 4μ)Σ_a|b_a|²/ρ`.
    pub fn estimate_stable_time_step(&self) -> f64 {
        let by_object = self.by_object();
        let wmax2 = self
            .body
            .rest
            .iter()
            .enumerate()
            .map(|(t, re)| {
                let m = by_object.tet(t).material;
                let (lambda, mu) = m.lame();
                4.0 * (lambda + 4.0 * mu) * re.grads.iter().map(|b| b.norm_squared()).sum::<f64>() / m.density
            })
            .fold(0.0, f64::max);
        2.0 / wmax2.sqrt()
    }
}
