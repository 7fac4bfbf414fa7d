//! The scene a parameter set describes: world frame, body (mesh and fixed vertices), the
//! simulation core's parameters and the static colliders.

use super::surface::EmbeddedSurface;
use super::{ConfigError, Params};
use crate::msgs::{self, Point, Pose, Quaternion, SolidPrimitive};
use ductile_core::{
    CarriedPoints, CgParams, Collider, ContactParams, Fracture, Integrator, LoadedMesh, Material, ModelKind,
    NewtonParams, ObjectParams, Plasticity, Preconditioner, Rayleigh, ShapeKind, SimParams, Simulation, TetMesh,
    is_surface_file, load_mesh,
};
use nalgebra::{Quaternion as NaQuaternion, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where the mesh comes from and which vertices are fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSpec {
    /// Mesh file ("" → generated box).
    pub file: String,
    pub box_size: Vector3<f64>,
    pub box_cells: [usize; 3],
    pub box_origin: Vector3<f64>,
    pub scale: f64,
    pub fixed_group: String,
    /// Fixed box `(min, max)`, if set.
    pub fixed_box: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Most tets the body may have (a generated box is refused before it is allocated).
    pub max_tets: usize,
    /// Grid cell edge for a surface file [m] (0 = automatic).
    pub resolution: f64,
    /// Placement of a loaded mesh: `x ↦ orientation · (scale x) + position`.
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

/// The body: its tet mesh, its fixed vertices (ascending) and, for a surface file, the surface.
#[derive(Debug, Clone)]
pub struct BuiltMesh {
    pub mesh: TetMesh,
    pub fixed: Vec<usize>,
    pub surface: Option<EmbeddedSurface>,
}

/// A complete scene: world frame, objects and simulation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub world_frame: String,
    /// The objects in `objects` order; without `objects`, one object named "" from the
    /// top-level keys.
    pub objects: Vec<ObjectSpec>,
    /// The scene's parameters (the top-level material, damping, plasticity and fracture are those of
    /// the objects that do not set their own).
    pub sim: SimParams,
    /// Validated colliders that never move.
    pub static_colliders: Vec<Collider>,
}

/// One object of a scene: its name ("" for the one object of a scene without `objects`),
/// where its mesh comes from, and its material, damping, plasticity and fracture.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    pub name: String,
    pub mesh: MeshSpec,
    pub params: ObjectParams,
}

/// The built scene: the objects' meshes joined into one body (object `k`'s tets labelled `k`),
/// its fixed vertices, and each object's user's surface (its embedding on the joined body).
#[derive(Debug, Clone)]
pub struct BuiltScene {
    pub mesh: TetMesh,
    pub fixed: Vec<usize>,
    pub tet_object: Vec<u32>,
    pub surfaces: Vec<Option<EmbeddedSurface>>,
}

/// The error `e` of object `name` (none for the unnamed object).
fn within(name: &str) -> impl Fn(ConfigError) -> ConfigError + '_ {
    move |e| {
        if name.is_empty() {
            e
        } else {
            ConfigError::Object {
                name: name.to_string(),
                source: Box::new(e),
            }
        }
    }
}

/// Checks `objects` (names of ROS name tokens, distinct, none a parameter section) and that
/// every object key names one of them.
fn check_objects(p: &Params) -> Result<&[String], ConfigError> {
    let names = p.string_array("objects")?;
    let invalid = |message: String| ConfigError::Invalid {
        key: "objects".into(),
        message,
    };
    for (i, n) in names.iter().enumerate() {
        let token = n.len() <= 64
            && n.starts_with(|c: char| c.is_ascii_alphabetic())
            && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !token {
            return Err(invalid(format!(
                "[{i}] '{n}' is not a name: a letter, then letters, digits or '_' (at most 64), as a topic ~/NAME/mesh needs"
            )));
        }
        if super::is_section(n) {
            return Err(invalid(format!(
                "[{i}] '{n}' is the name of a parameter or section; choose another name"
            )));
        }
        if names[..i].contains(n) {
            return Err(invalid(format!("[{i}] '{n}' is named twice")));
        }
    }
    for (key, _) in p.iter() {
        if let Some((name, _)) = super::object_key(key)
            && !names.iter().any(|n| n == name)
        {
            return Err(ConfigError::Invalid {
                key: key.into(),
                message: format!("'{name}' is not one of objects {names:?}"),
            });
        }
    }
    Ok(names)
}

