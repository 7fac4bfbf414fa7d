//! Tetrahedral meshes: validation, boundary surface, generated boxes.
//!
//! Orientation convention: a tet `(x0, x1, x2, x3)` is positively oriented when
//! `V = det([x1-x0, x2-x0, x3-x0]) / 6 > 0` (the Gmsh convention). Its four faces,
//! listed so that their right-hand normals point out of the tet, are
//! `(0,2,1)`, `(0,1,3)`, `(0,3,2)` and `(1,2,3)`.

use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;

/// Faces of a positively oriented tet, outward right-hand orientation.
pub const TET_FACES: [[usize; 3]; 4] = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];

/// A tet whose volume is below this fraction of (longest edge)³ is degenerate.
/// A regular tet has V/L³ = 0.118; 1e-10 only rejects tets that no solver can use.
pub const DEGENERATE_RELATIVE_VOLUME: f64 = 1e-10;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("mesh has no tetrahedra")]
    Empty,
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}")]
    NonFiniteVertex { vertex: usize, coords: [f64; 3] },
    #[error("tet {tet} refers to vertex {vertex}, but the mesh has only {count} vertices")]
    IndexOutOfRange { tet: usize, vertex: usize, count: usize },
    #[error("tet {tet} uses vertex {vertex} twice")]
    RepeatedVertex { tet: usize, vertex: usize },
    #[error("tet {tet} is inverted: rest volume {volume:e} m^3 (must be > 0)")]
    Inverted { tet: usize, volume: f64 },
    #[error("tet {tet} is degenerate: rest volume {volume:e} m^3 for longest edge {edge:e} m")]
    Degenerate { tet: usize, volume: f64, edge: f64 },
    #[error("vertex {vertex} belongs to no tet")]
    OrphanVertex { vertex: usize },
    #[error("tet {tet} has the vertices of tet {first}: a tet listed twice would count twice in mass and stiffness")]
    DuplicateTet { tet: usize, first: usize },
    #[error("box mesh needs positive finite size and at least one cell per axis, got size {size:?}, cells {cells:?}")]
    BadBox { size: [f64; 3], cells: [usize; 3] },
}

/// A validated tetrahedral mesh in its rest configuration [m].
#[derive(Debug, Clone, PartialEq)]
pub struct TetMesh {
    vertices: Vec<Vector3<f64>>,
    tets: Vec<[usize; 4]>,
}

/// Signed volume of the tet `(a, b, c, d)`: `det([b-a, c-a, d-a]) / 6`.
pub fn signed_volume(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    Matrix3::from_columns(&[b - a, c - a, d - a]).determinant() / 6.0
}

