//! Triangle surfaces (a user's object: STL, OBJ, PLY), the generalized winding number that tells
//! their inside from their outside, the regular-grid tet mesh made of the cells inside, and the
//! embedding that carries the surface along with that mesh.
//!
//! Real surfaces are rarely watertight: open seams, holes, overlapping shells. The generalized
//! winding number (Jacobson et al. 2013) is the sum of the signed solid angles of the triangles
//! seen from a point, over 4π: 1 inside a closed outward-oriented surface, 0 outside, and a smooth
//! value in between near a hole, so a threshold at ½ fills holes the way a person would. It is
//! evaluated with a bounding-volume tree whose far nodes count as one dipole (Barill et al. 2018).

use crate::mesh::{MeshError, TetMesh};
use nalgebra::Vector3;
use std::collections::HashMap;

/// A triangle surface: vertices and triangles (indices into them, counter-clockwise seen from
/// outside for a closed surface; the winding number tolerates either, shell by shell).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[usize; 3]>,
}

/// Why a surface is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    #[error("the surface has no triangles")]
    NoTriangles,
    #[error("vertex {index} has a non-finite coordinate {value:?}")]
    NonFinite { index: usize, value: [f64; 3] },
    #[error("triangle {triangle} uses vertex {vertex}, but there are only {count} vertices")]
    IndexOutOfRange {
        triangle: usize,
        vertex: usize,
        count: usize,
    },
}

impl Surface {
    /// A surface of `vertices` and `triangles`. Triangles with a repeated vertex are dropped
    /// (they have no area and no solid angle).
    pub fn new(vertices: Vec<Vector3<f64>>, triangles: Vec<[usize; 3]>) -> Result<Self, SurfaceError> {
        if let Some((index, v)) = vertices
            .iter()
            .enumerate()
            .find(|(_, v)| !v.iter().all(|c| c.is_finite()))
        {
            return Err(SurfaceError::NonFinite {
                index,
                value: [v.x, v.y, v.z],
            });
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v >= vertices.len()) {
                return Err(SurfaceError::IndexOutOfRange {
                    triangle: t,
                    vertex: v,
                    count: vertices.len(),
                });
            }
        }
        let triangles: Vec<[usize; 3]> = triangles
            .into_iter()
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        if triangles.is_empty() {
            return Err(SurfaceError::NoTriangles);
        }
        Ok(Self { vertices, triangles })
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
        let key = |v: usize| {
            let p = self.vertices[v];
            [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
        };
        let mut uses: HashMap<([u64; 3], [u64; 3]), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
                *uses.entry(if a < b { (a, b) } else { (b, a) }).or_default() += 1;
            }
        }
        uses.values().filter(|&&n| n == 1).count()
    }

    /// The volume enclosed, by the divergence theorem: exact for a closed outward-oriented
    /// surface (negative if it is oriented inward).
    pub fn enclosed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.vertices[v]);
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
        // Count first (bounded), then fill.
        let mut edges: HashMap<(usize, usize), usize> = HashMap::new();
        let mut used = vec![false; v.len()];
        for t in &self.triangles {
            for &i in t {
                used[i] = true;
            }
        }
        let mut count = used.iter().filter(|&&u| u).count();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
                if let std::collections::hash_map::Entry::Vacant(e) = edges.entry((a, b)) {
                    let n = divisions(&v[a], &v[b]);
                    e.insert(n);
                    count = count.saturating_add(n - 1);
                }
            }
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
        let mut keys: Vec<_> = edges.into_iter().collect();
        keys.sort_unstable();
        for ((a, b), n) in keys {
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

    /// The surface moved by `f` (vertex by vertex).
    pub fn mapped(&self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Result<Self, SurfaceError> {
        Self::new(self.vertices.iter().map(f).collect(), self.triangles.clone())
    }
}

/// Signed solid angle of triangle `abc` seen from the origin (Van Oosterom & Strackee 1983):
/// positive when the triangle is counter-clockwise seen from the origin's side... that is, when
/// its normal points away from the origin.
fn solid_angle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let numerator = a.dot(&b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * numerator.atan2(denominator)
}

/// Far nodes of the tree count as one dipole when the query is at least this many node radii
/// from their centre. At β = 2 the dipole's relative error is below (1/β)² = 25% of a node
/// whose own contribution is at most its solid angle, well inside the ½ margin of the
/// inside test away from the surface (Barill et al. 2018 use β = 2 for the same purpose).
const FAR: f64 = 2.0;

/// Triangles per leaf of the tree.
const LEAF: usize = 8;

struct Node {
    /// Area-weighted centroid of the node's triangles.
    centre: Vector3<f64>,
    /// Largest distance from `centre` to a vertex of the node's triangles.
    radius: f64,
    /// Sum of the node's triangle area vectors (area × unit normal): its dipole moment.
    dipole: Vector3<f64>,
    /// Children (`None` for a leaf), else the node's range of `order`.
    children: Option<[usize; 2]>,
    range: (usize, usize),
}

/// The generalized winding number of a surface, fast by a tree of its triangles.
pub struct WindingNumber<'s> {
    surface: &'s Surface,
    /// Triangle indices, grouped by node.
    order: Vec<usize>,
    nodes: Vec<Node>,
}

