//! Static equilibrium by Newton–Raphson with a line search.

use super::{Simulation, external_force};
use crate::linalg::operator::ShiftedOperator;
use crate::linalg::solver::{CgParams, CgStop, cholesky_solve, norm, pcg};
use crate::linalg::sparse::{as_vec3, as_vec3_mut, dot};
use crate::model::{ModelKind, Tangent};
use crate::params::SimError;
use nalgebra::Vector3;

/// What a static solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticReport {
    pub newton_iterations: usize,
    /// CG iterations summed over Newton iterations (0 when the direct solver was used).
    pub cg_iterations: usize,
    /// `‖f_ext + Mg − f_el‖ / ‖f_ext + Mg‖` at the end.
    pub relative_residual: f64,
    pub converged: bool,
    /// True when every linear solve used the sparse Cholesky factorisation.
    pub direct: bool,
}

/// Linear solver used by statics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StaticSolver {
    /// Sparse Cholesky; falls back to CG when the matrix is singular or indefinite.
    #[default]
    Direct,
    /// Preconditioned CG only (works for self-equilibrated loads on free bodies).
    Cg,
}

impl Simulation {
    /// Solves static equilibrium `f_el(x) = f_ext + M·g` from the current state by
    /// Newton–Raphson with a backtracking line search on `Π = Ψ(x) − (f_ext + Mg)·(x − x0)`.
    /// The linear model converges in one iteration. Velocities are set to zero.
    pub fn solve_static(&mut self, ext: &[Vector3<f64>], solver: StaticSolver) -> Result<StaticReport, SimError> {
        self.check_forces(ext)?;
        let n = self.body.dofs.num_rows();
        let g = self.params.gravity;
        let mut load = vec![0.0; 3 * n];
        {
            let l = as_vec3_mut(&mut load);
            for (r, &vi) in self.body.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                l[r] = g * self.body.mass[i] + external_force(ext, i);
            }
        }
        let load_norm = norm(&load);
        let x0 = self.body.mesh.vertices().to_vec();
        let potential = |sim: &mut Simulation| -> (f64, Vec<f64>) {
            let (f, psi) = sim.elastic_forces();
            let mut res = vec![0.0; 3 * n];
            let mut work = 0.0;
            let rv = as_vec3_mut(&mut res);
            let l = as_vec3(&load);
            for (r, &vi) in sim.body.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                rv[r] = l[r] - f[i];
                work += l[r].dot(&(sim.state.x[i] - x0[i]));
            }
            (psi - work, res)
        };
        let (mut pi, mut res) = potential(self);
        let mut report = StaticReport {
            newton_iterations: 0,
            cg_iterations: 0,
            relative_residual: 0.0,
            converged: false,
            direct: true,
        };
        // Relative to the load, or to the initial imbalance when there is no load (prescribed
        // displacements only).
        let initial = norm(&res);
        let scale = if load_norm > 0.0 {
            load_norm
        } else if initial > 0.0 {
            initial
        } else {
            1.0
        };
        let saved = self.state.x.clone();
        for it in 0..=self.params.newton.max_iterations {
            let rn = norm(&res);
            report.relative_residual = rn / scale;
            if rn <= self.params.newton.tolerance * scale {
                report.converged = true;
                report.newton_iterations = it;
                break;
            }
            if it == self.params.newton.max_iterations {
                report.newton_iterations = it;
                break;
            }
            let dx = self.static_direction(&res, solver, &mut report)?;
            // Backtracking line search (Armijo on Π, or any decrease of the residual).
            let slope = -dot(&res, &dx);
            let start = self.state.x.clone();
            let mut s = 1.0;
            loop {
                let dxv = as_vec3(&dx);
                for (r, &vi) in self.body.dofs.vertex_of.iter().enumerate() {
                    self.state.x[vi as usize] = start[vi as usize] + dxv[r] * s;
                }
                let (pi_new, res_new) = potential(self);
                let ok = pi_new.is_finite() && (pi_new <= pi + 1e-4 * s * slope || norm(&res_new) < rn);
                if ok || s < 1e-6 {
                    pi = pi_new;
                    res = res_new;
                    break;
                }
                s *= 0.5;
            }
            report.newton_iterations = it + 1;
        }
        if self.state.x.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            self.state.x = saved;
            return Err(SimError::NonFinite("static solve"));
        }
        self.state.v.fill(Vector3::zeros());
        self.ws.lin_step = None;
        Ok(report)
    }

    /// Newton direction `K_T·Δx = r`: exact tangent by Cholesky, then the warped tangent, then CG.
    fn static_direction(
        &mut self,
        res: &[f64],
        solver: StaticSolver,
        report: &mut StaticReport,
    ) -> Result<Vec<f64>, SimError> {
        if solver == StaticSolver::Direct {
            for tangent in [Tangent::Exact, Tangent::Warped] {
                self.assemble_stiffness(tangent);
                if let Ok(dx) = cholesky_solve(&self.k, &self.body.mass_free, 0.0, 1.0, res) {
                    return Ok(dx);
                }
                if self.params.model != ModelKind::Corotated {
                    break;
                }
            }
        }
        report.direct = false;
        self.assemble_stiffness(Tangent::Warped);
        // A free body's stiffness is singular: solve in the complement of its rigid motions.
        let free_body = self.body.fixed.iter().all(|f| !f);
        let mut res = res.to_vec();
        if free_body {
            project_out_rigid_modes(&self.state.x, &mut res);
        }
        let res = &res[..];
        let op = ShiftedOperator {
            k: &self.k,
            mass: &self.body.mass_free,
            a: 0.0,
            b: 1.0,
            extra: &[],
        };
        op.prepare(&mut self.ws.cg);
        let mut dx = vec![0.0; res.len()];
        // Block-Jacobi alone: a coarse space or a factored preconditioner, if any, was built for
        // the implicit step's operator.
        let cg = CgParams {
            tolerance: (self.params.newton.tolerance * 0.1).min(self.params.cg.tolerance),
            max_iterations: self.params.cg.max_iterations.max(20 * res.len()),
            two_level: false,
            preconditioner: crate::linalg::solver::Preconditioner::BlockJacobi,
            ..self.params.cg
        };
        let out = pcg(&op, res, &mut dx, &cg, &mut self.ws.cg);
        report.cg_iterations += out.iterations;
        if matches!(out.stop, CgStop::NonFinite | CgStop::NegativeCurvature) {
            return Err(SimError::Solve(out));
        }
        if free_body {
            project_out_rigid_modes(&self.state.x, &mut dx);
        }
        Ok(dx)
    }
}

