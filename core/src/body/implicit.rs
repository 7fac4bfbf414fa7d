//! Backward Euler: one linear solve per step with the warped stiffness.

use super::step::{Stage, StepReport, VertexSpring, notify};
use super::{ByObject, Simulation, external_force};
use crate::linalg::coarse::CoarseSpace;
use crate::linalg::factored::{FactoredPreconditioner, shear_of};
use crate::linalg::operator::{ExtraBlock, ShiftedOperator};
use crate::linalg::solver::{AUTO_TWO_LEVEL_MIN_VERTICES, CgStop, Preconditioner, PreconditionerUse, pcg};
use crate::linalg::sparse::{as_vec3, as_vec3_mut, chunked_sum};
use crate::model::Tangent;
use crate::params::SimError;

/// The implicit step stores its operator in single precision when CG is asked for a relative
/// residual of at least this. f32 rounding (6e-8 relative per entry, and of the vector) perturbs
/// `A·x` by about 6e-8·‖|A|·|x|‖, and `‖|A|·|x|‖` stays within ~10× `‖A·x‖` because the mass
/// term, which has no cancellation, is not small against `h²K`: a few 1e-7 of the residual (3e-7
/// measured on the benchmark beam). CG then runs to [`SINGLE_PRECISION_TOLERANCE_FACTOR`] × the
/// tolerance, so that the true double-precision residual meets the requested one (checked by a
/// test). Tighter tolerances keep double precision.
pub const SINGLE_PRECISION_MIN_TOLERANCE: f64 = 1e-6;
/// See [`SINGLE_PRECISION_MIN_TOLERANCE`].
pub const SINGLE_PRECISION_TOLERANCE_FACTOR: f64 = 0.7;

/// Position change, relative to the mesh size, below which the implicit step's CG stops
/// refining (1e-12: ~4,000 ulps of a coordinate, far below any physical effect, far above the
/// round-off of a body at rest).
pub const POSITION_ROUND_OFF: f64 = 1e-12;

/// Steps after the increments were cleared whose solves do not count towards switching the
/// coarse correction on: the warm start (extrapolated from the last three increments) is being
/// built, and a body let go from rest rings most in its first steps (the 43,740-tet benchmark
/// beam needs 56, 60, 59, 47, 45 block-Jacobi iterations in its first five, then 43 to 30).
const WARM_START_STEPS: usize = 5;

/// Consecutive slow block-Jacobi solves that switch the coarse correction on (see
/// [`crate::CgParams::two_level_above`]).
const AUTO_TWO_LEVEL_SLOW_STEPS: usize = 5;

/// Steps between rebuilds of the coarse operator at most.
const COARSE_REBUILD_STEPS: usize = 50;

