//! Contact of the body with itself: between its objects, between the pieces fracture made, and
//! between parts of one piece that fold onto each other.
//!
//! Each step, every free surface vertex `p` is tested against the surface triangles near it
//! (parry's BVH over the surface, refitted while the surface stays): `p` touches triangle `T`
//! when it lies behind `T` (depth `δ = −n_T·(p − a) > 0`, `n_T` the outward unit normal), by less
//! than [`DEPTH_WINDOW`] × `T`'s longest edge, its projection on `T`'s plane falls inside `T`,
//! the surfaces face each other (`n_p·n_T < 0`, `n_p` the area-weighted vertex normal), `p` is
//! in the body there (in one of the tets around `T`'s vertices), and `T` holds neither `p` nor a
//! vertex sharing a tet with `p` (its own neighbourhood). Of the
//! triangles `p` touches, the nearest (smallest depth) acts: a penalty spring `k·δ` along `n_T`
//! on the point `p − Σ wᵢ·tᵢ` (weights `[1, −w₀, −w₁, −w₂]`: the triangle's vertices take the
//! reaction in proportion to the projection's barycentric weights, so momentum is conserved),
//! damped by `d` along `n_T` and by kinetic friction `μ·k·δ / max(|v_t|, SLIP_SPEED)` across
//! it. The springs are linearised into the implicit step's matrix like the colliders' ones.
//!
//! The depth window keeps a point from being pulled through a thin part: a point can be caught
//! only by a triangle within half an element of it, so a wall at least an element thick is never
//! mistaken for a penetration from its far side. A point that has gone deeper than the window in
//! one step is not caught (the penalty keeps depths far below it: `W/(N·k)` for a weight `W` on
//! `N` points).

mod candidates;

use super::SLIP_SPEED;
use super::shape::TriangleBvh;
use crate::linalg::par;
use crate::model::fit_rotation;
use crate::params::ContactParams;
use crate::spring::VertexSpring;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// How deep behind a triangle a point may be caught, as a fraction of the triangle's longest
/// edge (see the module docs).
pub const DEPTH_WINDOW: f64 = 0.5;
/// Depths below this are not contacts [m].
const MIN_DEPTH: f64 = 1e-12;
/// Round-off allowed at a tet's faces.
const EDGE_TOLERANCE: f64 = 1e-9;
/// How far outside a triangle (in barycentric weight) a point's projection may fall and still
/// be pushed out through it (at its nearest point of the triangle): a point that has gone in
/// near a convex edge projects just outside both triangles of the edge.
const EDGE_REACH: f64 = 0.2;
/// Surface vertices per piece of the candidate listing and of the contact check (each piece
/// is done on its own, and the pieces are joined in order).
const LIST_CHUNK: usize = 128;
/// Pieces from which the listing and the check run in parallel. A piece's check takes ~10 µs,
/// and handing pieces to a worker that has gone to sleep costs its wake-up, which on a busy VM
/// is tens of µs: with three pieces (the 1,620-tet benchmark beam's 380 surface vertices) two
/// threads made the contact stage 4–5 times slower than one (0.17–0.21 against 0.04 ms).
const PARALLEL_PIECES: usize = 8;

/// What two objects (or an object and itself, `a == b`) pressed on each other with over the
/// last step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairLoad {
    /// The objects, `a ≤ b`.
    pub a: u32,
    pub b: u32,
    /// [N] force on `a` from `b` (world frame); for `a == b` the forces cancel and this sums
    /// the forces on the touching points (one side of each contact).
    pub force: Vector3<f64>,
    /// [N] sum of the magnitudes of the normal forces.
    pub normal_force: f64,
    pub count: u32,
    /// [m]
    pub max_penetration: f64,
}

/// One self-contact spring of the step being taken.
#[derive(Debug, Clone, Copy)]
struct Touch {
    /// The objects of the point and of the triangle.
    objects: (u32, u32),
    normal: Vector3<f64>,
    depth: f64,
}