/// Each object's material, damping, plasticity and fracture (its own keys, else the top-level ones),
/// in `objects` order; empty for a scene without `objects`.
pub fn object_params(p: &Params) -> Result<Vec<ObjectParams>, ConfigError> {
    check_objects(p)?
        .iter()
        .map(|n| {
            let q = p.for_object(n);
            sim_params(&q).map(|s| ObjectParams::of(&s)).map_err(within(n))
        })
        .collect()
}

/// Reads `static_colliders.*` (parallel lists) into checked colliders.
pub fn static_colliders(p: &Params) -> Result<Vec<Collider>, ConfigError> {
    let names = p.string_array("static_colliders.names")?;
    let shapes = p.string_array("static_colliders.shapes")?;
    let dims = p.f64s("static_colliders.dimensions")?;
    let poses = p.f64s("static_colliders.poses")?;
    let friction = p.f64s("static_colliders.friction")?;
    let invalid = |key: &str, message: String| ConfigError::Invalid {
        key: key.into(),
        message,
    };
    let n = names.len();
    if shapes.len() != n {
        return Err(invalid(
            "static_colliders.shapes",
            format!("{} shapes for {n} names", shapes.len()),
        ));
    }
    if poses.len() != 7 * n {
        return Err(invalid(
            "static_colliders.poses",
            format!("{} values for {n} colliders; 7 each (x y z qx qy qz qw)", poses.len()),
        ));
    }
    if !(friction.is_empty() || friction.len() == n) {
        return Err(invalid(
            "static_colliders.friction",
            format!("{} values for {n} colliders; one each, or none", friction.len()),
        ));
    }
    let mut colliders = Vec::with_capacity(n);
    let mut at = 0;
    for (i, (name, shape)) in names.iter().zip(shapes).enumerate() {
        let Some(kind) = ShapeKind::parse(shape) else {
            return Err(invalid(
                "static_colliders.shapes",
                format!("[{i}] '{shape}' is not box, sphere or cylinder"),
            ));
        };
        let (r#type, count) = (crate::colliders::primitive_type(kind), kind.dimensions());
        let Some(d) = dims.get(at..at + count) else {
            return Err(invalid(
                "static_colliders.dimensions",
                format!(
                    "{} values are too few: collider {i} ('{name}', {shape}) needs {count} from index {at}",
                    dims.len()
                ),
            ));
        };
        at += count;
        let q = &poses[7 * i..7 * i + 7];
        colliders.push(msgs::Collider {
            name: name.clone(),
            shape: SolidPrimitive {
                r#type,
                dimensions: d.to_vec(),
                ..Default::default()
            },
            pose: Pose {
                position: Point {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                },
                orientation: Quaternion {
                    x: q[3],
                    y: q[4],
                    z: q[5],
                    w: q[6],
                },
            },
            friction: friction.get(i).copied().unwrap_or(-1.0),
        });
    }
    if at != dims.len() {
        return Err(invalid(
            "static_colliders.dimensions",
            format!("{} values, but the shapes use {at}", dims.len()),
        ));
    }
    let in_field = |field: String, reason: String| invalid(&format!("static_colliders ({field})"), reason);
    let colliders = crate::colliders::from_msgs(&colliders).map_err(|e| in_field(e.field, e.reason))?;
    Collider::validate(&colliders).map_err(|e| in_field(e.field, e.reason))?;
    Ok(colliders)
}

/// Reads the simulation parameters (material, model, integrator, solver, damping, gravity).
pub fn sim_params(p: &Params) -> Result<SimParams, ConfigError> {
    let invalid = |key: &str, message: String| ConfigError::Invalid {
        key: key.into(),
        message,
    };
    let model =
        ModelKind::parse(p.string("solver.model")?).ok_or_else(|| invalid("solver.model", "unknown model".into()))?;
    let integrator = Integrator::parse(p.string("solver.integrator")?)
        .ok_or_else(|| invalid("solver.integrator", "unknown integrator".into()))?;
    let sim = SimParams {
        fracture: Fracture {
            enabled: p.bool("fracture.enabled")?,
            toughness: p.f64("fracture.toughness")?,
            max_splits_per_step: p.i64("fracture.max_splits_per_step")? as usize,
            release_fraction: p.f64("fracture.release_fraction")?,
        },
        plasticity: Plasticity {
            yield_strain: p.f64("plasticity.yield")?,
            creep: p.f64("plasticity.creep")?,
            max: p.f64("plasticity.max")?,
        },
        material: Material {
            youngs_modulus: p.f64("material.youngs_modulus")?,
            poisson_ratio: p.f64("material.poisson_ratio")?,
            density: p.f64("material.density")?,
        },
        model,
        integrator,
        time_step: p.f64("solver.time_step")?,
        gravity: p.vec3("gravity")?,
        damping: Rayleigh {
            mass: p.f64("damping.mass")?,
            stiffness: p.f64("damping.stiffness")?,
        },
        cg: CgParams {
            tolerance: p.f64("solver.cg_tolerance")?,
            max_iterations: p.i64("solver.cg_max_iterations")? as usize,
            two_level: p.bool("solver.two_level")?,
            two_level_above: p.i64("solver.two_level_above")? as usize,
            preconditioner: Preconditioner::parse(p.string("solver.preconditioner")?)
                .ok_or_else(|| invalid("solver.preconditioner", "unknown preconditioner".into()))?,
            ..CgParams::default()
        },
        newton: NewtonParams {
            tolerance: p.f64("solver.newton_tolerance")?,
            max_iterations: p.i64("solver.newton_max_iterations")? as usize,
        },
        contact: ContactParams {
            stiffness: p.f64("contact.stiffness")?,
            damping: p.f64("contact.damping")?,
            friction: p.f64("contact.friction")?,
            max_points: p.i64("contact.max_points")? as usize,
            self_contact: p.bool("contact.self_contact")?,
        },
    };
    sim.validate()
        .map_err(|e| invalid(e.parameter().unwrap_or("solver"), e.to_string()))?;
    Ok(sim)
}

impl Scene {
    pub fn from_params(p: &Params) -> Result<Self, ConfigError> {
        let sim = sim_params(p)?;
        let names = check_objects(p)?;
        let objects = if names.is_empty() {
            vec![ObjectSpec {
                name: String::new(),
                mesh: MeshSpec::from_params(p)?,
                params: ObjectParams::of(&sim),
            }]
        } else {
            let params = object_params(p)?;
            names
                .iter()
                .zip(params)
                .map(|(n, params)| {
                    Ok(ObjectSpec {
                        name: n.clone(),
                        mesh: MeshSpec::from_params(&p.for_object(n)).map_err(within(n))?,
                        params,
                    })
                })
                .collect::<Result<_, ConfigError>>()?
        };
        Ok(Scene {
            world_frame: p.string("world_frame")?.to_string(),
            objects,
            sim,
            static_colliders: static_colliders(p)?,
        })
    }

    /// Whether the objects are named (`objects` set): per-object topics and `a|b` contacts.
    pub fn named(&self) -> bool {
        self.objects.iter().any(|o| !o.name.is_empty())
    }

    /// Builds every object's mesh (see [`MeshSpec::build`]) and joins them into one body.
    pub fn build(&self, params_dir: Option<&Path>) -> Result<BuiltScene, ConfigError> {
        let mut parts = Vec::with_capacity(self.objects.len());
        let (mut fixed, mut surfaces) = (Vec::new(), Vec::new());
        let (mut vertices, mut tets) = (0usize, 0usize);
        let max_tets = self.objects.iter().map(|o| o.mesh.max_tets).max().unwrap_or(0);
        for o in &self.objects {
            let built = o.mesh.build(params_dir).map_err(within(&o.name))?;
            fixed.extend(built.fixed.iter().map(|v| v + vertices));
            surfaces.push(built.surface.map(|mut s| {
                s.offset_tets(tets as u32);
                s
            }));
            vertices += built.mesh.num_vertices();
            tets += built.mesh.num_tets();
            if tets > max_tets {
                return Err(ConfigError::Invalid {
                    key: "mesh.max_tets".into(),
                    message: format!("the objects up to '{}' have {tets} tets, more than {max_tets}", o.name),
                });
            }
            parts.push(built.mesh);
        }
        let (mesh, tet_object) = TetMesh::join(&parts).map_err(|e| ConfigError::Invalid {
            key: "objects".into(),
            message: e.to_string(),
        })?;
        if fixed.len() == mesh.num_vertices() {
            return Err(ConfigError::Invalid {
                key: "mesh.fixed_box_min".into(),
                message: "every vertex is fixed; nothing would move".into(),
            });
        }
        Ok(BuiltScene {
            mesh,
            fixed,
            tet_object,
            surfaces,
        })
    }

    /// The scene's simulation (objects labelled, each with its parameters; contact on the
    /// users' surfaces where an object has one; the static colliders) and each object's
    /// user's surface.
    pub fn simulation(
        &self,
        params_dir: Option<&Path>,
    ) -> Result<(Simulation, Vec<Option<EmbeddedSurface>>), ConfigError> {
        let built = self.build(params_dir)?;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.into(),
            message,
        };
        // Objects that start inside one another stay merged (contact cannot part them).
        // A body meshed from a surface stands out of it by up to √3/2 of a cell (a kept cell's
        // corner), and two surfaces that touch may have bodies that overlap by that much.
        let allowance: Vec<f64> = built
            .surfaces
            .iter()
            .map(|s| s.as_ref().map_or(0.0, |s| s.cell * 3f64.sqrt() / 2.0))
            .collect();
        if let Some(o) = ductile_core::overlaps(&built.mesh, &built.tet_object, &allowance).first() {
            let (inner, outer) = (&self.objects[o.inner].name, &self.objects[o.outer].name);
            return Err(invalid(
                "objects",
                format!(
                    "'{inner}' and '{outer}' start inside one another: {} boundary vertices of '{inner}' are inside \
                     '{outer}', up to {:.3e} m deep; move them apart ({inner}.mesh.position, or {inner}.mesh.box_origin for a \
                     box) so that contact can act between them",
                    o.vertices, o.depth
                ),
            ));
        }
        let mut sim =
            Simulation::new(built.mesh, &built.fixed, self.sim).map_err(|e| invalid("mesh", e.to_string()))?;
        if self.named() {
            sim.set_objects(&built.tet_object)
                .map_err(|e| invalid("objects", e.to_string()))?;
            let params: Vec<ObjectParams> = self.objects.iter().map(|o| o.params).collect();
            sim.set_object_params(&params)
                .map_err(|e| invalid(e.parameter().unwrap_or("objects"), e.to_string()))?;
        }
        if built.surfaces.iter().any(Option::is_some) {
            // Contact acts on the users' surfaces (sampled at the cell size), carried by the
            // tets, not on the grid's boundary; an object without one is touched on its
            // boundary vertices, each carried by one of its tets.
            sim.carry_points(carried_points(&sim, &built.tet_object, &built.surfaces))
                .map_err(|e| invalid("mesh.file", e.to_string()))?;
        }
        sim.set_static_colliders(&self.static_colliders)
            .map_err(|e| invalid(&format!("static_colliders ({})", e.field), e.reason))?;
        Ok((sim, built.surfaces))
    }
}

