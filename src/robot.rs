//! The robot's colliders from its URDF: every `<collision>` element of the chosen links as a
//! collider in its link's frame — box, cylinder, sphere and capsule as they are, a mesh (STL,
//! OBJ or COLLADA, by `package://`, `file://` or a relative path, with its `scale`) as its
//! convex hull.
//!
//! The URDF is parsed by `urdf-rs`; before that, the text's size and its elements are counted
//! (by `roxmltree`, which bounds nesting) so that nothing is built from an input past the
//! limits. A URDF that cannot be used is refused whole, with the link and element named.

use ductile_core::{ConvexHull, MAX_COLLIDER_NAME, MAX_COLLIDERS, Shape};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest URDF text [bytes].
pub const MAX_URDF_BYTES: usize = 8 << 20;
/// Most XML elements of a URDF.
pub const MAX_URDF_ELEMENTS: usize = 200_000;
/// Deepest nesting of a URDF's elements.
pub const MAX_URDF_DEPTH: usize = 32;
/// Most links of a URDF.
pub const MAX_LINKS: usize = 4096;
/// Largest collision mesh file [bytes], and most triangles of one.
pub const MAX_MESH_BYTES: u64 = 64 << 20;
pub const MAX_MESH_TRIANGLES: usize = 1_000_000;
/// Largest absolute value of an origin's `xyz` [m], a size [m] or a mesh scale.
pub const MAX_URDF_VALUE: f64 = 1e4;

/// One collision element: a collider that follows `link`'s frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCollider {
    /// `LINK`, or `LINK/N` for the N-th (from 0) collision element of a link with several.
    pub name: String,
    pub link: String,
    /// The shape's pose in the link's frame (the element's `<origin>`).
    pub origin: Isometry3<f64>,
    pub shape: Shape,
}

/// The colliders of a robot description.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotModel {
    pub name: String,
    pub colliders: Vec<LinkCollider>,
}

/// Why a URDF was refused: where, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("URDF{}: {reason}", if at.is_empty() { String::new() } else { format!(" {at}") })]
pub struct UrdfError {
    /// `link 'finger'`, `link 'finger' collision 1`, or "" for the whole document.
    pub at: String,
    pub reason: String,
}

fn refuse<T>(at: impl Into<String>, reason: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError {
        at: at.into(),
        reason: reason.into(),
    })
}

/// Where `package://NAME/...` and relative mesh paths are found.
#[derive(Debug, Clone, Default)]
pub struct MeshPaths {
    /// Install prefixes (`AMENT_PREFIX_PATH`): `PREFIX/share/NAME` is package NAME.
    pub prefixes: Vec<PathBuf>,
    /// Directories holding package folders (`robot.package_paths`): `DIR/NAME`.
    pub packages: Vec<PathBuf>,
    /// Relative paths are taken from here (the URDF file's folder, or the parameter file's).
    pub base: Option<PathBuf>,
}

impl MeshPaths {
    /// `AMENT_PREFIX_PATH` of the environment, and `robot.package_paths`.
    pub fn from_env(packages: &[String], base: Option<PathBuf>) -> Self {
        let prefixes = std::env::var_os("AMENT_PREFIX_PATH")
            .map(|v| std::env::split_paths(&v).collect())
            .unwrap_or_default();
        MeshPaths {
            prefixes,
            packages: packages.iter().map(PathBuf::from).collect(),
            base,
        }
    }

