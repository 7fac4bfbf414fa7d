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
    on_table(file, 0.05)
}

/// The object of `file` scaled by `scale`, turned 90° about z, resting on the grasp demo's table.
fn on_table(file: &str, scale: f64) -> (Params, UnitQuaternion<f64>, Vector3<f64>) {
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

/// The closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: Vector3<f64>, a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> Vector3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// The user's surface as the session carries it now (`~/surface`): vertices and triangles.
fn carried(s: &mut Session) -> (Vec<Vector3<f64>>, Vec<u32>) {
    let out = s.outputs(None).unwrap().surface().cloned().unwrap();
    let v = out
        .positions
        .chunks_exact(3)
        .map(|c| Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64))
        .collect();
    (v, out.surface_triangles)
}

/// The contact points of `report` (positions after its step) and the largest distance from one
/// of them to the surface `(vertices, triangles)`.
fn contact_points(
    s: &Session,
    report: &ductile_core::StepReport,
    surface: &(Vec<Vector3<f64>>, Vec<u32>),
) -> (Vec<Vector3<f64>>, f64) {
    let x = s.sim().positions();
    let (v, t) = surface;
    let points: Vec<Vector3<f64>> = report
        .springs
        .iter()
        .map(|sp| (0..4).map(|a| x[sp.vertices[a]] * sp.weights[a]).sum())
        .collect();
    let worst = points
        .iter()
        .map(|&p| {
            t.chunks_exact(3)
                .map(|t| (closest_on_triangle(p, v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]) - p).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    (points, worst)
}

#[test]
fn the_surface_is_published_where_the_user_placed_it() {
    let (p, q, position) = bunny_on_table("data/surfaces/bunny.obj");
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    let input = load_surface(Path::new("data/surfaces/bunny.obj")).unwrap();
    let out = s.outputs(Some((0.0, 0.0))).unwrap();
    // ~/stress_markers draws the user's surface: one point per triangle corner.
    let markers = out.markers.clone().expect("markers");
    assert_eq!(markers.markers[0].points.len(), 3 * 902);
    let surface = out.surface().cloned().expect("~/surface");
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
    // It touches with the bunny's own surface: every contact point of the next step lies on a
    // triangle of the user's surface as the body carries it (the message's f32 positions round
    // at 1e-8 m for 10 cm; at rest the body barely deforms between its points: 1e-6), none
    // deeper than 0.5 mm into the table (its weight over the penalty springs: ~0.1 mm).
    let surface = carried(&mut s);
    let (report, _) = s.step().unwrap();
    assert!(t.count > 0 && !report.springs.is_empty());
    let (points, worst) = contact_points(&s, &report, &surface);
    assert!(worst < 1e-6, "a contact point is {worst} m off the bunny's surface");
    assert!(points.iter().all(|p| p.z > -5e-4), "{points:?}");
    eprintln!(
        "bunny on the table: {} contact points, at most {worst:.1e} m off its surface",
        points.len()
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
            "encloses no volume",
        ),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let mut p = Params::defaults();
        p.apply_override(&format!("mesh.file:={}", path.display())).unwrap();
        p.apply_override("mesh.fixed_box_min:=[]").unwrap();
        p.apply_override("mesh.fixed_box_max:=[]").unwrap();
        let e = Scene::from_params(&p).unwrap().objects[0]
            .mesh
            .build(None)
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

#[test]
fn two_fingers_lift_the_mug_by_its_own_surface() {
    // config/mug_demo.yaml: the rubber mug (an open surface) on the table. Settle 0.2 s, then
    // close two 2 × 4 × 6 cm box fingers across its body (8.2 cm) by 2.5 mm and lift 3 cm by
    // +0.7 s; hold 0.2 s.
    let p = Params::defaults()
        .with_file(Path::new("config/mug_demo.yaml"), "ductile")
        .unwrap();
    let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
    let w = weight(&s);
    for _ in 0..200 {
        s.step().unwrap();
    }
    let g = ductile::colliders::ParallelGripper {
        finger: Vector3::new(0.02, 0.04, 0.06),
        friction: -1.0,
    };
    let centre = Vector3::new(0.0, 0.0, 0.05);
    let (t0, z0) = (s.time(), common::centroid(&s).z);
    for state in [
        g.state(0.0, centre, 0.082 + 0.004),
        g.state(t0 + 0.2, centre, 0.082 - 0.0025),
        g.state(t0 + 0.7, centre + Vector3::z() * 0.03, 0.082 - 0.0025),
    ] {
        s.apply_gripper(&state).unwrap();
    }
    let mut report = None;
    for _ in 0..900 {
        report = Some(s.step().unwrap().0);
    }
    let rise = common::centroid(&s).z - z0;
    let loads = s.sim().collider_loads();
    // Lifted with the fingers (3 cm) but for the slip of a soft grasp (a few mm), and held
    // off the table: the fingers carry its weight (within 5%: 0.4 s after the lift it still
    // swings a little), the table nothing.
    assert!(rise > 0.025, "the mug rose {rise} m");
    assert_eq!(loads[2].count, 0, "still on the table");
    let fz = loads[0].force.z + loads[1].force.z;
    assert!((-fz - w).abs() < 0.05 * w, "fingers carry {} N of {w} N", -fz);
    // Every finger contact is a point of the mug's own surface, carried by the body: at rest
    // on the user's triangles (to 1e-12, tests of ductile-core), now where the body took it.
    // A carried triangle stays straight between its vertices (the mug's sides are single
    // triangles 10 cm long) while the body under a finger is dented by the squeeze (1.25 mm a
    // side), so a point is off the carried triangle by at most about that dent: 2 mm.
    let surface = carried(&mut s);
    let report = report.unwrap();
    let (points, worst) = contact_points(&s, &report, &surface);
    assert!(points.len() >= 20, "{} contact points", points.len());
    assert!(worst < 2e-3, "a contact point is {worst} m off the mug's surface");
    eprintln!(
        "mug: rose {rise:.4} m, fingers carry {:.3} of {w:.3} N, {} contact points, at most {worst:.1e} m off its surface",
        -fz,
        points.len()
    );
}

#[test]
fn every_object_of_data_surfaces_loads_and_simulates() {
    // Each object at the automatic resolution (20 cells across), on the table under gravity:
    // 50 steps, its surface published with every vertex of the file, finite.
    for (file, scale) in [
        ("bunny.obj", 0.05),
        ("bunny_binary.stl", 0.05),
        ("bunny.ply", 0.05),
        ("teddy.obj", 0.1),
        ("duck.obj", 0.05),
        ("mug.obj", 1.0),
        ("l_finger.stl", 1.0),
    ] {
        let path = format!("data/surfaces/{file}");
        let (p, _, _) = on_table(&path, scale);
        let mut s = Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1000.0).unwrap();
        for _ in 0..50 {
            s.step().unwrap_or_else(|e| panic!("{file}: {e}"));
        }
        let n = load_surface(Path::new(&path)).unwrap().vertices().len();
        let out = s.outputs(Some((0.0, 0.0))).expect("finite");
        assert_eq!(out.surface().unwrap().positions.len(), 3 * n, "{file}");
    }
}

/// An OBJ of boxes (min corner, size [m]), each as 12 outward triangles
/// ([`Surface::cuboid`]), those numbered in `turned` wound the other way, then `extra` lines.
fn boxes_obj(boxes: &[([f64; 3], [f64; 3])], turned: &[usize], extra: &str) -> String {
    let mut text = String::new();
    let mut face = 0;
    for (k, (lo, size)) in boxes.iter().enumerate() {
        let b = ductile_core::surface::Surface::cuboid(Vector3::from(*lo), Vector3::from(*size));
        for c in b.vertices() {
            text += &format!("v {} {} {}\n", c.x, c.y, c.z);
        }
        for t in b.triangles() {
            let t = if turned.contains(&face) { [t[0], t[2], t[1]] } else { *t };
            let [a, b, c] = t.map(|i| 8 * k + i + 1);
            text += &format!("f {a} {b} {c}\n");
            face += 1;
        }
    }
    text + extra
}

/// The OBJ `text` of [`boxes_obj`] as an ASCII PLY (its vertices in order, unused ones too).
fn ply_of_obj(text: &str) -> String {
    let v: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("v ")).collect();
    let f: Vec<String> = text
        .lines()
        .filter_map(|l| l.strip_prefix("f "))
        .map(|l| {
            let i: Vec<usize> = l.split(' ').map(|x| x.parse::<usize>().unwrap() - 1).collect();
            format!("3 {} {} {}", i[0], i[1], i[2])
        })
        .collect();
    format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n{}\n{}\n",
        v.len(),
        f.len(),
        v.join("\n"),
        f.join("\n")
    )
}

