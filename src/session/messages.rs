//! The output messages of a session's state: `~/mesh`, `~/stress_markers`, `~/contacts`.

use super::{ObjectIndex, ObjectOutputs, Outputs, Session};
use crate::colliders::contact_message;
use crate::msgs::{
    ColliderContact, ColorRGBA, ContactState, DeformedMesh, Header, Marker, MarkerArray, Point, Pose, Quaternion, Time,
    Vector3 as MsgVector3, Wrench,
};
use ductile_core::{ColliderGroup, Shape};
use nalgebra::{Isometry3, Vector3};

/// A user's surface as carried: its vertex positions and interpolated vertex values.
pub type Carried = (Vec<Vector3<f64>>, Vec<f64>);

impl Session {
    /// `~/contacts` for the last step, if there is any collider or attachment or the objects
    /// are named: one entry per collider, then one per attachment (`attachment/NAME`: the
    /// force and torque it exerts on its frame, its vertex count, and the farthest a vertex is
    /// from its place as `max_penetration`), then, with named objects, one per pair of objects in contact
    /// (`a|b`, the force on `a` from `b`; `a|a` for an object touching itself, the force on the
    /// touching points), ascending by pair.
    pub fn contact_message(&self) -> Option<ContactState> {
        let named = self.named();
        if self.sim.collider_names().next().is_none() && !named && self.attachments.is_empty() {
            return None;
        }
        let mut m = contact_message(&self.sim, self.header());
        let v = |v: &Vector3<f64>| MsgVector3 { x: v.x, y: v.y, z: v.z };
        m.colliders.extend(self.attachments.iter().map(|a| ColliderContact {
            name: format!("attachment/{}", a.name),
            wrench: Wrench {
                force: v(&a.load.force),
                torque: v(&a.load.torque),
            },
            contact_count: a.load.count,
            max_penetration: a.load.max_penetration,
        }));
        if named {
            let name = |o: u32| self.objects.get(o as usize).map_or("", |o| o.name.as_str());
            m.colliders
                .extend(self.sim.pair_loads().iter().map(|l| ColliderContact {
                    name: format!("{}|{}", name(l.a), name(l.b)),
                    wrench: Wrench {
                        force: MsgVector3 {
                            x: l.force.x,
                            y: l.force.y,
                            z: l.force.z,
                        },
                        torque: MsgVector3::default(),
                    },
                    contact_count: l.count,
                    max_penetration: l.max_penetration,
                }));
        }
        Some(m)
    }

    /// The output messages of the current state, as the node publishes them and replay writes
    /// them: `~/mesh`; `~/stress_markers` if `markers` gives the colormap range (see
    /// [`Session::markers_message`]); `~/contacts` if there is any collider. `None` if a value is
    /// not finite (the core never accepts a non-finite state: this guards the conversions).
    pub fn outputs(&mut self, markers: Option<(f64, f64)>) -> Option<Outputs> {
        let vm = self.vertex_von_mises();
        let index = self.object_index();
        let contacts = self.contact_message();
        let wrenches = contacts.iter().flat_map(|c| &c.colliders).flat_map(|c| {
            let (f, t) = (&c.wrench.force, &c.wrench.torque);
            [f.x, f.y, f.z, t.x, t.y, t.z, c.max_penetration]
        });
        // Each user's surface as carried, once for ~/surface and ~/stress_markers.
        let carried: Vec<Option<Carried>> = (0..self.objects.len())
            .map(|k| self.carried_surface_of(k, &vm))
            .collect();
        let objects: Vec<ObjectOutputs> = carried
            .iter()
            .enumerate()
            .map(|(k, c)| ObjectOutputs {
                mesh: self.object_mesh_message(&vm, &index, k),
                surface: c.as_ref().and_then(|c| self.surface_message_of(k, c)),
            })
            .collect();
        let values = objects.iter().flat_map(|o| {
            let mesh = o.mesh.positions.iter().chain(&o.mesh.von_mises);
            let surface = o.surface.iter().flat_map(|s| s.positions.iter().chain(&s.von_mises));
            mesh.chain(surface)
        });
        let finite = values.into_iter().all(|x| x.is_finite()) && wrenches.into_iter().all(f64::is_finite);
        finite.then(|| Outputs {
            markers: markers.map(|(lo, hi)| self.markers_of(&vm, &index, &carried, lo, hi)),
            objects,
            contacts,
        })
    }

    /// The first object's user's surface as carried (see [`Session::surface_message_of`]).
    pub fn surface_message(&self, carried: &Carried) -> Option<DeformedMesh> {
        self.surface_message_of(0, carried)
    }

