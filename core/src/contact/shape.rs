//! Collider shapes, and the one place where parry's glam types meet the core's nalgebra types.

use nalgebra::{Isometry3, Unit, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::contact;
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, Shape as ParryShape, Triangle};
use std::sync::Arc;

/// The kinds of collider shape, with the number of dimensions each takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    Box,
    Sphere,
    Cylinder,
}

impl ShapeKind {
    pub const ALL: [ShapeKind; 3] = [ShapeKind::Box, ShapeKind::Sphere, ShapeKind::Cylinder];

    /// `box`, `sphere` or `cylinder`.
    pub fn name(self) -> &'static str {
        match self {
            ShapeKind::Box => "box",
            ShapeKind::Sphere => "sphere",
            ShapeKind::Cylinder => "cylinder",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// How many dimensions the shape takes: box `[x, y, z]`, sphere `[radius]`, cylinder
    /// `[height, radius]`.
    pub fn dimensions(self) -> usize {
        match self {
            ShapeKind::Box => 3,
            ShapeKind::Sphere => 1,
            ShapeKind::Cylinder => 2,
        }
    }
}

/// A collider's shape in its own frame, with the `shape_msgs/SolidPrimitive` conventions: a box
/// of full sizes centred on the origin, a sphere about the origin, a cylinder along its z axis
/// centred on the origin [m]; and, for URDF collision elements, a capsule (a cylinder of
/// `length` along z with hemispherical caps, centred on the origin) and a convex hull.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box { size: Vector3<f64> },
    Sphere { radius: f64 },
    Cylinder { height: f64, radius: f64 },
    Capsule { length: f64, radius: f64 },
    Convex(Arc<ConvexHull>),
}

/// Corners and the triangles joining them (indices into the corners).
pub type Triangles = (Vec<Vector3<f64>>, Vec<[u32; 3]>);

/// A convex hull: its corners and outward (counter-clockwise) triangles [m].
#[derive(Debug, Clone)]
pub struct ConvexHull {
    pub points: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    polyhedron: ConvexPolyhedron,
}

impl PartialEq for ConvexHull {
    fn eq(&self, other: &Self) -> bool {
        self.points == other.points && self.triangles == other.triangles
    }
}

/// Least thickness (relative to its size) of a hull that is a solid.
const MIN_HULL_THICKNESS: f64 = 1e-3;

impl ConvexHull {
    /// The convex hull of `points` [m], or why there is none: a non-finite point, fewer than
    /// four points, or points that are flat or on a line (thinner than 1/1000 of their size).
    pub fn of(points: &[Vector3<f64>]) -> Result<Self, String> {
        if let Some(p) = points.iter().find(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(format!("a point is not finite: {:?}", [p.x, p.y, p.z]));
        }
        if points.len() < 4 {
            return Err(format!("{} points; a solid hull needs at least 4", points.len()));
        }
        let (lo, hi) = points.iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let size = (hi - lo).norm();
        // The thinnest extent: the smallest singular value of the centred points.
        let centre = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
        let cov = points.iter().fold(nalgebra::Matrix3::zeros(), |m, p| {
            m + (p - centre) * (p - centre).transpose()
        }) / points.len() as f64;
        let thin = cov.symmetric_eigenvalues().min().max(0.0).sqrt();
        if size.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || thin < MIN_HULL_THICKNESS * size {
            return Err(format!(
                "the points are flat or on a line (thickness {thin:.3e} m across a size of {size:.3e} m)"
            ));
        }
        let pts: Vec<Vector> = points.iter().map(to_parry).collect();
        // parry may assert on degenerate input it does not foresee: caught, never unwound
        // further.
        let hull = std::panic::catch_unwind(|| parry3d_f64::transformation::try_convex_hull(&pts))
            .map_err(|_| "the hull could not be built from these points".to_string())?
            .map_err(|e| format!("the hull could not be built: {e:?}"))?;
        let polyhedron = ConvexPolyhedron::from_convex_mesh(hull.0.clone(), &hull.1)
            .ok_or_else(|| "the hull is not a closed convex solid".to_string())?;
        Ok(ConvexHull {
            points: hull.0.into_iter().map(from_parry).collect(),
            triangles: hull.1,
            polyhedron,
        })
    }
}

