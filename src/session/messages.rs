//! The output messages of a session's state: `~/mesh`, `~/stress_markers`, `~/contacts`.

use super::{Outputs, Session};
use crate::colliders::contact_message;
use crate::msgs::{
    ColorRGBA, ContactState, DeformedMesh, Header, Marker, MarkerArray, Point, Pose, Quaternion, Time,
    Vector3 as MsgVector3,
};
use ductile_core::Shape;
use nalgebra::{Isometry3, Vector3};

/// A user's surface as carried: its vertex positions and interpolated vertex values.
pub type Carried = (Vec<Vector3<f64>>, Vec<f64>);

impl Session {
    /// `~/contacts` for the last step, if there is any collider.
    pub fn contact_message(&self) -> Option<ContactState> {
        self.sim
            .collider_names()
            .next()
            .is_some()
            .then(|| contact_message(&self.sim, self.header()))
    }

    /// The output messages of the current state, as the node publishes them and replay writes
    /// them: `~/mesh`; `~/stress_markers` if `markers` gives the colormap range (see
    /// [`Session::markers_message`]); `~/contacts` if there is any collider. `None` if a value is
    /// not finite (the core never accepts a non-finite state: this guards the conversions).
    pub fn outputs(&mut self, markers: Option<(f64, f64)>) -> Option<Outputs> {
        let vm = self.vertex_von_mises();
        let mesh = self.mesh_message(&vm);
        let contacts = self.contact_message();
        let wrenches = contacts.iter().flat_map(|c| &c.colliders).flat_map(|c| {
            let (f, t) = (&c.wrench.force, &c.wrench.torque);
            [f.x, f.y, f.z, t.x, t.y, t.z, c.max_penetration]
        });
        // The user's surface as carried, once for ~/surface and ~/stress_markers.
        let carried = self.carried_surface(&vm);
        let surface = carried.as_ref().and_then(|c| self.surface_message(c));
        let surface_values = surface.iter().flat_map(|s| s.positions.iter().chain(&s.von_mises));
        let finite = mesh.positions.iter().chain(&mesh.von_mises).all(|x| x.is_finite())
            && surface_values.into_iter().all(|x| x.is_finite())
            && wrenches.into_iter().all(f64::is_finite);
        finite.then(|| Outputs {
            markers: markers.map(|(lo, hi)| self.markers_message(&vm, carried.as_ref(), lo, hi)),
            mesh,
            surface,
            contacts,
        })
    }

    /// The user's surface as the body carries it, when it was meshed from one: `~/surface`
    /// (positions and triangles of the user's file, placed; von Mises stress interpolated from
    /// the embedding tet's vertices, never below 0; `tets` empty), from its
    /// [`Session::carried_surface`].
    pub fn surface_message(&self, (positions, stress): &Carried) -> Option<DeformedMesh> {
        let s = self.surface.as_ref()?;
        Some(DeformedMesh {
            header: self.header(),
            topology_version: 0,
            positions: positions
                .iter()
                .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            surface_triangles: s.surface.triangles().iter().flatten().map(|&i| i as u32).collect(),
            tets: Vec::new(),
            von_mises: stress.iter().map(|&x| x as f32).collect(),
        })
    }

    /// The user's surface as the body carries it now, with `von_mises` (per body vertex)
    /// interpolated to its vertices; `None` without a user's surface.
    pub fn carried_surface(&self, von_mises: &[f64]) -> Option<Carried> {
        let s = self.surface.as_ref()?;
        Some(s.carried(self.sim.mesh(), self.sim.positions(), von_mises))
    }

    /// The user's surface, placed in the world, and its embedding in the body (if any).
    pub fn surface(&self) -> Option<&crate::config::EmbeddedSurface> {
        self.surface.as_ref()
    }

    pub(super) fn header(&self) -> Header {
        Header {
            stamp: Time::from_seconds(self.time()),
            frame_id: self.world_frame.clone(),
        }
    }

    /// Per-vertex von Mises stress [Pa] of the current state (brings the element rotations
    /// up to the current positions first).
    pub fn vertex_von_mises(&mut self) -> Vec<f64> {
        self.sim.update_rotations();
        let vm = self.sim.tet_von_mises();
        self.sim.vertex_average(&vm)
    }

    /// The `~/mesh` message for the current state and its per-vertex stress.
    pub fn mesh_message(&self, von_mises: &[f64]) -> DeformedMesh {
        let flat = |idx: &mut dyn Iterator<Item = usize>| idx.map(|i| i as u32).collect::<Vec<u32>>();
        DeformedMesh {
            header: self.header(),
            topology_version: self.topology_version,
            positions: self
                .sim
                .positions()
                .iter()
                .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            surface_triangles: flat(&mut self.sim.surface().iter().flatten().copied()),
            tets: flat(&mut self.sim.mesh().tets().iter().flatten().copied()),
            von_mises: von_mises.iter().map(|&s| s as f32).collect(),
        }
    }

