//! The linearised springs by which contact acts on the body during a step.

use nalgebra::{Matrix3, Vector3};

/// A spring acting during a time step on a point of the body that moves with up to four
/// vertices (`Σ weights[a]·x[vertices[a]]`: a vertex, a point of a surface triangle, or a point
/// carried by a tet, such as a vertex of a user's surface),
/// linearised at the start of the step (penalty contact): at the end of the step it pushes
/// the point with `force − stiffness·(x_{n+1} − x_n) − damping·(v_{n+1} − velocity)`, shared by
/// the vertices in proportion to their weights. The implicit step includes `stiffness` and
/// `damping` in its matrix (stable for any stiffness); the explicit step applies
/// `force − damping·(v_n − velocity)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexSpring {
    pub vertices: [usize; 4],
    /// Barycentric weights summing to 1 (a vertex spring is `[1, 0, 0, 0]`); a carried point
    /// just outside its tet has small negative ones.
    pub weights: [f64; 4],
    /// [N] force at the start of the step.
    pub force: Vector3<f64>,
    /// [N/m] symmetric positive semi-definite.
    pub stiffness: Matrix3<f64>,
    /// [N·s/m] symmetric positive semi-definite.
    pub damping: Matrix3<f64>,
    /// [m/s] velocity the damping is relative to (the collider's, at the point).
    pub velocity: Vector3<f64>,
}

impl VertexSpring {
    /// The point's velocity when the vertices move with `v`.
    pub fn point_velocity(&self, v: &[Vector3<f64>]) -> Vector3<f64> {
        (0..4).map(|a| v[self.vertices[a]] * self.weights[a]).sum()
    }

    /// The force it exerted over a step of length `h` that ended with vertex velocities `v`
    /// (the point moved by `h·v_point`), as the implicit step applied it.
    pub fn force_after(&self, h: f64, v: &[Vector3<f64>]) -> Vector3<f64> {
        let vp = self.point_velocity(v);
        self.force - self.stiffness * (vp * h) - self.damping * (vp - self.velocity)
    }
}