/// Self-contact state: the tree over the surface, the neighbourhoods, and the last loads.
#[derive(Debug, Clone, Default)]
pub(crate) struct SelfContact {
    /// The surface and vertex count the tree and the neighbourhoods were built for.
    surface: Vec<[usize; 3]>,
    /// The surface's triangles, each with its vertices ascending, sorted.
    surface_sorted: Vec<[usize; 3]>,
    num_vertices: usize,
    bvh: Option<TriangleBvh>,
    /// Per vertex: the vertices sharing a tet with it, ascending (compressed rows).
    ring_ptr: Vec<usize>,
    ring: Vec<u32>,
    /// Per vertex: the tets around it (compressed rows, see [`crate::mesh::vertex_incidence`]).
    tets_ptr: Vec<usize>,
    tets_of: Vec<(u32, u8)>,
    /// Scratch: per-vertex normals, per-triangle planes, the candidate lists of each piece of
    /// `LIST_CHUNK` surface vertices.
    vertex_normals: Vec<Vector3<f64>>,
    planes: Vec<Plane>,
    pieces: Vec<ListPiece>,
    /// Per surface vertex (in `surface_vertices` order), the triangles not around it whose box
    /// was within `cache_reach` of it at the positions `cache_x` (relative to their mean;
    /// compressed rows); valid while the surface's positions, after taking out the rigid
    /// motion that fits them best, are each within half of `cache_reach − cache_widest` of
    /// those, and the query reach is at most `cache_widest` (see [`SelfContact::springs`]).
    cand_ptr: Vec<usize>,
    cand: Vec<u32>,
    cache_x: Vec<Vector3<f64>>,
    /// The last fitted rotation from `cache_x` to the current positions (the next fit's start).
    cache_rotation: UnitQuaternion<f64>,
    cache_widest: f64,
    cache_reach: f64,
    cache_valid: bool,
    /// How many times the lists were made.
    #[cfg(test)]
    listings: usize,
    /// The vertices of the surface's triangles, fixed ones too (ascending).
    surface_all: Vec<usize>,
    /// The surface vertices the candidate lists are for.
    cache_vertices: Vec<usize>,
    found: Vec<(VertexSpring, Touch)>,
    touches: Vec<Touch>,
    loads: Vec<PairLoad>,
    dropped: usize,
}

/// The mean of some points (zero for none).
fn mean(points: impl ExactSizeIterator<Item = Vector3<f64>>) -> Vector3<f64> {
    let n = points.len().max(1) as f64;
    points.fold(Vector3::zeros(), |a, p| a + p) / n
}