/// The points contact acts on: each object's user's surface samples, or its boundary vertices.
fn carried_points(sim: &Simulation, tet_object: &[u32], surfaces: &[Option<EmbeddedSurface>]) -> CarriedPoints {
    let mut out = CarriedPoints {
        tet: Vec::new(),
        weights: Vec::new(),
        triangles: Vec::new(),
    };
    let push = |tet: u32, w: [f64; 4], out: &mut CarriedPoints| {
        let k = out.tet.len();
        out.tet.push(tet);
        out.weights.push(w);
        out.triangles.push([k; 3]);
    };
    let tets = sim.mesh().tets();
    let mut tet_of_vertex = vec![u32::MAX; sim.positions().len()];
    for (t, tet) in tets.iter().enumerate() {
        for &v in tet {
            if tet_of_vertex[v] == u32::MAX {
                tet_of_vertex[v] = t as u32;
            }
        }
    }
    for (k, surface) in surfaces.iter().enumerate() {
        match surface {
            Some(s) => {
                for (&t, &w) in s.contact_embedding.tet.iter().zip(&s.contact_embedding.weights) {
                    push(t, w, &mut out);
                }
            }
            None => {
                for &v in sim.surface_vertices() {
                    let t = tet_of_vertex[v];
                    if t != u32::MAX && tet_object.get(t as usize).copied().unwrap_or(0) == k as u32 {
                        let a = tets[t as usize]
                            .iter()
                            .position(|&x| x == v)
                            .expect("a vertex of its tet");
                        let mut w = [0.0; 4];
                        w[a] = 1.0;
                        push(t, w, &mut out);
                    }
                }
            }
        }
    }
    out
}

