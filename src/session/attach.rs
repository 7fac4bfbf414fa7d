//! Attachments: vertices of an object held by a moving frame — a cable end in a hand, a cloth
//! corner pinned to a link, an object screwed to a flange. The vertices of a region (a box or a
//! sphere in the frame) or a list follow the frame from where they were when attached, each
//! held by a zero-length spring to its place on the frame, in the implicit step's matrix (so
//! a stiff one is stable): given stiffness and damping, or stiff (the vertex's mass over the
//! time step squared, times [`STIFF`], critically damped). The reaction each attachment
//! exerts is reported in `~/contacts` as `attachment/NAME`.

use super::Session;
use crate::config::{ConfigError, Params};
use crate::input::{InputError, reject};
use crate::msgs::Attachment as AttachMsg;
use crate::tf::TfError;
use ductile_core::{ColliderLoad, VertexSpring};
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// A stiff attachment's spring per vertex, in units of its mass over the time step squared:
/// a vertex carrying a load `f` sits `f·h²/(STIFF·m)` from its place.
pub const STIFF: f64 = 100.0;
/// Most attachments at once, and the largest stiffness [N/m] and damping [N s/m] given.
pub const MAX_ATTACHMENTS: usize = 64;
pub const MAX_STIFFNESS: f64 = 1e9;

/// One attachment.
#[derive(Debug, Clone)]
pub struct Held {
    pub name: String,
    pub frame: String,
    /// Body vertex ids, ascending, and each one's place in the frame.
    pub vertices: Vec<usize>,
    local: Vec<Vector3<f64>>,
    /// Per vertex.
    stiffness: Vec<f64>,
    damping: Vec<f64>,
    /// The frame's pose at the end of the last step (for the places' velocity).
    last: Isometry3<f64>,
    /// What it exerted on the frame over the last step (force, torque about the frame's
    /// origin; `count` = vertices; `max_penetration` = the largest distance of a vertex from
    /// its place [m]).
    pub load: ColliderLoad,
}

impl Session {
    /// The attachments, in the order made.
    pub fn attachments(&self) -> &[Held] {
        &self.attachments
    }

    /// The pose of `frame` in the world at simulation time `t`: a TF frame at the lookup time
    /// the robot's colliders use (see `follow_frames`), or a collider.
    fn holder_pose(&self, frame: &str, t: f64) -> Result<Isometry3<f64>, TfError> {
        if let Some(p) = self.sim.collider_pose(frame, t) {
            return Ok(p);
        }
        let stamp = self.frames.lookup_time(self.ros_time_ns(t));
        match self.frames.tf.lookup(&self.world_frame, frame, Some(stamp)) {
            Ok((p, _)) => Ok(p),
            Err(TfError::Future { .. } | TfError::Past { .. }) => {
                self.frames.tf.lookup_nearest(&self.world_frame, frame, stamp)
            }
            Err(e) => Err(e),
        }
    }

