//! Triangle surfaces (a user's object: STL, OBJ, PLY), the generalized winding number that tells
//! their inside from their outside, the regular-grid tet mesh made of the cells inside, and the
//! embedding that carries the surface along with that mesh.
//!
//! Real surfaces are rarely watertight: open seams, holes, overlapping shells. The generalized
//! winding number (Jacobson et al. 2013) is the sum of the signed solid angles of the triangles
//! seen from a point, over 4π: 1 inside a closed outward-oriented surface, 0 outside, and a smooth
//! value in between near a hole, so a threshold at ½ fills holes the way a person would. It is
//! evaluated with a bounding-volume tree whose far nodes count as one dipole (Barill et al. 2018).

use nalgebra::Vector3;

mod orient;
mod voxel;
mod winding;

pub use orient::Orientation;
pub use voxel::{CRUMB_FRACTION, Embedding, VoxelizeError, Voxelized, voxelize};
pub use winding::WindingNumber;

/// A triangle surface: vertices and triangles (indices into them, counter-clockwise seen from
/// outside for a closed surface; [`Surface::orient`] makes them so).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[usize; 3]>,
    /// Vertices of the input that no triangle used, left out.
    unused: usize,
}

/// Largest coordinate a surface may have [in its file's units, before placement]: beyond it
/// squares of lengths lose all precision (and 1e300 overflows them).
pub const MAX_COORDINATE: f64 = 1e12;

/// Why a surface is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    #[error("the surface has no triangles")]
    NoTriangles,
    #[error("vertex {index} has a non-finite coordinate {value:?}")]
    NonFinite { index: usize, value: [f64; 3] },
    #[error("vertex {index} at {value:?} is beyond ±{MAX_COORDINATE:e}")]
    TooFar { index: usize, value: [f64; 3] },
    #[error("triangle {triangle} uses vertex {vertex}, but there are only {count} vertices")]
    IndexOutOfRange {
        triangle: usize,
        vertex: usize,
        count: usize,
    },
}