    /// Object `k`'s user's surface as the body carries it, when it was meshed from one:
    /// `~/surface` (positions and triangles of the user's file, placed; von Mises stress
    /// interpolated from the embedding tet's vertices, never below 0; `tets` empty), from its
    /// [`Session::carried_surface_of`].
    pub fn surface_message_of(&self, k: usize, (positions, stress): &Carried) -> Option<DeformedMesh> {
        let s = self.objects.get(k)?.surface.as_ref()?;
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

    /// The first object's user's surface as carried (see [`Session::carried_surface_of`]).
    pub fn carried_surface(&self, von_mises: &[f64]) -> Option<Carried> {
        self.carried_surface_of(0, von_mises)
    }

    /// Object `k`'s user's surface as the body carries it now, with `von_mises` (per body
    /// vertex) interpolated to its vertices; `None` without a user's surface.
    pub fn carried_surface_of(&self, k: usize, von_mises: &[f64]) -> Option<Carried> {
        let s = self.objects.get(k)?.surface.as_ref()?;
        Some(s.carried(self.sim.mesh(), self.sim.positions(), von_mises))
    }

    /// The first object's user's surface, placed in the world, and its embedding in the body
    /// (if any).
    pub fn surface(&self) -> Option<&crate::config::EmbeddedSurface> {
        self.surface_of(0)
    }

    /// Object `k`'s user's surface (if any).
    pub fn surface_of(&self, k: usize) -> Option<&crate::config::EmbeddedSurface> {
        self.objects.get(k)?.surface.as_ref()
    }

    pub(super) fn header(&self) -> Header {
        let t = self.ros_time_ns(self.time()).max(0);
        Header {
            stamp: Time {
                sec: (t / 1_000_000_000).min(i32::MAX as i64) as i32,
                nanosec: (t % 1_000_000_000) as u32,
            },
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

    /// Object `k`'s `~/mesh` (`~/NAME/mesh`): its vertices, boundary triangles and tets, by
    /// its own indices (see [`Session::object_index`]), and their stress.
    pub fn object_mesh_message(&self, von_mises: &[f64], index: &ObjectIndex, k: usize) -> DeformedMesh {
        if self.objects.len() == 1 {
            return self.mesh_message(von_mises);
        }
        let (x, own) = (self.sim.positions(), &index.vertices[k]);
        let local = |v: &usize| index.local[*v].1;
        let tets = self.sim.mesh().tets();
        DeformedMesh {
            header: self.header(),
            topology_version: self.topology_version,
            positions: own
                .iter()
                .flat_map(|&v| [x[v].x as f32, x[v].y as f32, x[v].z as f32])
                .collect(),
            surface_triangles: self
                .sim
                .surface()
                .iter()
                .filter(|f| index.local[f[0]].0 as usize == k)
                .flatten()
                .map(local)
                .collect(),
            tets: index.tets[k].iter().flat_map(|&t| tets[t].iter().map(local)).collect(),
            von_mises: own.iter().map(|&v| von_mises[v] as f32).collect(),
        }
    }

    /// The `~/mesh` message of the whole body for the current state and its per-vertex stress.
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
        let index = self.object_index();
        let mut carried = vec![carried.cloned()];
        carried.resize(self.objects.len(), None);
        self.markers_of(von_mises, &index, &carried, lo, hi)
    }

    /// `~/stress_markers` with one stress marker per object (namespace: its name; `stress` for
    /// the unnamed object), each drawn from `carried[k]` when it has a user's surface, then the
    /// colliders. With `hi <= lo` the range is automatic over all objects.
    fn markers_of(
        &mut self,
        von_mises: &[f64],
        index: &ObjectIndex,
        carried: &[Option<Carried>],
        lo: f64,
        hi: f64,
    ) -> MarkerArray {
        let drawn: Vec<Drawn> = (0..self.objects.len())
            .map(|k| match (&carried[k], &self.objects[k].surface) {
                (Some((x, stress)), Some(s)) => (x.as_slice(), stress.as_slice(), s.marker_triangles.clone()),
                _ => (
                    self.sim.positions(),
                    von_mises,
                    self.sim
                        .surface()
                        .iter()
                        .filter(|f| index.local[f[0]].0 as usize == k)
                        .copied()
                        .collect(),
                ),
            })
            .collect();
        let all = drawn
            .iter()
            .flat_map(|(_, stress, tri)| tri.iter().flatten().map(|&v| stress[v]));
        let (lo, hi) = stress_range(all, lo, hi);
        let mut markers: Vec<Marker> = drawn
            .iter()
            .zip(&self.objects)
            .map(|((x, stress, triangles), o)| {
                let ns = if o.name.is_empty() { "stress" } else { o.name.as_str() };
                self.stress_marker(ns, x, stress, triangles, lo, hi)
            })
            .collect();
        markers.extend(self.collider_markers());
        MarkerArray { markers }
    }

    fn collider_markers(&mut self) -> Vec<Marker> {
        let header = self.header();
        let placed: Vec<(String, Shape, Isometry3<f64>, bool)> = self
            .sim
            .colliders_now()
            .map(|(n, s, p, g)| (n.to_string(), s.clone(), p, g == ColliderGroup::Static))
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
            let mut points = Vec::new();
            let (r#type, scale) = match &shape {
                Shape::Box { size } => (Marker::CUBE, *size),
                Shape::Sphere { radius } => (Marker::SPHERE, Vector3::repeat(2.0 * radius)),
                // RViz's cylinder runs along its z, as the collider's does.
                Shape::Cylinder { height, radius } => {
                    (Marker::CYLINDER, Vector3::new(2.0 * radius, 2.0 * radius, *height))
                }
                // A capsule or a mesh's hull: its triangles in the collider's frame.
                Shape::Capsule { .. } | Shape::Convex(_) => {
                    let (corners, triangles) = shape.triangles().unwrap_or_default();
                    points = triangles
                        .iter()
                        .flatten()
                        .map(|&k| {
                            let c = corners[k as usize];
                            Point { x: c.x, y: c.y, z: c.z }
                        })
                        .collect();
                    (Marker::TRIANGLE_LIST, Vector3::repeat(1.0))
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
                points,
                ..Default::default()
            });
        }
        markers
    }

    /// A deformed surface (`triangles` of the points `x`) coloured by `stress` over `[lo, hi]`.
    fn stress_marker(
        &self,
        ns: &str,
        x: &[Vector3<f64>],
        stress: &[f64],
        triangles: &[[usize; 3]],
        lo: f64,
        hi: f64,
    ) -> Marker {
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
        Marker {
            header: self.header(),
            ns: ns.into(),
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

/// What one object's stress marker is drawn from: positions, per-vertex stress, triangles.
type Drawn<'a> = (&'a [Vector3<f64>], &'a [f64], Vec<[usize; 3]>);