    /// The file a URDF mesh `filename` names, or why there is none.
    pub fn resolve(&self, filename: &str) -> Result<PathBuf, String> {
        if let Some(rest) = filename.strip_prefix("package://") {
            let (pkg, rel) = rest
                .split_once('/')
                .ok_or_else(|| format!("'{filename}' names no file inside the package"))?;
            if pkg.is_empty() || rel.split('/').any(|c| c == "..") {
                return Err(format!("'{filename}' is not a package path"));
            }
            let candidates: Vec<PathBuf> = self
                .prefixes
                .iter()
                .map(|p| p.join("share").join(pkg))
                .chain(self.packages.iter().map(|d| d.join(pkg)))
                .map(|d| d.join(rel))
                .collect();
            return candidates.iter().find(|c| c.is_file()).cloned().ok_or_else(|| {
                format!(
                    "'{filename}': package '{pkg}' has no such file under AMENT_PREFIX_PATH's share/{pkg} or robot.package_paths (looked in {})",
                    if candidates.is_empty() {
                        "nothing: both are empty".to_string()
                    } else {
                        candidates.iter().map(|c| c.display().to_string()).collect::<Vec<_>>().join(", ")
                    }
                )
            });
        }
        let path = match filename.strip_prefix("file://") {
            Some(abs) => PathBuf::from(abs),
            None if filename.contains("://") => {
                return Err(format!(
                    "'{filename}': only package://, file:// and plain paths are read"
                ));
            }
            None => {
                let p = PathBuf::from(filename);
                match (&self.base, p.is_relative()) {
                    (Some(b), true) => b.join(p),
                    _ => p,
                }
            }
        };
        if path.is_file() {
            Ok(path)
        } else {
            Err(format!("'{filename}': no file at {}", path.display()))
        }
    }
}

fn finite3(v: &[f64; 3], bound: f64) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() <= bound)
}

/// Checks the size and the element counts before anything else reads the text.
fn check_bounds(text: &str) -> Result<(), UrdfError> {
    if text.len() > MAX_URDF_BYTES {
        return refuse("", format!("{} bytes; at most {MAX_URDF_BYTES} are read", text.len()));
    }
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: MAX_URDF_ELEMENTS as u32 * 4,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|e| UrdfError {
        at: String::new(),
        reason: format!("not well-formed XML: {e}"),
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return refuse(
            "",
            format!("the root element is <{}>, not <robot>", root.tag_name().name()),
        );
    }
    let elements = doc.descendants().filter(|n| n.is_element()).count();
    if elements > MAX_URDF_ELEMENTS {
        return refuse("", format!("{elements} elements; at most {MAX_URDF_ELEMENTS}"));
    }
    // urdf-rs walks the tree recursively: a deep one could exhaust the stack (a URDF is about
    // five deep).
    let nodes = doc.descendants().count();
    let mut depth = vec![0usize; nodes + 1];
    for n in doc.descendants() {
        let d = n
            .parent()
            .map_or(0, |p| depth.get(p.id().get_usize()).copied().unwrap_or(0) + 1);
        if let Some(slot) = depth.get_mut(n.id().get_usize()) {
            *slot = d;
        }
        if d > MAX_URDF_DEPTH {
            return refuse(
                "",
                format!(
                    "elements nested more than {MAX_URDF_DEPTH} deep (at <{}>)",
                    n.tag_name().name()
                ),
            );
        }
    }
    let links = root.children().filter(|n| n.has_tag_name("link")).count();
    if links > MAX_LINKS {
        return refuse("", format!("{links} links; at most {MAX_LINKS}"));
    }
    let collisions = root
        .children()
        .filter(|n| n.has_tag_name("link"))
        .flat_map(|l| l.children().filter(|n| n.has_tag_name("collision")))
        .count();
    if collisions > 16 * MAX_COLLIDERS {
        return refuse(
            "",
            format!(
                "{collisions} collision elements; at most {} are read",
                16 * MAX_COLLIDERS
            ),
        );
    }
    Ok(())
}