impl Surface {
    /// A surface of `vertices` and `triangles`. Triangles with a repeated vertex are dropped
    /// (they have no area and no solid angle), and so are the vertices no triangle uses (a
    /// scanner's stray or sentinel points: they are not on the surface); the others keep their
    /// order. The vertices used must be finite and within ±[`MAX_COORDINATE`] (a vertex is
    /// named by its index in `vertices`).
    pub fn new(vertices: Vec<Vector3<f64>>, triangles: Vec<[usize; 3]>) -> Result<Self, SurfaceError> {
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v >= vertices.len()) {
                return Err(SurfaceError::IndexOutOfRange {
                    triangle: t,
                    vertex: v,
                    count: vertices.len(),
                });
            }
        }
        let mut triangles: Vec<[usize; 3]> = triangles
            .into_iter()
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        if triangles.is_empty() {
            return Err(SurfaceError::NoTriangles);
        }
        let mut used = vec![false; vertices.len()];
        for &v in triangles.iter().flatten() {
            used[v] = true;
        }
        for (index, v) in vertices.iter().enumerate().filter(|(i, _)| used[*i]) {
            let value = [v.x, v.y, v.z];
            if !value.iter().all(|c| c.is_finite()) {
                return Err(SurfaceError::NonFinite { index, value });
            }
            if value.iter().any(|c| c.abs() > MAX_COORDINATE) {
                return Err(SurfaceError::TooFar { index, value });
            }
        }
        let unused = used.iter().filter(|u| !**u).count();
        if unused == 0 {
            return Ok(Self {
                vertices,
                triangles,
                unused,
            });
        }
        let mut renumber = vec![usize::MAX; vertices.len()];
        let mut kept = Vec::with_capacity(vertices.len() - unused);
        for (i, v) in vertices.into_iter().enumerate() {
            if used[i] {
                renumber[i] = kept.len();
                kept.push(v);
            }
        }
        for t in &mut triangles {
            *t = t.map(|v| renumber[v]);
        }
        Ok(Self {
            vertices: kept,
            triangles,
            unused,
        })
    }

    /// The surface of the box from `lo` of `size` [m]: its 8 corners (corner `i` at `lo + size`
    /// along the axes whose bit is set in `i`) and 12 triangles, wound outward.
    pub fn cuboid(lo: Vector3<f64>, size: Vector3<f64>) -> Self {
        let vertices = (0..8)
            .map(|i| lo + Vector3::from_fn(|a, _| size[a] * ((i >> a) & 1) as f64))
            .collect();
        // Each face as a quad, counter-clockwise seen from outside: z = 0, z = 1, y = 0, y = 1,
        // x = 0, x = 1.
        const QUADS: [[usize; 4]; 6] = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = QUADS
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Self {
            vertices,
            triangles,
            unused: 0,
        }
    }

    /// Vertices of the input that no triangle used, left out by [`Surface::new`].
    pub fn unused_vertices(&self) -> usize {
        self.unused
    }

    /// The total area of the triangles.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.vertices[v]);
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum()
    }

    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The axis-aligned bounds `(min, max)` of the vertices used by triangles.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for t in &self.triangles {
            for &v in t {
                lo = lo.inf(&self.vertices[v]);
                hi = hi.sup(&self.vertices[v]);
            }
        }
        (lo, hi)
    }

    /// Edges used by exactly one triangle (a closed surface has none). Vertices at the same
    /// position count as one, so seams split only in the vertex list are not open.
    pub fn open_edges(&self) -> usize {
        self.edges(&self.welded())
            .chunk_by(|x, y| x.0 == y.0)
            .filter(|g| g.len() == 1)
            .count()
    }

    /// The volume enclosed, by the divergence theorem about the vertices' centroid: exact for a
    /// closed outward-oriented surface (negative if it is oriented inward); for an open one the
    /// volume of the cone of its triangles from the centroid (0 for a flat sheet).
    pub fn enclosed_volume(&self) -> f64 {
        let n = self.vertices.len().max(1) as f64;
        let o = self.vertices.iter().sum::<Vector3<f64>>() / n;
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.vertices[v] - o);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// Points on the surface no farther apart than about `spacing`: the vertices of its
    /// triangles, points along each edge (shared edges once) and a lattice inside each triangle. Contact acts on these
    /// (a coarse surface has few vertices: a flat side spanned by long triangles would let a
    /// finger sink between them). At most `max_points`; refused beyond with the count.
    pub fn sample_points(&self, spacing: f64, max_points: usize) -> Result<Vec<Vector3<f64>>, usize> {
        let v = &self.vertices;
        let divisions = |a: &Vector3<f64>, b: &Vector3<f64>| ((a - b).norm() / spacing).ceil().clamp(1.0, 1e6) as usize;
        // Count first (bounded), then fill. The edges once each, in order.
        let mut edges: Vec<(usize, usize)> = self
            .triangles
            .iter()
            .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        let mut used = vec![false; v.len()];
        for t in &self.triangles {
            for &i in t {
                used[i] = true;
            }
        }
        let mut count = used.iter().filter(|&&u| u).count();
        for &(a, b) in &edges {
            count = count.saturating_add(divisions(&v[a], &v[b]) - 1);
        }
        if count > max_points {
            return Err(count);
        }
        for t in &self.triangles {
            let n = (0..3)
                .map(|k| divisions(&v[t[k]], &v[t[(k + 1) % 3]]))
                .max()
                .unwrap_or(1);
            // Interior lattice points: i, j ≥ 1, i + j ≤ n − 1.
            count = count.saturating_add(n.saturating_sub(1) * n.saturating_sub(2) / 2);
            if count > max_points {
                return Err(count);
            }
        }
        // The vertices of triangles (a vertex of none is not on the surface).
        let mut points: Vec<Vector3<f64>> = v.iter().zip(&used).filter(|(_, u)| **u).map(|(p, _)| *p).collect();
        for (a, b) in edges {
            let n = divisions(&v[a], &v[b]);
            points.extend((1..n).map(|i| v[a] + (v[b] - v[a]) * (i as f64 / n as f64)));
        }
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| v[i]);
            let n = (0..3)
                .map(|k| divisions(&v[t[k]], &v[t[(k + 1) % 3]]))
                .max()
                .unwrap_or(1);
            for i in 1..n {
                for j in 1..n - i {
                    points.push(a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64));
                }
            }
        }
        Ok(points)
    }

    /// At most `budget` triangles that draw the surface (on the same vertices): all of them
    /// if there are no more, else the surface with its vertices clustered on a grid (each
    /// triangle's corners moved to the first vertex of their grid cell; triangles that
    /// collapse, and repeats, dropped), the grid's spacing `spacing` doubled until they fit.
    pub fn drawn_triangles(&self, budget: usize, spacing: f64) -> Vec<[usize; 3]> {
        if self.triangles.len() <= budget {
            return self.triangles.clone();
        }
        let (lo, _) = self.bounds();
        let mut h = spacing.max(1e-9);
        loop {
            let key = |i: u32| {
                let c = ((self.vertices[i as usize] - lo) / h).map(|c| c.floor().clamp(0.0, 2e9) as u64);
                [c.x, c.y, c.z]
            };
            let mut order: Vec<u32> = (0..self.vertices.len() as u32).collect();
            order.sort_by_key(|&i| (key(i), i));
            let mut first = vec![0usize; self.vertices.len()];
            let mut head = 0;
            for (k, &i) in order.iter().enumerate() {
                if k == 0 || key(i) != key(order[k - 1]) {
                    head = i as usize;
                }
                first[i as usize] = head;
            }
            let mut drawn: Vec<[usize; 3]> = self
                .triangles
                .iter()
                .map(|t| t.map(|v| first[v]))
                .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
                .collect();
            drawn.sort_unstable();
            drawn.dedup();
            if drawn.len() <= budget {
                return drawn;
            }
            h *= 2.0;
        }
    }

    /// The surface moved by `f` (vertex by vertex; what [`Surface::new`] left out stays out).
    pub fn mapped(&self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Result<Self, SurfaceError> {
        let mut s = Self::new(self.vertices.iter().map(f).collect(), self.triangles.clone())?;
        s.unused = self.unused;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube's surface, outward, as 12 triangles.
    pub(super) fn cube() -> Surface {
        Surface::cuboid(Vector3::zeros(), Vector3::repeat(1.0))
    }

    #[test]
    fn the_winding_number_of_a_cube_is_one_inside_and_zero_outside() {
        let s = cube();
        assert_eq!(s.open_edges(), 0);
        // Exact for a closed polyhedron: the solid angles sum to 4π inside, 0 outside (to
        // round-off, 1e-12).
        assert!((s.enclosed_volume() - 1.0).abs() < 1e-15);
        let w = WindingNumber::new(&s);
        for (p, expect) in [
            (Vector3::new(0.5, 0.5, 0.5), 1.0),
            (Vector3::new(0.01, 0.99, 0.5), 1.0),
            (Vector3::new(1.5, 0.5, 0.5), 0.0),
            (Vector3::new(-3.0, 7.0, 2.0), 0.0),
        ] {
            assert!((w.exact(&p) - expect).abs() < 1e-12, "{p:?}: {}", w.exact(&p));
        }
    }

    #[test]
    fn a_cube_with_a_missing_face_is_still_filled() {
        let s = cube();
        let open = Surface::new(s.vertices.clone(), s.triangles[2..].to_vec()).unwrap();
        assert_eq!(open.open_edges(), 4);
        // Seen from the centre the missing face subtends 1/6 of the sphere: w = 5/6 (exact).
        let w = WindingNumber::new(&open);
        assert!((w.exact(&Vector3::new(0.5, 0.5, 0.5)) - 5.0 / 6.0).abs() < 1e-12);
        let v = voxelize(&open, 0.1, 1_000_000).unwrap();
        // Every cell centre of the 10³ grid over the cube has w > ½ (the lowest, next to the hole,
        // is well above it), so the mesh is the whole cube: 1000 cells, volume 1 (to round-off).
        assert_eq!(v.cells, 1000);
        assert!((v.mesh.total_volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sample_points_cover_the_triangles_at_the_spacing() {
        let s = cube();
        // Unit edges at spacing 0.25: 4 divisions per edge (the diagonals √2: 6). Every point
        // lies on the cube's surface (a coordinate at 0 or 1, to round-off) and none twice.
        let p = s.sample_points(0.25, 100_000).unwrap();
        assert!(p.len() > 8 + 12 * 3);
        for q in &p {
            assert!(q.iter().any(|&c| c.abs() < 1e-15 || (c - 1.0).abs() < 1e-15), "{q:?}");
            assert!(q.iter().all(|&c| (-1e-15..=1.0 + 1e-15).contains(&c)));
        }
        let mut keys: Vec<[u64; 3]> = p
            .iter()
            .map(|q| [q.x, q.y, q.z].map(|c| (c * 1e9).round() as u64))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), p.len());
        // No point of a face is farther than the spacing from its nearest sample point.
        for i in 0..=20 {
            for j in 0..=20 {
                let q = Vector3::new(i as f64 / 20.0, j as f64 / 20.0, 0.0);
                let d = p.iter().map(|x| (x - q).norm()).fold(f64::INFINITY, f64::min);
                assert!(d <= 0.25, "{q:?}: {d}");
            }
        }
        assert!(matches!(s.sample_points(1e-4, 1000), Err(n) if n > 1000));
    }

    #[test]
    fn unused_vertices_are_left_out_and_used_ones_bounded() {
        // A scanner's sentinel at FLT_MAX and a NaN, used by no triangle: left out, counted, and
        // the bounds are the triangle's (they once framed the stray point).
        let v = vec![
            Vector3::repeat(f32::MAX as f64),
            Vector3::zeros(),
            Vector3::repeat(f64::NAN),
            Vector3::x(),
            Vector3::y(),
        ];
        let s = Surface::new(v.clone(), vec![[1, 3, 4]]).unwrap();
        assert_eq!(
            (s.vertices().len(), s.unused_vertices(), s.triangles()),
            (3, 2, &[[0, 1, 2]][..])
        );
        assert_eq!(s.bounds(), (Vector3::zeros(), Vector3::new(1.0, 1.0, 0.0)));
        assert_eq!(s.mapped(|p| p * 2.0).unwrap().unused_vertices(), 2);
        // Used, the sentinel is refused by name (its index in the file).
        assert!(matches!(
            Surface::new(v.clone(), vec![[0, 3, 4]]),
            Err(SurfaceError::TooFar { index: 0, .. })
        ));
        assert!(matches!(
            Surface::new(v, vec![[2, 3, 4]]),
            Err(SurfaceError::NonFinite { index: 2, .. })
        ));
    }

    #[test]
    fn a_fine_surface_is_drawn_with_at_most_the_budget_of_triangles() {
        // A unit square of 100 × 100 quads (20,000 triangles): all of them within a budget of
        // 20,000; at most 1,000 beyond, on its own vertices, still spanning the square (its
        // corners are first of their grid cells, so they stay).
        let n = 100;
        let v: Vec<Vector3<f64>> = (0..=n)
            .flat_map(|j| (0..=n).map(move |i| Vector3::new(i as f64 / n as f64, j as f64 / n as f64, 0.0)))
            .collect();
        let at = |i: usize, j: usize| i + (n + 1) * j;
        let t: Vec<[usize; 3]> = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ]
                })
            })
            .collect();
        let s = Surface::new(v, t).unwrap();
        assert_eq!(s.drawn_triangles(20_000, 0.01), s.triangles());
        let d = s.drawn_triangles(1000, 0.01);
        assert!(!d.is_empty() && d.len() <= 1000, "{}", d.len());
        let used: Vec<&Vector3<f64>> = d.iter().flatten().map(|&i| &s.vertices()[i]).collect();
        let hi = used.iter().fold(Vector3::zeros(), |m, p| m.sup(p));
        assert!(
            used.iter().any(|p| p.x == 0.0 && p.y == 0.0) && hi.x > 0.9 && hi.y > 0.9,
            "{hi:?}"
        );
    }

    #[test]
    fn empty_and_broken_surfaces_are_refused() {
        let v = vec![Vector3::zeros(), Vector3::x(), Vector3::y()];
        assert_eq!(Surface::new(v.clone(), vec![]), Err(SurfaceError::NoTriangles));
        assert_eq!(Surface::new(v.clone(), vec![[0, 0, 1]]), Err(SurfaceError::NoTriangles));
        assert!(matches!(
            Surface::new(v.clone(), vec![[0, 1, 3]]),
            Err(SurfaceError::IndexOutOfRange { vertex: 3, .. })
        ));
        let mut bad = v;
        bad[1].y = f64::NAN;
        assert!(matches!(
            Surface::new(bad, vec![[0, 1, 2]]),
            Err(SurfaceError::NonFinite { index: 1, .. })
        ));
    }
}