thread_local! {
    /// Per vertex of the body being listed on this thread, the stamp of the last listed vertex
    /// whose neighbourhood (itself and the vertices sharing a tet with it) holds it: a triangle
    /// with a vertex stamped by `p` is around `p` (see [`SelfContact::refresh_candidates`]).
    static NEIGHBOURHOOD_MARKS: std::cell::RefCell<Vec<u64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The next unused stamp of [`NEIGHBOURHOOD_MARKS`] (one per vertex listed in the process; from 1,
/// as the marks start at 0).
static STAMPS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// A point's nearest touch: the depth, the triangle and the barycentric weights of the point's
/// projection on it.
type Nearest = (f64, usize, [f64; 3]);

/// A surface triangle's plane for the step: what the first tests of a candidate read, in one
/// place (a candidate list visits triangles in no memory order).
#[derive(Debug, Clone, Copy)]
struct Plane {
    /// Unit outward normal (zero for a degenerate triangle).
    normal: Vector3<f64>,
    /// The triangle's first vertex.
    corner: Vector3<f64>,
    /// How far behind the plane a point may be and be under it: `DEPTH_WINDOW` × longest edge.
    window: f64,
}

/// The candidate lists and the touches of one piece of surface vertices, as they are found
/// (scratch).
#[derive(Debug, Clone, Default)]
struct ListPiece {
    hits: Vec<usize>,
    cand: Vec<u32>,
    /// The piece's vertices under a triangle, in their order, with their nearest touch.
    found: Vec<(u32, Nearest)>,
    /// The triangles a vertex may be under, before the inside test (scratch).
    behind: Vec<Nearest>,
    /// Per vertex of the piece, the end of its list in `cand`.
    ends: Vec<u32>,
}

impl ListPiece {
    /// The first `n` pieces of `pieces`, made as needed.
    fn first(pieces: &mut Vec<ListPiece>, n: usize) -> &mut [ListPiece] {
        if pieces.len() < n {
            pieces.resize_with(n, ListPiece::default);
        }
        &mut pieces[..n]
    }
}

/// The body as self-contact sees it for one step.
pub(crate) struct BodyView<'a> {
    pub x: &'a [Vector3<f64>],
    pub v: &'a [Vector3<f64>],
    pub tets: &'a [[usize; 4]],
    /// Outward boundary triangles, and the free vertices on them (ascending).
    pub surface: &'a [[usize; 3]],
    pub surface_vertices: &'a [usize],
    /// Object of each vertex.
    pub object: &'a [u32],
}

impl SelfContact {
    /// Forgets the last step's loads (reset).
    pub fn reset(&mut self) {
        self.loads.clear();
        self.touches.clear();
        self.dropped = 0;
    }

    /// Loads of the last step, by pair of objects (ascending).
    pub fn loads(&self) -> &[PairLoad] {
        &self.loads
    }

    /// Points found beyond the budget of the last step and left out.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// The candidate triangle surface vertex `p` (the `j`-th of `surface_vertices`) is under,
    /// if any: the nearest, with the depth and the barycentric weights of the projection.
    /// The triangles it is behind and projects onto are taken nearest first (the earlier in the
    /// list on equal depths), so the costly inside test runs until one passes; `behind` is
    /// scratch.
    fn nearest_touch(&self, j: usize, p: usize, body: &BodyView, behind: &mut Vec<Nearest>) -> Option<Nearest> {
        let x = body.x;
        let xp = x[p];
        let np = self.vertex_normals[p];
        behind.clear();
        for &k in &self.cand[self.cand_ptr[j]..self.cand_ptr[j + 1]] {
            let k = k as usize;
            let plane = &self.planes[k];
            let n = plane.normal;
            let depth = -n.dot(&(xp - plane.corner));
            if !(depth > MIN_DEPTH && depth < plane.window) || np.dot(&n) >= 0.0 {
                continue;
            }
            let tri = body.surface[k];
            if let Some(w) = barycentric(&(xp + n * depth), &tri.map(|i| x[i])) {
                behind.push((depth, k, w));
            }
        }
        // Stable: equal depths keep the list's order.
        behind.sort_by(|a, b| a.0.total_cmp(&b.0));
        behind
            .iter()
            .copied()
            .find(|&(_, k, _)| self.under(&xp, &body.surface[k], body))
    }

    /// The spring of surface vertex `p` under triangle `k` at `depth`, its projection's
    /// barycentric weights `w`.
    fn touch(
        &self,
        p: usize,
        (depth, k, w): Nearest,
        params: &ContactParams,
        body: &BodyView,
    ) -> (VertexSpring, Touch) {
        let tri = body.surface[k];
        let n = self.planes[k].normal;
        let vertices = [p, tri[0], tri[1], tri[2]];
        let weights = [1.0, -w[0], -w[1], -w[2]];
        let vp: Vector3<f64> = (0..4).map(|j| body.v[vertices[j]] * weights[j]).sum();
        let nn = n * n.transpose();
        let tangent = Matrix3::identity() - nn;
        let fn0 = params.stiffness * depth;
        let speed = (tangent * vp).norm().max(SLIP_SPEED);
        let spring = VertexSpring {
            vertices,
            weights,
            force: n * fn0,
            stiffness: nn * params.stiffness,
            damping: nn * params.damping + tangent * (params.friction * fn0 / speed),
            velocity: Vector3::zeros(),
        };
        let touch = Touch {
            objects: (body.object[p], body.object[tri[0]]),
            normal: n,
            depth,
        };
        (spring, touch)
    }

    /// Appends to `out` the self-contact springs of the step (at most `budget`:
    /// beyond it the deepest are kept, in vertex order).
    pub fn springs(&mut self, params: &ContactParams, body: &BodyView, budget: usize, out: &mut Vec<VertexSpring>) {
        self.touches.clear();
        self.dropped = 0;
        if body.surface.is_empty() || body.surface_vertices.is_empty() {
            return;
        }
        let x = body.x;
        let rebuilt = self.num_vertices != x.len() || self.surface.as_slice() != body.surface || self.bvh.is_none();
        if rebuilt {
            self.rebuild(body);
        }
        self.vertex_normals.clear();
        self.vertex_normals.resize(x.len(), Vector3::zeros());
        self.planes.clear();
        let mut widest: f64 = 0.0;
        for tri in body.surface {
            let [a, b, c] = tri.map(|i| x[i]);
            let n = (b - a).cross(&(c - a));
            for &i in tri {
                self.vertex_normals[i] += n;
            }
            let len = n.norm();
            let edge = (b - a).norm().max((c - b).norm()).max((a - c).norm());
            let window = DEPTH_WINDOW * edge;
            self.planes.push(Plane {
                normal: if len > 0.0 { n / len } else { Vector3::zeros() },
                corner: a,
                window,
            });
            widest = widest.max(window);
        }
        if !widest.is_finite() {
            return;
        }
        self.refresh_candidates(body, widest, rebuilt);
        // Each piece of surface vertices is checked on its own (in parallel on large surfaces)
        // and the pieces are joined in order: the springs do not depend on the thread count.
        let verts = body.surface_vertices;
        let npieces = verts.len().div_ceil(LIST_CHUNK);
        let mut pieces = std::mem::take(&mut self.pieces);
        {
            let this = &*self;
            verts
                .par_chunks(LIST_CHUNK)
                .zip(ListPiece::first(&mut pieces, npieces).par_iter_mut())
                .enumerate()
                .with_min_len(par::min_len_from(npieces, PARALLEL_PIECES, 1))
                .for_each(|(c, (vs, piece))| {
                    piece.found.clear();
                    for (i, &p) in vs.iter().enumerate() {
                        if let Some(f) = this.nearest_touch(LIST_CHUNK * c + i, p, body, &mut piece.behind) {
                            piece.found.push((p as u32, f));
                        }
                    }
                });
        }
        self.found.clear();
        for piece in &pieces[..npieces] {
            for &(p, f) in &piece.found {
                let found = self.touch(p as usize, f, params, body);
                self.found.push(found);
            }
        }
        self.pieces = pieces;
        if self.found.len() > budget {
            self.dropped = self.found.len() - budget;
            // The deepest `budget`, kept in vertex order.
            let mut order: Vec<usize> = (0..self.found.len()).collect();
            let found = &self.found;
            order.sort_by(|&i, &j| found[j].1.depth.total_cmp(&found[i].1.depth).then(i.cmp(&j)));
            order.truncate(budget);
            order.sort_unstable();
            let kept: Vec<(VertexSpring, Touch)> = order.iter().map(|&i| self.found[i]).collect();
            self.found = kept;
        }
        for (s, t) in self.found.drain(..) {
            out.push(s);
            self.touches.push(t);
        }
    }

    /// After the step of length `h` succeeded with `springs` (those [`SelfContact::springs`]
    /// appended, in order), ending with velocities `v`: sums the loads by pair of objects.
    pub fn finish_step(&mut self, springs: &[VertexSpring], v: &[Vector3<f64>], h: f64) {
        self.loads.clear();
        for (s, t) in springs.iter().zip(&self.touches) {
            let f = s.force_after(h, v);
            let (a, b, sign) = if t.objects.0 <= t.objects.1 {
                (t.objects.0, t.objects.1, 1.0)
            } else {
                (t.objects.1, t.objects.0, -1.0)
            };
            let at = match self.loads.binary_search_by_key(&(a, b), |l| (l.a, l.b)) {
                Ok(i) => i,
                Err(i) => {
                    self.loads.insert(
                        i,
                        PairLoad {
                            a,
                            b,
                            ..PairLoad::default()
                        },
                    );
                    i
                }
            };
            let load = &mut self.loads[at];
            load.force += f * sign;
            load.normal_force += t.normal.dot(&f).abs();
            load.count += 1;
            let depth = t.depth - t.normal.dot(&s.point_velocity(v)) * h;
            load.max_penetration = load.max_penetration.max(depth);
        }
        self.touches.clear();
    }
}

/// Barycentric weights of `q` (in the triangle's plane) in triangle `t`, clamped into the
/// triangle, if it lies inside or within [`EDGE_REACH`] of it.
fn barycentric(q: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> Option<[f64; 3]> {
    let (e0, e1, d) = (t[1] - t[0], t[2] - t[0], q - t[0]);
    let (d00, d01, d11) = (e0.dot(&e0), e0.dot(&e1), e1.dot(&e1));
    let (d20, d21) = (d.dot(&e0), d.dot(&e1));
    let den = d00 * d11 - d01 * d01;
    if den.is_nan() || den <= 0.0 {
        return None;
    }
    let w1 = (d11 * d20 - d01 * d21) / den;
    let w2 = (d00 * d21 - d01 * d20) / den;
    let w0 = 1.0 - w1 - w2;
    let w = [w0, w1, w2];
    if !w.iter().all(|&c| c >= -EDGE_REACH) {
        return None;
    }
    let w = w.map(|c| c.max(0.0));
    let sum: f64 = w.iter().sum();
    Some(w.map(|c| c / sum))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs two 0.1 m blocks, the second sunk 2 mm into the top of the first, through 60 steps
    /// of `motion(step, i, x)` (vertex `i` of the first block has `i < na`); asserts at each
    /// step that the springs found from the kept candidate lists are those of a search from
    /// scratch, and returns how many times the lists were made and the springs found.
    fn kept_against_fresh(motion: impl Fn(usize, usize, usize, &Vector3<f64>) -> Vector3<f64>) -> (usize, usize) {
        use crate::TetMesh;
        let a = TetMesh::generate_box(Vector3::zeros(), Vector3::repeat(0.1), [3, 3, 3]).unwrap();
        let b = TetMesh::generate_box(Vector3::new(0.013, 0.021, 0.098), Vector3::repeat(0.1), [3, 3, 3]).unwrap();
        let na = a.num_vertices();
        let mut x0 = a.vertices().to_vec();
        x0.extend_from_slice(b.vertices());
        let mut tets = a.tets().to_vec();
        tets.extend(b.tets().iter().map(|t| t.map(|i| i + na)));
        let mesh = TetMesh::new(x0.clone(), tets).unwrap();
        let surface = mesh.boundary_faces();
        let surface_vertices = mesh.boundary_vertices();
        let object: Vec<u32> = (0..mesh.num_vertices()).map(|i| u32::from(i >= na)).collect();
        let v = vec![Vector3::zeros(); mesh.num_vertices()];
        let params = ContactParams::default();
        let mut kept = SelfContact::default();
        let mut total = 0;
        for step in 0..60 {
            let x: Vec<Vector3<f64>> = x0.iter().enumerate().map(|(i, p)| motion(step, i, na, p)).collect();
            let body = BodyView {
                x: &x,
                v: &v,
                tets: mesh.tets(),
                surface: &surface,
                surface_vertices: &surface_vertices,
                object: &object,
            };
            let (mut s1, mut s2) = (Vec::new(), Vec::new());
            kept.springs(&params, &body, usize::MAX, &mut s1);
            SelfContact::default().springs(&params, &body, usize::MAX, &mut s2);
            assert_eq!(s1.len(), s2.len(), "step {step}");
            for (p, q) in s1.iter().zip(&s2) {
                assert_eq!(
                    (p.vertices, p.weights, p.force),
                    (q.vertices, q.weights, q.force),
                    "step {step}"
                );
            }
            total += s1.len();
        }
        (kept.listings, total)
    }

    /// The second block slides 1 mm a step over the first (60 mm in all, five times the
    /// distance that makes the lists again), bobbing up and down.
    fn slide(step: usize, i: usize, na: usize, p: &Vector3<f64>) -> Vector3<f64> {
        let slide = 1e-3 * step as f64;
        let bob = 5e-4 * ((step as f64) * 0.7).sin();
        if i >= na {
            p + Vector3::new(slide, 0.3 * slide, bob)
        } else {
            *p
        }
    }

    /// The whole body at step `step` of a fall (20 mm a step) while turning (0.05 rad a step
    /// about a tilted axis): 1.2 m and 3 rad in all.
    fn carried(step: usize, p: &Vector3<f64>) -> Vector3<f64> {
        let turn = nalgebra::Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)),
            0.05 * step as f64,
        );
        turn * p + Vector3::new(0.0, 0.0, -0.02 * step as f64)
    }

    #[test]
    fn kept_candidates_find_the_springs_of_a_fresh_search() {
        let (listings, total) = kept_against_fresh(slide);
        assert!(total > 100, "the blocks must touch: {total} springs");
        assert!((2..=20).contains(&listings), "lists made {listings} times in 60 steps");
    }

    /// A body that moves as a whole keeps its lists: made once over 1.2 m of fall and 3 rad of
    /// turn; with the slide on top they are made as often as for the slide alone.
    #[test]
    fn a_body_carried_as_a_whole_keeps_its_candidates() {
        let (listings, total) = kept_against_fresh(|step, _, _, p| carried(step, p));
        assert!(total > 100, "the blocks must touch: {total} springs");
        assert_eq!(listings, 1);
        let (alone, _) = kept_against_fresh(slide);
        let (listings, _) = kept_against_fresh(|step, i, na, p| carried(step, &slide(step, i, na, p)));
        assert_eq!(listings, alone);
    }

    #[test]
    fn barycentric_weights_reproduce_the_point_and_refuse_outside() {
        let t = [Vector3::zeros(), Vector3::x(), Vector3::y()];
        let q = Vector3::new(0.2, 0.3, 0.0);
        let w = barycentric(&q, &t).unwrap();
        let back: Vector3<f64> = (0..3).map(|i| t[i] * w[i]).sum();
        assert!((back - q).norm() < 1e-15);
        assert!(barycentric(&Vector3::new(0.7, 0.7, 0.0), &t).is_none());
        assert!(barycentric(&Vector3::new(-0.3, 0.5, 0.0), &t).is_none());
        // Just outside an edge: the nearest point of the triangle, weights summing to 1.
        let w = barycentric(&Vector3::new(-0.01, 0.5, 0.0), &t).unwrap();
        assert!(w[1] == 0.0 && (w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }
}