/// The colliders of the URDF `text` for `links` (`["*"]` = every link with a collision
/// element; a named link must exist), with `friction`. Mesh paths are resolved by `paths`.
pub fn parse(text: &str, links: &[String], paths: &MeshPaths) -> Result<RobotModel, UrdfError> {
    check_bounds(text)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError {
        at: String::new(),
        reason: format!("{e}"),
    })?;
    let all = links.iter().any(|l| l == "*");
    for wanted in links.iter().filter(|l| *l != "*") {
        if !robot.links.iter().any(|l| &l.name == wanted) {
            return refuse(
                "",
                format!(
                    "robot.links names '{wanted}', which is not a link of robot '{}'",
                    robot.name
                ),
            );
        }
    }
    let mut colliders = Vec::new();
    for link in robot.links.iter().filter(|l| all || links.contains(&l.name)) {
        let several = link.collision.len() > 1;
        for (n, c) in link.collision.iter().enumerate() {
            let at = format!("link '{}' collision {n}", link.name);
            let name = if several {
                format!("{}/{n}", link.name)
            } else {
                link.name.clone()
            };
            if name.len() > MAX_COLLIDER_NAME {
                return refuse(
                    at,
                    format!("the collider name '{name}' is longer than {MAX_COLLIDER_NAME} bytes"),
                );
            }
            let (xyz, rpy) = (c.origin.xyz.0, c.origin.rpy.0);
            if !finite3(&xyz, MAX_URDF_VALUE) || !finite3(&rpy, MAX_URDF_VALUE) {
                return refuse(
                    at,
                    format!("<origin xyz={xyz:?} rpy={rpy:?}> must be finite, within ±{MAX_URDF_VALUE}"),
                );
            }
            // URDF rpy: roll about x, then pitch about y, then yaw about z, in fixed axes.
            let origin = Isometry3::from_parts(
                Translation3::new(xyz[0], xyz[1], xyz[2]),
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            );
            let shape = geometry(&c.geometry, paths).map_err(|reason| UrdfError { at: at.clone(), reason })?;
            colliders.push(LinkCollider {
                name,
                link: link.name.clone(),
                origin,
                shape,
            });
        }
    }
    if colliders.len() > MAX_COLLIDERS {
        return refuse(
            "",
            format!(
                "{} collision elements in the links chosen; at most {MAX_COLLIDERS} (choose fewer with robot.links)",
                colliders.len()
            ),
        );
    }
    Ok(RobotModel {
        name: robot.name,
        colliders,
    })
}

fn positive(name: &str, x: f64) -> Result<f64, String> {
    if x.is_finite() && x > 0.0 && x <= MAX_URDF_VALUE {
        Ok(x)
    } else {
        Err(format!("{name} {x} must be finite, > 0 and <= {MAX_URDF_VALUE}"))
    }
}

fn geometry(g: &urdf_rs::Geometry, paths: &MeshPaths) -> Result<Shape, String> {
    use urdf_rs::Geometry as G;
    Ok(match g {
        G::Box { size } => Shape::Box {
            size: Vector3::new(
                positive("box size x", size.0[0])?,
                positive("box size y", size.0[1])?,
                positive("box size z", size.0[2])?,
            ),
        },
        G::Cylinder { radius, length } => Shape::Cylinder {
            height: positive("cylinder length", *length)?,
            radius: positive("cylinder radius", *radius)?,
        },
        G::Capsule { radius, length } => Shape::Capsule {
            length: positive("capsule length", *length)?,
            radius: positive("capsule radius", *radius)?,
        },
        G::Sphere { radius } => Shape::Sphere {
            radius: positive("sphere radius", *radius)?,
        },
        G::Mesh { filename, scale } => {
            let scale = scale.map_or([1.0; 3], |s| s.0);
            for (k, s) in scale.iter().enumerate() {
                positive(&format!("mesh scale[{k}]"), *s)?;
            }
            let path = paths.resolve(filename)?;
            Shape::Convex(Arc::new(mesh_hull(&path, scale)?))
        }
    })
}

/// The convex hull of the mesh file at `path`, scaled.
pub fn mesh_hull(path: &Path, scale: [f64; 3]) -> Result<ConvexHull, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("stl" | "obj" | "dae")) {
        return Err(format!(
            "{}: collision meshes are read from STL, OBJ and COLLADA (.dae) files",
            path.display()
        ));
    }
    let size = std::fs::metadata(path)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .len();
    if size > MAX_MESH_BYTES {
        return Err(format!("{}: {size} bytes; at most {MAX_MESH_BYTES}", path.display()));
    }
    let s = Vector3::from(scale);
    if ext.as_deref() == Some("dae") {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let points = crate::collada::points(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let points: Vec<Vector3<f64>> = points.iter().map(|p| p.component_mul(&s)).collect();
        return ConvexHull::of(&points).map_err(|e| format!("{}: {e}", path.display()));
    }
    let surface = ductile_core::load_surface(path).map_err(|e| e.to_string())?;
    if surface.triangles().len() > MAX_MESH_TRIANGLES {
        return Err(format!(
            "{}: {} triangles; at most {MAX_MESH_TRIANGLES}",
            path.display(),
            surface.triangles().len()
        ));
    }
    let points: Vec<Vector3<f64>> = surface.vertices().iter().map(|v| v.component_mul(&s)).collect();
    ConvexHull::of(&points).map_err(|e| format!("{}: {e}", path.display()))
}

