//! The regular-grid tet mesh of the cells inside a surface, and the embedding that carries the
//! surface along with it.

use super::{Surface, WindingNumber};
use crate::mesh::{MeshError, TetMesh};
use nalgebra::Vector3;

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
    /// Pieces kept (face-connected cells; pieces that touch only along an edge or at a corner
    /// share no vertex, so they are not hinged together).
    pub pieces: usize,
}

/// A surface whose enclosed volume is below this fraction of area^(3/2) encloses nothing: a
/// flat sheet, one triangle, collinear faces. (A sphere's is 0.094, a 0.1 mm × 10 cm × 10 cm
/// slab's 3.5e-4.)
pub const FLAT: f64 = 1e-6;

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
    #[error(
        "the surface encloses no volume ({volume:.3e} m³ for {area:.3e} m² of triangles: a flat sheet, a single \
         triangle or collinear faces); a body needs a closed surface, or one closed but for holes"
    )]
    NoVolume { area: f64, volume: f64 },
    #[error(
        "a cell size of {cell} m is more than half the object's {longest} m: it would be one or two cells; \
         choose a mesh.resolution below {half} m (0 = automatic, 1/20 of it)", half = longest / 2.0
    )]
    CellTooLarge { cell: f64, longest: f64 },
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// The tet mesh of the grid cells of edge `cell` whose centres are inside `surface` (winding
/// number of magnitude > ½: a shell wound inward counts as well, while a cavity, a shell
/// wound against the one around it, stays empty), 6 tets per cell as
/// [`TetMesh::generate_box`] splits them, over a grid covering the surface's bounds. Pieces
/// (face-connected cells) smaller than [`CRUMB_FRACTION`] of the cells inside are dropped; the
/// others share no vertex. At most `max_tets` tets. A surface that encloses no volume
/// ([`FLAT`]) or a cell over half the object's longest extent is refused.
pub fn voxelize(surface: &Surface, cell: f64, max_tets: u64) -> Result<Voxelized, VoxelizeError> {
    use rayon::prelude::*;
    if !(cell.is_finite() && cell > 0.0) {
        return Err(VoxelizeError::BadCell(cell));
    }
    let (area, volume) = (surface.area(), surface.enclosed_volume());
    if !(volume.abs() > FLAT * area.powf(1.5)) {
        return Err(VoxelizeError::NoVolume { area, volume });
    }
    let (lo, hi) = surface.bounds();
    let extent = hi - lo;
    if cell > extent.max() / 2.0 {
        return Err(VoxelizeError::CellTooLarge {
            cell,
            longest: extent.max(),
        });
    }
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
            winding.at(&centre).abs() > 0.5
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
    let kept: Vec<usize> = (0..sizes.len()).filter(|&p| kept_piece[p]).collect();
    let mesh = if kept.len() == 1 {
        TetMesh::generate_cells(origin, cell, n, |i, j, k| keep(index(i, j, k)))?
    } else {
        // Each piece its own vertices: pieces that touch along an edge or at a corner (a hinge
        // of zero area, not a solid joint) stay apart.
        let mut vertices = Vec::new();
        let mut tets = Vec::new();
        for &p in &kept {
            let m = TetMesh::generate_cells(origin, cell, n, |i, j, k| {
                let c = index(i, j, k);
                inside[c] && piece[c] == p
            })?;
            let base = vertices.len();
            vertices.extend_from_slice(m.vertices());
            tets.extend(m.tets().iter().map(|t| t.map(|v| v + base)));
        }
        TetMesh::new(vertices, tets)?
    };
    Ok(Voxelized {
        mesh,
        cell,
        grid: n,
        cells,
        crumbs,
        crumb_volume: dropped as f64 * cell.powi(3),
        pieces: kept.len(),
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
        // Each tet's corners and bounding box, side by side (no lookups through the vertices).
        let corners: Vec<[Vector3<f64>; 4]> = tets.iter().map(|t| t.map(|i| v[i])).collect();
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = corners
            .iter()
            .map(|c| {
                (
                    c[0].inf(&c[1]).inf(&c[2]).inf(&c[3]),
                    c[0].sup(&c[1]).sup(&c[2]).sup(&c[3]),
                )
            })
            .collect();
        // The tet of ring 0 that contains `p`, trying only the tets whose box does (a tet that
        // contains it is one of them, and the others have a negative weight): most points.
        let containing = |p: &Vector3<f64>| -> Option<(u32, [f64; 4])> {
            let mut best: Option<(u32, [f64; 4], f64)> = None;
            for &t in &buckets[flat(bucket_of(p))] {
                let (lo, hi) = &boxes[t as usize];
                if (0..3).any(|a| p[a] < lo[a] || p[a] > hi[a]) {
                    continue;
                }
                let w = crate::mesh::tet_barycentric(p, corners[t as usize]);
                let worst = w.iter().copied().fold(f64::INFINITY, f64::min);
                if best.is_none_or(|(_, _, m)| worst > m) {
                    best = Some((t, w, worst));
                }
            }
            best.filter(|b| b.2 >= -1e-9).map(|(t, w, _)| (t, w))
        };
        // The best tet of the buckets within `ring` of p's, each tried once (a tet lies in
        // several buckets): `seen[t] == stamp` once tried, the stamp new for each search.
        let best_in =
            |p: &Vector3<f64>, ring: usize, seen: &mut Vec<u32>, stamp: &mut u32| -> Option<(u32, [f64; 4])> {
                *stamp += 1;
                let b = bucket_of(p);
                let mut best: Option<(u32, [f64; 4], f64)> = None;
                for z in b[2].saturating_sub(ring)..=(b[2] + ring).min(dims[2] - 1) {
                    for y in b[1].saturating_sub(ring)..=(b[1] + ring).min(dims[1] - 1) {
                        for x in b[0].saturating_sub(ring)..=(b[0] + ring).min(dims[0] - 1) {
                            for &t in &buckets[flat([x, y, z])] {
                                if std::mem::replace(&mut seen[t as usize], *stamp) == *stamp {
                                    continue;
                                }
                                let w = crate::mesh::tet_barycentric(p, corners[t as usize]);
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
            .map_init(
                || (vec![0u32; tets.len()], 0u32),
                |(seen, stamp), p| {
                    if let Some(found) = containing(p) {
                        return found;
                    }
                    // Grow the search until some tet is found; a point inside is found in ring 0.
                    let mut ring = 0;
                    loop {
                        if let Some((t, w)) = best_in(p, ring, seen, stamp) {
                            if w.iter().all(|&x| x >= -1e-9) || ring >= dims.max() {
                                return (t, w);
                            }
                            // Outside every tet of these buckets: look one ring further, once.
                            if let Some(further) = best_in(p, ring + 1, seen, stamp) {
                                return further;
                            }
                            return (t, w);
                        }
                        ring += 1;
                    }
                },
            )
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
    use super::super::tests::cube;
    use super::*;

    /// `s` moved by `d`.
    fn moved(s: &Surface, d: Vector3<f64>) -> Surface {
        s.mapped(|p| p + d).unwrap()
    }

    /// Two surfaces as one.
    fn joined(a: &Surface, b: &Surface) -> Surface {
        let n = a.vertices().len();
        let v = a.vertices().iter().chain(b.vertices()).copied().collect();
        let t = a
            .triangles()
            .iter()
            .copied()
            .chain(b.triangles().iter().map(|t| t.map(|i| i + n)))
            .collect();
        Surface::new(v, t).unwrap()
    }

    #[test]
    fn an_inside_out_shell_is_filled_and_a_cavity_is_not() {
        // The unit cube wound inward: w = −1 inside, |w| > ½, all 1000 cells of 0.1 m.
        let inward = cube();
        let inward = Surface::new(
            inward.vertices().to_vec(),
            inward.triangles().iter().map(|t| [t[0], t[2], t[1]]).collect(),
        )
        .unwrap();
        assert_eq!(voxelize(&inward, 0.1, 1_000_000).unwrap().cells, 1000);
        // A 3 m cube, outward, around the inward unit cube at its centre (a cavity of 1 m³):
        // w = 1 − 1 = 0 there, so 27 − 1 = 26 m³ of cells (2,600 of 0.1 m, exact: the cavity's
        // faces lie on cell faces).
        let outer = cube().mapped(|p| p * 3.0).unwrap();
        let hollow = joined(&outer, &moved(&inward, Vector3::repeat(1.0)));
        let v = voxelize(&hollow, 0.1, 10_000_000).unwrap();
        assert_eq!(v.cells, 26_000);
        assert!((v.mesh.total_volume() - 26.0).abs() < 1e-9);
    }

    #[test]
    fn flat_and_degenerate_surfaces_and_huge_cells_are_refused_with_the_cause() {
        let sq = Surface::new(
            vec![
                Vector3::zeros(),
                Vector3::x(),
                Vector3::new(1.0, 1.0, 0.0),
                Vector3::y(),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        assert!(matches!(
            voxelize(&sq, 0.1, 1_000_000),
            Err(VoxelizeError::NoVolume { .. })
        ));
        let collinear = Surface::new(
            vec![Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let e = voxelize(&collinear, 0.1, 1_000_000).unwrap_err();
        assert!(e.to_string().contains("encloses no volume"), "{e}");
        let e = voxelize(&cube(), 0.6, 1_000_000).unwrap_err();
        assert!(matches!(e, VoxelizeError::CellTooLarge { .. }), "{e}");
        assert!(e.to_string().contains("below 0.5 m"), "{e}");
        // Half the extent is still two cells across.
        assert_eq!(voxelize(&cube(), 0.5, 1_000_000).unwrap().cells, 8);
    }

    #[test]
    fn pieces_that_touch_along_an_edge_share_no_vertex() {
        // Two unit cubes meeting along the edge x = 1, y = 1: two pieces of 1000 cells, each
        // with the 11³ vertices of its own grid (a shared edge would have joined 11 of them).
        let two = joined(&cube(), &moved(&cube(), Vector3::new(1.0, 1.0, 0.0)));
        let v = voxelize(&two, 0.1, 10_000_000).unwrap();
        assert_eq!((v.pieces, v.cells), (2, 2000));
        assert_eq!(v.mesh.num_vertices(), 2 * 11 * 11 * 11);
        assert!((v.mesh.total_volume() - 2.0).abs() < 1e-9);
        // Meeting along a face they are one piece (the face's vertices shared).
        let one = joined(&cube(), &moved(&cube(), Vector3::new(1.0, 0.0, 0.0)));
        let v = voxelize(&one, 0.1, 10_000_000).unwrap();
        assert_eq!((v.pieces, v.mesh.num_vertices()), (1, 21 * 11 * 11));
    }
}