impl Shape {
    /// The shape of `kind` with `dimensions` in the order of [`ShapeKind::dimensions`]; an
    /// error says how many it needs. Values are checked by [`crate::Collider::validate`].
    pub fn new(kind: ShapeKind, dimensions: &[f64]) -> Result<Self, String> {
        let d = dimensions;
        if d.len() != kind.dimensions() {
            return Err(format!(
                "{} needs {} dimensions, got {}",
                kind.name().to_uppercase(),
                kind.dimensions(),
                d.len()
            ));
        }
        Ok(match kind {
            ShapeKind::Box => Shape::Box {
                size: Vector3::new(d[0], d[1], d[2]),
            },
            ShapeKind::Sphere => Shape::Sphere { radius: d[0] },
            ShapeKind::Cylinder => Shape::Cylinder {
                height: d[0],
                radius: d[1],
            },
        })
    }

    /// The dimensions in the order of [`ShapeKind::dimensions`] (a capsule's: length and
    /// radius; a hull's: its size along x, y and z).
    pub fn dimensions(&self) -> Vec<f64> {
        match self {
            Shape::Box { size } => vec![size.x, size.y, size.z],
            Shape::Sphere { radius } => vec![*radius],
            Shape::Cylinder { height, radius } => vec![*height, *radius],
            Shape::Capsule { length, radius } => vec![*length, *radius],
            Shape::Convex(h) => {
                let (lo, hi) = h.points.iter().fold(
                    (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
                    |(lo, hi), p| (lo.inf(p), hi.sup(p)),
                );
                (hi - lo).iter().copied().collect()
            }
        }
    }

    /// The surface as triangles in the shape's frame, for drawing a capsule or hull
    /// (`visualization_msgs` has no marker of either): corners and outward triangles. `None`
    /// for the shapes a marker draws itself.
    pub fn triangles(&self) -> Option<Triangles> {
        match self {
            Shape::Capsule { length, radius } => {
                let (v, t) = Capsule::new_z(0.5 * length, *radius).to_trimesh(16, 8);
                Some((v.into_iter().map(from_parry).collect(), t))
            }
            Shape::Convex(h) => Some((h.points.clone(), h.triangles.clone())),
            _ => None,
        }
    }

    /// The farthest a point of the shape is from its origin [m].
    pub fn reach(&self) -> f64 {
        match self {
            Shape::Box { size } => 0.5 * size.norm(),
            Shape::Sphere { radius } => *radius,
            Shape::Cylinder { height, radius } => (0.25 * height * height + radius * radius).sqrt(),
            Shape::Capsule { length, radius } => 0.5 * length + radius,
            Shape::Convex(h) => h.points.iter().map(|p| p.norm()).fold(0.0, f64::max),
        }
    }
}

/// The distance from each of `points` to the triangles (`vertices`, `faces`), through parry's
/// tree of them; `None` if parry refuses the triangles.
pub(crate) fn distances_to_triangles(
    vertices: &[Vector3<f64>],
    faces: &[[usize; 3]],
    points: &[Vector3<f64>],
) -> Option<Vec<f64>> {
    use parry3d_f64::query::PointQuery;
    let mesh = parry3d_f64::shape::TriMesh::new(
        vertices.iter().map(to_parry).collect(),
        faces.iter().map(|f| f.map(|v| v as u32)).collect(),
    )
    .ok()?;
    Some(
        points
            .iter()
            .map(|p| mesh.distance_to_local_point(to_parry(p), false))
            .collect(),
    )
}

fn to_parry(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn pose_to_parry(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation.quaternion();
    Pose::from_parts(to_parry(&p.translation.vector), Rotation::from_xyzw(q.i, q.j, q.k, q.w))
}

/// A [`Shape`] in parry (parry's cylinder runs along y, hence the fixed local rotation).
#[derive(Debug, Clone)]
pub(crate) struct RigidShape {
    kind: Kind,
    /// Pose of parry's shape in the collider's frame.
    local: Isometry3<f64>,
}

#[derive(Debug, Clone)]
enum Kind {
    Box(Cuboid),
    Sphere(Ball),
    Cylinder(Cylinder),
    Capsule(Capsule),
    Convex(ConvexPolyhedron),
}

/// Where a point lies inside a shape: the nearest surface point and the outward unit normal
/// there (world frame), and the depth [m].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Penetration {
    pub surface: Vector3<f64>,
    pub normal: Vector3<f64>,
    pub depth: f64,
}

impl RigidShape {
    pub(crate) fn new(s: &Shape) -> Self {
        let (kind, local) = match s {
            Shape::Box { size } => (
                Kind::Box(Cuboid::new(Vector::new(0.5 * size.x, 0.5 * size.y, 0.5 * size.z))),
                Isometry3::identity(),
            ),
            Shape::Sphere { radius } => (Kind::Sphere(Ball::new(*radius)), Isometry3::identity()),
            Shape::Cylinder { height, radius } => (
                Kind::Cylinder(Cylinder::new(0.5 * height, *radius)),
                Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2),
            ),
            Shape::Capsule { length, radius } => (
                Kind::Capsule(Capsule::new_z(0.5 * length, *radius)),
                Isometry3::identity(),
            ),
            Shape::Convex(h) => (Kind::Convex(h.polyhedron.clone()), Isometry3::identity()),
        };
        RigidShape { kind, local }
    }

