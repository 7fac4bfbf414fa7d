//! Brittle fracture after a step: which tets crack, and the vertex splits that make the crack.

use super::Simulation;
use crate::params::SimError;
use crate::topology::split_and_separate;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// One vertex split by fracture.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// Tet whose stress exceeded the toughness.
    pub tet: usize,
    /// Vertex split (kept by the negative side) and the new vertex (the positive side).
    pub vertex: usize,
    pub new_vertex: usize,
    /// A point of the crack plane (the vertex's position) and its unit normal (world frame).
    pub plane_point: Vector3<f64>,
    pub normal: Vector3<f64>,
    /// Largest principal stress of the tet [Pa].
    pub principal_stress: f64,
    /// Further vertices added to separate pieces touching at a vertex or edge.
    pub separated: Vec<(usize, usize)>,
}

impl Simulation {
    /// Brittle fracture after a step: the tets whose largest principal stress of the
    /// elastic strain exceeds `fracture.toughness`, highest first (ties by tet index), each
    /// split one vertex — a crack tip of the tet if it has one, else one picked by the seeded
    /// generator — along the plane through it normal to the principal direction, up to
    /// `max_splits_per_step`; then pieces touching at a vertex or edge are separated. The body
    /// is rebuilt (sparsity, mass, incidence) keeping positions, velocities, rotations, plastic
    /// strains and the solver's warm start. Returns the splits made.
    pub(super) fn fracture(&mut self) -> Result<Vec<Split>, SimError> {
        let fr = self.params.fracture;
        if !fr.enabled || fr.max_splits_per_step == 0 {
            return Ok(Vec::new());
        }
        self.update_rotations();
        let nt = self.body.mesh.num_tets();
        let toughness = fr.toughness;
        let rot = &self.ws.rot;
        let sigma_of = |t: usize| -> (Matrix3<f64>, Matrix3<f64>) {
            let (_, sigma, s) = self.tet_local_strain_stress(t, rot);
            (sigma, s.r)
        };
        // Bound: the largest eigenvalue of a symmetric 3×3 is at most its mean plus
        // sqrt(2/3)·‖deviator‖_F (equality when the other two are equal, as in tension).
        let bound = |t: usize| -> Option<(f64, usize)> {
            let (sigma, _) = sigma_of(t);
            let mean = sigma.trace() / 3.0;
            let b = mean + (2.0f64 / 3.0).sqrt() * (sigma - Matrix3::identity() * mean).norm();
            (b > toughness).then_some((b, t))
        };
        let mut bounds: Vec<(f64, usize)> = (0..nt)
            .into_par_iter()
            .with_min_len(crate::par::min_len(nt, 256))
            .filter_map(bound)
            .collect();
        if bounds.is_empty() {
            return Ok(Vec::new());
        }
        bounds.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        // Exact principal stresses, computed lazily in the order of the bounds: a candidate is
        // taken once no tet still unsolved could exceed it, so the order is that of a full sort
        // by (stress descending, tet ascending) without solving every tet.
        let exact = |t: usize| -> (f64, Vector3<f64>) {
            let (sigma, r) = sigma_of(t);
            let eig = nalgebra::SymmetricEigen::new(sigma);
            let i = eig.eigenvalues.imax();
            (eig.eigenvalues[i], r * eig.eigenvectors.column(i).into_owned())
        };
        let mut solved: Vec<(f64, usize, Vector3<f64>)> = Vec::new();
        let mut next_bound = 0;
        let mut candidates = std::iter::from_fn(|| {
            loop {
                // The best solved so far (stress descending, tet ascending).
                let best = solved
                    .iter()
                    .enumerate()
                    .max_by(|(_, a), (_, b)| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
                    .map(|(i, c)| (i, c.0));
                let bounded = bounds.get(next_bound).map(|b| b.0);
                match (best, bounded) {
                    (Some((i, s1)), b) if b.is_none_or(|b| s1 > b) => return Some(solved.swap_remove(i)),
                    (_, Some(_)) => {
                        let t = bounds[next_bound].1;
                        next_bound += 1;
                        let (s1, n) = exact(t);
                        if s1 > toughness {
                            solved.push((s1, t, n));
                        }
                    }
                    (_, None) => return None,
                }
            }
        });
        let mut tets = self.body.mesh.tets().to_vec();
        let mut rest_x = self.body.mesh.vertices().to_vec();
        let mut x = self.state.x.clone();
        let mut origin: Vec<usize> = (0..x.len()).collect();
        let mut touched = vec![false; nt];
        let mut splits = Vec::new();
        while splits.len() < fr.max_splits_per_step {
            let Some((s1, t, n)) = candidates.next() else { break };
            if touched[t] {
                continue;
            }
            let tet = tets[t];
            let mut order: Vec<usize> = tet
                .iter()
                .copied()
                .filter(|v| self.state.crack_tips.binary_search(v).is_ok())
                .collect();
            if order.is_empty() {
                // Seeded and reproducible: the step count and tet pick the starting corner.
                let mut h = fr.seed
                    ^ self.state.steps.wrapping_mul(0x9e37_79b9_7f4a_7c15)
                    ^ (t as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                h ^= h >> 31;
                let start = (h % 4) as usize;
                order = (0..4).map(|k| tet[(start + k) % 4]).collect();
            } else {
                let rest: Vec<usize> = tet.iter().copied().filter(|v| !order.contains(v)).collect();
                order.extend(rest);
            }
            for v in order {
                if self.body.fixed[origin[v]] {
                    continue;
                }
                let Some((new, separated)) = split_and_separate(&mut tets, &mut x, v, &n) else {
                    continue;
                };
                rest_x.push(rest_x[v]);
                origin.push(origin[v]);
                for &(o, _) in &separated {
                    rest_x.push(rest_x[o]);
                    origin.push(origin[o]);
                }
                for (q, tq) in tets.iter().enumerate() {
                    if tq.contains(&v) || tq.contains(&new) {
                        touched[q] = true;
                    }
                }
                splits.push(Split {
                    tet: t,
                    vertex: v,
                    new_vertex: new,
                    plane_point: x[v],
                    normal: n,
                    principal_stress: s1,
                    separated,
                });
                break;
            }
        }
        if !splits.is_empty() {
            self.rebuild_topology(rest_x, tets, &origin)?;
            for s in &splits {
                self.state.crack_tips.push(s.vertex);
                self.state.crack_tips.push(s.new_vertex);
            }
            self.state.crack_tips.sort_unstable();
            self.state.crack_tips.dedup();
        }
        Ok(splits)
    }
}
