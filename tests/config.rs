//! Scene parameter files: ROS 2 layout, defaults, overrides, and errors that name the key.

use ductile::config::{ConfigError, PARAMS, Params, Scene, Value, load_params};
use ductile_core::{Integrator, ModelKind};
use std::path::Path;

#[test]
fn the_declared_defaults_build_the_scene() {
    let p = Params::defaults();
    for s in PARAMS {
        assert!(p.get(s.name).is_some(), "no default for '{}'", s.name);
    }
    let scene = Scene::from_params(&p).unwrap();
    assert_eq!(scene.world_frame, "world");
    assert_eq!(scene.sim.model, ModelKind::Corotated);
    assert_eq!(scene.sim.integrator, Integrator::ImplicitEuler);
    let built = scene.objects[0].mesh.build(None).unwrap();
    let (mesh, fixed) = (built.mesh, built.fixed);
    assert_eq!(mesh.num_tets(), 6 * 18 * 3 * 3);
    // The clamp box holds exactly the x = 0 face: 4 × 4 vertices.
    assert_eq!(fixed.len(), 16);
    assert!(fixed.iter().all(|&i| mesh.vertices()[i].x.abs() < 1e-12));
}

#[test]
fn parameter_file_sections_and_overrides() {
    let text = "/**:\n  ros__parameters:\n    material:\n      density: 500.0\nductile:\n  ros__parameters:\n    material: {youngs_modulus: 2000000}\n    solver:\n      model: linear\n";
    let p = Params::parse_file_text(text, "t.yaml", "ductile", Some(&Params::defaults())).unwrap();
    assert_eq!(p.get("material.density"), Some(&Value::Double(500.0)));
    // An integer is accepted for a double.
    assert_eq!(p.get("material.youngs_modulus"), Some(&Value::Double(2.0e6)));
    let mut p = p;
    p.apply_override("gravity:=[0, 0, -1.62]").unwrap();
    p.apply_override("solver.integrator:=explicit_euler").unwrap();
    p.apply_override("mesh.fixed_box_min:=[]").unwrap();
    p.apply_override("mesh.fixed_box_max:=").unwrap();
    let s = Scene::from_params(&p).unwrap();
    assert_eq!(s.sim.gravity.z, -1.62);
    assert_eq!(s.sim.model, ModelKind::Linear);
    assert_eq!(s.sim.integrator, Integrator::ExplicitEuler);
    assert_eq!(s.objects[0].mesh.fixed_box, None);
    // A renamed node reads its own section.
    let q = Params::parse_file_text(
        "arm_sim:\n  ros__parameters:\n    solver: {time_step: 0.002}\n",
        "t.yaml",
        "/arm_sim",
        Some(&Params::defaults()),
    )
    .unwrap();
    assert_eq!(q.get("solver.time_step"), Some(&Value::Double(0.002)));
}

/// Parameter files as `ros 2 launch` and users write them: sections keyed by the node's full
/// name, `/**`, `/**/NAME` and `/NS/*` all apply to node `/lab/soft`; sections for other nodes
/// are ignored as rcl ignores them; the most specific section wins; `use_sim_time` is taken.
#[test]
fn launch_parameter_files_match_the_node_as_rcl_does() {
    let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    material: {density: 500.0, poisson_ratio: 0.25}\n\
/**/soft:\n  ros__parameters:\n    material: {density: 600.0}\n\
/lab/*:\n  ros__parameters:\n    publish_rate: 10.0\n\
/lab/soft:\n  ros__parameters:\n    material: {youngs_modulus: 3.0e6}\n\
/other/soft_arm:\n  ros__parameters:\n    material: {youngs_modulus: 1.0}\n\
camera_driver:\n  ros__parameters:\n    exposure: 3\n";
    let p = Params::parse_file_text(text, "launch.yaml", "/lab/soft", Some(&Params::defaults())).unwrap();
    assert_eq!(p.get("use_sim_time"), Some(&Value::Bool(true)));
    assert_eq!(
        p.get("material.density"),
        Some(&Value::Double(600.0)),
        "/**/soft beats /**"
    );
    assert_eq!(p.get("material.poisson_ratio"), Some(&Value::Double(0.25)));
    assert_eq!(p.get("publish_rate"), Some(&Value::Double(10.0)));
    assert_eq!(p.get("material.youngs_modulus"), Some(&Value::Double(3.0e6)));
    // The same file for a node of another name in another namespace: only `/**` applies.
    let q = Params::parse_file_text(text, "launch.yaml", "/arm/ductile", Some(&Params::defaults())).unwrap();
    assert_eq!(q.get("material.density"), Some(&Value::Double(500.0)));
    assert_eq!(q.get("publish_rate"), Some(&Value::Double(30.0)));
    // A file only for other nodes sets nothing, and is no error.
    let r = Params::parse_file_text(
        "other_node:\n  ros__parameters:\n    gravity: [0, 0, 0]\n",
        "t.yaml",
        "/ductile",
        Some(&Params::defaults()),
    )
    .unwrap();
    assert_eq!(r, Params::defaults());
    // A bare node name in the file is the node at the root namespace; `*` is one token only.
    use ductile::config::node_pattern_matches as m;
    assert!(m("/ductile", "/ductile").unwrap() && !m("/ductile", "/lab/ductile").unwrap());
    assert!(m("/**", "/a/b/c").unwrap() && m("/**/c", "/c").unwrap() && m("/**/c", "/a/b/c").unwrap());
    assert!(m("/a/*", "/a/b").unwrap() && !m("/a/*", "/a/b/c").unwrap() && !m("/*", "/a/b").unwrap());
    assert!(m("/a/**/d", "/a/b/c/d").unwrap() && !m("/a/**/d", "/a/b/c").unwrap());
}