/// The surface of `text` (file `name`) built with `params`, or the error's text.
fn import(name: &str, text: &str, params: &[&str]) -> Result<ductile::config::EmbeddedSurface, String> {
    let dir = std::env::temp_dir().join(format!("ductile_import_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let mut p = Params::defaults();
    p.apply_override(&format!("mesh.file:={}", path.display())).unwrap();
    for o in ["mesh.fixed_box_min:=[]", "mesh.fixed_box_max:=[]"]
        .iter()
        .chain(params)
    {
        p.apply_override(o).unwrap();
    }
    let built = Scene::from_params(&p).unwrap().objects[0].mesh.build(None);
    std::fs::remove_file(&path).unwrap();
    built.map(|b| b.surface.unwrap()).map_err(|e| e.to_string())
}

/// Surfaces as exporters and scanners write them wrong: each becomes the body it means, with a
/// warning that says what was found, or is refused naming the real cause and a change that helps.
#[test]
fn surfaces_written_wrong_become_the_body_they_mean_or_are_refused_with_the_cause() {
    let cube = ([0.0, 0.0, 0.0], [0.1, 0.1, 0.1]);
    // At the automatic 20 cells across a 10 cm cube is 8,000 cells of 5 mm: 1e-3 m³ (exact to
    // round-off, 1e-12 relative).
    let volume_is_the_cubes = |s: &ductile::config::EmbeddedSurface| (s.mesh_volume - 1e-3).abs() < 1e-15;

    // A scanner's sentinel vertex at FLT_MAX that no triangle uses: left out (it once halted the
    // node after 33 steps, silently).
    let s = import(
        "sentinel.ply",
        &ply_of_obj(&boxes_obj(&[cube], &[], "v 3.4028235e38 3.4028235e38 0\n")),
        &[],
    )
    .unwrap();
    assert_eq!((s.unused_vertices, s.surface.vertices().len()), (1, 8));
    assert!(s.summary().contains("1 vertices no triangle uses left out") && s.warnings().is_empty());
    assert!(volume_is_the_cubes(&s));

    // Wound inward (inside-out), or 3 of its 12 triangles turned: the same cube, and said so.
    let all: Vec<usize> = (0..12).collect();
    let s = import("inward.obj", &boxes_obj(&[cube], &all, ""), &[]).unwrap();
    assert!(s.orientation.inside_out && volume_is_the_cubes(&s), "{}", s.summary());
    assert!(s.summary().contains("wound inside-out"), "{}", s.summary());
    let s = import("turned.obj", &boxes_obj(&[cube], &[0, 5, 9], ""), &[]).unwrap();
    assert_eq!(s.orientation.turned, 3);
    assert!(
        volume_is_the_cubes(&s) && s.summary().contains("3 triangles wound against"),
        "{}",
        s.summary()
    );

    // A 0.1 mm slab at 5 mm cells: one layer of whole cells, 50× its volume, warned with figures.
    let slab = import("slab.obj", &boxes_obj(&[([0.0; 3], [0.1, 0.1, 1e-4])], &[], ""), &[]).unwrap();
    let w = slab.warnings().join("; ");
    assert!((slab.mesh_volume / slab.surface_volume - 50.0).abs() < 1e-6, "{w}");
    assert!(
        w.contains("5000% of the surface's") && w.contains("thinner than a cell are inflated"),
        "{w}"
    );

    // Two cubes meeting along an edge: two pieces, not hinged, and said so.
    let hinged = boxes_obj(&[cube, ([0.1, 0.1, 0.0], [0.1, 0.1, 0.1])], &[], "");
    let s = import("hinged.obj", &hinged, &["mesh.resolution:=0.01"]).unwrap();
    assert_eq!(s.pieces, 2);
    assert!(
        s.summary().contains("2 pieces that touch at most along an edge"),
        "{}",
        s.summary()
    );

    // Refused, naming the cause: a coordinate beyond any position (in millimetres, unscaled),
    // a flat sheet, a cell larger than half the object.
    let far = boxes_obj(&[([1e9, 0.0, 0.0], [100.0, 100.0, 100.0])], &[], "");
    let e = import("far.obj", &far, &[]).unwrap_err();
    assert!(e.contains("beyond ±1e4 m") && e.contains("mesh.scale: 0.001"), "{e}");
    let sheet = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n";
    let e = import("sheet.obj", sheet, &[]).unwrap_err();
    assert!(e.contains("encloses no volume") && e.contains("sheet.obj"), "{e}");
    let e = import(
        "huge_cell.obj",
        &boxes_obj(&[cube], &[], ""),
        &["mesh.resolution:=1000.0"],
    )
    .unwrap_err();
    assert!(
        e.contains("more than half the object's") && e.contains("mesh.resolution"),
        "{e}"
    );
}