    fn shape(&self) -> &dyn ParryShape {
        match &self.kind {
            Kind::Box(s) => s,
            Kind::Sphere(s) => s,
            Kind::Cylinder(s) => s,
            Kind::Capsule(s) => s,
            Kind::Convex(s) => s,
        }
    }

    /// World-frame bounding box `(min, max)` at the collider pose `pose`.
    pub(crate) fn aabb(&self, pose: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let a = self.shape().compute_aabb(&pose_to_parry(&(pose * self.local)));
        (from_parry(a.mins), from_parry(a.maxs))
    }

    /// The penetration of `point` into the shape at `pose`, if it is inside by more than
    /// `min_depth`.
    pub(crate) fn penetration(
        &self,
        pose: &Isometry3<f64>,
        point: &Vector3<f64>,
        min_depth: f64,
    ) -> Option<Penetration> {
        let proj = self
            .shape()
            .project_point(&pose_to_parry(&(pose * self.local)), to_parry(point), false);
        if !proj.is_inside {
            return None;
        }
        let surface = from_parry(proj.point);
        let (normal, depth) = Unit::try_new_and_get(surface - point, 0.0)?;
        (depth > min_depth).then_some(Penetration {
            surface,
            normal: normal.into_inner(),
            depth,
        })
    }

    /// How far a collider at `pose` reaches into the triangle `corners` (world frame): the
    /// triangle's deepest point, as barycentric weights of the corners, with the collider's
    /// surface point and outward normal there, if deeper than `min_depth`.
    pub(crate) fn triangle_penetration(
        &self,
        pose: &Isometry3<f64>,
        corners: &[Vector3<f64>; 3],
        min_depth: f64,
    ) -> Option<(Penetration, [f64; 3])> {
        let tri = Triangle::new(to_parry(&corners[0]), to_parry(&corners[1]), to_parry(&corners[2]));
        let c = contact(
            &Pose::IDENTITY,
            &tri,
            &pose_to_parry(&(pose * self.local)),
            self.shape(),
            0.0,
        )
        .ok()??;
        let depth = -c.dist;
        let normal = from_parry(c.normal2);
        // NaN fails both comparisons: such a contact is dropped.
        if depth.is_nan() || depth <= min_depth || (normal.norm() - 1.0).abs() > 1e-6 {
            return None;
        }
        let weights = barycentric(corners, &from_parry(c.point1))?;
        Some((
            Penetration {
                surface: from_parry(c.point2),
                normal,
                depth,
            },
            weights,
        ))
    }
}

/// Barycentric weights of `p` (a point of the triangle's plane) in the triangle, clamped to
/// the triangle; `None` for a degenerate triangle.
fn barycentric(c: &[Vector3<f64>; 3], p: &Vector3<f64>) -> Option<[f64; 3]> {
    let (e1, e2, d) = (c[1] - c[0], c[2] - c[0], p - c[0]);
    let (a, b, cc) = (e1.dot(&e1), e1.dot(&e2), e2.dot(&e2));
    let den = a * cc - b * b;
    if den.is_nan() || den <= 0.0 {
        return None;
    }
    let (p1, p2) = (e1.dot(&d), e2.dot(&d));
    let v = ((cc * p1 - b * p2) / den).max(0.0);
    let w = ((a * p2 - b * p1) / den).max(0.0);
    let u = (1.0 - v - w).max(0.0);
    let s = u + v + w;
    Some([u / s, v / s, w / s])
}

/// parry's bounding-volume hierarchy over triangles: the indices of those whose bounding box
/// overlaps a box.
#[derive(Debug, Clone)]
pub(crate) struct TriangleBvh(parry3d_f64::partitioning::Bvh);

fn triangle_aabb(t: &[Vector3<f64>; 3]) -> Aabb {
    let (lo, hi) = (t[0].inf(&t[1]).inf(&t[2]), t[0].sup(&t[1]).sup(&t[2]));
    Aabb::new(to_parry(&lo), to_parry(&hi))
}

