//! The colliders: what a user gives ([`Collider`], checked by [`Collider::validate`]) and what
//! the contact stage keeps of each ([`Rigid`]: its parry shape, pose timeline and friction
//! anchors).

use super::shape::{RigidShape, Shape};
use super::{MAX_COLLIDER_DISTANCE, MAX_COLLIDER_NAME, MAX_COLLIDER_SIZE, MAX_COLLIDERS};
use nalgebra::{Isometry3, Vector3};

/// A kinematic rigid collider: a shape at a pose, with its friction.
#[derive(Debug, Clone, PartialEq)]
pub struct Collider {
    /// Unique among the colliders of a scene.
    pub name: String,
    pub shape: Shape,
    /// Pose of the shape's frame in the world frame.
    pub pose: Isometry3<f64>,
    /// Coulomb friction coefficient [-]; negative = `contact.friction`.
    pub friction: f64,
}

/// Why a collider was refused: the offending field (`colliders[i].…`) and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ColliderError {
    pub field: String,
    pub reason: String,
}

pub(super) fn refuse<T>(field: String, reason: String) -> Result<T, ColliderError> {
    Err(ColliderError { field, reason })
}

impl Collider {
    /// Checks colliders: count, unique names, positive finite dimensions no larger than
    /// [`MAX_COLLIDER_SIZE`], finite positions within [`MAX_COLLIDER_DISTANCE`] of the origin,
    /// finite friction.
    pub fn validate(colliders: &[Collider]) -> Result<(), ColliderError> {
        if colliders.len() > MAX_COLLIDERS {
            return refuse(
                "colliders".into(),
                format!("{} colliders; at most {MAX_COLLIDERS} are supported", colliders.len()),
            );
        }
        for (i, c) in colliders.iter().enumerate() {
            let f = |name: &str| format!("colliders[{i}].{name}");
            if c.name.is_empty() {
                return refuse(f("name"), "empty; every collider needs a unique name".into());
            }
            if c.name.len() > MAX_COLLIDER_NAME {
                return refuse(
                    f("name"),
                    format!("{} bytes; at most {MAX_COLLIDER_NAME}", c.name.len()),
                );
            }
            if colliders[..i].iter().any(|o| o.name == c.name) {
                return refuse(f("name"), format!("'{}' is used by an earlier collider", c.name));
            }
            let d = c.shape.dimensions();
            if let Some(j) = d
                .iter()
                .position(|x| !(x.is_finite() && *x > 0.0 && *x <= MAX_COLLIDER_SIZE))
            {
                return refuse(
                    format!("colliders[{i}].shape.dimensions[{j}]"),
                    format!("{} m must be finite, > 0 and <= {MAX_COLLIDER_SIZE} m", d[j]),
                );
            }
            let p = c.pose.translation.vector;
            if !p.iter().all(|x| x.is_finite()) {
                return refuse(f("pose.position"), format!("not finite: {:?}", [p.x, p.y, p.z]));
            }
            if p.norm() > MAX_COLLIDER_DISTANCE {
                return refuse(
                    f("pose.position"),
                    format!(
                        "{:?} is more than {MAX_COLLIDER_DISTANCE} m from the origin",
                        [p.x, p.y, p.z]
                    ),
                );
            }
            if !c.pose.rotation.coords.iter().all(|x| x.is_finite()) {
                return refuse(f("pose.orientation"), "not finite".into());
            }
            if !c.friction.is_finite() {
                return refuse(
                    f("friction"),
                    format!("{} is not finite (negative = contact.friction)", c.friction),
                );
            }
        }
        Ok(())
    }
}

/// Where a collider comes from, which decides what replaces it: a gripper message replaces
/// the gripper's, the scene's parameters the static ones, the robot's description the robot's
/// (whose poses follow its frames, [`Contacts::move_robot`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColliderGroup {
    Gripper,
    Robot,
    Static,
}

/// One collider: its shape, friction, pose timeline and friction anchors.
#[derive(Debug, Clone)]
pub(super) struct Rigid {
    pub(super) name: String,
    /// The shape as given, and as parry sees it.
    pub(super) given: Shape,
    pub(super) shape: RigidShape,
    /// Negative = `contact.friction`.
    pub(super) friction: f64,
    /// `(time, pose)`, ascending in time; the pose holds before the first and after the last.
    pub(super) timeline: Vec<(f64, Isometry3<f64>)>,
    /// The time the last pose message was for (its stamp, or its arrival if unstamped).
    pub(super) last_given: f64,
    /// Contact point (a vertex `[i; 3]`, or a triangle's sorted vertices) and its friction
    /// anchor in the collider's frame, sorted by point (rebuilt each step in place).
    pub(super) anchors: Vec<([usize; 4], Vector3<f64>)>,
    pub(super) group: ColliderGroup,
}

impl Rigid {
    /// A collider at its pose from time `time` on; `given`: the time its pose is for.
    pub(super) fn new(c: &Collider, time: f64, given: f64, group: ColliderGroup) -> Self {
        Rigid {
            name: c.name.clone(),
            given: c.shape.clone(),
            shape: RigidShape::new(&c.shape),
            friction: c.friction,
            timeline: vec![(time, c.pose)],
            last_given: given,
            anchors: Vec::new(),
            group,
        }
    }

    pub(super) fn pose_at(&self, t: f64) -> Isometry3<f64> {
        let tl = &self.timeline;
        let k = tl.partition_point(|(ti, _)| *ti <= t);
        if k == 0 {
            return tl[0].1;
        }
        if k == tl.len() {
            return tl[k - 1].1;
        }
        let ((t0, p0), (t1, p1)) = (&tl[k - 1], &tl[k]);
        p0.lerp_slerp(p1, (t - t0) / (t1 - t0))
    }

    /// Adds the waypoint `(at, pose)` given at time `now` (`at >= now`): the pose at `now`
    /// starts the motion, later waypoints at or after `at` are replaced.
    pub(super) fn add_waypoint(&mut self, now: f64, at: f64, pose: Isometry3<f64>) {
        let current = self.pose_at(now);
        self.timeline.retain(|(t, _)| *t > now && *t < at);
        self.timeline.insert(0, (now, current));
        if at > now {
            self.timeline.push((at, pose));
        } else {
            self.timeline[0].1 = pose;
        }
    }
}

pub(super) fn group_name(g: ColliderGroup) -> &'static str {
    match g {
        ColliderGroup::Gripper => "gripper",
        ColliderGroup::Robot => "robot (URDF)",
        ColliderGroup::Static => "static",
    }
}