impl<'s> WindingNumber<'s> {
    pub fn new(surface: &'s Surface) -> Self {
        let v = &surface.vertices;
        let centroid = |t: usize| {
            let [a, b, c] = surface.triangles[t].map(|i| v[i]);
            (a + b + c) / 3.0
        };
        let mut w = Self {
            surface,
            order: (0..surface.triangles.len()).collect(),
            nodes: Vec::new(),
        };
        let centroids: Vec<Vector3<f64>> = (0..surface.triangles.len()).map(centroid).collect();
        w.build(0, surface.triangles.len(), &centroids);
        w
    }

    /// Builds the node of `order[lo..hi]` (split at the median of the widest axis of the
    /// triangle centroids) and returns its index.
    fn build(&mut self, lo: usize, hi: usize, centroids: &[Vector3<f64>]) -> usize {
        let v = &self.surface.vertices;
        let mut area_sum = 0.0;
        let mut weighted = Vector3::zeros();
        let mut dipole = Vector3::zeros();
        for &t in &self.order[lo..hi] {
            let [a, b, c] = self.surface.triangles[t].map(|i| v[i]);
            let n = (b - a).cross(&(c - a)) / 2.0;
            area_sum += n.norm();
            weighted += centroids[t] * n.norm();
            dipole += n;
        }
        let centre = if area_sum > 0.0 {
            weighted / area_sum
        } else {
            centroids[self.order[lo]]
        };
        let radius = self.order[lo..hi]
            .iter()
            .flat_map(|&t| self.surface.triangles[t])
            .map(|i| (v[i] - centre).norm())
            .fold(0.0, f64::max);
        let me = self.nodes.len();
        self.nodes.push(Node {
            centre,
            radius,
            dipole,
            children: None,
            range: (lo, hi),
        });
        if hi - lo > LEAF {
            let (mut cmin, mut cmax) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
            for &t in &self.order[lo..hi] {
                cmin = cmin.inf(&centroids[t]);
                cmax = cmax.sup(&centroids[t]);
            }
            let axis = (cmax - cmin).imax();
            let mid = lo + (hi - lo) / 2;
            self.order[lo..hi]
                .select_nth_unstable_by(mid - lo, |&p, &q| centroids[p][axis].total_cmp(&centroids[q][axis]));
            let left = self.build(lo, mid, centroids);
            let right = self.build(mid, hi, centroids);
            self.nodes[me].children = Some([left, right]);
        }
        me
    }

    /// The winding number at `p`: 1 inside a closed outward-oriented surface, 0 outside.
    pub fn at(&self, p: &Vector3<f64>) -> f64 {
        let v = &self.surface.vertices;
        let mut total = 0.0;
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n];
            let r = node.centre - p;
            let d = r.norm();
            if d > FAR * node.radius {
                total += node.dipole.dot(&r) / (d * d * d);
                continue;
            }
            match node.children {
                Some([a, b]) => stack.extend([a, b]),
                None => {
                    for &t in &self.order[node.range.0..node.range.1] {
                        let [a, b, c] = self.surface.triangles[t].map(|i| v[i] - p);
                        total += solid_angle(&a, &b, &c);
                    }
                }
            }
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// The exact winding number at `p`, triangle by triangle (for checking the tree).
    pub fn exact(&self, p: &Vector3<f64>) -> f64 {
        let v = &self.surface.vertices;
        self.surface
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| v[i] - p);
                solid_angle(&a, &b, &c)
            })
            .sum::<f64>()
            / (4.0 * std::f64::consts::PI)
    }
}

/// What [`voxelize`] made.
#[derive(Debug, Clone)]
pub struct Voxelized {
    pub mesh: TetMesh,
    /// Cell edge [m] and cells along x, y, z of the grid over the surface's bounds.
    pub cell: f64,
    pub grid: [usize; 3],
    /// Cells kept (6 tets each).
    pub cells: usize,
    /// Pieces below [`CRUMB_FRACTION`] of the kept volume, dropped: their count and volume.
    pub crumbs: usize,
    pub crumb_volume: f64,
}

