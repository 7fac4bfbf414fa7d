//! Contact between the body's surface and kinematic rigid colliders (gripper fingers that move,
//! static shapes such as a table), with Coulomb friction.
//!
//! Each step, every free surface vertex inside a collider (at the collider's pose at the end of
//! the step) gets a penalty spring along the collider's outward normal, `k·depth`, and a
//! tangential spring to an anchor point fixed on the collider, `k·δ` (stick), capped at
//! `μ·k·depth` (slip: the anchor is dragged so the spring sits on the Coulomb limit). The
//! springs are linearised into the implicit step's matrix ([`VertexSpring`]), so stiff contact
//! stays stable at the default time step. Damping `d` acts on the velocity relative to the
//! collider (all directions while sticking, normal only while slipping).
//!
//! Collider poses are waypoints on the simulation timeline: a gripper state stamped in the
//! future is reached at its stamp, moving linearly (position) and by slerp (orientation) from
//! where the collider is when the message arrives. A pose for now or the past (stamp 0 = the
//! arrival time) is reached after the interval since the collider's previous pose (at most
//! [`STREAM_SMOOTHING`]), so a stream of current poses at a steady rate moves smoothly, one
//! interval behind; a new collider appears at its pose at once. A collider's velocity is the
//! change of its pose over the step.

mod collider;
mod overlap;
mod shape;
mod touching;

use crate::params::ContactParams;
use crate::spring::VertexSpring;
pub use collider::{Collider, ColliderError, ColliderGroup};
use collider::{Rigid, group_name, refuse};
use nalgebra::{Isometry3, Matrix3, Vector3};
pub use overlap::{Overlap, overlaps};
pub use shape::{ConvexHull, Shape, ShapeKind};
use shape::{Penetration, RigidShape, TriangleBvh};
pub(crate) use touching::BodyView;
use touching::SelfContact;
pub use touching::{DEPTH_WINDOW, PairLoad};

/// How far ahead of simulation time a pose may be stamped [s]; further is taken for a wall-clock
/// stamp (ROS time since 1970) and rejected.
pub const MAX_STAMP_LEAD: f64 = 60.0;
/// Longest interval [s] over which a pose stamped now or in the past is reached (the interval
/// since the collider's previous pose, capped): smooths a stream of current poses.
pub const STREAM_SMOOTHING: f64 = 0.1;
/// Most waypoints one collider may have pending.
pub const MAX_WAYPOINTS: usize = 1024;
/// Longest collider name [bytes]: names are echoed in every `ContactState`.
pub const MAX_COLLIDER_NAME: usize = 128;
/// Most colliders of one gripper state, and of the static ones.
pub const MAX_COLLIDERS: usize = 64;
/// Largest collider dimension [m] and distance of a collider from the origin [m]: beyond
/// these a value is taken for a unit mistake (mm, or a wall-clock stamp in a position).
pub const MAX_COLLIDER_SIZE: f64 = 100.0;
pub const MAX_COLLIDER_DISTANCE: f64 = 1e4;
/// Penetrations below this are not contacts [m].
const MIN_DEPTH: f64 = 1e-12;
/// Below this sliding speed kinetic friction is taken proportional to the speed [m/s]: the
/// friction damper stays finite (`μ·f_n / SLIP_SPEED`) as sliding stops.
pub(crate) const SLIP_SPEED: f64 = 1e-3;

/// A triangle point as contact key and weights: the corners with a weight (above round-off),
/// ascending, the last repeated with weight 0 — so a point on an edge shared by two triangles,
/// or at a corner, is the same contact from either triangle, and a point at a vertex is keyed
/// like that vertex.
fn canonical(tri: &[usize; 3], weights: [f64; 3]) -> ([usize; 4], [f64; 4]) {
    let mut used: Vec<(usize, f64)> = (0..3)
        .filter(|&a| weights[a] > 1e-9)
        .map(|a| (tri[a], weights[a]))
        .collect();
    used.sort_unstable_by_key(|&(v, _)| v);
    let total: f64 = used.iter().map(|&(_, w)| w).sum();
    let (mut key, mut w) = ([used[used.len() - 1].0; 4], [0.0; 4]);
    for (k, &(v, wv)) in used.iter().enumerate() {
        key[k] = v;
        w[k] = wv / total;
    }
    (key, w)
}