impl TriangleBvh {
    pub(crate) fn new(triangles: impl Iterator<Item = [Vector3<f64>; 3]>) -> Self {
        let leaves: Vec<Aabb> = triangles.map(|t| triangle_aabb(&t)).collect();
        TriangleBvh(parry3d_f64::partitioning::Bvh::from_leaves(
            parry3d_f64::partitioning::BvhBuildStrategy::Binned,
            &leaves,
        ))
    }

    /// Moves the triangles (the same ones, in the same order, as built) and refits the tree.
    pub(crate) fn update(&mut self, triangles: impl Iterator<Item = [Vector3<f64>; 3]>) {
        for (i, t) in triangles.enumerate() {
            self.0.update_partially_if_present(triangle_aabb(&t), i as u32, 0.0);
        }
        self.0.refit_without_opt();
    }

    /// Puts the leaf indices whose box overlaps `[min, max]` in `hits` (ascending).
    pub(crate) fn overlapping(&self, min: &Vector3<f64>, max: &Vector3<f64>, hits: &mut Vec<usize>) {
        let b = Aabb::new(to_parry(min), to_parry(max));
        hits.clear();
        hits.extend(self.0.intersect_aabb(&b).map(|i| i as usize));
        hits.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn primitive(kind: ShapeKind, dimensions: &[f64]) -> RigidShape {
        RigidShape::new(&Shape::new(kind, dimensions).unwrap())
    }

    #[test]
    fn shapes_follow_the_solid_primitive_conventions() {
        let at = Isometry3::translation(1.0, 2.0, 3.0);
        let p = |x: f64, y: f64, z: f64| Vector3::new(1.0 + x, 2.0 + y, 3.0 + z);
        // BOX dimensions are full sizes: [0.1, 0.02, 0.04] reaches 0.05 along x.
        let b = primitive(ShapeKind::Box, &[0.1, 0.02, 0.04]);
        let pen = b.penetration(&at, &p(0.049, 0.0, 0.0), 0.0).unwrap();
        assert!((pen.depth - 0.001).abs() < 1e-12 && (pen.normal - Vector3::x()).norm() < 1e-12);
        assert!(b.penetration(&at, &p(0.0, 0.011, 0.0), 0.0).is_none());
        let (lo, hi) = b.aabb(&at);
        assert!((lo - p(-0.05, -0.01, -0.02)).norm() < 1e-12 && (hi - p(0.05, 0.01, 0.02)).norm() < 1e-12);
        // CYLINDER [height, radius] stands along its z axis (parry's runs along y).
        let c = primitive(ShapeKind::Cylinder, &[0.1, 0.01]);
        let pen = c.penetration(&at, &p(0.0, 0.0, 0.048), 0.0).unwrap();
        assert!((pen.depth - 0.002).abs() < 1e-12 && (pen.normal - Vector3::z()).norm() < 1e-12);
        assert!(c.penetration(&at, &p(0.0, 0.02, 0.0), 0.0).is_none());
        let pen = c.penetration(&at, &p(0.0, 0.009, 0.0), 0.0).unwrap();
        assert!((pen.normal - Vector3::y()).norm() < 1e-12);
        // Turned 90° about x, the cylinder lies along y.
        let lying = at * Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        assert!(c.penetration(&lying, &p(0.0, 0.04, 0.0), 0.0).is_some());
        assert!(c.penetration(&lying, &p(0.0, 0.0, 0.04), 0.0).is_none());
        // SPHERE [radius].
        let s = primitive(ShapeKind::Sphere, &[0.02]);
        let pen = s.penetration(&at, &p(0.0, 0.0, -0.015), 0.0).unwrap();
        assert!((pen.depth - 0.005).abs() < 1e-12 && (pen.normal + Vector3::z()).norm() < 1e-12);
        // A triangle the sphere reaches into, though none of its corners is inside.
        let tri = [p(-0.05, -0.05, 0.019), p(0.05, -0.05, 0.019), p(0.0, 0.05, 0.019)];
        let (pen, w) = s.triangle_penetration(&at, &tri, 0.0).unwrap();
        assert!((pen.depth - 0.001).abs() < 1e-9 && (pen.normal - Vector3::z()).norm() < 1e-9);
        let deepest: Vector3<f64> = (0..3).map(|a| tri[a] * w[a]).sum();
        assert!((deepest - p(0.0, 0.0, 0.019)).norm() < 1e-9);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
