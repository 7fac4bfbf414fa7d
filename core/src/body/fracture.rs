//! Brittle fracture after a step: which tets crack, and the vertex splits that make the crack.

use super::Simulation;
use crate::params::SimError;
use crate::topology::split_and_separate;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Least share of a split vertex's tets (by rest volume) on each side of the crack plane.
const MIN_SIDE_SHARE: f64 = 0.25;

/// Fewest tets of a piece fracture may cut off.
const MIN_PIECE_TETS: usize = 24;

/// Whether a piece of fewer than `min` tets holds one of the tets `seeds` (by a search through
/// shared faces from each, stopped at `min` tets).
fn leaves_small_piece(tets: &[[usize; 4]], nv: usize, seeds: &[usize], min: usize) -> bool {
    let (start, list) = crate::mesh::vertex_incidence(tets, nv);
    let around = |v: usize| list[start[v]..start[v + 1]].iter().map(|&(t, _)| t as usize);
    let mut seen: Vec<usize> = Vec::with_capacity(min);
    for &seed in seeds {
        seen.clear();
        seen.push(seed);
        let mut k = 0;
        while k < seen.len() && seen.len() < min {
            let t = tets[seen[k]];
            k += 1;
            for skip in 0..4 {
                let face = crate::mesh::face_opposite(&t, skip);
                for q in around(face[0]) {
                    if !seen.contains(&q) && face.iter().all(|f| tets[q].contains(f)) {
                        seen.push(q);
                    }
                }
            }
        }
        if seen.len() < min {
            return true;
        }
    }
    false
}

/// The mean over the tets around vertex `v` of `of(tet)`, weighted by their rest volumes
/// (zero when it has none).
fn volume_mean<T>(body: &super::Body, v: usize, of: impl Fn(usize) -> T) -> T
where
    T: std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T> + Default,
{
    let (mut sum, mut vol) = (T::default(), 0.0);
    for &(t, _) in body.inc.of(v) {
        let w = body.rest[t as usize].volume;
        sum = sum + of(t as usize) * w;
        vol += w;
    }
    if vol > 0.0 { sum * (1.0 / vol) } else { T::default() }
}

/// One vertex split by fracture.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// The tet around the split vertex with the largest normal stress across the crack plane.
    pub tet: usize,
    /// Vertex split (kept by the negative side) and the new vertex (the positive side).
    pub vertex: usize,
    pub new_vertex: usize,
    /// A point of the crack plane (the vertex's position) and its unit normal (world frame).
    pub plane_point: Vector3<f64>,
    pub normal: Vector3<f64>,
    /// Largest principal stress averaged around the split vertex [Pa] (what passed the
    /// toughness).
    pub principal_stress: f64,
    /// Further vertices added to separate pieces touching at a vertex or edge.
    pub separated: Vec<(usize, usize)>,
}

