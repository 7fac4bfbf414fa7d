//! The ROS 2 interface package in msg/: every definition parses, every type it names exists
//! (in msg/ or among the standard Jazzy definitions copied into interfaces/), and the
//! package's CMakeLists.txt and package.xml list exactly the messages and dependencies used.

use ductile::msgdef::parse_msg;
use std::collections::BTreeSet;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn reference(pkg: &str, name: &str) -> PathBuf {
    root()
        .join("interfaces")
        .join(pkg)
        .join("msg")
        .join(format!("{name}.msg"))
}

#[test]
fn interface_package_is_complete_and_consistent() {
    let dir = root().join("msg/msg");
    let mut msgs: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "msg"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    msgs.sort();
    for required in [
        "AppliedForce",
        "Collider",
        "ColliderContact",
        "ContactState",
        "DeformedMesh",
        "FractureEvent",
        "GripperState",
    ] {
        assert!(msgs.iter().any(|m| m == required), "msg/msg/{required}.msg is missing");
    }
    let mut deps = BTreeSet::new();
    for m in &msgs {
        let text = std::fs::read_to_string(dir.join(format!("{m}.msg"))).unwrap();
        let def = parse_msg(&text).unwrap_or_else(|e| panic!("{m}.msg: {e}"));
        assert!(def.fields().count() > 0, "{m}.msg has no field");
        for (ty, name) in def.fields() {
            if ty.is_primitive() {
                continue;
            }
            match ty.package.as_deref() {
                None | Some("ductile_msgs") => assert!(msgs.contains(&ty.name), "{m}.{name}: unknown type {ty}"),
                Some(pkg) => {
                    assert!(
                        reference(pkg, &ty.name).exists(),
                        "{m}.{name}: {ty} is not a standard Jazzy message"
                    );
                    deps.insert(pkg.to_string());
                }
            }
        }
        // Every field's meaning is documented: a comment precedes it or follows on its line.
        let lines: Vec<&str> = text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let code = l.split('#').next().unwrap().trim();
            if code.is_empty() {
                continue;
            }
            let documented = l.contains('#') || (i > 0 && lines[i - 1].trim_start().starts_with('#'));
            assert!(documented, "{m}.msg line {}: '{code}' has no comment", i + 1);
        }
    }
    let cmake = std::fs::read_to_string(root().join("msg/CMakeLists.txt")).unwrap();
    let listed: Vec<String> = cmake
        .lines()
        .filter_map(|l| l.trim().strip_prefix("\"msg/"))
        .map(|l| l.trim_end_matches("\"").trim_end_matches(".msg").to_string())
        .collect();
    assert_eq!(listed, msgs, "CMakeLists.txt must list every .msg file, in order");
    assert!(cmake.contains("project(ductile_msgs)"));
    let package = std::fs::read_to_string(root().join("msg/package.xml")).unwrap();
    assert!(package.contains("<name>ductile_msgs</name>"));
    for d in &deps {
        assert!(
            package.contains(&format!("<depend>{d}</depend>")),
            "package.xml lacks <depend>{d}</depend>"
        );
        assert!(
            cmake.contains(&format!("find_package({d} REQUIRED)")),
            "CMakeLists.txt lacks find_package({d})"
        );
        let dep_line = cmake
            .lines()
            .find(|l| l.trim_start().starts_with("DEPENDENCIES"))
            .unwrap();
        assert!(dep_line.split_whitespace().any(|w| w == d), "DEPENDENCIES lacks {d}");
    }
}

/// The definition text of `pkg/Type` (`Type_Request`/`Type_Response` name a service's halves).
fn definition_text(full: &str) -> String {
    let (pkg, name) = full.split_once('/').unwrap();
    if let Some((srv, half)) = name.rsplit_once('_')
        && (half == "Request" || half == "Response")
    {
        let path = if pkg == "ductile_msgs" {
            root().join("msg/srv").join(format!("{srv}.srv"))
        } else {
            root()
                .join("interfaces")
                .join(pkg)
                .join("srv")
                .join(format!("{srv}.srv"))
        };
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let text = format!("\n{text}");
        let (req, resp) = text.split_once("\n---").expect("a .srv file has a --- separator");
        return if half == "Request" {
            req.to_string()
        } else {
            resp.to_string()
        };
    }
    let path = if pkg == "ductile_msgs" {
        root().join("msg/msg").join(format!("{name}.msg"))
    } else {
        reference(pkg, name)
    };
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{full}: {}: {e}", path.display()))
}

