//! The ROS 2 interface package in msg/: every definition parses, every type it names exists
//! (in msg/ or among the standard Jazzy definitions in shared/reference/ros2_msgs), and the
//! package's CMakeLists.txt and package.xml list exactly the messages and dependencies used.

use ductile::msgdef::parse_msg;
use std::collections::BTreeSet;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn reference(pkg: &str, name: &str) -> PathBuf {
    root()
        .join("../shared/reference/ros2_msgs")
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
