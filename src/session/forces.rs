//! Applied forces: an `AppliedForce` checked and put in its slot (the vertices near its point,
//! on the object it names), and forces released when fracture leaves them on small pieces.

use super::*;

impl Session {
    /// Validates and applies an `AppliedForce` (between steps).
    pub fn apply_force(&mut self, msg: &AppliedForce) -> Result<ForceChange, InputError> {
        let r = self.apply_force_inner(msg);
        if matches!(
            r,
            Ok(ForceChange::Set { .. }) | Ok(ForceChange::Removed { existed: true, .. })
        ) {
            self.input_changed = true;
        }
        r
    }

    fn apply_force_inner(&mut self, msg: &AppliedForce) -> Result<ForceChange, InputError> {
        if !frame_ok(&msg.header.frame_id, &self.world_frame) {
            return reject(
                "header.frame_id",
                format!(
                    "'{}' is not the world frame '{}' (leave it empty or use the world frame)",
                    msg.header.frame_id, self.world_frame
                ),
            );
        }
        if !finite3(&msg.force) {
            return reject(
                "force",
                format!("not finite: {:?}", [msg.force.x, msg.force.y, msg.force.z]),
            );
        }
        let force = Vector3::new(msg.force.x, msg.force.y, msg.force.z);
        if force == Vector3::zeros() {
            let existed = self.slots.remove(&msg.id).is_some();
            return Ok(ForceChange::Removed { id: msg.id, existed });
        }
        if force.norm() > self.max_force {
            return reject(
                "force",
                format!(
                    "magnitude {:.6e} N exceeds input.max_force = {} N",
                    force.norm(),
                    self.max_force
                ),
            );
        }
        let Some(duration) = msg.duration.seconds() else {
            return reject("duration.nanosec", format!("{} is not below 1e9", msg.duration.nanosec));
        };
        if duration < 0.0 {
            return reject("duration", format!("{duration} s is negative (0 = until replaced)"));
        }
        let object = self.object_named(&msg.object)?;
        let index = self.object_index();
        let own = &index.vertices[object];
        let n = own.len();
        let vertices = match msg.vertex {
            v if v < -1 => return reject("vertex", format!("{v} is not a vertex id (use -1 to choose by point)")),
            v if v >= 0 => {
                let v = v as usize;
                if v >= n {
                    return reject("vertex", format!("{v} is out of range (the mesh has {n} vertices)"));
                }
                if self.sim.fixed()[own[v]] {
                    return reject("vertex", format!("{v} is fixed; a force on it would have no effect"));
                }
                vec![own[v]]
            }
            _ => self.vertices_near(&msg.point, msg.radius, object, &index)?,
        };
        if !self.slots.contains_key(&msg.id) && self.slots.len() >= MAX_FORCE_SLOTS {
            return reject(
                "id",
                format!("{MAX_FORCE_SLOTS} force slots are in use; remove one first"),
            );
        }
        let h = self.sim.params().time_step;
        let steps_left = (duration > 0.0).then(|| ((duration / h) * (1.0 - 1e-12)).ceil().max(1.0) as u64);
        let per_vertex = force / vertices.len() as f64;
        let replaced = self
            .slots
            .insert(
                msg.id,
                ForceSlot {
                    vertices: vertices.clone(),
                    per_vertex,
                    steps_left,
                },
            )
            .is_some();
        Ok(ForceChange::Set {
            id: msg.id,
            vertices,
            replaced,
        })
    }

    /// The index of the object `name` names ("" = the first).
    pub(super) fn object_named(&self, name: &str) -> Result<usize, InputError> {
        if name.is_empty() {
            return Ok(0);
        }
        match self.objects.iter().position(|o| o.name == name) {
            Some(k) => Ok(k),
            None if !self.named() => reject(
                "object",
                format!("'{name}': this scene has one object, unnamed (leave object empty)"),
            ),
            None => reject(
                "object",
                format!(
                    "'{name}' is not one of the objects [{}]",
                    self.object_names().collect::<Vec<_>>().join(", ")
                ),
            ),
        }
    }

    /// Free surface vertices of `object` within `radius` of `point` (the nearest one for
    /// radius 0).
    fn vertices_near(
        &self,
        point: &Point,
        radius: f64,
        object: usize,
        index: &ObjectIndex,
    ) -> Result<Vec<usize>, InputError> {
        if !(point.x.is_finite() && point.y.is_finite() && point.z.is_finite()) {
            return reject("point", format!("not finite: {:?}", [point.x, point.y, point.z]));
        }
        if !radius.is_finite() || radius < 0.0 {
            return reject("radius", format!("{radius} m must be finite and >= 0"));
        }
        let p = Vector3::new(point.x, point.y, point.z);
        let x = self.sim.positions();
        let dist = |v: usize| (x[v] - p).norm();
        let surface_vertices: Vec<usize> = self
            .sim
            .surface_vertices()
            .iter()
            .copied()
            .filter(|&v| index.local[v].0 as usize == object)
            .collect();
        let Some(nearest) = surface_vertices
            .iter()
            .copied()
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(a.cmp(&b)))
        else {
            return reject("point", "the object has no free surface vertex");
        };
        if radius == 0.0 {
            return Ok(vec![nearest]);
        }
        let within: Vec<usize> = surface_vertices
            .iter()
            .copied()
            .filter(|&v| dist(v) <= radius)
            .collect();
        if within.is_empty() {
            return reject(
                "radius",
                format!(
                    "no free surface vertex within {radius} m of the point (nearest: vertex {} at {:.6} m)",
                    index.local[nearest].1,
                    dist(nearest)
                ),
            );
        }
        Ok(within)
    }

    /// Removes the forces all of whose vertices are now on pieces smaller than
    /// `fracture.release_fraction` of their object (noted for [`Stepped::released`]).
    pub(super) fn release_forces_on_small_pieces(&mut self) {
        let fraction = self.sim.params().fracture.release_fraction;
        if self.slots.is_empty() || fraction <= 0.0 {
            return;
        }
        let pieces = self.sim.pieces();
        let released: Vec<ReleasedForce> = self
            .slots
            .iter()
            .filter(|(_, s)| pieces.all_on_small_pieces(&s.vertices, fraction))
            .map(|(&id, s)| {
                let p = s
                    .vertices
                    .iter()
                    .map(|&v| pieces.of_vertex[v] as usize)
                    .max_by(|&a, &b| pieces.volume[a].total_cmp(&pieces.volume[b]))
                    .unwrap_or(0);
                let whole = pieces.object_volume[pieces.object[p] as usize];
                ReleasedForce {
                    id,
                    volume: pieces.volume[p],
                    fraction: pieces.volume[p] / whole,
                }
            })
            .collect();
        for r in &released {
            self.slots.remove(&r.id);
        }
        self.released.extend(released);
    }
}
