//! The scene a parameter set describes: world frame, body (mesh and fixed vertices), the
//! simulation core's parameters and the static colliders.

use super::{ConfigError, Params};
use crate::msgs::{self, Point, Pose, Quaternion, SolidPrimitive};
use ductile_core::{
    CgParams, Collider, ContactParams, Fracture, Integrator, LoadedMesh, Material, ModelKind, NewtonParams, Plasticity,
    Rayleigh, ShapeKind, SimParams, TetMesh, is_surface_file, load_mesh, load_surface,
    surface::{Embedding, Surface, voxelize},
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

/// A user's surface, placed in the world, with the embedding that carries it on the body.
#[derive(Debug, Clone)]
pub struct EmbeddedSurface {
    pub surface: Surface,
    pub embedding: Embedding,
    /// The points contact acts on (the surface sampled at the cell size, see
    /// [`Surface::sample_points`]) and their embedding.
    pub contact_points: Vec<Vector3<f64>>,
    pub contact_embedding: Embedding,
    /// Sampled points left out of contact: too far outside every tet (on a dropped piece).
    pub uncarried: usize,
    /// Edges of the surface used by one triangle (0 for a closed surface).
    pub open_edges: usize,
    /// The grid cell edge used [m], and the small pieces dropped (count, volume [m³]).
    pub cell: f64,
    pub crumbs: usize,
    pub crumb_volume: f64,
}

impl EmbeddedSurface {
    /// The points contact acts on, as the body carries them (for
    /// [`ductile_core::Simulation::carry_points`]); each point its own box in the broad phase.
    pub fn carried_points(&self) -> ductile_core::CarriedPoints {
        ductile_core::CarriedPoints {
            tet: self.contact_embedding.tet.clone(),
            weights: self.contact_embedding.weights.clone(),
            triangles: (0..self.contact_points.len()).map(|k| [k; 3]).collect(),
        }
    }

    /// The surface as the body carries it: its vertices for the body's positions `x` (of
    /// `mesh`), and `vertex_values` of the body (e.g. von Mises stress) interpolated to them by
    /// the same weights, never below 0.
    pub fn carried(&self, mesh: &TetMesh, x: &[Vector3<f64>], vertex_values: &[f64]) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let values = self
            .embedding
            .tet
            .iter()
            .zip(&self.embedding.weights)
            .map(|(&t, w)| {
                let tet = mesh.tets()[t as usize];
                (0..4).map(|k| w[k] * vertex_values[tet[k]]).sum::<f64>().max(0.0)
            })
            .collect();
        (self.embedding.positions(mesh, x), values)
    }

    /// What became of the surface: its size, the grid, and what a user should know of it
    /// (open edges, dropped pieces).
    pub fn summary(&self) -> String {
        let mut text = format!(
            "surface: {} vertices, {} triangles, meshed on {:.4} m cells",
            self.surface.vertices().len(),
            self.surface.triangles().len(),
            self.cell
        );
        if self.open_edges > 0 {
            text += &format!(
                "; warning: {} open edges (not watertight: holes are filled by the winding number)",
                self.open_edges
            );
        }
        if self.uncarried > 0 {
            text += &format!(
                "; warning: {} surface points too far from the body to be carried are left out of contact",
                self.uncarried
            );
        }
        if self.crumbs > 0 {
            text += &format!(
                "; warning: {} small pieces dropped ({:.3e} m³, joined to the body by an edge or a corner at most)",
                self.crumbs, self.crumb_volume
            );
        }
        text
    }
}

/// The body: its tet mesh, its fixed vertices (ascending) and, for a surface file, the surface.
#[derive(Debug, Clone)]
pub struct BuiltMesh {
    pub mesh: TetMesh,
    pub fixed: Vec<usize>,
    pub surface: Option<EmbeddedSurface>,
}

/// Most points a surface is sampled at for contact (one per cell size along it).
pub const MAX_CONTACT_SAMPLES: usize = 2_000_000;

/// Cells across the longest extent of a surface when `mesh.resolution` is 0.
pub const AUTO_CELLS_ACROSS: f64 = 20.0;

/// A complete scene: world frame, mesh and simulation parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub world_frame: String,
    pub mesh: MeshSpec,
    pub sim: SimParams,
    /// Validated colliders that never move.
    pub static_colliders: Vec<Collider>,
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
        Ok(Scene {
            world_frame: p.string("world_frame")?.to_string(),
            mesh: MeshSpec {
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
            },
            sim: sim_params(p)?,
            static_colliders: static_colliders(p)?,
        })
    }

    /// Loads or generates the mesh and collects the fixed vertices (group ∪ box, ascending).
    /// A relative `mesh.file` is looked up in the working directory, then beside `params_dir`.
    pub fn build_mesh(&self, params_dir: Option<&Path>) -> Result<BuiltMesh, ConfigError> {
        let m = &self.mesh;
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

    /// Loads the surface at `path`, places it, meshes the grid cells inside it and embeds it.
    fn mesh_surface(&self, path: &Path) -> Result<(TetMesh, EmbeddedSurface), ConfigError> {
        let m = &self.mesh;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.into(),
            message,
        };
        let surface = load_surface(path)?
            .mapped(|x| m.orientation * (x * m.scale) + m.position)
            .map_err(|e| invalid("mesh.scale", format!("{}: {e}", path.display())))?;
        let (lo, hi) = surface.bounds();
        let cell = if m.resolution > 0.0 {
            m.resolution
        } else {
            (hi - lo).max() / AUTO_CELLS_ACROSS
        };
        let v = voxelize(&surface, cell, m.max_tets as u64).map_err(|e| {
            use ductile_core::surface::VoxelizeError as E;
            match e {
                E::TooManyTets { .. } | E::Empty { .. } | E::BadCell(_) => invalid(
                    "mesh.resolution",
                    format!("{}: {e} (mesh.max_tets = {})", path.display(), m.max_tets),
                ),
                E::Mesh(e) => invalid("mesh.file", format!("{}: {e}", path.display())),
            }
        })?;
        let embedding = Embedding::new(&v.mesh, surface.vertices());
        let contact_points = surface.sample_points(cell, MAX_CONTACT_SAMPLES).map_err(|n| {
            invalid(
                "mesh.resolution",
                format!(
                    "{}: sampling the surface every {cell} m for contact gives {n} points, more than {MAX_CONTACT_SAMPLES}",
                    path.display()
                ),
            )
        })?;
        let all = Embedding::new(&v.mesh, &contact_points);
        // Points far outside every tet (on a dropped piece) would be levers, not carried: left
        // out of contact and counted.
        let keep: Vec<usize> = (0..contact_points.len())
            .filter(|&k| {
                all.weights[k]
                    .iter()
                    .all(|w| w.abs() <= ductile_core::MAX_CARRIED_WEIGHT)
            })
            .collect();
        let uncarried = contact_points.len() - keep.len();
        let contact_points: Vec<Vector3<f64>> = keep.iter().map(|&k| contact_points[k]).collect();
        let contact_embedding = Embedding {
            tet: keep.iter().map(|&k| all.tet[k]).collect(),
            weights: keep.iter().map(|&k| all.weights[k]).collect(),
        };
        let open_edges = surface.open_edges();
        Ok((
            v.mesh,
            EmbeddedSurface {
                surface,
                embedding,
                contact_points,
                contact_embedding,
                uncarried,
                open_edges,
                cell,
                crumbs: v.crumbs,
                crumb_volume: v.crumb_volume,
            },
        ))
    }
}
