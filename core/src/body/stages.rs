//! The element stages shared by both integrators, statics and the stress queries: rotations,
//! elastic forces and energies, and the stiffness refill.

use super::fused::{self, Inputs, Outputs, Rotations, Start};
use super::step::{Energy, Stage, notify};
use super::{ByObject, Simulation};
use crate::element::add_rotated_block;
use crate::linalg::lanes::LANES;
use crate::linalg::par;
use crate::linalg::sparse::{BlockCsr, NO_SLOT, as_vec3, as_vec3_mut, chunked_sum};
use crate::model::{ModelKind, Tangent, TetState, piola, strain, tangent_blocks};
use crate::plasticity::{from_voigt, to_voigt};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Tets per task of the corotated element pass (a multiple of its four lanes).
const PASS_TASK: usize = 256;

/// Vertex → incident (tet, local index) lists, with the stiffness slots of each incidence.
#[derive(Debug, Clone)]
pub(super) struct Incidence {
    ptr: Vec<usize>,
    list: Vec<(u32, u8)>,
    /// For incidence (t, a): slots of blocks (a, b), b = 0..3.
    slots: Vec<[u32; 4]>,
}

impl Incidence {
    pub(super) fn new(tets: &[[usize; 4]], nv: usize, tet_slots: &[[u32; 16]]) -> Self {
        let (ptr, list) = crate::mesh::vertex_incidence(tets, nv);
        let slots = list
            .iter()
            .map(|&(t, a)| [0, 1, 2, 3].map(|b| tet_slots[t as usize][4 * a as usize + b]))
            .collect();
        Self { ptr, list, slots }
    }

    #[inline(always)]
    pub(super) fn of(&self, v: usize) -> &[(u32, u8)] {
        &self.list[self.ptr[v]..self.ptr[v + 1]]
    }

    #[inline(always)]
    fn slots_of(&self, v: usize) -> &[[u32; 4]] {
        &self.slots[self.ptr[v]..self.ptr[v + 1]]
    }
}

/// One term of an upper-triangle refill: row `r`'s block at `out` (counted from its diagonal)
/// gets block `(a, b)` of tet `t`.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub(super) struct UpperTerm {
    pub t: u32,
    pub out: u16,
    pub a: u8,
    pub b: u8,
}

/// Per free row, the terms of its blocks on and right of the diagonal, in the order the full
/// refill adds them (incidences by ascending tet, then `b`): a branch-free list for the
/// single-precision refill, each tet's ten blocks `(a ≤ b)` computed once between its rows.
#[derive(Debug, Clone, Default)]
pub(super) struct UpperProgram {
    ptr: Vec<usize>,
    terms: Vec<UpperTerm>,
}

impl UpperProgram {
    pub(super) fn new(inc: &Incidence, vertex_of: &[u32], k: &BlockCsr) -> Self {
        let mut ptr = Vec::with_capacity(vertex_of.len() + 1);
        let mut terms = Vec::new();
        ptr.push(0);
        for (r, &v) in vertex_of.iter().enumerate() {
            let lo = k.diag_position(r);
            for (&(t, a), sl) in inc.of(v as usize).iter().zip(inc.slots_of(v as usize)) {
                for (b, &slot) in sl.iter().enumerate() {
                    if slot != NO_SLOT && slot as usize >= lo {
                        terms.push(UpperTerm {
                            t,
                            out: u16::try_from(slot as usize - lo).expect("fewer than 65,536 blocks in a row"),
                            a,
                            b: b as u8,
                        });
                    }
                }
            }
            ptr.push(terms.len());
        }
        Self { ptr, terms }
    }

    #[inline(always)]
    fn of(&self, r: usize) -> &[UpperTerm] {
        &self.terms[self.ptr[r]..self.ptr[r + 1]]
    }
}

