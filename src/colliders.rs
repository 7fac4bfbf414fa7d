//! Colliders between their messages (`ductile_msgs/Collider`, `shape_msgs/SolidPrimitive`,
//! `ductile_msgs/ContactState`) and the core's [`Collider`]s, with the message-level checks
//! (frame, collider count, stamp, primitive type and its number of dimensions, unit
//! quaternion; the core checks the values); and builders of gripper messages for examples,
//! tests and benchmarks.

use crate::input::InputError;
use crate::msgs::{
    self, ColliderContact, ContactState, GripperState, Header, Point, Pose, Quaternion, SolidPrimitive, Time,
    Vector3 as MsgVector3, Wrench,
};
use ductile_core::{Collider, ColliderError, ColliderLoad, Shape, ShapeKind, Simulation};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// How far from 1 a message quaternion's norm may be.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

impl From<ColliderError> for InputError {
    fn from(e: ColliderError) -> Self {
        InputError {
            field: e.field,
            reason: e.reason,
        }
    }
}

/// The shape kind of a `SolidPrimitive` type, or why it is not supported.
pub fn shape_kind(r#type: u8) -> Result<ShapeKind, String> {
    match r#type {
        SolidPrimitive::BOX => Ok(ShapeKind::Box),
        SolidPrimitive::SPHERE => Ok(ShapeKind::Sphere),
        SolidPrimitive::CYLINDER => Ok(ShapeKind::Cylinder),
        t => {
            let name = match t {
                SolidPrimitive::CONE => "CONE",
                SolidPrimitive::PRISM => "PRISM",
                _ => "unknown",
            };
            Err(format!(
                "{t} ({name}) is not supported; use BOX (1), SPHERE (2) or CYLINDER (3)"
            ))
        }
    }
}

/// The `SolidPrimitive` type of a shape kind.
pub fn primitive_type(kind: ShapeKind) -> u8 {
    match kind {
        ShapeKind::Box => SolidPrimitive::BOX,
        ShapeKind::Sphere => SolidPrimitive::SPHERE,
        ShapeKind::Cylinder => SolidPrimitive::CYLINDER,
    }
}

/// A message pose as an isometry, if its quaternion is a unit one (then normalised).
pub fn pose_from_msg(p: &msgs::Pose) -> Result<Isometry3<f64>, String> {
    let o = &p.orientation;
    let norm = (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!("not a unit quaternion (norm {norm})"));
    }
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
    Ok(Isometry3::from_parts(
        Translation3::new(p.position.x, p.position.y, p.position.z),
        q,
    ))
}

/// The core colliders of collider messages (the core checks the values when they are applied).
pub fn from_msgs(colliders: &[msgs::Collider]) -> Result<Vec<Collider>, InputError> {
    let reject = |i: usize, field: &str, reason: String| InputError {
        field: format!("colliders[{i}].{field}"),
        reason,
    };
    colliders
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let kind = shape_kind(c.shape.r#type).map_err(|r| reject(i, "shape.type", r))?;
            let shape = Shape::new(kind, &c.shape.dimensions).map_err(|r| reject(i, "shape.dimensions", r))?;
            let pose = pose_from_msg(&c.pose).map_err(|r| reject(i, "pose.orientation", r))?;
            Ok(Collider {
                name: c.name.clone(),
                shape,
                pose,
                friction: c.friction,
            })
        })
        .collect()
}

/// The colliders of a `GripperState` and the time they are for [s] (0 = now), after the
/// message-level checks: frame, stamp, shape types, quaternions.
pub fn gripper_from_msg(msg: &GripperState, world_frame: &str) -> Result<(Vec<Collider>, f64), InputError> {
    let frame = &msg.header.frame_id;
    if !(frame.is_empty() || frame == world_frame) {
        return Err(InputError {
            field: "header.frame_id".into(),
            reason: format!("'{frame}' is not the world frame '{world_frame}' (leave it empty or use the world frame)"),
        });
    }
    if msg.colliders.len() > ductile_core::MAX_COLLIDERS {
        return Err(InputError {
            field: "colliders".into(),
            reason: format!(
                "{} colliders; at most {} are supported",
                msg.colliders.len(),
                ductile_core::MAX_COLLIDERS
            ),
        });
    }
    if msg.header.stamp.nanosec >= 1_000_000_000 {
        return Err(InputError {
            field: "header.stamp.nanosec".into(),
            reason: format!("{} is not below 1e9", msg.header.stamp.nanosec),
        });
    }
    Ok((from_msgs(&msg.colliders)?, msg.header.stamp.seconds()))
}