impl TetMesh {
    /// Builds a mesh and checks it: finite coordinates, indices in range, no repeated
    /// vertex in a tet, every rest volume positive and non-degenerate, no orphan vertex.
    pub fn new(vertices: Vec<Vector3<f64>>, tets: Vec<[usize; 4]>) -> Result<Self, MeshError> {
        if tets.is_empty() {
            return Err(MeshError::Empty);
        }
        for (i, v) in vertices.iter().enumerate() {
            if !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()) {
                return Err(MeshError::NonFiniteVertex {
                    vertex: i,
                    coords: [v.x, v.y, v.z],
                });
            }
        }
        let mut used = vec![false; vertices.len()];
        for (t, tet) in tets.iter().enumerate() {
            for (k, &i) in tet.iter().enumerate() {
                if i >= vertices.len() {
                    return Err(MeshError::IndexOutOfRange {
                        tet: t,
                        vertex: i,
                        count: vertices.len(),
                    });
                }
                if tet[..k].contains(&i) {
                    return Err(MeshError::RepeatedVertex { tet: t, vertex: i });
                }
                used[i] = true;
            }
            check_tet_volume(t, tet.map(|i| vertices[i]))?;
        }
        if let Some(vertex) = used.iter().position(|u| !u) {
            return Err(MeshError::OrphanVertex { vertex });
        }
        let mut sorted: Vec<([usize; 4], usize)> = tets
            .iter()
            .enumerate()
            .map(|(t, tet)| {
                let mut k = *tet;
                k.sort_unstable();
                (k, t)
            })
            .collect();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(MeshError::DuplicateTet {
                tet: w[1].1,
                first: w[0].1,
            });
        }
        Ok(Self { vertices, tets })
    }

    /// Generates the box `[origin, origin + size]` from an `nx × ny × nz` hex grid, each hex
    /// split into 6 tets around a main diagonal (the Kuhn split). The split is mirrored along
    /// every axis whose cell index is odd, so that diagonals alternate like a checkerboard: the
    /// mesh stays conforming and has no preferred diagonal direction, which would otherwise
    /// couple bending in y and z. Vertices and cells are numbered with the axis of most cells
    /// varying slowest (for `[90, 9, 9]`: y fastest, then z, then x).
    pub fn generate_box(origin: Vector3<f64>, size: Vector3<f64>, cells: [usize; 3]) -> Result<Self, MeshError> {
        let bad = MeshError::BadBox {
            size: [size.x, size.y, size.z],
            cells,
        };
        if cells.contains(&0)
            || size.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || !origin.iter().all(|o| o.is_finite())
        {
            return Err(bad);
        }
        Self::grid(
            origin,
            Vector3::from_fn(|a, _| size[a] / cells[a] as f64),
            cells,
            |_, _, _| true,
        )
    }

    /// One mesh of several (each part's vertices and tets after the previous parts'), with
    /// the part of each tet (for [`crate::Simulation::set_objects`]).
    pub fn join(parts: &[TetMesh]) -> Result<(Self, Vec<u32>), MeshError> {
        let (mut vertices, mut tets, mut object) = (Vec::new(), Vec::new(), Vec::new());
        for (k, part) in parts.iter().enumerate() {
            let base = vertices.len();
            vertices.extend_from_slice(&part.vertices);
            tets.extend(part.tets.iter().map(|t| t.map(|v| v + base)));
            object.extend(std::iter::repeat_n(k as u32, part.tets.len()));
        }
        Ok((Self::new(vertices, tets)?, object))
    }

    /// The cells `(i, j, k)` of the `n[0] × n[1] × n[2]` grid of cubes of edge `cell` from
    /// `origin` for which `keep` holds, each split into 6 tets as [`Self::generate_box`] splits
    /// them; grid vertices of no kept cell are left out.
    pub fn generate_cells(
        origin: Vector3<f64>,
        cell: f64,
        n: [usize; 3],
        keep: impl Fn(usize, usize, usize) -> bool,
    ) -> Result<Self, MeshError> {
        if n.contains(&0) || !(cell.is_finite() && cell > 0.0) || !origin.iter().all(|o| o.is_finite()) {
            return Err(MeshError::BadBox {
                size: [cell * n[0] as f64, cell * n[1] as f64, cell * n[2] as f64],
                cells: n,
            });
        }
        Self::grid(origin, Vector3::repeat(cell), n, keep)
    }

    fn grid(
        origin: Vector3<f64>,
        step: Vector3<f64>,
        cells: [usize; 3],
        keep: impl Fn(usize, usize, usize) -> bool,
    ) -> Result<Self, MeshError> {
        // Number along the axis with the most cells last (slowest): for a beam the vertex graph
        // then has a narrow band, which keeps each stiffness row's neighbours and incident tets
        // close in memory.
        let mut order = [0usize, 1, 2];
        order.sort_by_key(|&a| cells[a]);
        let n = cells;
        let idx = |p: [usize; 3]| p[order[0]] + (n[order[0]] + 1) * (p[order[1]] + (n[order[1]] + 1) * p[order[2]]);
        let mut vertices = Vec::with_capacity((n[0] + 1) * (n[1] + 1) * (n[2] + 1));
        for s2 in 0..=n[order[2]] {
            for s1 in 0..=n[order[1]] {
                for s0 in 0..=n[order[0]] {
                    let mut p = [0usize; 3];
                    (p[order[0]], p[order[1]], p[order[2]]) = (s0, s1, s2);
                    vertices.push(origin + Vector3::from_fn(|a, _| step[a] * p[a] as f64));
                }
            }
        }
        // The six monotone paths from corner 000 to corner 111, one per axis permutation.
        const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
        let mut tets = Vec::with_capacity(6 * n[0] * n[1] * n[2]);
        for s2 in 0..n[order[2]] {
            for s1 in 0..n[order[1]] {
                for s0 in 0..n[order[0]] {
                    let mut base = [0usize; 3];
                    (base[order[0]], base[order[1]], base[order[2]]) = (s0, s1, s2);
                    if !keep(base[0], base[1], base[2]) {
                        continue;
                    }
                    let flip = base.map(|b| b % 2);
                    let corner = |l: [usize; 3]| idx([0, 1, 2].map(|a| base[a] + (l[a] ^ flip[a])));
                    for perm in PERMS {
                        let mut l = [0usize; 3];
                        let mut tet = [corner(l); 4];
                        for (s, &axis) in perm.iter().enumerate() {
                            l[axis] = 1;
                            tet[s + 1] = corner(l);
                        }
                        let [a, b, cc, d] = tet.map(|v| vertices[v]);
                        if signed_volume(&a, &b, &cc, &d) < 0.0 {
                            tet.swap(1, 2);
                        }
                        tets.push(tet);
                    }
                }
            }
        }
        // Leave out the vertices of no kept cell, keeping the order of the others.
        let mut used = vec![false; vertices.len()];
        for t in &tets {
            for &v in t {
                used[v] = true;
            }
        }
        if used.iter().all(|&u| u) {
            return Self::new(vertices, tets);
        }
        let mut renumber = vec![usize::MAX; vertices.len()];
        let mut kept = Vec::with_capacity(vertices.len());
        for (i, v) in vertices.into_iter().enumerate() {
            if used[i] {
                renumber[i] = kept.len();
                kept.push(v);
            }
        }
        let tets = tets.into_iter().map(|t| t.map(|v| renumber[v])).collect();
        Self::new(kept, tets)
    }

    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    pub fn tets(&self) -> &[[usize; 4]] {
        &self.tets
    }

    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    pub fn num_tets(&self) -> usize {
        self.tets.len()
    }

    /// Rest volume of tet `t` [m³].
    pub fn rest_volume(&self, t: usize) -> f64 {
        let [a, b, c, d] = self.tets[t].map(|i| self.vertices[i]);
        signed_volume(&a, &b, &c, &d)
    }

    /// Total rest volume [m³].
    pub fn total_volume(&self) -> f64 {
        (0..self.tets.len()).map(|t| self.rest_volume(t)).sum()
    }

    /// Returns a copy scaled by `s` about the origin (s > 0).
    pub fn scaled(&self, s: f64) -> Result<Self, MeshError> {
        Self::new(self.vertices.iter().map(|v| v * s).collect(), self.tets.clone())
    }

    /// Boundary triangles: faces that belong to exactly one tet, oriented so that their
    /// right-hand normal points out of the body. Sorted deterministically (by tet, then face).
    pub fn boundary_faces(&self) -> Vec<[usize; 3]> {
        boundary_faces(&self.tets)
    }

    /// Vertices on the boundary surface, ascending.
    pub fn boundary_vertices(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.boundary_faces().iter().flatten().copied().collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Indices of vertices inside the axis-aligned box `[min, max]` (inclusive).
    pub fn vertices_in_box(&self, min: &Vector3<f64>, max: &Vector3<f64>) -> Vec<usize> {
        (0..self.vertices.len())
            .filter(|&i| {
                let p = &self.vertices[i];
                (0..3).all(|a| p[a] >= min[a] && p[a] <= max[a])
            })
            .collect()
    }
}