/// Removes from the flat vector `v` (one 3-vector per vertex) its components along the six
/// rigid motions of the point set `x` (translations and rotations about the centroid),
/// orthonormalised by Gram–Schmidt.
fn project_out_rigid_modes(x: &[Vector3<f64>], v: &mut [f64]) {
    let n = x.len();
    let c: Vector3<f64> = x.iter().sum::<Vector3<f64>>() / n as f64;
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(6);
    for k in 0..6 {
        let mut m = vec![0.0; 3 * n];
        for (i, p) in x.iter().enumerate() {
            let mv = if k < 3 {
                Vector3::ith(k, 1.0)
            } else {
                Vector3::<f64>::ith(k - 3, 1.0).cross(&(p - c))
            };
            m[3 * i..3 * i + 3].copy_from_slice(mv.as_slice());
        }
        for b in &basis {
            let d = dot(&m, b);
            m.iter_mut().zip(b).for_each(|(m, b)| *m -= d * b);
        }
        let norm = norm(&m);
        if norm > 1e-12 {
            m.iter_mut().for_each(|m| *m /= norm);
            basis.push(m);
        }
    }
    for b in &basis {
        let d = dot(v, b);
        v.iter_mut().zip(b).for_each(|(v, b)| *v -= d * b);
    }
}