/// `~/contacts`: one entry per collider of `sim`, with what it felt over the last step.
pub fn contact_message(sim: &Simulation, header: Header) -> ContactState {
    let v = |v: &Vector3<f64>| MsgVector3 { x: v.x, y: v.y, z: v.z };
    ContactState {
        header,
        colliders: sim
            .collider_names()
            .zip(sim.collider_loads())
            .map(|(name, l): (&str, &ColliderLoad)| ColliderContact {
                name: name.to_string(),
                wrench: Wrench {
                    force: v(&l.force),
                    torque: v(&l.torque),
                },
                contact_count: l.count,
                max_penetration: l.max_penetration,
            })
            .collect(),
    }
}

/// An axis-aligned collider of `shape_msgs/SolidPrimitive` type `r#type` (BOX, SPHERE,
/// CYLINDER) and `dimensions`, centred on `centre` [m], with the node's default friction.
pub fn collider(name: &str, r#type: u8, dimensions: &[f64], centre: Vector3<f64>) -> msgs::Collider {
    msgs::Collider {
        name: name.into(),
        shape: SolidPrimitive {
            r#type,
            dimensions: dimensions.to_vec(),
            ..Default::default()
        },
        pose: Pose {
            position: Point {
                x: centre.x,
                y: centre.y,
                z: centre.z,
            },
            orientation: Quaternion {
                w: 1.0,
                ..Default::default()
            },
        },
        friction: -1.0,
    }
}

/// A `GripperState` of `colliders` for the time `stamp` [s] (0 = now), in the world frame.
pub fn gripper_state(stamp: f64, colliders: Vec<msgs::Collider>) -> GripperState {
    GripperState {
        header: Header {
            stamp: Time::from_seconds(stamp),
            frame_id: String::new(),
        },
        colliders,
    }
}

/// A parallel-jaw gripper: two box fingers (`left_finger` at −x, `right_finger` at +x) whose
/// inner faces are `opening` apart, centred on `centre`, axis-aligned. For examples, tests and
/// benchmarks that drive a grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParallelGripper {
    /// Finger box size [m] (x = thickness).
    pub finger: Vector3<f64>,
    /// Friction coefficient of both fingers (negative = `contact.friction`).
    pub friction: f64,
}

impl ParallelGripper {
    /// The fingers' `GripperState` for the time `stamp` [s] (0 = now).
    pub fn state(&self, stamp: f64, centre: Vector3<f64>, opening: f64) -> GripperState {
        let f = self.finger;
        let finger = |name: &str, side: f64| msgs::Collider {
            friction: self.friction,
            ..collider(
                name,
                SolidPrimitive::BOX,
                &[f.x, f.y, f.z],
                centre + Vector3::x() * (side * 0.5 * (opening + f.x)),
            )
        };
        gripper_state(stamp, vec![finger("left_finger", -1.0), finger("right_finger", 1.0)])
    }

    /// The grasp the example program drives, for an object whose bounding box is `[lo, hi]`:
    /// fingers 0.4 × 0.75 × 0.75 of its size facing each other along x, `friction`; as
    /// waypoints, open 1 cm clear of its sides now, touching them at `t0 + 0.5 s`, closed by
    /// `squeeze` of its width at `t0 + 0.8 s`, and lifted by `lift` at `t0 + 1.8 s`.
    pub fn grasp(
        lo: Vector3<f64>,
        hi: Vector3<f64>,
        t0: f64,
        lift: f64,
        squeeze: f64,
        friction: f64,
    ) -> (Self, Vec<GripperState>) {
        let (centre, size) = ((lo + hi) / 2.0, hi - lo);
        let g = ParallelGripper {
            finger: Vector3::new(0.4 * size.x, 0.75 * size.y, 0.75 * size.z),
            friction,
        };
        let closed = size.x * (1.0 - squeeze);
        let plan = vec![
            g.state(0.0, centre, size.x + 0.02),
            g.state(t0 + 0.5, centre, size.x),
            g.state(t0 + 0.8, centre, closed),
            g.state(t0 + 1.8, centre + Vector3::z() * lift, closed),
        ];
        (g, plan)
    }
}

/// Bounding box `(min, max)` of a `DeformedMesh`'s positions.
pub fn mesh_bounds(m: &msgs::DeformedMesh) -> (Vector3<f64>, Vector3<f64>) {
    m.positions.chunks_exact(3).fold(
        (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
        |(lo, hi), p| {
            let p = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            (lo.inf(&p), hi.sup(&p))
        },
    )
}