fn check_tet_volume(t: usize, p: [Vector3<f64>; 4]) -> Result<(), MeshError> {
    let volume = signed_volume(&p[0], &p[1], &p[2], &p[3]);
    let mut edge: f64 = 0.0;
    for a in 0..4 {
        for b in a + 1..4 {
            edge = edge.max((p[a] - p[b]).norm());
        }
    }
    if volume < 0.0 {
        return Err(MeshError::Inverted { tet: t, volume });
    }
    if volume <= DEGENERATE_RELATIVE_VOLUME * edge.powi(3) {
        return Err(MeshError::Degenerate { tet: t, volume, edge });
    }
    Ok(())
}

/// Barycentric coordinates of `p` in tet `[a, b, c, d]` (summing to one; not finite for a
/// flat tet).
pub(crate) fn tet_barycentric(p: &Vector3<f64>, t: [Vector3<f64>; 4]) -> [f64; 4] {
    let v = signed_volume(&t[0], &t[1], &t[2], &t[3]);
    let w1 = signed_volume(&t[0], p, &t[2], &t[3]) / v;
    let w2 = signed_volume(&t[0], &t[1], p, &t[3]) / v;
    let w3 = signed_volume(&t[0], &t[1], &t[2], p) / v;
    [1.0 - w1 - w2 - w3, w1, w2, w3]
}

