//! A user's surface as a body: the file loaded, placed and bounded, wound outward, meshed on
//! the grid cells inside it and embedded in them, and what a user should know of the result.

use super::ConfigError;
use super::scene::MeshSpec;
use ductile_core::{
    TetMesh, load_surface,
    surface::{Embedding, Surface, voxelize},
};
use nalgebra::Vector3;
use std::path::Path;

/// A user's surface, placed in the world, with the embedding that carries it on the body.
#[derive(Debug, Clone)]
pub struct EmbeddedSurface {
    pub surface: Surface,
    pub embedding: Embedding,
    /// The points contact acts on (the surface sampled at the cell size, see
    /// [`Surface::sample_points`]) and their embedding.
    pub contact_points: Vec<Vector3<f64>>,
    pub contact_embedding: Embedding,
    /// Sampled points left out of contact: too far outside every tet (on a dropped piece).
    pub uncarried: usize,
    /// Vertices of the surface too far from the body to be carried within
    /// [`ductile_core::MAX_CARRIED_WEIGHT`], left out with the triangles that use them.
    pub uncarried_vertices: usize,
    pub uncarried_triangles: usize,
    /// Vertices of the file no triangle used, left out.
    pub unused_vertices: usize,
    /// Triangles turned to agree with their neighbours, and whether the whole surface was
    /// wound inside-out (see [`ductile_core::surface::Orientation`]).
    pub orientation: ductile_core::surface::Orientation,
    /// Pieces of the body (they touch at most along an edge or at a corner, not joined).
    pub pieces: usize,
    /// The body's volume and the surface's enclosed volume [m³] (the latter meaningful only
    /// when `open_edges` is 0).
    pub mesh_volume: f64,
    pub surface_volume: f64,
    /// Twice the enclosed volume over the area [m]: a slab's thickness, a third of a sphere's
    /// diameter (the size of its thinnest parts, on average).
    pub mean_thickness: f64,
    /// The triangles `~/stress_markers` draws: the surface's, or at most
    /// [`MAX_MARKER_TRIANGLES`] of it with its vertices clustered (see
    /// [`Surface::drawn_triangles`]); `~/surface` has every triangle.
    pub marker_triangles: Vec<[usize; 3]>,
    /// Edges of the surface used by one triangle (0 for a closed surface).
    pub open_edges: usize,
    /// The grid cell edge used [m], and the small pieces dropped (count, volume [m³]).
    pub cell: f64,
    pub crumbs: usize,
    pub crumb_volume: f64,
}

impl EmbeddedSurface {
    /// The points contact acts on, as the body carries them (for
    /// [`ductile_core::Simulation::carry_points`]); each point its own box in the broad phase.
    pub fn carried_points(&self) -> ductile_core::CarriedPoints {
        ductile_core::CarriedPoints {
            tet: self.contact_embedding.tet.clone(),
            weights: self.contact_embedding.weights.clone(),
            triangles: (0..self.contact_points.len()).map(|k| [k; 3]).collect(),
        }
    }