impl Simulation {
    /// Backward Euler, linearised once per step:
    /// `(M + hC + h²K)·Δv = h·(f_ext + Mg − f_el − C·v − h·K·v)`, `v += Δv`, `x += h·v`,
    /// with `K` the warped (corotated) or exact tangent at the start of the step.
    pub(super) fn step_implicit(
        &mut self,
        ext: &[nalgebra::Vector3<f64>],
        springs: &[VertexSpring],
        observe: Option<&dyn Fn(Stage)>,
    ) -> Result<StepReport, SimError> {
        let h = self.params.time_step;
        let (alpha, beta) = (self.params.damping.mass, self.params.damping.stiffness);
        let g = self.params.gravity;
        let energy = self.element_stages(true, observe);
        let single = self.params.cg.tolerance >= SINGLE_PRECISION_MIN_TOLERANCE;
        let (mut a_m, b_k) = (1.0 + h * alpha, h * beta + h * h);
        // Objects of their own damping: β per tet scales the tet's K by (h·β_t + h²)/b_k, so that
        // b_k·K is Σ_t (h·β_t + h²)·K_t in the operator and in K·v, and α per vertex joins the
        // mass term as (1 + h·α_i)·m_i (with a_m = 1).
        let by_object = self.damping_by_object();
        let mut scale = std::mem::take(&mut self.ws.damp_beta);
        if by_object {
            scale.iter_mut().for_each(|b| *b = (h * *b + h * h) / b_k);
        }
        self.refill(Tangent::Warped, single, if by_object { &scale } else { &[] });
        self.ws.damp_beta = scale;
        let linearization = if by_object {
            None
        } else {
            self.linearization_residual(h)
        };
        if by_object {
            let (body, ws) = (&self.body, &mut self.ws);
            ws.damped_mass.clear();
            ws.damped_mass.extend(
                body.dofs
                    .vertex_of
                    .iter()
                    .map(|&v| (1.0 + h * ws.damp_alpha[v as usize]) * body.mass[v as usize]),
            );
            a_m = 1.0;
        }
        let (fixed, dofs) = (&self.body.fixed, &self.body.dofs);
        // Springs join the matrix as (h²·K_s + h·D_s)/b_k on their diagonal block, so that the
        // operator a_m·M + b_k·K carries h²·K_s + h·D_s and K·v the matching h·(h·K_s + D_s)·v/b_k
        // (b_k = h·(β + h) is exactly the factor of K·v in the right-hand side).
        // A self-contact spring couples vertices that share no tet: those blocks are applied
        // beside the matrix (`extra`).
        self.ws.extra.clear();
        for s in springs {
            let m = (s.stiffness * (h * h) + s.damping * h) / b_k;
            for a in 0..4 {
                for b in 0..4 {
                    let (va, vb) = (s.vertices[a], s.vertices[b]);
                    let w = s.weights[a] * s.weights[b];
                    if w != 0.0 && !fixed[va] && !fixed[vb] {
                        let (ra, rb) = (dofs.row_of[va] as usize, dofs.row_of[vb] as usize);
                        if self.k.has_block(ra, rb) {
                            self.k.add_to_block(ra, rb, &(m * w));
                        } else {
                            self.ws.extra.push(ExtraBlock {
                                row: ra as u32,
                                col: rb as u32,
                                m: m * w,
                            });
                        }
                    }
                }
            }
        }
        notify(observe, Stage::Refill);

        self.gather_velocity_and_kv();
        let n = self.body.dofs.num_rows();
        self.ws.rhs.resize(3 * n, 0.0);
        {
            let (body, ws) = (&self.body, &mut self.ws);
            let rhs = as_vec3_mut(&mut ws.rhs);
            let vel = as_vec3(&ws.vel);
            let kv = as_vec3(&ws.kv);
            for (r, &vi) in body.dofs.vertex_of.iter().enumerate() {
                let i = vi as usize;
                let m = body.mass[i];
                let fe = external_force(ext, i);
                let alpha = if by_object { ws.damp_alpha[i] } else { alpha };
                rhs[r] = (fe + g * m - ws.forces[i] - vel[r] * (alpha * m) - kv[r] * (beta + h)) * h;
            }
            for s in springs {
                let f = (s.force + s.damping * s.velocity) * h;
                for a in 0..4 {
                    let v = s.vertices[a];
                    if s.weights[a] != 0.0 && !body.fixed[v] {
                        rhs[body.dofs.row_of[v] as usize] += f * s.weights[a];
                    }
                }
            }
        }
        let ws = &mut self.ws;
        if ws.dv.len() != 3 * n {
            ws.dv = vec![0.0; 3 * n];
            ws.dv_prev = vec![0.0; 3 * n];
            ws.dv_prev2 = vec![0.0; 3 * n];
            ws.warm_steps = 0;
        }
        // Warm start: extrapolate the last three steps' Δv quadratically (Δv varies smoothly).
        for ((d, p), q) in ws.dv.iter_mut().zip(ws.dv_prev.iter_mut()).zip(ws.dv_prev2.iter_mut()) {
            let last = *d;
            *d = 3.0 * (last - *p) + *q;
            *q = *p;
            *p = last;
        }
        let damped_mass = std::mem::take(&mut self.ws.damped_mass);
        let min_mass = if by_object {
            damped_mass.iter().copied().fold(f64::INFINITY, f64::min)
        } else {
            a_m * self.body.min_free_mass
        };
        let made = self.prepare_factored(by_object.then_some(&damped_mass[..]), a_m, b_k, single);
        let factored = made.is_some();
        if factored {
            self.ws.cg.coarse = None;
        } else {
            self.prepare_coarse(by_object.then_some(&damped_mass[..]), a_m, b_k);
        }
        let mass = if by_object { &damped_mass } else { &self.body.mass_free };
        let extra = std::mem::take(&mut self.ws.extra);
        let op = ShiftedOperator {
            k: &self.k,
            mass,
            a: a_m,
            b: b_k,
            extra: &extra,
        };
        // Block-Jacobi, with both sides of every self-contact coupling solved together.
        if !factored {
            op.prepare(&mut self.ws.cg);
        }
        let mut cg = self.params.cg;
        // Forced or switched on by itself: the coarse correction is in use when prepared.
        cg.two_level = self.ws.cg.coarse.is_some();
        if single {
            cg.tolerance *= SINGLE_PRECISION_TOLERANCE_FACTOR;
        }
        // A residual r moves the positions by h·‖A⁻¹r‖ ≤ h·‖r‖ / min(a_m·m) (A ≥ a_m·M): below
        // POSITION_ROUND_OFF of the mesh size, solving further changes nothing that matters.
        cg.absolute_floor = POSITION_ROUND_OFF * self.body.size * min_mass / h;
        let ws = &mut self.ws;
        let outcome = pcg(&op, &ws.rhs, &mut ws.dv, &cg, &mut ws.cg);
        if let Some(c) = ws.cg.coarse.as_mut() {
            if c.steps_since_rebuild == 0 {
                c.baseline_iterations = outcome.iterations;
            }
            c.steps_since_rebuild += 1;
        }
        ws.last_cg_iterations = outcome.iterations;
        // Slow block-Jacobi solves, several steps in a row (not those of the first steps after the
        // increments were cleared, whose warm start is still being built), switch the coarse
        // correction on.
        let above = self.params.cg.two_level_above;
        ws.warm_steps += 1;
        if ws.warm_steps <= WARM_START_STEPS {
            ws.slow_solves = 0;
        } else if ws.cg.coarse.is_none() && above > 0 && outcome.iterations > above {
            ws.slow_solves += 1;
            if ws.slow_solves >= AUTO_TWO_LEVEL_SLOW_STEPS {
                ws.two_level_auto = Some((a_m, b_k));
            }
        } else {
            ws.slow_solves = 0;
        }
        ws.cg.coupled.solved(outcome.iterations);
        ws.extra = extra;
        ws.damped_mass = damped_mass;
        notify(observe, Stage::Solve);
        if matches!(outcome.stop, CgStop::NonFinite | CgStop::NegativeCurvature) {
            ws.clear_increments();
            // Positions and velocities are untouched; the rotations were computed from those same
            // positions, so they stay valid as the next warm start (only the increment is not).
            ws.q_prev_valid = false;
            return Err(SimError::Solve(outcome));
        }
        // What the next step's residual of this one needs: the elastic forces at the start, the
        // right-hand side's size.
        ws.lin_forces.clone_from(&ws.forces);
        ws.lin_rhs_norm = crate::linalg::solver::norm(&ws.rhs);
        ws.lin_floor = cg.absolute_floor;
        let dv = as_vec3(&ws.dv);
        let s = &mut self.state;
        for (r, &vi) in self.body.dofs.vertex_of.iter().enumerate() {
            let i = vi as usize;
            s.v[i] += dv[r];
            s.x[i] += s.v[i] * h;
        }
        s.time += h;
        s.steps += 1;
        self.ws.lin_step = Some(s.steps);
        notify(observe, Stage::Update);
        let preconditioner = match (made, &self.ws.cg.factored, self.ws.cg.coarse.is_some()) {
            (Some(made), Some(f), _) => PreconditionerUse::Factored {
                made,
                nonzeros: f.nonzeros(),
            },
            (_, _, true) => PreconditionerUse::TwoLevel,
            _ => PreconditionerUse::BlockJacobi,
        };
        Ok(StepReport {
            cg: Some(outcome),
            preconditioner: Some(preconditioner),
            linearization_residual: linearization,
            energy,
            ..StepReport::default()
        })
    }