impl Simulation {
    /// Brittle fracture after a step. The criterion reads the stress field, not single tets:
    /// at each free vertex the tensile part of the stress of the elastic strain (its positive
    /// eigenvalues with their directions) is averaged over the tets around it, weighted by their
    /// rest volumes, and a vertex whose averaged largest principal stress exceeds
    /// `fracture.toughness` is split along the plane through it normal to that principal
    /// direction. Tension beside compression does not cancel in the mean: the vertex at the
    /// neutral axis of a bent ligament still sees the tension below it. Vertices go highest
    /// first (ties by index), up to `max_splits_per_step`, a vertex next to one split this step
    /// waiting for the next; then pieces touching at a
    /// vertex or edge are separated. Averaging over a vertex's neighbourhood picks where the
    /// field is high over a region (a notch, a crack's tip) rather than a single tet under a
    /// point load, and gives the crack one plane through its tip. The body is rebuilt
    /// (sparsity, mass, incidence) keeping positions, velocities, rotations, plastic strains and
    /// the solver's warm start. Returns the splits made.
    pub(super) fn fracture(&mut self) -> Result<Vec<Split>, SimError> {
        let fr = self.params.fracture;
        if !self.by_object().any(|o| o.fracture) || fr.max_splits_per_step == 0 {
            return Ok(Vec::new());
        }
        self.update_rotations();
        let nt = self.body.mesh.num_tets();
        let nv = self.body.mesh.num_vertices();
        let by_object = self.by_object();
        let rot = &self.ws.rot;
        // World-frame stress of each tet, and a bound on the largest eigenvalue of its
        // tensile part: the largest eigenvalue of a symmetric 3×3 is at most its mean plus
        // sqrt(2/3)·‖deviator‖_F (equality when the other two are equal, as in tension).
        let world: Vec<(Matrix3<f64>, f64)> = (0..nt)
            .into_par_iter()
            .with_min_len(crate::linalg::par::min_len(nt, 256))
            .map(|t| {
                let (_, sigma, s) = self.tet_local_strain_stress(t, rot);
                let w = s.r * sigma * s.r.transpose();
                let mean = w.trace() / 3.0;
                let upper = mean + (2.0f64 / 3.0).sqrt() * (w - Matrix3::identity() * mean).norm();
                (w, upper.max(0.0))
            })
            .collect();
        let (body, fixed) = (&self.body, &self.body.fixed);
        // The largest eigenvalue of the mean of the tets' tensile parts is at most the mean of
        // their largest eigenvalues, hence of the tets' bounds: only the vertices past it are
        // solved exactly, and the tensile parts of their tets only.
        let may_crack = |v: usize| -> bool {
            let object = by_object.vertex(v);
            !fixed[v] && object.fracture && volume_mean(body, v, |t| world[t].1) > object.toughness
        };
        let passed: Vec<usize> = (0..nv)
            .into_par_iter()
            .with_min_len(crate::linalg::par::min_len(nv, 256))
            .filter(|&v| may_crack(v))
            .collect();
        if passed.is_empty() {
            return Ok(Vec::new());
        }
        // The tensile part of a tet's stress, Σ max(λ_i, 0) v_i v_iᵀ: what pulls the material
        // apart, without the compression beside it that would cancel it in a mean (at the
        // neutral axis of a bent ligament, tension below and compression above), for the tets
        // around the vertices that passed.
        let mut near: Vec<u32> = passed
            .iter()
            .flat_map(|&v| body.inc.of(v).iter().map(|&(t, _)| t))
            .collect();
        near.sort_unstable();
        near.dedup();
        let tensile: std::collections::HashMap<u32, Matrix3<f64>> = near
            .par_iter()
            .map(|&t| {
                let (w, upper) = world[t as usize];
                let mut plus = Matrix3::zeros();
                if upper > 0.0 {
                    let eig = nalgebra::SymmetricEigen::new(w);
                    for i in 0..3 {
                        if eig.eigenvalues[i] > 0.0 {
                            let e = eig.eigenvectors.column(i);
                            plus += e * e.transpose() * eig.eigenvalues[i];
                        }
                    }
                }
                (t, plus)
            })
            .collect();
        let candidate = |v: usize| -> Option<(f64, usize, Vector3<f64>)> {
            let eig = nalgebra::SymmetricEigen::new(volume_mean(body, v, |t| tensile[&(t as u32)]));
            let i = eig.eigenvalues.imax();
            let s1 = eig.eigenvalues[i];
            (s1 > by_object.vertex(v).toughness).then(|| (s1, v, eig.eigenvectors.column(i).into_owned()))
        };
        let mut candidates: Vec<(f64, usize, Vector3<f64>)> = passed.into_par_iter().filter_map(candidate).collect();
        if candidates.is_empty() {
            return Ok(Vec::new());
        }
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut tets = self.body.mesh.tets().to_vec();
        let mut rest_x = self.body.mesh.vertices().to_vec();
        let mut x = self.state.x.clone();
        let mut origin: Vec<usize> = (0..x.len()).collect();
        let mut touched = vec![false; nv];
        let mut splits = Vec::new();
        for (s1, v, n) in candidates {
            if splits.len() >= fr.max_splits_per_step {
                break;
            }
            if touched[v] {
                continue;
            }
            // The tet around the vertex that pulls hardest across the crack plane.
            let tet = body
                .inc
                .of(v)
                .iter()
                .map(|&(t, _)| t as usize)
                .max_by(|&a, &b| {
                    let (sa, sb) = ((n.transpose() * world[a].0 * n)[0], (n.transpose() * world[b].0 * n)[0]);
                    sa.total_cmp(&sb).then(b.cmp(&a))
                })
                .unwrap_or(0);
            // Each side of the plane must keep a fair share of the vertex's tets: a plane that
            // would cut a sliver off (a vertex on a crack face, pulled along it) is not a crack
            // through the vertex, and its splits would chip single tets off.
            let (mut plus, mut all) = (0.0, 0.0);
            for (q, tq) in tets.iter().enumerate() {
                if tq.contains(&v) {
                    let w = body.rest[q].volume;
                    let c = tq.iter().map(|&i| x[i]).sum::<Vector3<f64>>() / 4.0;
                    all += w;
                    if (c - x[v]).dot(&n) > 0.0 {
                        plus += w;
                    }
                }
            }
            if plus.min(all - plus) < MIN_SIDE_SHARE * all {
                continue;
            }
            // Tried on copies: a split that would leave a piece of fewer than MIN_PIECE_TETS tets
            // (a chip, cut off where the crack meets the surface) is not made.
            let (mut tried, mut tried_x) = (tets.clone(), x.clone());
            let Some((new, separated)) = split_and_separate(&mut tried, &mut tried_x, v, &n) else {
                continue;
            };
            let changed: Vec<usize> = (0..tets.len())
                .filter(|&q| tried[q] != tets[q] || tried[q].contains(&v))
                .collect();
            if leaves_small_piece(&tried, tried_x.len(), &changed, MIN_PIECE_TETS) {
                continue;
            }
            (tets, x) = (tried, tried_x);
            rest_x.push(rest_x[v]);
            origin.push(origin[v]);
            for &(o, _) in &separated {
                rest_x.push(rest_x[o]);
                origin.push(origin[o]);
            }
            touched.resize(x.len(), false);
            for tq in &tets {
                if tq.contains(&v) || tq.contains(&new) {
                    for &q in tq {
                        touched[q] = true;
                    }
                }
            }
            splits.push(Split {
                tet,
                vertex: v,
                new_vertex: new,
                plane_point: x[v],
                normal: n,
                principal_stress: s1,
                separated,
            });
        }
        if !splits.is_empty() {
            self.rebuild_topology(rest_x, tets, &origin)?;
        }
        Ok(splits)
    }
}