    /// The surface as the body carries it: its vertices for the body's positions `x` (of
    /// `mesh`), and `vertex_values` of the body (e.g. von Mises stress) interpolated to them by
    /// the same weights, never below 0.
    pub fn carried(&self, mesh: &TetMesh, x: &[Vector3<f64>], vertex_values: &[f64]) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let values = self
            .embedding
            .tet
            .iter()
            .zip(&self.embedding.weights)
            .map(|(&t, w)| {
                let tet = mesh.tets()[t as usize];
                (0..4).map(|k| w[k] * vertex_values[tet[k]]).sum::<f64>().max(0.0)
            })
            .collect();
        (self.embedding.positions(mesh, x), values)
    }

    /// Moves the embedding onto a mesh in which this object's tets come after `by` others.
    pub fn offset_tets(&mut self, by: u32) {
        for t in self
            .embedding
            .tet
            .iter_mut()
            .chain(self.contact_embedding.tet.iter_mut())
        {
            *t += by;
        }
    }

    /// The body's volume off the surface's by more than this fraction is warned of (a closed
    /// surface; the cells cut by the surface make 1.3% at 20 cells across the bunny).
    pub const VOLUME_TOLERANCE: f64 = 0.05;

    /// What a user should know of the import (open edges, dropped pieces, turned triangles,
    /// vertices left out, hinges, a volume off), each with its figures.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.open_edges > 0 {
            w.push(format!(
                "{} open edges (not watertight: holes are filled by the winding number)",
                self.open_edges
            ));
        }
        if self.uncarried > 0 {
            w.push(format!(
                "{} surface points too far from the body to be carried are left out of contact",
                self.uncarried
            ));
        }
        if self.crumbs > 0 {
            w.push(format!(
                "{} small pieces dropped ({:.3e} m³, joined to the body by an edge or a corner at most)",
                self.crumbs, self.crumb_volume
            ));
        }
        if self.orientation.inside_out {
            w.push("the surface is wound inside-out (its triangles face inward): taken the other way".into());
        }
        if self.orientation.turned > 0 {
            w.push(format!(
                "{} triangles wound against their neighbours were turned to agree",
                self.orientation.turned
            ));
        }
        if self.uncarried_vertices > 0 {
            w.push(format!(
                "{} vertices too far from the body to be carried (weights beyond {}) are left out of ~/surface with \
                 their {} triangles",
                self.uncarried_vertices,
                ductile_core::MAX_CARRIED_WEIGHT,
                self.uncarried_triangles
            ));
        }
        if self.pieces > 1 {
            w.push(format!(
                "the body is {} pieces that touch at most along an edge or at a corner: they are not joined (a \
                 joint needs a face of cells; a finer mesh.resolution may join them)",
                self.pieces
            ));
        }
        let ratio = self.mesh_volume / self.surface_volume;
        if self.open_edges == 0 && (ratio - 1.0).abs() > Self::VOLUME_TOLERANCE {
            let what = if ratio > 1.0 {
                "features thinner than a cell are inflated to whole cells"
            } else {
                "thin features are lost between cell centres"
            };
            w.push(format!(
                "the body's volume {:.3e} m³ is {:.0}% of the surface's {:.3e} m³: {what} ({} m); a \
                 mesh.resolution of {:.2e} m or finer follows its mean thickness of {:.2e} m",
                self.mesh_volume,
                100.0 * ratio,
                self.surface_volume,
                self.cell,
                (self.mean_thickness / 2.0).min(self.cell / 2.0),
                self.mean_thickness
            ));
        }
        w
    }

    /// What became of the surface: its size, the grid, and its [`warnings`](Self::warnings).
    pub fn summary(&self) -> String {
        let mut text = format!(
            "surface: {} vertices, {} triangles, meshed on {:.4} m cells",
            self.surface.vertices().len(),
            self.surface.triangles().len(),
            self.cell
        );
        if self.unused_vertices > 0 {
            text += &format!("; {} vertices no triangle uses left out", self.unused_vertices);
        }
        if self.marker_triangles.len() < self.surface.triangles().len() {
            text += &format!(
                "; ~/stress_markers draws it with {} triangles (its vertices clustered; ~/surface has all)",
                self.marker_triangles.len()
            );
        }
        for w in self.warnings() {
            text += &format!("; warning: {w}");
        }
        text
    }
}

/// Most triangles of a user's surface `~/stress_markers` draws: a marker point is 40 bytes
/// with its colour, so 2M triangles made 240 MB a message, and the node published at 1/40 of
/// real time.
pub const MAX_MARKER_TRIANGLES: usize = 100_000;

/// Largest coordinate of a placed surface [m], as every other position.
pub const MAX_PLACED: f64 = 1e4;

/// Whether barycentric `weights` carry a point within [`ductile_core::MAX_CARRIED_WEIGHT`].
fn carried_within_bound(weights: &[f64; 4]) -> bool {
    weights.iter().all(|w| w.abs() <= ductile_core::MAX_CARRIED_WEIGHT)
}

/// Most points a surface is sampled at for contact (one per cell size along it).
pub const MAX_CONTACT_SAMPLES: usize = 2_000_000;

/// Cells across the longest extent of a surface when `mesh.resolution` is 0.
pub const AUTO_CELLS_ACROSS: f64 = 20.0;