/// One contact point during the step being taken.
#[derive(Debug, Clone, Copy)]
struct Active {
    body: usize,
    /// The point's identity, for its friction anchor: its vertices and weights' key (see
    /// [`canonical`]), or `[usize::MAX, k, k, k]` for carried point `k`.
    key: [usize; 4],
    normal: Vector3<f64>,
    depth: f64,
    /// The friction anchor (collider frame) while sticking; `None` while slipping.
    anchor: Option<Vector3<f64>>,
}

/// What one collider felt over the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ColliderLoad {
    /// [N] force the object exerts on the collider (world frame).
    pub force: Vector3<f64>,
    /// [N m] torque about the collider's origin (world frame).
    pub torque: Vector3<f64>,
    pub count: u32,
    /// [m]
    pub max_penetration: f64,
}

/// Points carried by the body's tets — the vertices of a user's surface, each the affine
/// combination `Σ weights[a]·x[tet[a]]` of its tet's vertices — on which contact acts instead
/// of the body's boundary; `triangles` join them (the user's triangles), for the broad phase.
#[derive(Debug, Clone, PartialEq)]
pub struct CarriedPoints {
    pub tet: Vec<u32>,
    pub weights: Vec<[f64; 4]>,
    pub triangles: Vec<[usize; 3]>,
}

/// Carried points with the body's tets and its vertices' fixed flags, for one step.
pub(crate) type Carried<'a> = (&'a CarriedPoints, &'a [[usize; 4]], &'a [bool]);

/// The colliders and their contact with the object.
#[derive(Debug, Clone, Default)]
pub(crate) struct Contacts {
    /// Gripper colliders in message order, then the robot's, then the static ones.
    bodies: Vec<Rigid>,
    springs: Vec<VertexSpring>,
    active: Vec<Active>,
    loads: Vec<ColliderLoad>,
    /// parry's BVH over the surface triangles it was built for (refitted while they stay).
    triangles: Option<(Vec<[usize; 3]>, TriangleBvh)>,
    scratch: Scratch,
    /// Contact points of the last step beyond `ContactParams::max_points`, not applied.
    dropped: usize,
    /// Contact of the body with itself (its objects and pieces).
    touching: SelfContact,
}

/// Buffers of [`Contacts::springs`] kept between steps (no allocation per step).
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// Each collider's pose at the end of the step being taken.
    end_poses: Vec<Isometry3<f64>>,
    hits: Vec<usize>,
    candidates: Vec<usize>,
    touching: Vec<usize>,
    seen: Vec<[usize; 4]>,
    /// Carried points: positions and velocities of this step.
    carried_x: Vec<Vector3<f64>>,
    order: Vec<usize>,
    keep: Vec<bool>,
    /// Per vertex: a free surface vertex.
    free: Vec<bool>,
    /// Per vertex: touching the collider being checked.
    touches: Vec<bool>,
}

impl Contacts {
    /// Replaces the static colliders (validated; poses fixed).
    pub fn set_static(&mut self, colliders: &[Collider]) {
        self.bodies.retain(|b| b.group != ColliderGroup::Static);
        self.bodies
            .extend(colliders.iter().map(|c| Rigid::new(c, 0.0, 0.0, ColliderGroup::Static)));
        self.loads = vec![ColliderLoad::default(); self.bodies.len()];
    }