    /// Attaches (see [`AttachMsg`]); returns how many vertices it holds. A refusal changes
    /// nothing.
    pub fn attach(&mut self, m: &AttachMsg) -> Result<usize, InputError> {
        if m.name.is_empty() || m.name.len() > ductile_core::MAX_COLLIDER_NAME {
            return reject(
                "name",
                format!("must be 1 to {} bytes", ductile_core::MAX_COLLIDER_NAME),
            );
        }
        if self.attachments.iter().any(|a| a.name == m.name) {
            return reject("name", format!("'{}' is attached already (detach it first)", m.name));
        }
        if self.attachments.len() >= MAX_ATTACHMENTS {
            return reject("name", format!("{MAX_ATTACHMENTS} attachments are held already"));
        }
        for (field, x) in [("stiffness", m.stiffness), ("damping", m.damping)] {
            if !x.is_finite() || x > MAX_STIFFNESS || (field == "stiffness" && x < 0.0) {
                return reject(
                    field,
                    format!(
                        "{x} must be finite and at most {MAX_STIFFNESS}{}",
                        if field == "stiffness" {
                            ", >= 0 (0 = stiff)"
                        } else {
                            " (negative = critical)"
                        }
                    ),
                );
            }
        }
        let object = self.object_named(&m.object)?;
        let now = self.time();
        let frame = crate::tf::frame_name(&m.frame).to_string();
        let pose = self.holder_pose(&frame, now).map_err(|e| InputError {
            field: "frame".into(),
            reason: format!(
                "'{frame}' is neither a collider nor a frame with a transform to '{}': {e}",
                self.world_frame
            ),
        })?;
        let index = self.object_index();
        let own = &index.vertices[object];
        let x = self.sim.positions();
        let fixed = self.sim.fixed();
        let vertices: Vec<usize> = match m.region {
            AttachMsg::BOX | AttachMsg::SPHERE => {
                let kind = if m.region == AttachMsg::BOX { "BOX" } else { "SPHERE" };
                let need = if m.region == AttachMsg::BOX { 3 } else { 1 };
                if m.dimensions.len() != need
                    || !m
                        .dimensions
                        .iter()
                        .all(|d| d.is_finite() && *d > 0.0 && *d <= ductile_core::MAX_COLLIDER_SIZE)
                {
                    return reject(
                        "dimensions",
                        format!(
                            "{kind} takes {need} sizes in (0, {}] m, got {:?}",
                            ductile_core::MAX_COLLIDER_SIZE,
                            m.dimensions
                        ),
                    );
                }
                let region = pose
                    * pose_of(&m.pose).map_err(|r| InputError {
                        field: "pose".into(),
                        reason: r,
                    })?;
                let inverse = region.inverse();
                let inside = |p: &Vector3<f64>| {
                    let l = inverse * Point3::from(*p);
                    if m.region == AttachMsg::BOX {
                        (0..3).all(|a| l[a].abs() <= 0.5 * m.dimensions[a])
                    } else {
                        l.coords.norm() <= m.dimensions[0]
                    }
                };
                own.iter().copied().filter(|&v| inside(&x[v])).collect()
            }
            AttachMsg::VERTICES => {
                if m.vertices.len() > own.len() {
                    return reject(
                        "vertices",
                        format!("{} ids; the object has {} vertices", m.vertices.len(), own.len()),
                    );
                }
                let mut out = Vec::with_capacity(m.vertices.len());
                for &v in &m.vertices {
                    if v < 0 || v as usize >= own.len() {
                        return reject(
                            "vertices",
                            format!("{v} is out of range (the object has {} vertices)", own.len()),
                        );
                    }
                    out.push(own[v as usize]);
                }
                out.sort_unstable();
                out.dedup();
                out
            }
            r => return reject("region", format!("{r} is not BOX (0), SPHERE (1) or VERTICES (2)")),
        };
        if vertices.is_empty() {
            return reject("region", "holds no vertex of the object");
        }
        if let Some(&v) = vertices.iter().find(|&&v| fixed[v]) {
            return reject(
                "region",
                format!("catches vertex {} which is fixed (mesh.fixed_*)", index.local[v].1),
            );
        }
        if let Some((a, &v)) = self.attachments.iter().find_map(|a| {
            vertices
                .iter()
                .find(|v| a.vertices.binary_search(v).is_ok())
                .map(|v| (a, v))
        }) {
            return reject(
                "region",
                format!("vertex {} is held by attachment '{}' already", index.local[v].1, a.name),
            );
        }
        let h = self.sim.params().time_step;
        let masses = self.sim.masses();
        let stiffness: Vec<f64> = vertices
            .iter()
            .map(|&v| {
                if m.stiffness > 0.0 {
                    m.stiffness
                } else {
                    STIFF * masses[v] / (h * h)
                }
            })
            .collect();
        let damping: Vec<f64> = vertices
            .iter()
            .zip(&stiffness)
            .map(|(&v, k)| {
                if m.damping >= 0.0 {
                    m.damping
                } else {
                    2.0 * (k * masses[v]).sqrt()
                }
            })
            .collect();
        let inverse = pose.inverse();
        let local = vertices
            .iter()
            .map(|&v| (inverse * Point3::from(x[v])).coords)
            .collect();
        let n = vertices.len();
        self.attachments.push(Held {
            name: m.name.clone(),
            frame,
            vertices,
            local,
            stiffness,
            damping,
            last: pose,
            load: ColliderLoad::default(),
        });
        self.input_changed = true;
        Ok(n)
    }