impl Simulation {
    /// Brings the per-tet rotations of the polar decomposition up to the current positions
    /// (warm-started; corotated only), with the rotated shape gradients `c_a = R·b_a` of the
    /// warped refill. The stress queries read them, and the next step starts from them.
    /// Nothing to do when they were computed at the current positions with the current model
    /// (e.g. by the fracture check at the end of a step).
    pub fn update_rotations(&mut self) {
        if !self.rotations_current() {
            self.update_rotations_with(false);
        }
    }

    /// Whether the rotations were computed at the current positions with the current model.
    pub(super) fn rotations_current(&self) -> bool {
        self.ws.rot_model == Some(self.params.model)
            && self.ws.rot.len() == self.body.mesh.num_tets()
            && self.ws.rot_at == self.state.x
    }

    /// As [`Simulation::update_rotations`]; with `predict` (once per time step) the warm start
    /// repeats each tet's last rotation increment, `q_n·q_{n−1}⁻¹·q_n`, which leaves Newton
    /// only the change of angular velocity to correct (typically one iteration instead of two).
    pub(super) fn update_rotations_with(&mut self, predict: bool) {
        if self.params.model == ModelKind::Corotated {
            self.corotated_pass(true, predict, None);
            return;
        }
        let nt = self.body.mesh.num_tets();
        self.ws.rot.clear();
        self.ws.rot.resize(nt, Matrix3::identity());
        self.ws.c.clone_from(&self.body.lanes.grads);
        self.ws.q_prev_valid = false;
        self.state.rotations_valid = false;
        self.ws.rot_at.clone_from(&self.state.x);
        self.ws.rot_model = Some(self.params.model);
    }