/// The robot demo's gripper (`data/robots/two_finger_gripper.urdf`) on its way: the poses
/// robot_state_publisher would send for its joints at time `t` [s] since the start, for the
/// block of `config/robot_demo.yaml` (5 × 4 × 4 cm, centre at 2 cm). The hand reaches down
/// over 1 s with the fingers 1 cm clear of the block's sides, closes in 0.5 s to 0.6 mm past
/// touching, lifts 5 cm in 1 s, carries the block 5 cm along y in 1 s, and holds.
pub mod demo {
    use nalgebra::{Isometry3, Vector3};

    /// The URDF of the demo's gripper.
    pub const URDF: &str = include_str!("../data/robots/two_finger_gripper.urdf");
    /// Half thicknesses of the fingers along x [m]: the box, and the hull of the scaled mesh.
    pub const LEFT_HALF: f64 = 0.01;
    pub const RIGHT_HALF: f64 = 0.008325;
    /// The palm's fixed joint (`/tf_static`): 3 cm above the hand frame.
    pub fn palm() -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.0, 0.03)
    }

    fn ramp(t: f64, t0: f64, t1: f64) -> f64 {
        ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
    }

    /// The hand's pose in the world and the gap between the fingers' inner faces [m] at `t`.
    pub fn hand_at(t: f64) -> (Isometry3<f64>, f64) {
        let (width, squeeze) = (0.05, 0.0006);
        let z = 0.12 - 0.10 * ramp(t, 0.0, 1.0) + 0.05 * ramp(t, 1.5, 2.5);
        let y = 0.05 * ramp(t, 2.5, 3.5);
        let gap = width + 0.02 - (0.02 + squeeze) * ramp(t, 1.0, 1.5);
        (Isometry3::translation(0.0, y, z), gap)
    }

    /// The cable demo's hand (`config/cable_demo.yaml`) at `t`: at the cable's end (centre of
    /// its cross-section, x = 0), still for 0.5 s, then swinging 10 cm to each side along y at
    /// 0.5 Hz, ramped up over the first second of the swing.
    pub fn swing_at(t: f64) -> Isometry3<f64> {
        let s = (t - 0.5).max(0.0);
        let y = 0.1 * ramp(s, 0.0, 1.0) * (std::f64::consts::PI * s).sin();
        Isometry3::translation(0.0, y, 0.5075)
    }

    /// `(parent, child, pose)` of the moving joints at `t`: the hand in the world, and each
    /// finger in the hand.
    pub fn joints_at(t: f64) -> [(&'static str, &'static str, Isometry3<f64>); 3] {
        let (hand, gap) = hand_at(t);
        let finger = |x: f64| Isometry3::from_parts(Vector3::new(x, 0.0, 0.0).into(), Default::default());
        [
            ("world", "hand", hand),
            ("hand", "left_finger", finger(-(0.5 * gap + LEFT_HALF))),
            ("hand", "right_finger", finger(0.5 * gap + RIGHT_HALF)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn urdf(links: &str) -> String {
        format!(r#"<?xml version="1.0"?><robot name="g">{links}<gazebo reference="hand"/></robot>"#)
    }

    #[test]
    fn collision_elements_become_colliders_in_their_link_frames() {
        let text = urdf(
            r#"<link name="hand"><collision><origin xyz="0 0 0.1" rpy="0 0 1.5707963267948966"/>
                 <geometry><box size="0.1 0.2 0.05"/></geometry></collision></link>
               <link name="finger"><collision><geometry><capsule radius="0.01" length="0.04"/></geometry></collision>
                 <collision><origin xyz="0.01 0 0"/><geometry><sphere radius="0.005"/></geometry></collision></link>
               <link name="base"/>"#,
        );
        let m = parse(&text, &["*".into()], &MeshPaths::default()).unwrap();
        let names: Vec<&str> = m.colliders.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["hand", "finger/0", "finger/1"]);
        let hand = &m.colliders[0];
        assert_eq!(
            hand.shape,
            Shape::Box {
                size: Vector3::new(0.1, 0.2, 0.05)
            }
        );
        // The yaw of 90° turns the box's x axis onto y.
        let x = hand.origin * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((x.coords - Vector3::new(0.0, 1.0, 0.1)).norm() < 1e-12);
        assert_eq!(
            m.colliders[1].shape,
            Shape::Capsule {
                length: 0.04,
                radius: 0.01
            }
        );
        let only = parse(&text, &["finger".into()], &MeshPaths::default()).unwrap();
        assert_eq!(only.colliders.len(), 2);
    }

    /// A COLLADA mesh (a 1 m cube in millimetres, Y_UP, moved 2 m by its node) scaled by 0.1:
    /// its hull is the 0.1 m cube, turned z up.
    #[test]
    fn a_collada_mesh_becomes_its_hull() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("cube.dae"), crate::collada::EXAMPLE_CUBE).unwrap();
        let text = urdf(
            r#"<link name="a"><collision><geometry><mesh filename="cube.dae" scale="0.1 0.1 0.1"/></geometry></collision></link>"#,
        );
        let paths = MeshPaths {
            base: Some(dir.path().to_path_buf()),
            ..Default::default()
        };
        let m = parse(&text, &["*".into()], &paths).unwrap();
        let Shape::Convex(h) = &m.colliders[0].shape else {
            panic!("{:?}", m.colliders[0].shape)
        };
        assert_eq!(h.points.len(), 8);
        let d = m.colliders[0].shape.dimensions();
        assert!(d.iter().all(|x| (x - 0.1).abs() < 1e-12), "{d:?}");
        assert!(
            h.points.iter().all(|p| p.x >= 0.2 - 1e-12 && p.z >= -1e-12),
            "{:?}",
            h.points
        );
    }

    #[test]
    fn bad_urdfs_are_refused_with_the_element_named() {
        let paths = MeshPaths::default();
        let cases = [
            ("<robot", "not well-formed"),
            ("<urdf/>", "not <robot>"),
            (
                &urdf(r#"<link name="a"><collision><geometry><box size="1 nan 1"/></geometry></collision></link>"#)[..],
                "link 'a' collision 0",
            ),
            (
                &urdf(r#"<link name="a"><collision><geometry><sphere radius="-1"/></geometry></collision></link>"#),
                "sphere radius -1",
            ),
            (
                &urdf(
                    r#"<link name="a"><collision><origin xyz="0 0 1e9"/><geometry><sphere radius="1"/></geometry></collision></link>"#,
                ),
                "<origin",
            ),
            (
                &urdf(
                    r#"<link name="a"><collision><geometry><mesh filename="package://nothing/here.stl"/></geometry></collision></link>"#,
                ),
                "package 'nothing'",
            ),
            (
                &urdf(
                    r#"<link name="a"><collision><geometry><mesh filename="http://x/y.stl"/></geometry></collision></link>"#,
                ),
                "only package://",
            ),
        ];
        for (text, expected) in cases {
            let e = parse(text, &["*".into()], &paths).unwrap_err().to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
        let e = parse(&urdf(r#"<link name="a"/>"#), &["b".into()], &paths).unwrap_err();
        assert!(e.to_string().contains("'b'"), "{e}");
        let many: String = (0..=MAX_COLLIDERS)
            .map(|k| {
                format!(r#"<link name="l{k}"><collision><geometry><sphere radius="1"/></geometry></collision></link>"#)
            })
            .collect();
        assert!(parse(&urdf(&many), &["*".into()], &paths).is_err());
        assert!(parse(&" ".repeat(MAX_URDF_BYTES + 1), &["*".into()], &paths).is_err());
    }
}