fn err(text: &str) -> ConfigError {
    Params::parse_file_text(text, "bad.yaml", "ductile", Some(&Params::defaults())).unwrap_err()
}

#[test]
fn bad_files_and_values_are_errors_naming_the_key() {
    let cases: [(&str, &str); 10] = [
        (
            "ductile:\n  ros__parameters:\n    material: {youngs_modulas: 1.0}\n",
            "'material.youngs_modulas' (did you mean 'material.youngs_modulus'?)",
        ),
        (
            "ductile:\n  ros__parameters:\n    material: {youngs_modulus: -1.0}\n",
            "'material.youngs_modulus' = -1 is out of range",
        ),
        (
            "ductile:\n  ros__parameters:\n    material: {poisson_ratio: 0.5}\n",
            "'material.poisson_ratio' = 0.5 is out of range",
        ),
        (
            "ductile:\n  ros__parameters:\n    material: {density: fast}\n",
            "'material.density' must be of type double, got \"fast\"",
        ),
        (
            "ductile:\n  ros__parameters:\n    gravity: [0, 0]\n",
            "'gravity' must have 3 elements, got 2",
        ),
        (
            "ductile:\n  ros__parameters:\n    solver: {model: neohookean}\n",
            "'solver.model' = 'neohookean' is not one of",
        ),
        (
            "ductile:\n  ros__parameters:\n    solver: {time_step: 0.0}\n",
            "'solver.time_step' = 0 is out of range",
        ),
        (
            "ductile:\n  ros__parameters:\n    solver: {cg_max_iterations: 2.5}\n",
            "'solver.cg_max_iterations' must be of type integer",
        ),
        (
            "/lab/so*:\n  ros__parameters:\n    gravity: [0, 0, 0]\n",
            "a wildcard is a whole name token",
        ),
        ("ductile:\n  parameters: {}\n", "no 'ros__parameters'"),
    ];
    for (text, expected) in cases {
        let e = err(text).to_string();
        assert!(
            e.contains(expected),
            "{text:?}\n  gave: {e}\n  expected to contain: {expected}"
        );
    }
    assert!(matches!(err("ductile: [unclosed"), ConfigError::Yaml { .. }));
    let mut p = Params::defaults();
    let before = p.clone();
    assert!(p.apply_override("material.youngs_modulus=5").is_err());
    assert!(p.apply_override("material.youngs_modulus:=nan").is_err());
    assert!(p.apply_override("material.youngs_modulus:=.inf").is_err());
    // Each refusal says what is wrong with the value itself (`.nan` was once answered "must
    // have the form name:=value", which it has).
    let refusals = [
        (
            "material.youngs_modulus:=.nan",
            "parameter 'material.youngs_modulus' = '.nan': not a finite number",
        ),
        ("material.youngs_modulus:=-.inf", "'-.inf': not a finite number"),
        ("gravity:=[0, 0", "'[0, 0': not a value in YAML syntax"),
        ("real_time_factor:=1e-300", "out of range [0.001, 1e6] (or 0)"),
        ("real_time_factor:=-1", "out of range [0.001, 1e6] (or 0)"),
        ("material.youngs_modulus=5", "must have the form name:=value"),
    ];
    for (arg, expected) in refusals {
        let e = p.apply_override(arg).unwrap_err().to_string();
        assert!(e.contains(expected), "{arg}: '{e}' lacks '{expected}'");
    }
    // 0 (as fast as possible) and the slowest pace are taken.
    let mut q = p.clone();
    q.apply_override("real_time_factor:=0").unwrap();
    q.apply_override("real_time_factor:=0.001").unwrap();
    assert_eq!(p, before, "a refused value changes nothing");
    let e = load_params(Some(Path::new("/nonexistent.yaml")), &[], "ductile").unwrap_err();
    assert!(e.to_string().contains("/nonexistent.yaml"));
}

#[test]
fn scene_errors_name_the_key() {
    let mut p = Params::defaults();
    p.apply_override("mesh.fixed_group:=clamp").unwrap();
    let e = Scene::from_params(&p).unwrap().objects[0]
        .mesh
        .build(None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mesh.fixed_group") && e.contains("no physical group 'clamp'"),
        "{e}"
    );
    let mut p = Params::defaults();
    p.apply_override("mesh.file:=missing.msh").unwrap();
    let e = Scene::from_params(&p).unwrap().objects[0]
        .mesh
        .build(None)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("mesh.file:") && e.contains("missing.msh"), "{e}");
    let mut p = Params::defaults();
    p.apply_override("mesh.fixed_box_min:=[0, 0]").unwrap();
    assert!(
        Scene::from_params(&p)
            .unwrap_err()
            .to_string()
            .contains("mesh.fixed_box_min")
    );
    let mut p = Params::defaults();
    p.apply_override("mesh.fixed_box_min:=[-10, -10, -10]").unwrap();
    p.apply_override("mesh.fixed_box_max:=[10, 10, 10]").unwrap();
    assert!(
        Scene::from_params(&p).unwrap().objects[0]
            .mesh
            .build(None)
            .unwrap_err()
            .to_string()
            .contains("every vertex is fixed")
    );
}

/// Deep nesting used to take quadratic time (100,000 `[` took over 40 s); it is now an error at
/// the depth bound after reading the text once.
#[test]
fn deeply_nested_files_are_refused() {
    for n in [40, 100_000] {
        let text = format!("ductile:\n  ros__parameters:\n    gravity: {}\n", "[".repeat(n));
        let e = err(&text);
        assert!(matches!(e, ConfigError::Yaml { .. }), "{n}: {e}");
    }
    let mut p = Params::defaults();
    assert!(p.apply_override(&format!("gravity:={}", "[".repeat(100_000))).is_err());
    assert_eq!(p, Params::defaults());
}