    /// The backward-Euler residual the last implicit step left by linearising the elastic forces,
    /// relative to that step's right-hand side (the measure of CG's tolerance): with `Δx` the
    /// step's displacement `h·v`, `h·‖f_el(x + Δx) − f_el(x) − K(x + Δx)·Δx‖ / ‖b‖`, from this
    /// step's element pass and refill (before any spring joins the matrix). To leading order it
    /// is the residual of the exact backward-Euler equation (the step used `K(x)`, which differs
    /// from `K(x + Δx)` by O(Δx)): second order in `Δx` for an exact tangent, first order for
    /// the warped one. With stiffness damping, the change of `K` in `β·K·v` is not in it; with
    /// plasticity, `f_el(x + Δx)` carries the plastic flow of the new step, which counts in it.
    /// 0 when it is below the floor at which the step's CG stopped. `None` when the state was not left by an
    /// implicit step just before (the first step, after `set_state`, a reset, a static solve, a
    /// change of the parameters or of an object's, an explicit step, a fracture), and with
    /// per-object damping.
    fn linearization_residual(&mut self, h: f64) -> Option<f64> {
        let (body, ws) = (&self.body, &mut self.ws);
        if ws.lin_step != Some(self.state.steps) || ws.lin_forces.len() != ws.forces.len() || ws.lin_rhs_norm <= 0.0 {
            return None;
        }
        let n = body.dofs.num_rows();
        ws.lin_dx.resize(3 * n, 0.0);
        ws.lin_kdx.resize(3 * n, 0.0);
        for (d, &v) in as_vec3_mut(&mut ws.lin_dx).iter_mut().zip(&body.dofs.vertex_of) {
            *d = self.state.v[v as usize] * h;
        }
        self.k
            .mul_shifted(&ws.lin_dx, &mut ws.lin_kdx, 0.0, &body.mass_free, 1.0, &mut ws.x32);
        let kdx = as_vec3(&ws.lin_kdx);
        let sum = chunked_sum(n, |rows| {
            rows.map(|r| {
                let v = body.dofs.vertex_of[r] as usize;
                (ws.forces[v] - ws.lin_forces[v] - kdx[r]).norm_squared()
            })
            .sum()
        });
        // Below the floor at which the step's CG stopped, the residual moves no vertex by more
        // than round-off (a body at rest, whose right-hand side is round-off itself).
        let residual = h * sum.sqrt();
        Some(if residual <= ws.lin_floor {
            0.0
        } else {
            residual / ws.lin_rhs_norm
        })
    }