    /// The `~/stress_markers` message: the deformed surface as one TRIANGLE_LIST coloured by
    /// von Mises stress (viridis) over `[lo, hi]`; `hi <= lo` = automatic (0 to the maximum
    /// on the surface); then, in namespace `colliders`, one translucent CUBE, SPHERE or CYLINDER
    /// per collider at its pose (gripper blue, static grey; each keeps its id while it exists),
    /// and a DELETE for each collider gone since the last message.
    /// With a user's surface, `carried` is its [`Session::carried_surface`], drawn instead of
    /// the body's boundary.
    pub fn markers_message(&mut self, von_mises: &[f64], carried: Option<&Carried>, lo: f64, hi: f64) -> MarkerArray {
        let mut m = self.stress_marker(von_mises, carried, lo, hi);
        m.markers.extend(self.collider_markers());
        m
    }

    fn collider_markers(&mut self) -> Vec<Marker> {
        let header = self.header();
        let placed: Vec<(String, Shape, Isometry3<f64>, bool)> = self
            .sim
            .colliders_now()
            .map(|(n, s, p, st)| (n.to_string(), s, p, st))
            .collect();
        let mut markers = Vec::with_capacity(placed.len());
        let gone: Vec<String> = self
            .collider_markers
            .keys()
            .filter(|k| !placed.iter().any(|(n, ..)| n == *k))
            .cloned()
            .collect();
        for name in gone {
            let id = self.collider_markers.remove(&name).expect("listed");
            markers.push(Marker {
                header: header.clone(),
                ns: "colliders".into(),
                id,
                action: Marker::DELETE,
                ..Default::default()
            });
        }
        for (name, shape, pose, is_static) in placed {
            let id = match self.collider_markers.get(&name) {
                Some(&id) => id,
                None => {
                    self.last_marker_id += 1;
                    self.collider_markers.insert(name, self.last_marker_id);
                    self.last_marker_id
                }
            };
            let (r#type, scale) = match shape {
                Shape::Box { size } => (Marker::CUBE, size),
                Shape::Sphere { radius } => (Marker::SPHERE, Vector3::repeat(2.0 * radius)),
                // RViz's cylinder runs along its z, as the collider's does.
                Shape::Cylinder { height, radius } => {
                    (Marker::CYLINDER, Vector3::new(2.0 * radius, 2.0 * radius, height))
                }
            };
            let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
            let grey = if is_static { 0.6 } else { 0.35 };
            markers.push(Marker {
                header: header.clone(),
                ns: "colliders".into(),
                id,
                r#type,
                action: Marker::ADD,
                pose: Pose {
                    position: Point { x: t.x, y: t.y, z: t.z },
                    orientation: Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                },
                scale: MsgVector3 {
                    x: scale.x,
                    y: scale.y,
                    z: scale.z,
                },
                color: ColorRGBA {
                    r: grey as f32,
                    g: if is_static { 0.6 } else { 0.55 },
                    b: if is_static { 0.6 } else { 0.9 },
                    a: 0.4,
                },
                ..Default::default()
            });
        }
        markers
    }

    /// The deformed surface coloured by stress: the user's surface when the body was meshed
    /// from one, else the body's boundary.
    fn stress_marker(&self, von_mises: &[f64], carried: Option<&Carried>, lo: f64, hi: f64) -> MarkerArray {
        let (x, stress, triangles): (&[Vector3<f64>], &[f64], &[[usize; 3]]) = match (carried, &self.surface) {
            (Some((x, stress)), Some(s)) => (x, stress, s.surface.triangles()),
            _ => (self.sim.positions(), von_mises, self.sim.surface()),
        };
        let (lo, hi) = stress_range(triangles.iter().flatten().map(|&v| stress[v]), lo, hi);
        let mut points = Vec::with_capacity(triangles.len() * 3);
        let mut colors = Vec::with_capacity(triangles.len() * 3);
        for &v in triangles.iter().flatten() {
            points.push(Point {
                x: x[v].x,
                y: x[v].y,
                z: x[v].z,
            });
            colors.push(colormap((stress[v] - lo) / (hi - lo)));
        }
        MarkerArray {
            markers: vec![Marker {
                header: self.header(),
                ns: "stress".into(),
                id: 0,
                r#type: Marker::TRIANGLE_LIST,
                action: Marker::ADD,
                pose: Pose {
                    position: Point::default(),
                    orientation: Quaternion {
                        w: 1.0,
                        ..Default::default()
                    },
                },
                scale: MsgVector3 { x: 1.0, y: 1.0, z: 1.0 },
                color: ColorRGBA {
                    r: 1.0,
                    g: 1.0,
                    b: 1.0,
                    a: 1.0,
                },
                points,
                colors,
                ..Default::default()
            }],
        }
    }
}

/// The colormap range: `[lo, hi]` if `hi > lo`, else `[0, max(values)]` (or `[0, 1]` when
/// every value is 0).
pub fn stress_range(values: impl Iterator<Item = f64>, lo: f64, hi: f64) -> (f64, f64) {
    if hi > lo {
        return (lo, hi);
    }
    let max = values.fold(0.0, f64::max);
    (0.0, if max > 0.0 { max } else { 1.0 })
}

/// Viridis (perceptually uniform) at `t`, clamped to `[0, 1]`; opaque.
pub fn colormap(t: f64) -> ColorRGBA {
    let c = colorous::VIRIDIS.eval_continuous(if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 });
    ColorRGBA {
        r: c.r as f32 / 255.0,
        g: c.g as f32 / 255.0,
        b: c.b as f32 / 255.0,
        a: 1.0,
    }
}