    /// Replaces the robot's colliders (validated) at time `now`: one of the same name as before
    /// keeps its motion and friction anchors; a name used by a gripper or static collider is
    /// refused, and nothing changes.
    pub fn set_robot(&mut self, colliders: &[Collider], now: f64) -> Result<(), ColliderError> {
        for (i, c) in colliders.iter().enumerate() {
            if let Some(b) = self
                .bodies
                .iter()
                .find(|b| b.group != ColliderGroup::Robot && b.name == c.name)
            {
                return refuse(
                    format!("colliders[{i}].name"),
                    format!("'{}' is already a {} collider", b.name, group_name(b.group)),
                );
            }
        }
        let mut bodies = Vec::with_capacity(self.bodies.len() + colliders.len());
        let (mut old, mut statics) = (Vec::new(), Vec::new());
        for b in std::mem::take(&mut self.bodies) {
            match b.group {
                ColliderGroup::Gripper => bodies.push(b),
                ColliderGroup::Robot => old.push(b),
                ColliderGroup::Static => statics.push(b),
            }
        }
        for c in colliders {
            let body = match old.iter().position(|b| b.name == c.name) {
                Some(k) => {
                    let mut b = old.swap_remove(k);
                    if b.given != c.shape {
                        b.given = c.shape.clone();
                        b.shape = RigidShape::new(&c.shape);
                    }
                    b.friction = c.friction;
                    b.add_waypoint(now, now, c.pose);
                    b
                }
                None => Rigid::new(c, now, now, ColliderGroup::Robot),
            };
            bodies.push(body);
        }
        bodies.extend(statics);
        self.bodies = bodies;
        self.loads = vec![ColliderLoad::default(); self.bodies.len()];
        Ok(())
    }

    /// Moves the robot's colliders, in [`Contacts::set_robot`] order, to `poses` (checked
    /// finite and within [`MAX_COLLIDER_DISTANCE`] of the origin; a pose that is not keeps its
    /// collider where it is, and is counted in the result) reached at time `at` (`now` or
    /// later); `None` lets a collider go on as it moves.
    pub fn move_robot(&mut self, poses: &[Option<Isometry3<f64>>], at: f64, now: f64) -> usize {
        let mut refused = 0;
        let robot = self.bodies.iter_mut().filter(|b| b.group == ColliderGroup::Robot);
        for (b, pose) in robot.zip(poses) {
            let Some(pose) = pose else { continue };
            let p = pose.translation.vector;
            let ok =
                p.iter().chain(pose.rotation.coords.iter()).all(|x| x.is_finite()) && p.norm() <= MAX_COLLIDER_DISTANCE;
            if !ok {
                refused += 1;
                continue;
            }
            if b.timeline.iter().filter(|(t, _)| *t > now).count() >= MAX_WAYPOINTS {
                b.timeline.retain(|(t, _)| *t <= now);
            }
            b.add_waypoint(now, at.max(now), *pose);
        }
        refused
    }