impl MeshSpec {
    /// Loads the surface at `path`, places it, winds it outward, meshes the grid cells inside it
    /// and embeds it.
    pub(super) fn mesh_surface(&self, path: &Path) -> Result<(TetMesh, EmbeddedSurface), ConfigError> {
        let m = self;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.into(),
            message,
        };
        let mut surface = load_surface(path)?
            .mapped(|x| m.orientation * (x * m.scale) + m.position)
            .map_err(|e| invalid("mesh.scale", format!("{}: {e}", path.display())))?;
        // Placed, it is bounded like every other position (a coordinate of 1e9 m once made a
        // body whose float32 mesh had no extent).
        if let Some((i, p)) = surface
            .vertices()
            .iter()
            .enumerate()
            .find(|(_, p)| p.iter().any(|c| c.abs() > MAX_PLACED))
        {
            return Err(invalid(
                "mesh.scale",
                format!(
                    "{}: placed, vertex {i} is at [{:.3e}, {:.3e}, {:.3e}] m, beyond ±{MAX_PLACED:e} m (is the file in \
                     millimetres? mesh.scale: 0.001)",
                    path.display(),
                    p.x,
                    p.y,
                    p.z
                ),
            ));
        }
        let orientation = surface.orient();
        // The file's vertices no triangle uses (the reduction below leaves out more, counted
        // as uncarried).
        let unused_vertices = surface.unused_vertices();
        let (lo, hi) = surface.bounds();
        let cell = if m.resolution > 0.0 {
            m.resolution
        } else {
            (hi - lo).max() / AUTO_CELLS_ACROSS
        };
        let v = voxelize(&surface, cell, m.max_tets as u64).map_err(|e| {
            use ductile_core::surface::VoxelizeError as E;
            match e {
                E::TooManyTets { .. } | E::Empty { .. } | E::BadCell(_) | E::CellTooLarge { .. } => invalid(
                    "mesh.resolution",
                    format!("{}: {e} (mesh.max_tets = {})", path.display(), m.max_tets),
                ),
                E::NoVolume { .. } | E::Mesh(_) => invalid("mesh.file", format!("{}: {e}", path.display())),
            }
        })?;
        // Vertices far outside every tet (on a dropped piece) would be carried as levers, with
        // weights in the tens: left out with their triangles, and counted.
        let all = Embedding::new(&v.mesh, surface.vertices());
        let far: Vec<bool> = all.weights.iter().map(|w| !carried_within_bound(w)).collect();
        let uncarried_vertices = far.iter().filter(|f| **f).count();
        let (surface, uncarried_triangles) = if uncarried_vertices == 0 {
            (surface, 0)
        } else {
            let kept: Vec<[usize; 3]> = surface
                .triangles()
                .iter()
                .filter(|t| t.iter().all(|&i| !far[i]))
                .copied()
                .collect();
            let dropped = surface.triangles().len() - kept.len();
            let reduced = Surface::new(surface.vertices().to_vec(), kept).map_err(|_| {
                invalid(
                    "mesh.resolution",
                    format!(
                        "{}: no triangle of the surface is near enough to the body's cells to be carried: choose a \
                         smaller mesh.resolution",
                        path.display()
                    ),
                )
            })?;
            (reduced, dropped)
        };
        let embedding = if uncarried_vertices == 0 {
            all
        } else {
            Embedding::new(&v.mesh, surface.vertices())
        };
        let contact_points = surface.sample_points(cell, MAX_CONTACT_SAMPLES).map_err(|n| {
            invalid(
                "mesh.resolution",
                format!(
                    "{}: sampling the surface every {cell} m for contact gives {n} points, more than {MAX_CONTACT_SAMPLES}",
                    path.display()
                ),
            )
        })?;
        // The samples begin with the surface's vertices, in order (every vertex is used), whose
        // embedding is the one above: only the points along edges and inside triangles are new.
        let n = surface.vertices().len();
        debug_assert_eq!(&contact_points[..n], surface.vertices());
        let more = Embedding::new(&v.mesh, &contact_points[n..]);
        let all = Embedding {
            tet: embedding.tet.iter().chain(&more.tet).copied().collect(),
            weights: embedding.weights.iter().chain(&more.weights).copied().collect(),
        };
        // Points far outside every tet (on a dropped piece) would be levers, not carried: left
        // out of contact and counted.
        let keep: Vec<usize> = (0..contact_points.len())
            .filter(|&k| carried_within_bound(&all.weights[k]))
            .collect();
        let uncarried = contact_points.len() - keep.len();
        let contact_points: Vec<Vector3<f64>> = keep.iter().map(|&k| contact_points[k]).collect();
        let contact_embedding = Embedding {
            tet: keep.iter().map(|&k| all.tet[k]).collect(),
            weights: keep.iter().map(|&k| all.weights[k]).collect(),
        };
        let open_edges = surface.open_edges();
        let (area, surface_volume) = (surface.area(), surface.enclosed_volume());
        let mesh_volume = v.mesh.total_volume();
        let marker_triangles = surface.drawn_triangles(MAX_MARKER_TRIANGLES, cell / 4.0);
        Ok((
            v.mesh,
            EmbeddedSurface {
                mesh_volume,
                surface_volume,
                mean_thickness: 2.0 * surface_volume / area,
                marker_triangles,
                surface,
                embedding,
                contact_points,
                contact_embedding,
                uncarried,
                uncarried_vertices,
                uncarried_triangles,
                unused_vertices,
                orientation,
                pieces: v.pieces,
                open_edges,
                cell,
                crumbs: v.crumbs,
                crumb_volume: v.crumb_volume,
            },
        ))
    }
}