impl MeshSpec {
    /// The `mesh.*` keys.
    pub fn from_params(p: &Params) -> Result<Self, ConfigError> {
        let cells = p.i64s("mesh.box_cells")?;
        let (min, max) = (p.f64s("mesh.fixed_box_min")?, p.f64s("mesh.fixed_box_max")?);
        let fixed_box = match (min.len(), max.len()) {
            (0, 0) => None,
            (3, 3) => {
                let (lo, hi) = (
                    Vector3::new(min[0], min[1], min[2]),
                    Vector3::new(max[0], max[1], max[2]),
                );
                if (0..3).any(|a| lo[a] > hi[a]) {
                    return Err(ConfigError::Invalid {
                        key: "mesh.fixed_box_min".into(),
                        message: format!("{min:?} must not exceed mesh.fixed_box_max {max:?}"),
                    });
                }
                Some((lo, hi))
            }
            (a, b) => {
                let key = if a != 0 && a != 3 {
                    "mesh.fixed_box_min"
                } else {
                    "mesh.fixed_box_max"
                };
                return Err(ConfigError::Invalid {
                    key: key.into(),
                    message: format!("both corners need 3 values, or both none (got {a} and {b})"),
                });
            }
        };
        let q = p.f64s("mesh.orientation")?;
        let quaternion = NaQuaternion::new(q[3], q[0], q[1], q[2]);
        if (quaternion.norm() - 1.0).abs() > 1e-3 {
            return Err(ConfigError::Invalid {
                key: "mesh.orientation".into(),
                message: format!(
                    "{q:?} is not a unit quaternion [qx, qy, qz, qw] (length {})",
                    quaternion.norm()
                ),
            });
        }
        Ok(MeshSpec {
            file: p.string("mesh.file")?.to_string(),
            box_size: p.vec3("mesh.box_size")?,
            box_cells: [cells[0] as usize, cells[1] as usize, cells[2] as usize],
            box_origin: p.vec3("mesh.box_origin")?,
            scale: p.f64("mesh.scale")?,
            max_tets: p.i64("mesh.max_tets")? as usize,
            fixed_group: p.string("mesh.fixed_group")?.to_string(),
            fixed_box,
            resolution: p.f64("mesh.resolution")?,
            position: p.vec3("mesh.position")?,
            orientation: UnitQuaternion::from_quaternion(quaternion),
        })
    }