/// Every Rust message type has exactly the fields of its `.msg` file: same names, same types
/// (bare types resolved to their package), same order; every message type a field names is
/// itself checked; the constants the node uses have the `.msg` values.
#[test]
fn rust_types_match_the_definitions() {
    let types = ductile::msgs::all_types();
    let names: BTreeSet<&str> = types.iter().map(|(n, _)| *n).collect();
    for (full, fields) in &types {
        let pkg = full.split_once('/').unwrap().0;
        let def = parse_msg(&definition_text(full)).unwrap_or_else(|e| panic!("{full}: {e}"));
        let mut expected: Vec<(String, String)> = def
            .fields()
            .map(|(ty, name)| {
                let mut ty = ty.clone();
                if !ty.is_primitive() && ty.package.is_none() {
                    ty.package = Some(pkg.to_string());
                }
                (name.to_string(), ty.to_string())
            })
            .collect();
        if expected.is_empty() {
            // ROS gives an empty structure one placeholder byte on the wire.
            expected.push(("structure_needs_at_least_one_member".into(), "uint8".into()));
        }
        let actual: Vec<(String, String)> = fields.iter().map(|(n, t)| (n.to_string(), t.clone())).collect();
        assert_eq!(actual, expected, "{full}: Rust fields differ from the definition");
        for (_, ty) in &expected {
            let base = ty.split('[').next().unwrap();
            if base.contains('/') {
                assert!(
                    names.contains(base),
                    "{full} uses {base}, which has no Rust type in the check list"
                );
            }
        }
    }
    for (full, constant, value) in ductile::msgs::used_constants() {
        let def = parse_msg(&definition_text(full)).unwrap();
        let found = def.members.iter().find_map(|m| match m {
            ductile::msgdef::Member::Constant { name, value, .. } if name == constant => Some(value.clone()),
            _ => None,
        });
        let found = found.unwrap_or_else(|| panic!("{full} has no constant {constant}"));
        assert_eq!(found.trim().parse::<i64>().unwrap(), value, "{full}::{constant}");
    }
}

/// The embedded definitions are the texts of msg/ and interfaces/ (see interfaces/NOTICE.md),
/// and every message type the Rust types use has an embedded definition.
#[test]
fn embedded_definitions_are_the_sources_and_complete() {
    for (name, text) in ductile::msgdef::definitions() {
        let (pkg, ty) = name.split_once('/').unwrap();
        let source = if pkg == "ductile_msgs" {
            root().join("msg/msg").join(format!("{ty}.msg"))
        } else {
            reference(pkg, ty)
        };
        let original = std::fs::read_to_string(&source).unwrap_or_else(|e| panic!("{}: {e}", source.display()));
        assert_eq!(*text, original, "{name} differs from {}", source.display());
    }
    for (name, _) in ductile::msgs::all_types() {
        if name.ends_with("_Request") || name.ends_with("_Response") {
            continue;
        }
        assert!(ductile::msgdef::definition(name).is_some(), "{name} is not embedded");
    }
}

/// The rosbag2 full text: the root definition, then each dependency once, depth first, with
/// the separator and `MSG:` line.
#[test]
fn full_definitions_have_the_rosbag2_layout() {
    let text = ductile::msgdef::full_definition("ductile_msgs/msg/AppliedForce").unwrap();
    let own = ductile::msgdef::definition("ductile_msgs/AppliedForce").unwrap();
    assert!(text.starts_with(own));
    let sep = format!("\n{}\n", "=".repeat(80));
    let sections: Vec<&str> = text.split(&sep).collect();
    let names: Vec<&str> = sections[1..]
        .iter()
        .map(|s| s.lines().next().unwrap().strip_prefix("MSG: ").unwrap())
        .collect();
    // Sorted dependencies, each followed by its own not-yet-written dependencies.
    assert_eq!(
        names,
        [
            "builtin_interfaces/Duration",
            "geometry_msgs/Point",
            "geometry_msgs/Vector3",
            "std_msgs/Header",
            "builtin_interfaces/Time"
        ]
    );
    for s in &sections[1..] {
        let (first, body) = s.split_once('\n').unwrap();
        let name = first.strip_prefix("MSG: ").unwrap();
        assert_eq!(body, ductile::msgdef::definition(name).unwrap());
    }
    let marker = ductile::msgdef::full_definition("visualization_msgs/MarkerArray").unwrap();
    assert_eq!(marker.matches("MSG: std_msgs/Header\n").count(), 1);
    assert!(ductile::msgdef::full_definition("ductile_msgs/Nope").is_err());
}