/// The face of `tet` opposite its corner `corner`, its vertices ascending.
pub fn face_opposite(tet: &[usize; 4], corner: usize) -> [usize; 3] {
    let mut f = [0; 3];
    let mut k = 0;
    for (i, &v) in tet.iter().enumerate() {
        if i != corner {
            f[k] = v;
            k += 1;
        }
    }
    f.sort_unstable();
    f
}

/// The tets around each vertex, as a compressed table: the entries of vertex `v` are
/// `list[start[v]..start[v + 1]]`, each `(tet, local index of v in it)`, tets ascending.
pub fn vertex_incidence(tets: &[[usize; 4]], num_vertices: usize) -> (Vec<usize>, Vec<(u32, u8)>) {
    let mut start = vec![0usize; num_vertices + 1];
    for t in tets {
        for &v in t {
            start[v + 1] += 1;
        }
    }
    for i in 0..num_vertices {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut list = vec![(0u32, 0u8); start[num_vertices]];
    for (t, tet) in tets.iter().enumerate() {
        for (a, &v) in tet.iter().enumerate() {
            list[fill[v]] = (t as u32, a as u8);
            fill[v] += 1;
        }
    }
    (start, list)
}

/// Boundary triangles of a tet list (see [`TetMesh::boundary_faces`]).
pub fn boundary_faces(tets: &[[usize; 4]]) -> Vec<[usize; 3]> {
    let mut keyed: Vec<([usize; 3], u32, u8)> = Vec::with_capacity(tets.len() * 4);
    for (t, tet) in tets.iter().enumerate() {
        for (f, face) in TET_FACES.iter().enumerate() {
            let mut key = face.map(|k| tet[k]);
            key.sort_unstable();
            keyed.push((key, t as u32, f as u8));
        }
    }
    keyed.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let mut j = i + 1;
        while j < keyed.len() && keyed[j].0 == keyed[i].0 {
            j += 1;
        }
        if j - i == 1 {
            let (_, t, f) = keyed[i];
            out.push((t, f, TET_FACES[f as usize].map(|k| tets[t as usize][k])));
        }
        i = j;
    }
    out.sort_unstable_by_key(|&(t, f, _)| (t, f));
    out.into_iter().map(|(_, _, tri)| tri).collect()
}

/// A mesh loaded from a file, with named vertex groups (Gmsh physical groups).
#[derive(Debug, Clone)]
pub struct LoadedMesh {
    pub mesh: TetMesh,
    /// Physical group name → sorted vertex indices of the elements in that group.
    pub groups: BTreeMap<String, Vec<usize>>,
}