    /// Names of the colliders in gripper, robot, static order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.bodies.iter().map(|b| b.name.as_str())
    }

    /// Each collider at time `t`: name, shape, pose, and whether it is static.
    pub fn placed_at(&self, t: f64) -> impl Iterator<Item = (&str, &Shape, Isometry3<f64>, ColliderGroup)> {
        self.bodies
            .iter()
            .map(move |b| (b.name.as_str(), &b.given, b.pose_at(t), b.group))
    }

    /// Loads of the last step, in gripper-then-static order.
    pub fn loads(&self) -> &[ColliderLoad] {
        &self.loads
    }

    /// The pose of collider `name` at time `t`.
    pub fn pose_at(&self, name: &str, t: f64) -> Option<Isometry3<f64>> {
        self.bodies.iter().find(|b| b.name == name).map(|b| b.pose_at(t))
    }

    /// Applies validated gripper colliders given at simulation time `now` for the time `stamp`
    /// (0 = now): the colliders listed (others are removed), each moving to its pose by the
    /// stamp.
    pub fn apply(&mut self, colliders: &[Collider], stamp: f64, now: f64) -> Result<(), ColliderError> {
        if stamp > now + MAX_STAMP_LEAD {
            return refuse(
                "header.stamp".into(),
                format!(
                    "{stamp:.3} s is {:.3} s ahead of simulation time {now:.3} s (more than {MAX_STAMP_LEAD} s); \
                     stamps are simulation time (see /clock or ~/mesh), 0 = now",
                    stamp - now
                ),
            );
        }
        // The time the poses are for: the stamp, or the arrival for an unstamped message.
        let given = if stamp > 0.0 { stamp } else { now };
        for (i, c) in colliders.iter().enumerate() {
            if let Some(b) = self
                .bodies
                .iter()
                .find(|b| b.group != ColliderGroup::Gripper && b.name == c.name)
            {
                return refuse(
                    format!("colliders[{i}].name"),
                    format!("'{}' is already a {} collider", b.name, group_name(b.group)),
                );
            }
            if let Some(b) = self
                .bodies
                .iter()
                .find(|b| b.group == ColliderGroup::Gripper && b.name == c.name)
                && given > now
                && b.timeline.iter().filter(|(t, _)| *t > now && *t < given).count() >= MAX_WAYPOINTS
            {
                return refuse(
                    format!("colliders[{i}]"),
                    format!("'{}' has {MAX_WAYPOINTS} waypoints pending already", c.name),
                );
            }
        }
        let (statics, mut old): (Vec<Rigid>, Vec<Rigid>) = std::mem::take(&mut self.bodies)
            .into_iter()
            .partition(|b| b.group != ColliderGroup::Gripper);
        let mut bodies = Vec::with_capacity(colliders.len() + statics.len());
        for c in colliders {
            let body = match old.iter().position(|b| b.name == c.name) {
                Some(k) => {
                    let mut b = old.swap_remove(k);
                    b.shape = RigidShape::new(&c.shape);
                    b.friction = c.friction;
                    // A pose for now or the past (a stream of current poses) is reached one
                    // message interval later (at most STREAM_SMOOTHING), so a stream at a steady
                    // rate moves the collider smoothly instead of in jumps; a future one is a
                    // waypoint for its time.
                    let at = if given > now {
                        given
                    } else {
                        now + (given - b.last_given).clamp(0.0, STREAM_SMOOTHING)
                    };
                    b.add_waypoint(now, at, c.pose);
                    b.last_given = given;
                    b
                }
                None => Rigid::new(c, now, given, ColliderGroup::Gripper),
            };
            bodies.push(body);
        }
        bodies.extend(statics);
        self.bodies = bodies;
        self.loads = vec![ColliderLoad::default(); self.bodies.len()];
        Ok(())
    }

    /// Removes the gripper's colliders (keeps the robot's and the static ones) and every
    /// friction anchor.
    pub fn reset(&mut self) {
        self.bodies.retain(|b| b.group != ColliderGroup::Gripper);
        for b in &mut self.bodies {
            b.anchors.clear();
        }
        self.loads = vec![ColliderLoad::default(); self.bodies.len()];
        self.springs.clear();
        self.active.clear();
        self.dropped = 0;
        self.touching.reset();
    }

    /// Vertex ids changed (fracture): anchors of points no longer on the surface go (carried
    /// points stay: tets keep their indices).
    pub fn retain_vertices(&mut self, surface: &[usize]) {
        for b in &mut self.bodies {
            b.anchors
                .retain(|(key, _)| key[0] == usize::MAX || key.iter().all(|v| surface.binary_search(v).is_ok()));
        }
    }

    /// The springs of the step from time `t` to `t + h`, for positions `x` and velocities
    /// `v` at `t`: every free surface vertex of `surface_vertices` (ascending) inside a
    /// collider, and, where a collider reaches into a triangle of `surface_triangles` none of
    /// whose vertices touches it (a corner or edge, or a sphere smaller than the mesh spacing,
    /// between vertices), the triangle's deepest point.
    #[allow(clippy::too_many_arguments)]
    pub fn springs(
        &mut self,
        params: &ContactParams,
        x: &[Vector3<f64>],
        v: &[Vector3<f64>],
        surface_vertices: &[usize],
        surface_triangles: &[[usize; 3]],
        carried: Option<Carried>,
        t: f64,
        h: f64,
    ) -> &[VertexSpring] {
        self.springs.clear();
        self.active.clear();
        self.dropped = 0;
        if self.bodies.is_empty() || surface_vertices.is_empty() {
            return &self.springs;
        }
        if let Some((points, tets, fixed)) = carried {
            self.carried_springs(params, x, v, points, tets, fixed, t, h);
            return &self.springs;
        }
        let corners = surface_triangles.iter().map(|t| t.map(|i| x[i]));
        match &mut self.triangles {
            Some((tris, bvh)) if tris.as_slice() == surface_triangles => bvh.update(corners),
            slot => *slot = Some((surface_triangles.to_vec(), TriangleBvh::new(corners))),
        }
        let built = self.triangles.take().expect("just built");
        let bvh = &built.1;
        let mut sc = std::mem::take(&mut self.scratch);
        sc.end_poses.clear();
        sc.free.clear();
        sc.free.resize(x.len(), false);
        for &i in surface_vertices {
            sc.free[i] = true;
        }
        sc.touches.clear();
        sc.touches.resize(x.len(), false);
        for bi in 0..self.bodies.len() {
            let (p0, p1) = (self.bodies[bi].pose_at(t), self.bodies[bi].pose_at(t + h));
            sc.end_poses.push(p1);
            let shape = self.bodies[bi].shape.clone();
            let (lo, hi) = shape.aabb(&p1);
            // Broad phase: the surface triangles whose boxes overlap the collider's; their free
            // vertices are the candidate vertices.
            let Scratch {
                hits,
                candidates,
                touching,
                seen,
                free,
                touches,
                ..
            } = &mut sc;
            bvh.overlapping(&lo, &hi, hits);
            candidates.clear();
            candidates.extend(hits.iter().flat_map(|&k| surface_triangles[k]).filter(|&i| free[i]));
            candidates.sort_unstable();
            candidates.dedup();
            touching.clear();
            for &i in candidates.iter() {
                if let Some(pen) = shape.penetration(&p1, &x[i], MIN_DEPTH) {
                    touching.push(i);
                    touches[i] = true;
                    self.add_spring(
                        params,
                        bi,
                        ([i; 4], [i; 4], [1.0, 0.0, 0.0, 0.0]),
                        &pen,
                        x,
                        v,
                        (&p0, &p1),
                        h,
                    );
                }
            }
            seen.clear();
            for &k in hits.iter() {
                let tri = surface_triangles[k];
                // A triangle with a vertex in contact is held by that vertex; one of fixed
                // vertices only cannot move.
                if tri.iter().any(|&i| touches[i]) || tri.iter().all(|&i| !free[i]) {
                    continue;
                }
                let corners = tri.map(|i| x[i]);
                if let Some((pen, weights)) = shape.triangle_penetration(&p1, &corners, MIN_DEPTH) {
                    let (key, weights) = canonical(&tri, weights);
                    if !seen.contains(&key) {
                        seen.push(key);
                        self.add_spring(params, bi, (key, key, weights), &pen, x, v, (&p0, &p1), h);
                    }
                }
            }
            for &i in touching.iter() {
                touches[i] = false;
            }
        }
        self.triangles = Some(built);
        self.limit_points(params.max_points, &mut sc);
        self.scratch = sc;
        &self.springs
    }

    /// Keeps the `max` deepest contact points (of equal depth, the earlier), in their order;
    /// the others are counted in [`Contacts::dropped`]. This bounds the work of a step whatever
    /// the colliders (64 boxes engulfing a body made 5,312 points).
    fn limit_points(&mut self, max: usize, sc: &mut Scratch) {
        let n = self.springs.len();
        self.dropped = n.saturating_sub(max);
        if self.dropped == 0 {
            return;
        }
        let active = &self.active;
        sc.order.clear();
        sc.order.extend(0..n);
        sc.order.select_nth_unstable_by(max - 1, |&a, &b| {
            active[b].depth.total_cmp(&active[a].depth).then(a.cmp(&b))
        });
        sc.keep.clear();
        sc.keep.resize(n, false);
        for &i in &sc.order[..max] {
            sc.keep[i] = true;
        }
        let keep = &sc.keep;
        let mut i = 0;
        self.springs.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        let mut i = 0;
        self.active.retain(|_| {
            i += 1;
            keep[i - 1]
        });
    }

    /// Contact points the last [`Contacts::springs`] and [`Contacts::self_springs`] found beyond
    /// the limit and left out.
    pub fn dropped(&self) -> usize {
        self.dropped + self.touching.dropped()
    }

    /// Appends the springs of the body's contact with itself (see the `touching` module) to the
    /// colliders' springs of [`Contacts::springs`], within what is left of `max_points`; returns
    /// all the springs of the step.
    pub fn self_springs(&mut self, params: &ContactParams, body: &BodyView) -> &[VertexSpring] {
        let budget = params.max_points.saturating_sub(self.springs.len());
        if params.self_contact {
            self.touching.springs(params, body, budget, &mut self.springs);
        } else {
            self.touching.reset();
        }
        &self.springs
    }

    /// Loads between objects (and of an object on itself) of the last step.
    pub fn pair_loads(&self) -> &[PairLoad] {
        self.touching.loads()
    }

    /// The springs of the step for carried points (see [`CarriedPoints`]): every carried
    /// point with a free vertex that is inside a collider. `tets` are the body's tets, `fixed`
    /// its vertices' fixed flags.
    #[allow(clippy::too_many_arguments)]
    fn carried_springs(
        &mut self,
        params: &ContactParams,
        x: &[Vector3<f64>],
        v: &[Vector3<f64>],
        points: &CarriedPoints,
        tets: &[[usize; 4]],
        fixed: &[bool],
        t: f64,
        h: f64,
    ) {
        let mut sc = std::mem::take(&mut self.scratch);
        sc.carried_x.clear();
        sc.carried_x
            .extend(points.tet.iter().zip(&points.weights).map(|(&k, w)| {
                let tet = tets[k as usize];
                (0..4).map(|a| x[tet[a]] * w[a]).sum::<Vector3<f64>>()
            }));
        let corners = points.triangles.iter().map(|t| t.map(|i| sc.carried_x[i]));
        match &mut self.triangles {
            Some((tris, bvh)) if tris.as_slice() == points.triangles.as_slice() => bvh.update(corners),
            slot => *slot = Some((points.triangles.clone(), TriangleBvh::new(corners))),
        }
        let built = self.triangles.take().expect("just built");
        sc.end_poses.clear();
        for bi in 0..self.bodies.len() {
            let (p0, p1) = (self.bodies[bi].pose_at(t), self.bodies[bi].pose_at(t + h));
            sc.end_poses.push(p1);
            let shape = self.bodies[bi].shape.clone();
            let (lo, hi) = shape.aabb(&p1);
            built.1.overlapping(&lo, &hi, &mut sc.hits);
            sc.candidates.clear();
            sc.candidates.extend(sc.hits.iter().flat_map(|&k| points.triangles[k]));
            sc.candidates.sort_unstable();
            sc.candidates.dedup();
            for &k in &sc.candidates {
                let tet = tets[points.tet[k] as usize];
                if tet.iter().all(|&i| fixed[i]) {
                    continue;
                }
                if let Some(pen) = shape.penetration(&p1, &sc.carried_x[k], MIN_DEPTH) {
                    let id = [usize::MAX, k, k, k];
                    self.add_spring(params, bi, (id, tet, points.weights[k]), &pen, x, v, (&p0, &p1), h);
                }
            }
        }
        self.triangles = Some(built);
        self.limit_points(params.max_points, &mut sc);
        self.scratch = sc;
    }

    /// The contact spring of the point `Σ w·x[vertices]` with identity `key` (for a point of
    /// the body's surface its `vertices`, sorted; a vertex is `[i; 4]` with weights
    /// `[1, 0, 0, 0]`) in collider `bi` moving from pose `p0` to `p1` over the step.
    #[allow(clippy::too_many_arguments)]
    fn add_spring(
        &mut self,
        params: &ContactParams,
        bi: usize,
        (key, vertices, weights): ([usize; 4], [usize; 4], [f64; 4]),
        pen: &Penetration,
        x: &[Vector3<f64>],
        v: &[Vector3<f64>],
        (p0, p1): (&Isometry3<f64>, &Isometry3<f64>),
        h: f64,
    ) {
        let ContactParams {
            stiffness: k,
            damping: d,
            friction: default_mu,
            ..
        } = *params;
        let b = &self.bodies[bi];
        let mu = if b.friction >= 0.0 { b.friction } else { default_mu };
        let point: Vector3<f64> = (0..4).map(|a| x[vertices[a]] * weights[a]).sum();
        let vp: Vector3<f64> = (0..4).map(|a| v[vertices[a]] * weights[a]).sum();
        let n = pen.normal;
        let nn = n * n.transpose();
        let tangent = Matrix3::identity() - nn;
        let fn0 = k * pen.depth;
        // The collider's velocity at the point: the motion of the material point of the
        // collider that is there now.
        let here = nalgebra::Point3::from(point);
        let w = (p1 * (p0.inverse() * here) - here) / h;
        let anchor_world = match b.anchors.binary_search_by_key(&key, |(k, _)| *k) {
            Ok(j) => p1 * nalgebra::Point3::from(b.anchors[j].1),
            Err(_) => nalgebra::Point3::from(pen.surface),
        };
        let delta = tangent * (point - anchor_world.coords);
        let limit = mu * fn0;
        let (force_t, stiff_t, damp, anchor) = if limit > 0.0 && delta.norm() * k <= limit {
            // Stick: a tangential spring to the anchor, damped in every direction.
            (
                -delta * k,
                tangent * k,
                Matrix3::identity() * d,
                Some((p1.inverse() * anchor_world).coords),
            )
        } else {
            // Slip: kinetic friction `μ·f_n` against the sliding velocity, made implicit as a
            // damper `η = μ·f_n / |v_t|` so that it cannot reverse the sliding within the step;
            // the anchor is re-placed after the step (see `finish_step`).
            let speed = (tangent * (vp - w)).norm().max(SLIP_SPEED);
            (
                Vector3::zeros(),
                Matrix3::zeros(),
                nn * d + tangent * (limit / speed),
                None,
            )
        };
        self.springs.push(VertexSpring {
            vertices,
            weights,
            force: n * fn0 + force_t,
            stiffness: nn * k + stiff_t,
            damping: damp,
            velocity: w,
        });
        self.active.push(Active {
            body: bi,
            key,
            normal: n,
            depth: pen.depth,
            anchor,
        });
    }

    /// After the step of length `h` succeeded with the springs of [`Contacts::springs`]:
    /// keeps the anchors of the points in contact and sums each collider's load.
    /// `x`, `v`: positions and velocities after the step.
    pub fn finish_step(&mut self, params: &ContactParams, x: &[Vector3<f64>], v: &[Vector3<f64>], h: f64) {
        self.loads.iter_mut().for_each(|l| *l = ColliderLoad::default());
        for b in &mut self.bodies {
            b.anchors.clear();
        }
        for (s, a) in self.springs.iter().zip(&self.active) {
            let f = s.force_after(h, v);
            let point: Vector3<f64> = (0..4).map(|k| x[s.vertices[k]] * s.weights[k]).sum();
            let end = &self.scratch.end_poses[a.body];
            let load = &mut self.loads[a.body];
            load.force -= f;
            load.torque += (point - end.translation.vector).cross(&-f);
            load.count += 1;
            let depth = a.depth - a.normal.dot(&s.point_velocity(v)) * h;
            load.max_penetration = load.max_penetration.max(depth);
            // After sliding, the anchor goes where the tangential spring gives the friction force
            // the step ended with (within the cone), so a stop turns into sticking without a jump.
            let anchor = a.anchor.unwrap_or_else(|| {
                let f_t = f - a.normal * a.normal.dot(&f);
                let at = point + a.normal * depth + f_t / params.stiffness;
                end.inverse_transform_point(&nalgebra::Point3::from(at)).coords
            });
            self.bodies[a.body].anchors.push((a.key, anchor));
        }
        for b in &mut self.bodies {
            b.anchors.sort_unstable_by_key(|(k, _)| *k);
        }
        let rigid = self.active.len();
        self.touching.finish_step(&self.springs[rigid..], v, h);
        self.springs.clear();
        self.active.clear();
    }
}
