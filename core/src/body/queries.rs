//! Read-only stress queries of the current state.

use super::Simulation;
use crate::material::hooke;
use crate::model::{ModelKind, TetState, extract_rotation, strain};
use crate::plasticity::from_voigt;
use crate::stress::{TetStress, vertex_average, von_mises};
use nalgebra::{Matrix3, Vector3};
use std::borrow::Cow;

/// The connected pieces of the mesh (through shared faces; fracture separates pieces that touch
/// only at a vertex or an edge, so these are also the vertex-connected ones).
#[derive(Debug, Clone, PartialEq)]
pub struct Pieces {
    /// Piece of each vertex.
    pub of_vertex: Vec<u32>,
    /// Rest volume of each piece [m³] and the object it belongs to.
    pub volume: Vec<f64>,
    pub object: Vec<u32>,
    /// Rest volume of each object [m³] (index = object label).
    pub object_volume: Vec<f64>,
}

impl Pieces {
    /// Whether every one of `vertices` is on a piece smaller than `fraction` of its object's
    /// volume (false for none).
    pub fn all_on_small_pieces(&self, vertices: &[usize], fraction: f64) -> bool {
        !vertices.is_empty()
            && vertices.iter().all(|&v| {
                let p = self.of_vertex[v] as usize;
                self.volume[p] < fraction * self.object_volume[self.object[p] as usize]
            })
    }
}

impl Simulation {
    /// The connected pieces of the current mesh, with their volumes (see [`Pieces`]).
    pub fn pieces(&self) -> Pieces {
        let tets = self.body.mesh.tets();
        let (piece_of_tet, count) = crate::topology::pieces_by_faces(tets);
        let objects = self.tet_object.iter().max().map_or(1, |&m| m as usize + 1);
        let mut out = Pieces {
            of_vertex: vec![0; self.body.mesh.num_vertices()],
            volume: vec![0.0; count],
            object: vec![0; count],
            object_volume: vec![0.0; objects],
        };
        for (t, tet) in tets.iter().enumerate() {
            let (p, o) = (piece_of_tet[t], self.tet_object.get(t).copied().unwrap_or(0));
            let v = self.body.rest[t].volume;
            out.volume[p] += v;
            out.object[p] = o;
            out.object_volume[o as usize] += v;
            for &i in tet {
                out.of_vertex[i] = p as u32;
            }
        }
        out
    }

    /// Per-tet strain and stress of the current state (see [`TetStress`]).
    pub fn tet_stresses(&self) -> Vec<TetStress> {
        let rot = self.current_rotations();
        (0..self.body.mesh.num_tets())
            .map(|t| {
                let (eps, sigma) = self.tet_strain_stress(t, &rot);
                TetStress::new(eps, sigma)
            })
            .collect()
    }

    /// Per-tet von Mises stress of the current state [Pa]: [`Self::tet_stresses`] without the
    /// principal axes (what a viewer colours by).
    pub fn tet_von_mises(&self) -> Vec<f64> {
        let rot = self.current_rotations();
        (0..self.body.mesh.num_tets())
            .map(|t| von_mises(&self.tet_strain_stress(t, &rot).1))
            .collect()
    }

    /// Volume-weighted average of per-tet von Mises stress at each vertex [Pa].
    pub fn vertex_von_mises(&self, stresses: &[TetStress]) -> Vec<f64> {
        let vm: Vec<f64> = stresses.iter().map(|s| s.von_mises).collect();
        self.vertex_average(&vm)
    }

    /// Volume-weighted average at each vertex of a per-tet value.
    pub fn vertex_average(&self, per_tet: &[f64]) -> Vec<f64> {
        vertex_average(
            self.body.mesh.tets(),
            self.body.rest.iter().map(|r| r.volume),
            per_tet,
            self.body.mesh.num_vertices(),
        )
    }

    /// The rotation of each tet at the current positions: those of the last
    /// [`Simulation::update_rotations`] when they are current, else computed here (warm-started
    /// from the stored ones, which stay as they are).
    fn current_rotations(&self) -> Cow<'_, [Matrix3<f64>]> {
        if self.rotations_current() {
            return Cow::Borrowed(&self.ws.rot);
        }
        let corotated = self.params.model == ModelKind::Corotated;
        let valid = self.state.rotations_valid;
        Cow::Owned(
            (0..self.body.mesh.num_tets())
                .map(|t| {
                    if !corotated {
                        return Matrix3::identity();
                    }
                    let f = self.body.rest[t].deformation_gradient(&self.tet_positions(t));
                    let guess = valid.then_some(self.state.rotations[t]);
                    extract_rotation(&f, guess).0.to_rotation_matrix().into_inner()
                })
                .collect(),
        )
    }

    #[inline(always)]
    fn tet_positions(&self, t: usize) -> [Vector3<f64>; 4] {
        self.body.mesh.tets()[t].map(|i| self.state.x[i])
    }

    /// Tet `t`'s strain in the model's measure (for `corotated`, in the tet's unrotated frame),
    /// the stress of its elastic part `ε − ε_pl` (what the element feels), and the tet's state,
    /// with the rotations `rot`.
    pub(super) fn tet_local_strain_stress(
        &self,
        t: usize,
        rot: &[Matrix3<f64>],
    ) -> (Matrix3<f64>, Matrix3<f64>, TetState) {
        let (lambda, mu) = self.by_object().tet(t).material.lame();
        let s = TetState {
            f: self.body.rest[t].deformation_gradient(&self.tet_positions(t)),
            r: rot[t],
        };
        let eps = strain(self.params.model, &s);
        let elastic = match self.state.plastic.get(t) {
            Some(pl) if self.state.plastic_nonzero => eps - from_voigt(pl),
            _ => eps,
        };
        (eps, hooke(lambda, mu, &elastic), s)
    }

    /// World-frame strain (total) and stress (of the elastic strain) of tet `t`.
    fn tet_strain_stress(&self, t: usize, rot: &[Matrix3<f64>]) -> (Matrix3<f64>, Matrix3<f64>) {
        let (eps, sigma, s) = self.tet_local_strain_stress(t, rot);
        match self.params.model {
            ModelKind::Linear => (eps, sigma),
            ModelKind::Corotated => (s.r * eps * s.r.transpose(), s.r * sigma * s.r.transpose()),
            ModelKind::Stvk => {
                let j = s.f.determinant();
                let cauchy = if j.abs() > 1e-300 {
                    s.f * sigma * s.f.transpose() / j
                } else {
                    Matrix3::zeros()
                };
                (eps, cauchy)
            }
        }
    }
}