    /// Sets up the prefactored scalar preconditioner when the parameters ask for it, made again
    /// when what it is made from changed (time step, damping, materials, mesh); returns whether
    /// the step uses it. `damped_mass`, when given, is the mass term in place of the free masses,
    /// and `ws.damp_beta` the tets' stiffness scales.
    fn prepare_factored(&mut self, damped_mass: Option<&[f64]>, a: f64, b: f64, single: bool) -> Option<bool> {
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object);
        let ws = &mut self.ws;
        if self.params.cg.preconditioner != Preconditioner::Factored {
            ws.cg.factored = None;
            return None;
        }
        let key = &mut ws.factor_key;
        key.single = single;
        key.diagonal.clear();
        key.diagonal
            .extend(damped_mass.unwrap_or(&self.body.mass_free).iter().map(|m| a * m));
        let uniform = by_object.uniform().map(|o| o.material.lame());
        let scale = if damped_mass.is_some() { &ws.damp_beta[..] } else { &[] };
        key.shear.clear();
        key.shear.extend((0..self.body.mesh.num_tets()).map(|t| {
            let (lambda, mu) = uniform.unwrap_or_else(|| by_object.tet(t).material.lame());
            b * shear_of(lambda, mu) * scale.get(t).copied().unwrap_or(1.0)
        }));
        let made = ws.cg.factored.as_ref().is_none_or(|f| f.key != *key);
        if made {
            let (tets, row_of, rest) = (self.body.mesh.tets(), &self.body.dofs.row_of, &self.body.rest);
            ws.cg.factored = FactoredPreconditioner::new(
                key.clone(),
                tets.iter().map(|t| t.map(|v| row_of[v])),
                |t| rest[t].grads,
                |t| rest[t].volume,
            )
            .ok();
        }
        ws.cg.factored.is_some().then_some(made)
    }

    /// Sets up the coarse correction of the implicit step's CG (meshes with at least
    /// `cg.two_level_min_vertices` free vertices): rebuilt from the current operator when the operator
    /// scalings changed, every `COARSE_REBUILD_STEPS` steps, or when the iteration count has
    /// more than doubled (plus 4) since the last rebuild; otherwise only its aggregate rotations follow.
    /// `damped_mass`, when given, is the mass term in place of the free masses.
    fn prepare_coarse(&mut self, damped_mass: Option<&[f64]>, a: f64, b: f64) {
        let cgp = &self.params.cg;
        let rows = self.body.dofs.num_rows();
        // Switched on by a slow block-Jacobi solve at these scalings (see `CgParams::two_level_above`).
        if self.ws.two_level_auto.is_some_and(|s| s != (a, b)) || cgp.two_level_above == 0 {
            self.ws.two_level_auto = None;
        }
        let auto = self.ws.two_level_auto.is_some() && rows >= AUTO_TWO_LEVEL_MIN_VERTICES;
        let forced = cgp.two_level && rows >= cgp.two_level_min_vertices.max(1);
        if !(auto || forced) {
            self.ws.cg.coarse = None;
            return;
        }
        let (k, ws) = (&self.k, &mut self.ws);
        let cs = ws.cg.coarse.get_or_insert_with(|| CoarseSpace::new(k));
        ws.xf.clear();
        ws.xf
            .extend(self.body.dofs.vertex_of.iter().map(|&v| self.state.x[v as usize]));
        let stale = !cs.is_factored()
            || cs.scalings != (a, b)
            || cs.steps_since_rebuild >= COARSE_REBUILD_STEPS
            || (cs.baseline_iterations > 0 && ws.last_cg_iterations > 2 * cs.baseline_iterations + 4);
        if stale {
            cs.rebuild(k, damped_mass.unwrap_or(&self.body.mass_free), a, b, &ws.xf);
        } else {
            cs.update_rotations(&ws.xf);
        }
    }
}
