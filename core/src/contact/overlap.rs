//! Objects that start inside one another. Contact pushes apart surfaces that meet; it cannot
//! separate bodies that begin interpenetrated (no point of either is on the other's outside), so
//! such a start is found before the first step: each object's boundary vertices located in every
//! other object's tets, and the depth of those inside measured to that object's boundary.

use super::shape::distances_to_triangles;
use crate::mesh::TetMesh;
use crate::surface::Embedding;
use nalgebra::Vector3;

/// Object `inner`'s boundary vertices inside object `outer` at the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overlap {
    pub inner: usize,
    pub outer: usize,
    /// Boundary vertices of `inner` more than [`OVERLAP_TOLERANCE`] inside `outer`.
    pub vertices: usize,
    /// The deepest of them: its distance to `outer`'s boundary [m].
    pub depth: f64,
}

/// Deeper than this a vertex is inside [m]: objects that touch (a block resting on another)
/// do not overlap.
pub const OVERLAP_TOLERANCE: f64 = 1e-6;

/// The overlaps between the objects of `mesh` (`tet_object[t]`: the object of tet `t`), each
/// ordered pair once. `allowance[k]` is how far object `k`'s body may stand out of what it
/// stands for [m] (a body of grid cells meshed from a surface, up to √3/2 of a cell): a vertex
/// counts when it is deeper than [`OVERLAP_TOLERANCE`] and both objects' allowances.
pub fn overlaps(mesh: &TetMesh, tet_object: &[u32], allowance: &[f64]) -> Vec<Overlap> {
    let objects = tet_object.iter().max().map_or(0, |&m| m as usize + 1);
    if objects < 2 || tet_object.len() != mesh.num_tets() {
        return Vec::new();
    }
    // Each object as a mesh of its own, with its boundary and bounds.
    let parts: Vec<(TetMesh, Vec<[usize; 3]>, Vector3<f64>, Vector3<f64>)> = (0..objects as u32)
        .filter_map(|k| {
            let mut renumber = vec![usize::MAX; mesh.num_vertices()];
            let mut vertices = Vec::new();
            let tets: Vec<[usize; 4]> = mesh
                .tets()
                .iter()
                .zip(tet_object)
                .filter(|(_, o)| **o == k)
                .map(|(t, _)| {
                    t.map(|v| {
                        if renumber[v] == usize::MAX {
                            renumber[v] = vertices.len();
                            vertices.push(mesh.vertices()[v]);
                        }
                        renumber[v]
                    })
                })
                .collect();
            let m = TetMesh::new(vertices, tets).ok()?;
            let faces = m.boundary_faces();
            let lo = m
                .vertices()
                .iter()
                .fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
            let hi = m
                .vertices()
                .iter()
                .fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
            Some((m, faces, lo, hi))
        })
        .collect();
    if parts.len() != objects {
        return Vec::new();
    }
    let mut found = Vec::new();
    for (a, (ma, _, _, _)) in parts.iter().enumerate() {
        for (b, (mb, faces_b, lo, hi)) in parts.iter().enumerate() {
            if a == b {
                continue;
            }
            let points: Vec<Vector3<f64>> = ma
                .boundary_vertices()
                .into_iter()
                .map(|v| ma.vertices()[v])
                .filter(|p| (0..3).all(|k| p[k] > lo[k] && p[k] < hi[k]))
                .collect();
            if points.is_empty() {
                continue;
            }
            let e = Embedding::new(mb, &points);
            let inside: Vec<Vector3<f64>> = points
                .iter()
                .zip(&e.weights)
                // In a tet or on its faces; on the boundary is then depth 0, not an overlap.
                .filter(|(_, w)| w.iter().all(|&x| x >= -1e-9))
                .map(|(p, _)| *p)
                .collect();
            let Some(depths) = distances_to_triangles(mb.vertices(), faces_b, &inside) else {
                continue;
            };
            let allowed = |k: usize| allowance.get(k).copied().unwrap_or(0.0);
            let deep: Vec<f64> = depths
                .into_iter()
                .filter(|&d| d > OVERLAP_TOLERANCE + allowed(a) + allowed(b))
                .collect();
            if !deep.is_empty() {
                found.push(Overlap {
                    inner: a,
                    outer: b,
                    vertices: deep.len(),
                    depth: deep.iter().copied().fold(0.0, f64::max),
                });
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit-cell boxes of 2 × 2 × 2 cells, the second at `x` along the x axis.
    fn two_boxes(x: f64) -> (TetMesh, Vec<u32>) {
        let a = TetMesh::generate_box(Vector3::zeros(), Vector3::repeat(1.0), [2, 2, 2]).unwrap();
        let b = TetMesh::generate_box(Vector3::new(x, 0.2, 0.2), Vector3::repeat(0.6), [2, 2, 2]).unwrap();
        TetMesh::join(&[a, b]).unwrap()
    }

    #[test]
    fn touching_boxes_do_not_overlap_and_sunk_ones_do_with_their_depth() {
        // Beside, and resting against the first box's face x = 1: no overlap.
        for x in [1.5, 1.0] {
            let (m, o) = two_boxes(x);
            assert!(overlaps(&m, &o, &[]).is_empty(), "x = {x}");
        }
        // Sunk 0.25 m into it through the face x = 1: the second box's 3 × 3 face vertices at
        // x = 0.75 are inside the first, the deepest (the face's centre) 0.25 m from its face
        // x = 1, the others 0.2 m from its faces y = 0, y = 1, z = 0 or z = 1; and the first box's vertex
        // (1, 0.5, 0.5) is 0.25 m inside the second. Exact for boxes, to round-off.
        let (m, o) = two_boxes(0.75);
        // Allowed 0.1 m each (bodies of cells standing out of their surfaces), 0.25 m is
        // still an overlap; allowed 0.13 m each, it is not.
        assert!(overlaps(&m, &o, &[0.13, 0.13]).is_empty());
        let found = overlaps(&m, &o, &[0.1, 0.1]);
        let inner = found
            .iter()
            .find(|f| f.inner == 1)
            .expect("the second box is inside the first");
        // Of its 9 face vertices only the centre is deeper than 0.1 + 0.1 m.
        assert_eq!((inner.outer, inner.vertices), (0, 1));
        assert!((inner.depth - 0.25).abs() < 1e-12, "{inner:?}");
        let other = found
            .iter()
            .find(|f| f.inner == 0)
            .expect("and the first in the second");
        assert_eq!(other.vertices, 1);
        assert!((other.depth - 0.25).abs() < 1e-12, "{other:?}");
    }
}