/// Connected pieces of cells smaller than this fraction of all cells inside are dropped.
pub const CRUMB_FRACTION: f64 = 0.01;

/// Why a surface could not become a tet mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VoxelizeError {
    #[error("cell size {0} m must be finite and > 0")]
    BadCell(f64),
    #[error(
        "a cell size of {cell} m over the object's {extent:?} m gives {tets} tets, more than the {max} allowed: \
         choose a larger mesh.resolution"
    )]
    TooManyTets {
        cell: f64,
        extent: [f64; 3],
        tets: u64,
        max: u64,
    },
    #[error("no cell of {cell} m has its centre inside the surface: choose a smaller mesh.resolution")]
    Empty { cell: f64 },
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// The tet mesh of the grid cells of edge `cell` whose centres are inside `surface` (winding
/// number > ½), 6 tets per cell as [`TetMesh::generate_box`] splits them, over a grid
/// covering the surface's bounds. Pieces (face-connected cells) smaller than
/// [`CRUMB_FRACTION`] of the cells inside are dropped. At most `max_tets` tets.
pub fn voxelize(surface: &Surface, cell: f64, max_tets: u64) -> Result<Voxelized, VoxelizeError> {
    use rayon::prelude::*;
    if !(cell.is_finite() && cell > 0.0) {
        return Err(VoxelizeError::BadCell(cell));
    }
    let (lo, hi) = surface.bounds();
    let extent = hi - lo;
    let counts = extent.map(|e| (e / cell).ceil().max(1.0));
    // In f64: a product beyond any usize is refused here, not overflowed below.
    let tets = counts.iter().product::<f64>() * 6.0;
    if tets > max_tets as f64 {
        return Err(VoxelizeError::TooManyTets {
            cell,
            extent: [extent.x, extent.y, extent.z],
            tets: tets.min(u64::MAX as f64) as u64,
            max: max_tets,
        });
    }
    let n = [counts.x as usize, counts.y as usize, counts.z as usize];
    // The grid is centred on the bounds.
    let origin = (lo + hi) / 2.0 - Vector3::from_fn(|a, _| n[a] as f64 * cell / 2.0);
    let winding = WindingNumber::new(surface);
    let index = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
    let inside: Vec<bool> = (0..n[0] * n[1] * n[2])
        .into_par_iter()
        .map(|c| {
            let (i, j, k) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
            let centre = origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * cell;
            winding.at(&centre) > 0.5
        })
        .collect();

    // Face-connected pieces, largest first kept; small ones dropped.
    let mut piece = vec![usize::MAX; inside.len()];
    let mut sizes = Vec::new();
    for start in 0..inside.len() {
        if !inside[start] || piece[start] != usize::MAX {
            continue;
        }
        let id = sizes.len();
        let mut stack = vec![start];
        piece[start] = id;
        let mut size = 0usize;
        while let Some(c) = stack.pop() {
            size += 1;
            let (i, j, k) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
            let mut visit = |i: usize, j: usize, k: usize| {
                let d = index(i, j, k);
                if inside[d] && piece[d] == usize::MAX {
                    piece[d] = id;
                    stack.push(d);
                }
            };
            if i > 0 {
                visit(i - 1, j, k);
            }
            if i + 1 < n[0] {
                visit(i + 1, j, k);
            }
            if j > 0 {
                visit(i, j - 1, k);
            }
            if j + 1 < n[1] {
                visit(i, j + 1, k);
            }
            if k > 0 {
                visit(i, j, k - 1);
            }
            if k + 1 < n[2] {
                visit(i, j, k + 1);
            }
        }
        sizes.push(size);
    }
    let total: usize = sizes.iter().sum();
    if total == 0 {
        return Err(VoxelizeError::Empty { cell });
    }
    let kept_piece: Vec<bool> = sizes
        .iter()
        .map(|&s| s as f64 >= CRUMB_FRACTION * total as f64)
        .collect();
    let keep = |c: usize| inside[c] && kept_piece[piece[c]];
    let crumbs = kept_piece.iter().filter(|k| !**k).count();
    let dropped: usize = sizes
        .iter()
        .zip(&kept_piece)
        .filter(|(_, k)| !**k)
        .map(|(s, _)| s)
        .sum();
    let cells = total - dropped;
    let mesh = TetMesh::generate_cells(origin, cell, n, |i, j, k| keep(index(i, j, k)))?;
    Ok(Voxelized {
        mesh,
        cell,
        grid: n,
        cells,
        crumbs,
        crumb_volume: dropped as f64 * cell.powi(3),
    })
}