    /// Frees attachment `name` ("" = all); returns how many were freed.
    pub fn detach(&mut self, name: &str) -> Result<usize, InputError> {
        let before = self.attachments.len();
        if name.is_empty() {
            self.attachments.clear();
        } else {
            self.attachments.retain(|a| a.name != name);
            if self.attachments.len() == before {
                let names: Vec<&str> = self.attachments.iter().map(|a| a.name.as_str()).collect();
                return reject(
                    "name",
                    format!("'{name}' is not attached (attached: [{}])", names.join(", ")),
                );
            }
        }
        self.input_changed = true;
        Ok(before - self.attachments.len())
    }

    /// The attachments' springs for the step from now to now + h: each vertex pulled to its
    /// place on the frame at the step's end, damped relative to the place's velocity. A frame
    /// whose pose is not known keeps its last one.
    pub(super) fn attachment_springs(&mut self) -> Vec<VertexSpring> {
        let (now, h) = (self.time(), self.sim.params().time_step);
        let mut springs = Vec::new();
        let ends: Vec<Isometry3<f64>> = self
            .attachments
            .iter()
            .map(|a| {
                // A pose that is not known, or far beyond any collider, leaves the place where it
                // was: the springs never pull a vertex off to a unit mistake.
                self.holder_pose(&a.frame, now + h)
                    .ok()
                    .filter(|p| p.translation.vector.norm() <= ductile_core::MAX_COLLIDER_DISTANCE)
                    .unwrap_or(a.last)
            })
            .collect();
        let x = self.sim.positions();
        for (a, end) in self.attachments.iter_mut().zip(ends) {
            for (k, &v) in a.vertices.iter().enumerate() {
                let place = (end * Point3::from(a.local[k])).coords;
                let velocity = (place - (a.last * Point3::from(a.local[k])).coords) / h;
                springs.push(VertexSpring {
                    vertices: [v; 4],
                    weights: [1.0, 0.0, 0.0, 0.0],
                    force: (place - x[v]) * a.stiffness[k],
                    stiffness: Matrix3::identity() * a.stiffness[k],
                    damping: Matrix3::identity() * a.damping[k],
                    velocity,
                });
            }
            a.last = end;
        }
        springs
    }

    /// What each attachment exerted over the step just taken with `springs` (from
    /// [`Session::attachment_springs`], in order).
    pub(super) fn attachment_loads(&mut self, springs: &[VertexSpring]) {
        let h = self.sim.params().time_step;
        let (x, v) = (self.sim.positions(), self.sim.velocities());
        let mut k = 0;
        for a in &mut self.attachments {
            let mut load = ColliderLoad {
                count: a.vertices.len() as u32,
                ..Default::default()
            };
            let origin = a.last.translation.vector;
            for (j, &vx) in a.vertices.iter().enumerate() {
                // The spring pulls the vertex with f; the vertex pulls the frame with −f.
                let f = -springs[k].force_after(h, v);
                load.force += f;
                load.torque += (x[vx] - origin).cross(&f);
                let place = (a.last * Point3::from(a.local[j])).coords;
                load.max_penetration = load.max_penetration.max((x[vx] - place).norm());
                k += 1;
            }
            a.load = load;
        }
    }
}

fn pose_of(p: &crate::msgs::Pose) -> Result<Isometry3<f64>, String> {
    let t = [p.position.x, p.position.y, p.position.z];
    if !t
        .iter()
        .all(|x| x.is_finite() && x.abs() <= ductile_core::MAX_COLLIDER_DISTANCE)
    {
        return Err(format!(
            "position {t:?} must be finite, within {} m",
            ductile_core::MAX_COLLIDER_DISTANCE
        ));
    }
    crate::colliders::pose_from_msg(p)
}