    /// The corotated element pass (see [`super::fused`]) over all tets: with `solve`, the
    /// rotations at the current positions (with `predict`, once per time step, started from the
    /// repeated last increment); with `forces = Some(plastic_step)` also the per-tet nodal forces
    /// and energies (into `ws.pv`, `ws.tet_energy`), from the given rotations when not `solve`.
    fn corotated_pass(&mut self, solve: bool, predict: bool, forces: Option<Option<f64>>) {
        let nt = self.body.mesh.num_tets();
        let groups = nt.div_ceil(LANES);
        let ws = &mut self.ws;
        ws.rot.resize(nt, Matrix3::identity());
        ws.c.resize(groups, Default::default());
        ws.q_prev.resize(nt, UnitQuaternion::identity());
        ws.pv.resize(groups, Default::default());
        ws.tet_energy.resize(nt, 0.0);
        self.state.plastic.resize(nt, [0.0; 6]);
        let valid = self.state.rotations_valid;
        let rotations = if solve {
            let start = if predict && valid && ws.q_prev_valid {
                Start::Extrapolated
            } else if valid {
                Start::Last
            } else {
                Start::Svd
            };
            Rotations::Solve {
                start,
                shift_previous: predict,
            }
        } else {
            Rotations::Given
        };
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object);
        let plastic_any = by_object.any(|o| o.plasticity.enabled());
        let inputs = Inputs {
            tets: self.body.mesh.tets(),
            x: &self.state.x,
            rest: &self.body.lanes,
            by_object: &by_object,
            lame: by_object.uniform().map(|o| o.material.lame()),
            rotations,
            forces,
            plastic_on: plastic_any || self.state.plastic_nonzero,
        };
        let (task, task_groups) = (PASS_TASK, PASS_TASK / LANES);
        self.state
            .rotations
            .par_chunks_mut(task)
            .zip(ws.q_prev.par_chunks_mut(task))
            .zip(ws.rot.par_chunks_mut(task))
            .zip(ws.c.par_chunks_mut(task_groups))
            .zip(ws.pv.par_chunks_mut(task_groups))
            .zip(ws.tet_energy.par_chunks_mut(task))
            .zip(self.state.plastic.par_chunks_mut(task))
            .enumerate()
            .with_min_len(par::min_len_from(nt, par::PAR_MIN, 1))
            .for_each(|(k, ((((((q, q_prev), rot), c), pv), energy), plastic))| {
                fused::run(
                    &inputs,
                    Outputs {
                        first: k * task_groups,
                        q,
                        q_prev,
                        rot,
                        c,
                        pv,
                        energy,
                        plastic,
                    },
                )
            });
        if forces.is_some() && plastic_any {
            self.state.plastic_nonzero = true;
        }
        if solve {
            if predict {
                self.ws.q_prev_valid = valid;
            }
            self.state.rotations_valid = true;
            self.ws.rot_at.clone_from(&self.state.x);
            self.ws.rot_model = Some(self.params.model);
        }
    }

    /// Elastic forces `f_el,i = Σ_e V_e·P_e·b_{e,a(i)}` per vertex (into `ws.forces`) and the
    /// elastic energy, with the rotations of the last [`Simulation::update_rotations`].
    /// Per-tet stresses first, then a gather per vertex (no write conflicts, a fixed summation
    /// order). The stress is that of the elastic strain `ε − ε_pl`; with `plastic_step =
    /// Some(h)` (once per time step) the plastic strains are first updated by the rule of
    /// [`crate::Plasticity`].
    pub(super) fn compute_forces(&mut self, plastic_step: Option<f64>) -> f64 {
        if self.params.model == ModelKind::Corotated {
            self.corotated_pass(false, false, Some(plastic_step));
        } else {
            self.tet_forces(plastic_step);
        }
        self.gather_forces()
    }

    /// The per-tet nodal forces and energies of the linear and StVK models (the corotated
    /// model's come from its element pass).
    fn tet_forces(&mut self, plastic_step: Option<f64>) {
        let nt = self.body.mesh.num_tets();
        self.ws.pv.resize(nt.div_ceil(LANES), Default::default());
        self.ws.tet_energy.resize(nt, 0.0);
        self.state.plastic.resize(nt, [0.0; 6]);
        let model = self.params.model;
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object);
        let plastic_any = by_object.any(|o| o.plasticity.enabled());
        let plastic_on = plastic_any || self.state.plastic_nonzero;
        let (tets, x, rest, rot) = (self.body.mesh.tets(), &self.state.x, &self.body.rest, &self.ws.rot);
        let per_tet = |t: usize, e: &mut f64, pl: &mut [f64; 6]| {
            let object = by_object.tet(t);
            let (lambda, mu) = object.material.lame();
            let plasticity = object.plasticity;
            let p = tets[t].map(|i| x[i]);
            let re = &rest[t];
            let s = TetState {
                f: re.deformation_gradient(&p),
                r: rot[t],
            };
            let mut eps = strain(model, &s);
            if plastic_on {
                if let Some(h) = plastic_step.filter(|_| plasticity.enabled()) {
                    plasticity.update(h, &to_voigt(&eps), pl);
                }
                eps -= from_voigt(pl);
            }
            let (pk, psi) = piola(model, lambda, mu, &s, &eps);
            let pv = pk * re.volume;
            *e = psi * re.volume;
            re.grads.map(|g| pv * g)
        };
        // Tets in groups of four, one group per entry of `pv`.
        self.ws
            .pv
            .par_iter_mut()
            .zip(self.ws.tet_energy.par_chunks_mut(LANES))
            .zip(self.state.plastic.par_chunks_mut(LANES))
            .enumerate()
            .with_min_len(par::min_len(nt / LANES, 64))
            .for_each(|(g, ((p, e), l))| {
                for (k, (e, l)) in e.iter_mut().zip(l).enumerate() {
                    let t = LANES * g + k;
                    for (a, fa) in per_tet(t, e, l).iter().enumerate() {
                        fused::set_corner(std::slice::from_mut(p), k, a, fa);
                    }
                }
            });
        if plastic_any {
            self.state.plastic_nonzero = true;
        }
    }

    /// Sums the per-tet nodal forces into `ws.forces` (a gather per vertex: no write conflicts,
    /// a fixed summation order) and returns the elastic energy.
    fn gather_forces(&mut self) -> f64 {
        let (nt, nv) = (self.body.mesh.num_tets(), self.state.x.len());
        self.ws.forces.resize(nv, Vector3::zeros());
        let (inc, pv) = (&self.body.inc, &self.ws.pv);
        self.ws
            .forces
            .par_iter_mut()
            .enumerate()
            .with_min_len(par::min_len(nv, 256))
            .for_each(|(i, f)| {
                let mut acc = Vector3::zeros();
                for &(t, a) in inc.of(i) {
                    acc += fused::corner(pv, t as usize, a as usize);
                }
                *f = acc;
            });
        chunked_sum(nt, |r| self.ws.tet_energy[r].iter().sum())
    }

    /// Refills the stiffness values (pattern fixed) with the model's tangent, row by row: each
    /// free vertex's row sums the blocks `K_ab` of its incident tets (a = its local index).
    /// Warped/linear blocks come straight from `c = R·b`:
    /// `K_ab = V·[λ c_a c_bᵀ + μ c_b c_aᵀ + μ (b_a·b_b) I]`; exact tangents are formed per tet
    /// first. With `single`, the operator is also stored in single precision. A non-empty `scale`
    /// multiplies each tet's blocks by `scale[t]` (the blocks are linear in λ and μ).
    pub(super) fn refill(&mut self, tangent: Tangent, single: bool, scale: &[f64]) {
        let by_object = ByObject::new(&self.params, &self.objects, &self.tet_object, &self.body.object);
        let uniform = by_object.uniform().map(|o| o.material.lame());
        let lame = |t: usize| {
            let (lambda, mu) = uniform.unwrap_or_else(|| by_object.tet(t).material.lame());
            match scale.get(t) {
                Some(s) => (lambda * s, mu * s),
                None => (lambda, mu),
            }
        };
        let model = self.params.model;
        let exact = model == ModelKind::Stvk || (tangent == Tangent::Exact && model == ModelKind::Corotated);
        let nt = self.body.mesh.num_tets();
        if exact {
            self.ws.blocks.resize(nt, [[Matrix3::zeros(); 4]; 4]);
            let (tets, x, rest, rot) = (self.body.mesh.tets(), &self.state.x, &self.body.rest, &self.ws.rot);
            self.ws
                .blocks
                .par_iter_mut()
                .enumerate()
                .with_min_len(par::min_len(nt, 128))
                .for_each(|(t, kb)| {
                    let re = &rest[t];
                    let s = TetState {
                        f: re.deformation_gradient(&tets[t].map(|i| x[i])),
                        r: rot[t],
                    };
                    let (lambda, mu) = lame(t);
                    *kb = tangent_blocks(model, Tangent::Exact, lambda, mu, re, &s);
                });
        }
        let (inc, rest, c, blocks) = (&self.body.inc, &self.body.rest, &self.ws.c, &self.ws.blocks);
        let vertex_of = &self.body.dofs.vertex_of;
        if single && !exact {
            // The implicit step's operator: only the blocks on and right of the diagonal, each
            // tet's (a, b) and (b, a) computed once between them.
            let (volume, program) = (&self.body.lanes.volume, &self.body.upper);
            self.k.refill_upper_single(
                #[inline(always)]
                |r, _, out| {
                    for e in program.of(r) {
                        let t = e.t as usize;
                        let (lambda, mu) = lame(t);
                        let (a, b) = (e.a as usize, e.b as usize);
                        let ct = [fused::corner(c, t, a), fused::corner(c, t, b)];
                        let v = volume[t / LANES].0[t % LANES];
                        add_rotated_block(&ct, v, lambda, mu, &mut out[e.out as usize]);
                    }
                },
            );
            return;
        }
        self.k.refill_rows(single, |r, lo, out| {
            let i = vertex_of[r] as usize;
            for (&(t, a), sl) in inc.of(i).iter().zip(inc.slots_of(i)) {
                let (t, a) = (t as usize, a as usize);
                let row = if exact {
                    blocks[t][a]
                } else {
                    let (lambda, mu) = lame(t);
                    let ct = [0, 1, 2, 3].map(|b| fused::corner(c, t, b));
                    rest[t].rotated_row(&ct, a, lambda, mu)
                };
                for b in 0..4 {
                    if sl[b] != NO_SLOT {
                        out[sl[b] as usize - lo] += row[b];
                    }
                }
            }
        });
    }

    /// Assembles the stiffness at the current state (for tests, eigen-analysis and statics).
    pub fn assemble_stiffness(&mut self, tangent: Tangent) -> &BlockCsr {
        self.update_rotations();
        self.refill(tangent, false, &[]);
        &self.k
    }

    /// Elastic forces `f_el(x)` at the current state and the elastic energy `Ψ(x)`.
    pub fn elastic_forces(&mut self) -> (Vec<Vector3<f64>>, f64) {
        self.update_rotations();
        let e = self.compute_forces(None);
        (self.ws.forces.clone(), e)
    }

    fn kinetic_energy(&self) -> f64 {
        let (m, v) = (&self.body.mass, &self.state.v);
        chunked_sum(v.len(), |r| r.map(|i| 0.5 * m[i] * v[i].norm_squared()).sum())
    }

    fn gravity_energy(&self) -> f64 {
        let g = self.params.gravity;
        let (m, x, x0) = (&self.body.mass, &self.state.x, self.body.mesh.vertices());
        chunked_sum(x.len(), |r| r.map(|i| -m[i] * g.dot(&(x[i] - x0[i]))).sum())
    }

    /// Energies of the current state (computes rotations and forces).
    pub fn energy(&mut self) -> Energy {
        self.element_stages(false, None)
    }

    /// The element stages shared by both integrators and [`Simulation::energy`]: rotations
    /// (with `predict`, once per time step, the warm start repeats the last increment), then
    /// elastic forces; returns the energies of the current state.
    pub(super) fn element_stages(&mut self, predict: bool, observe: Option<&dyn Fn(Stage)>) -> Energy {
        let plastic_step = predict.then_some(self.params.time_step);
        if self.params.model == ModelKind::Corotated {
            // One pass: each tet's rotation, then its forces while its data are at hand.
            self.corotated_pass(true, predict, Some(plastic_step));
            notify(observe, Stage::Rotations);
        } else {
            self.update_rotations_with(predict);
            notify(observe, Stage::Rotations);
            self.tet_forces(plastic_step);
        }
        let elastic = self.gather_forces();
        let energy = Energy {
            kinetic: self.kinetic_energy(),
            elastic,
            gravity: self.gravity_energy(),
        };
        notify(observe, Stage::Forces);
        energy
    }

    /// Gathers free-vertex velocities into `ws.vel` and returns `K·v` in `ws.kv`.
    pub(super) fn gather_velocity_and_kv(&mut self) {
        let n = self.body.dofs.num_rows();
        self.ws.vel.resize(3 * n, 0.0);
        self.ws.kv.resize(3 * n, 0.0);
        let vel = as_vec3_mut(&mut self.ws.vel);
        for (r, &v) in self.body.dofs.vertex_of.iter().enumerate() {
            vel[r] = self.state.v[v as usize];
        }
        self.k.mul_shifted(
            &self.ws.vel,
            &mut self.ws.kv,
            0.0,
            &self.body.mass_free,
            1.0,
            &mut self.ws.x32,
        );
        // The spring blocks outside the pattern (self-contact) belong to K too.
        let (vel, kv) = (as_vec3(&self.ws.vel), as_vec3_mut(&mut self.ws.kv));
        for e in &self.ws.extra {
            kv[e.row as usize] += e.m * vel[e.col as usize];
        }
    }
}
