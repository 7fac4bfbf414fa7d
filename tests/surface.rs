//! A user's own object: a surface file (data/surfaces) meshed, placed, carried and published on
//! `~/surface`.
mod common;

use common::weight;
use ductile::config::{Params, Scene};
use ductile::session::Session;
use ductile_core::load_surface;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;

/// The bunny scaled to 10 cm (its longest extent, 1.98 → 0.099 m), turned 90° about z, resting
/// on the grasp demo's table (top face at z = 0) with nothing fixed.
fn bunny_on_table(file: &str) -> (Params, UnitQuaternion<f64>, Vector3<f64>) {
    let scale = 0.05;
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let s = load_surface(Path::new(file)).unwrap();
    let lowest = s
        .vertices()
        .iter()
        .map(|v| (q * (v * scale)).z)
        .fold(f64::INFINITY, f64::min);
    let position = Vector3::new(0.0, 0.0, -lowest);
    let mut p = Params::defaults()
        .with_file(Path::new("config/grasp_demo.yaml"), "ductile")
        .unwrap();
    let qc = q.coords; // [x, y, z, w]
    for o in [
        format!("mesh.file:={file}"),
        format!("mesh.scale:={scale}"),
        format!("mesh.position:=[{}, {}, {}]", position.x, position.y, position.z),
        format!("mesh.orientation:=[{}, {}, {}, {}]", qc.x, qc.y, qc.z, qc.w),
    ] {
        p.apply_override(&o).unwrap();
    }
    (p, q, position)
}

#[test]
fn the_surface_is_published_where_the_user_placed_it() {
    let (p, q, position) = bunny_on_table("data/surfaces/bunny.obj");
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    let input = load_surface(Path::new("data/surfaces/bunny.obj")).unwrap();
    let out = s.outputs(Some((0.0, 0.0))).unwrap();
    // ~/stress_markers draws the user's surface: one point per triangle corner.
    let markers = out.markers.expect("markers");
    assert_eq!(markers.markers[0].points.len(), 3 * 902);
    let surface = out.surface.expect("~/surface");
    assert!(surface.tets.is_empty());
    assert_eq!(surface.surface_triangles.len(), 3 * 902);
    assert_eq!(surface.positions.len(), 3 * 453);
    // At rest the embedding reproduces each placed input vertex to round-off in f64 (1e-12,
    // checked in ductile-core); the message carries f32, whose rounding at 0.1 m is 7e-9.
    for (k, v) in input.vertices().iter().enumerate() {
        let placed = q * (v * 0.05) + position;
        for a in 0..3 {
            let got = surface.positions[3 * k + a] as f64;
            assert!(
                (got - placed[a]).abs() < 2e-8,
                "vertex {k} axis {a}: {got} vs {}",
                placed[a]
            );
        }
    }
    // At rest under gravity the stress is small and finite; none below 0.
    assert!(surface.von_mises.iter().all(|&x| x >= 0.0 && x.is_finite()));
}

#[test]
fn the_bunny_on_a_table_presses_with_its_weight() {
    let (p, _, _) = bunny_on_table("data/surfaces/bunny_binary.stl");
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    // Mass = ρ × the simulation mesh's volume (lumped masses sum to it to round-off).
    let rho = p.f64("material.density").unwrap();
    let volume = s.sim().mesh().total_volume();
    let mass: f64 = s.sim().masses().iter().sum();
    assert!((mass - rho * volume).abs() < 1e-12 * mass, "{mass} vs {}", rho * volume);
    let w = weight(&s);
    for _ in 0..1500 {
        s.step().unwrap();
    }
    let i = s.sim().collider_names().position(|n| n == "table").unwrap();
    let t = s.sim().collider_loads()[i];
    // Settled (1.5 s at 5/s mass damping, as the block of tests/contact.rs): the table carries
    // the weight within 1%.
    assert!(
        ((-t.force.z) - w).abs() < 0.01 * w,
        "table force {:?} vs weight {w}",
        t.force
    );
    // It touches with the bunny's own surface: every contact point of the next step is a vertex
    // of the user's surface as the body carries it (the message's f32 positions round at 1e-8
    // m for 10 cm; the step moves them by well under a micrometre at rest: 1e-6), none deeper
    // than 0.5 mm into the table (its weight over the penalty springs: ~0.1 mm).
    let carried = |s: &mut Session| -> Vec<Vector3<f64>> {
        let out = s.outputs(None).unwrap().surface.unwrap();
        out.positions
            .chunks_exact(3)
            .map(|c| Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64))
            .collect()
    };
    let before = carried(&mut s);
    let (report, _) = s.step().unwrap();
    assert!(t.count > 0 && !report.springs.is_empty());
    let x = s.sim().positions();
    for sp in &report.springs {
        let point: Vector3<f64> = (0..4).map(|a| x[sp.vertices[a]] * sp.weights[a]).sum();
        let nearest = before.iter().map(|c| (c - point).norm()).fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 1e-6,
            "contact point {point:?} is {nearest} m from the surface's vertices"
        );
        assert!(point.z > -5e-4, "{point:?}");
    }
    eprintln!(
        "bunny on the table: {} contact points on its surface",
        report.springs.len()
    );
}

#[test]
fn bad_surface_files_are_refused_with_the_file_named() {
    let dir = std::env::temp_dir().join(format!("ductile_surface_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text, expect) in [
        ("empty.obj", "", "the file is empty"),
        ("words.stl", "hello, not a mesh at all", "not an STL file"),
        ("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "OBJ"),
        ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no triangles"),
        (
            "flat.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            "no cell",
        ),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let mut p = Params::defaults();
        p.apply_override(&format!("mesh.file:={}", path.display())).unwrap();
        p.apply_override("mesh.fixed_box_min:=[]").unwrap();
        p.apply_override("mesh.fixed_box_max:=[]").unwrap();
        let e = Scene::from_params(&p)
            .unwrap()
            .build_mesh(None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(expect) && e.contains(name), "{name}: {e}");
    }
    let mut p = Params::defaults();
    p.apply_override("mesh.orientation:=[0.0, 0.0, 0.5, 0.5]").unwrap();
    let e = Scene::from_params(&p).unwrap_err().to_string();
    assert!(e.contains("mesh.orientation") && e.contains("unit quaternion"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