/// The attachments of the parameters `attachments.*`, checked for their counts and shapes
/// (the rest is checked when each is made, once its frame has a transform).
pub fn attachments_from_params(p: &Params) -> Result<Vec<AttachMsg>, ConfigError> {
    let names = p.string_array("attachments.names")?;
    let frames = p.string_array("attachments.frames")?;
    let shapes = p.string_array("attachments.shapes")?;
    let dims = p.f64s("attachments.dimensions")?;
    let poses = p.f64s("attachments.poses")?;
    let stiffness = p.f64s("attachments.stiffness")?;
    let objects = p.string_array("attachments.objects")?;
    let invalid = |key: &str, message: String| ConfigError::Invalid {
        key: key.into(),
        message,
    };
    let n = names.len();
    for (key, len, optional) in [
        ("attachments.frames", frames.len(), false),
        ("attachments.shapes", shapes.len(), false),
        ("attachments.stiffness", stiffness.len(), true),
        ("attachments.objects", objects.len(), true),
    ] {
        if len != n && !(optional && len == 0) {
            return Err(invalid(
                key,
                format!(
                    "{len} values for {n} attachments; one each{}",
                    if optional { ", or none" } else { "" }
                ),
            ));
        }
    }
    if poses.len() != 7 * n {
        return Err(invalid(
            "attachments.poses",
            format!("{} values for {n} attachments; 7 each (x y z qx qy qz qw)", poses.len()),
        ));
    }
    let mut out = Vec::with_capacity(n);
    let mut at = 0;
    for i in 0..n {
        let (region, count) = match shapes[i].as_str() {
            "box" => (AttachMsg::BOX, 3),
            "sphere" => (AttachMsg::SPHERE, 1),
            other => {
                return Err(invalid(
                    "attachments.shapes",
                    format!("[{i}] '{other}' is not box or sphere"),
                ));
            }
        };
        let Some(d) = dims.get(at..at + count) else {
            return Err(invalid(
                "attachments.dimensions",
                format!(
                    "{} values are too few: attachment {i} ('{}') needs {count} from index {at}",
                    dims.len(),
                    names[i]
                ),
            ));
        };
        at += count;
        let q = &poses[7 * i..7 * i + 7];
        out.push(AttachMsg {
            name: names[i].clone(),
            object: objects.get(i).cloned().unwrap_or_default(),
            frame: frames[i].clone(),
            region,
            pose: crate::msgs::Pose {
                position: crate::msgs::Point {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                },
                orientation: crate::msgs::Quaternion {
                    x: q[3],
                    y: q[4],
                    z: q[5],
                    w: q[6],
                },
            },
            dimensions: d.to_vec(),
            vertices: vec![],
            stiffness: stiffness.get(i).copied().unwrap_or(0.0),
            damping: -1.0,
        });
    }
    if at != dims.len() {
        return Err(invalid(
            "attachments.dimensions",
            format!("{} values; the shapes take {at}", dims.len()),
        ));
    }
    Ok(out)
}

impl Session {
    /// Makes the attachments of the parameters whose frames have come, and places the static
    /// colliders given in frames that have; each outcome with the attachment's or collider's
    /// name. One whose frame has not come waits.
    pub(super) fn place_pending(&mut self) -> Vec<(String, Result<usize, InputError>)> {
        let mut out = Vec::new();
        for m in std::mem::take(&mut self.pending_attachments) {
            match self.attach(&m) {
                Err(e) if e.field == "frame" => self.pending_attachments.push(m),
                r => out.push((format!("attachment '{}'", m.name), r)),
            }
        }
        if !self.pending_statics.is_empty() {
            let mut placed = false;
            for (frame, c) in std::mem::take(&mut self.pending_statics) {
                match self.frames.tf.lookup(&self.world_frame, &frame, None) {
                    Ok((pose, _)) => {
                        let mut c = c;
                        c.pose = pose * c.pose;
                        self.placed_statics.push(c);
                        placed = true;
                    }
                    Err(_) => self.pending_statics.push((frame, c)),
                }
            }
            if placed {
                let all = self.placed_statics.clone();
                let r = self
                    .sim
                    .set_static_colliders(&all)
                    .map(|()| all.len())
                    .map_err(InputError::from);
                out.push(("static colliders".into(), r));
            }
        }
        out
    }
}