    /// Loads or generates the mesh and collects the fixed vertices (group ∪ box, ascending).
    /// A relative `mesh.file` is looked up in the working directory, then beside `params_dir`.
    pub fn build(&self, params_dir: Option<&Path>) -> Result<BuiltMesh, ConfigError> {
        let m = self;
        let place = |x: &Vector3<f64>| m.orientation * (x * m.scale) + m.position;
        let mut surface = None;
        let loaded = if m.file.is_empty() {
            let tets = 6 * m.box_cells.iter().product::<usize>();
            if tets > m.max_tets {
                return Err(ConfigError::Invalid {
                    key: "mesh.box_cells".into(),
                    message: format!(
                        "{:?} cells make {tets} tets, more than mesh.max_tets = {}",
                        m.box_cells, m.max_tets
                    ),
                });
            }
            let mesh =
                TetMesh::generate_box(m.box_origin, m.box_size, m.box_cells).map_err(|e| ConfigError::Invalid {
                    key: "mesh.box_size".into(),
                    message: e.to_string(),
                })?;
            LoadedMesh {
                mesh,
                groups: BTreeMap::new(),
            }
        } else {
            let mut path = PathBuf::from(&m.file);
            if path.is_relative()
                && !path.exists()
                && let Some(dir) = params_dir
                && dir.join(&path).exists()
            {
                path = dir.join(&path);
            }
            if is_surface_file(&path) {
                let (mesh, embedded) = self.mesh_surface(&path)?;
                surface = Some(embedded);
                LoadedMesh {
                    mesh,
                    groups: BTreeMap::new(),
                }
            } else {
                let mut l = load_mesh(&path)?;
                if l.mesh.num_tets() > m.max_tets {
                    return Err(ConfigError::Invalid {
                        key: "mesh.file".into(),
                        message: format!(
                            "{} has {} tets, more than mesh.max_tets = {}",
                            path.display(),
                            l.mesh.num_tets(),
                            m.max_tets
                        ),
                    });
                }
                if m.scale != 1.0 || m.position != Vector3::zeros() || m.orientation != UnitQuaternion::identity() {
                    l.mesh = TetMesh::new(l.mesh.vertices().iter().map(place).collect(), l.mesh.tets().to_vec())
                        .map_err(|e| ConfigError::Invalid {
                            key: "mesh.scale".into(),
                            message: e.to_string(),
                        })?;
                }
                l
            }
        };
        let mut fixed = Vec::new();
        if !m.fixed_group.is_empty() {
            let g = loaded.groups.get(&m.fixed_group).ok_or_else(|| ConfigError::Invalid {
                key: "mesh.fixed_group".into(),
                message: format!(
                    "no physical group '{}' in the mesh (groups: {:?})",
                    m.fixed_group,
                    loaded.groups.keys().collect::<Vec<_>>()
                ),
            })?;
            fixed.extend_from_slice(g);
        }
        if let Some((lo, hi)) = &m.fixed_box {
            fixed.extend(loaded.mesh.vertices_in_box(lo, hi));
        }
        fixed.sort_unstable();
        fixed.dedup();
        if fixed.len() == loaded.mesh.num_vertices() {
            return Err(ConfigError::Invalid {
                key: "mesh.fixed_box_min".into(),
                message: "every vertex is fixed; nothing would move".into(),
            });
        }
        Ok(BuiltMesh {
            mesh: loaded.mesh,
            fixed,
            surface,
        })
    }
}