/// A surface carried by a tet mesh: each surface vertex is an affine combination of the four
/// vertices of one tet (the one containing it, else the nearest), with barycentric weights
/// that sum to one. Any affine motion of the mesh therefore moves the surface by the same map.
#[derive(Debug, Clone)]
pub struct Embedding {
    /// Per surface vertex: its tet and the weights of that tet's vertices.
    pub tet: Vec<u32>,
    pub weights: Vec<[f64; 4]>,
}

impl Embedding {
    /// Embeds `points` in `mesh`: each in the tet that contains it (the one whose smallest
    /// barycentric weight is largest among the tets near it), found through a grid of tet
    /// bounding boxes; a point outside every tet goes to the tet whose weights are least
    /// negative among the nearest ones.
    pub fn new(mesh: &TetMesh, points: &[Vector3<f64>]) -> Self {
        use rayon::prelude::*;
        let v = mesh.vertices();
        let tets = mesh.tets();
        let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        for p in v {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        // A bucket grid of about one tet per bucket.
        let extent = (hi - lo).map(|e| e.max(1e-300));
        let per_axis = (tets.len() as f64).cbrt().ceil().max(1.0);
        let h = extent.max() / per_axis;
        let dims = extent.map(|e| ((e / h).ceil() as usize).clamp(1, 1024));
        let bucket_of = |p: &Vector3<f64>| -> [usize; 3] {
            [0, 1, 2].map(|a| (((p[a] - lo[a]) / h).floor().max(0.0) as usize).min(dims[a] - 1))
        };
        let flat = |b: [usize; 3]| b[0] + dims[0] * (b[1] + dims[1] * b[2]);
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        for (t, tet) in tets.iter().enumerate() {
            let (mut tl, mut th) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
            for &i in tet {
                tl = tl.inf(&v[i]);
                th = th.sup(&v[i]);
            }
            let (bl, bh) = (bucket_of(&tl), bucket_of(&th));
            for z in bl[2]..=bh[2] {
                for y in bl[1]..=bh[1] {
                    for x in bl[0]..=bh[0] {
                        buckets[flat([x, y, z])].push(t as u32);
                    }
                }
            }
        }
        let best_in = |p: &Vector3<f64>, ring: usize| -> Option<(u32, [f64; 4])> {
            let b = bucket_of(p);
            let mut best: Option<(u32, [f64; 4], f64)> = None;
            for z in b[2].saturating_sub(ring)..=(b[2] + ring).min(dims[2] - 1) {
                for y in b[1].saturating_sub(ring)..=(b[1] + ring).min(dims[1] - 1) {
                    for x in b[0].saturating_sub(ring)..=(b[0] + ring).min(dims[0] - 1) {
                        for &t in &buckets[flat([x, y, z])] {
                            let w = crate::mesh::tet_barycentric(p, tets[t as usize].map(|i| v[i]));
                            let worst = w.iter().copied().fold(f64::INFINITY, f64::min);
                            if best.is_none_or(|(_, _, m)| worst > m) {
                                best = Some((t, w, worst));
                            }
                        }
                    }
                }
            }
            best.map(|(t, w, _)| (t, w))
        };
        let found: Vec<(u32, [f64; 4])> = points
            .par_iter()
            .map(|p| {
                // Grow the search until some tet is found; a point inside is found in ring 0.
                let mut ring = 0;
                loop {
                    if let Some((t, w)) = best_in(p, ring) {
                        if w.iter().all(|&x| x >= -1e-9) || ring >= dims.max() {
                            return (t, w);
                        }
                        // Outside every tet of these buckets: look one ring further, once.
                        if let Some(further) = best_in(p, ring + 1) {
                            return further;
                        }
                        return (t, w);
                    }
                    ring += 1;
                }
            })
            .collect();
        Self {
            tet: found.iter().map(|f| f.0).collect(),
            weights: found.iter().map(|f| f.1).collect(),
        }
    }

    /// The embedded points for the mesh vertex positions `x`.
    pub fn positions(&self, mesh: &TetMesh, x: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        self.tet
            .iter()
            .zip(&self.weights)
            .map(|(&t, w)| {
                let tet = mesh.tets()[t as usize];
                (0..4).map(|k| x[tet[k]] * w[k]).sum()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube's surface, outward, as 12 triangles.
    fn cube() -> Surface {
        let v: Vec<Vector3<f64>> = (0..8)
            .map(|i| Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let quads = [
            [0, 2, 3, 1], // z = 0, normal -z
            [4, 5, 7, 6], // z = 1
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = 1
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = 1
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Surface::new(v, t).unwrap()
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
