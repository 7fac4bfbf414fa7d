//! Mesh loading, validation and surface extraction on the Gmsh meshes of data/meshes,
//! TetGen round trips, generated boxes and malformed files.

mod common;
use common::meshes_dir;
use ductile_core::TET_FACES;
use ductile_core::{MeshError, MeshFileError, TetMesh, load_mesh};
use ductile_core::{parse_gmsh, parse_tetgen};
use nalgebra::Vector3;
use std::collections::HashMap;
use std::path::Path;

/// Checks the boundary surface: every directed edge appears once and its reverse once (closed,
/// consistently oriented), the divergence theorem gives the tet volume (outward), and the Euler
/// characteristic V − E + F matches the expected genus.
fn check_surface(mesh: &TetMesh, euler: i64) {
    let tris = mesh.boundary_faces();
    let x = mesh.vertices();
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for t in &tris {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "directed edge {a}->{b} used {n} times");
        assert_eq!(
            directed.get(&(b, a)),
            Some(&1),
            "edge {a}-{b} is not shared by exactly two triangles"
        );
    }
    // Divergence theorem: V = Σ x0·((x1−x0)×(x2−x0))/6 over outward triangles. Same
    // arithmetic as the tet volumes in another order: 1e-10 relative.
    let v_surf: f64 = tris
        .iter()
        .map(|t| x[t[0]].dot(&(x[t[1]] - x[t[0]]).cross(&(x[t[2]] - x[t[0]]))) / 6.0)
        .sum();
    let v = mesh.total_volume();
    assert!(
        ((v_surf - v) / v).abs() < 1e-10,
        "surface volume {v_surf:e} vs tets {v:e}"
    );
    let nv = mesh.boundary_vertices().len() as i64;
    let ne = directed.len() as i64 / 2;
    assert_eq!(nv - ne + tris.len() as i64, euler, "Euler characteristic");
}

#[test]
fn loads_every_bundled_gmsh_mesh() {
    // (file, vertices, tets, Euler characteristic of the surface, analytic volume, tolerance)
    // Volumes of curved shapes are those of the inscribed polyhedra: below the analytic value
    // by about the chordal error of Gmsh's element size (2–6% here).
    let r = 0.02;
    let cases: [(&str, usize, usize, i64, f64, f64); 6] = [
        ("clamped_bar.msh", 374, 980, 2, 0.2 * 0.02 * 0.02, 1e-12),
        // The whole bar: its notch is a slit, its sides' vertices doubled below the tip.
        ("notched_bar.msh", 1515, 6048, 2, 0.21 * 0.02 * 0.03, 1e-12),
        ("bar_msh22.msh", 739, 2395, 2, 0.2 * 0.02 * 0.02, 1e-12),
        ("cylinder.msh", 409, 1423, 2, std::f64::consts::PI * r * r * 0.1, 0.03),
        (
            "sphere.msh",
            466,
            1800,
            2,
            4.0 / 3.0 * std::f64::consts::PI * 0.05f64.powi(3),
            0.03,
        ),
        (
            "torus.msh",
            398,
            1066,
            0,
            2.0 * std::f64::consts::PI.powi(2) * 0.05 * 0.015f64.powi(2),
            0.07,
        ),
    ];
    let mut seen = 0;
    for (file, nv, nt, euler, volume, tol) in cases {
        let loaded = load_mesh(&meshes_dir().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let m = &loaded.mesh;
        assert_eq!((m.num_vertices(), m.num_tets()), (nv, nt), "{file}");
        let v = m.total_volume();
        assert!(
            v <= volume * (1.0 + 1e-12) && (v - volume).abs() <= tol * volume,
            "{file}: volume {v:e} vs {volume:e}"
        );
        for t in 0..m.num_tets() {
            assert!(m.rest_volume(t) > 0.0);
        }
        check_surface(m, euler);
        seen += 1;
    }
    // Every mesh in the folder is covered.
    let files = std::fs::read_dir(meshes_dir())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "msh"))
        .count();
    assert_eq!(seen, files);
}

#[test]
fn clamped_bar_has_its_clamp_group_on_the_x0_face() {
    let loaded = load_mesh(&meshes_dir().join("clamped_bar.msh")).unwrap();
    let clamp = &loaded.groups["clamp"];
    let x = loaded.mesh.vertices();
    assert!(!clamp.is_empty());
    assert!(
        clamp.iter().all(|&i| x[i].x.abs() < 1e-9),
        "clamp vertices must lie on x = 0"
    );
    let on_face = (0..x.len()).filter(|&i| x[i].x.abs() < 1e-9).count();
    assert_eq!(clamp.len(), on_face, "the clamp group is the whole x = 0 face");
    assert_eq!(loaded.groups["body"].len(), x.len());
}

fn write_tetgen(mesh: &TetMesh, base: usize, flip: bool) -> (String, String) {
    let mut node = format!("# written by the test\n{} 3 0 0\n", mesh.num_vertices());
    for (i, p) in mesh.vertices().iter().enumerate() {
        node += &format!("{} {:.17e} {:.17e} {:.17e}\n", i + base, p.x, p.y, p.z);
    }
    let mut ele = format!("{} 4 0\n", mesh.num_tets());
    for (i, t) in mesh.tets().iter().enumerate() {
        let t = if flip { [t[0], t[2], t[1], t[3]] } else { *t };
        ele += &format!(
            "{} {} {} {} {}  # tet\n",
            i + base,
            t[0] + base,
            t[1] + base,
            t[2] + base,
            t[3] + base
        );
    }
    (node, ele)
}

#[test]
fn tetgen_round_trip_with_either_index_base_and_orientation() {
    let mesh = load_mesh(&meshes_dir().join("sphere.msh")).unwrap().mesh;
    for (base, flip) in [(0, false), (1, false), (1, true)] {
        let (node, ele) = write_tetgen(&mesh, base, flip);
        let back = parse_tetgen(&node, Path::new("s.node"), &ele, Path::new("s.ele"))
            .unwrap()
            .mesh;
        assert_eq!(back.num_tets(), mesh.num_tets());
        assert_eq!(back.vertices(), mesh.vertices());
        let vol = back.total_volume();
        assert!(((vol - mesh.total_volume()) / vol).abs() < 1e-12);
    }
    // Files on disk, through load_mesh.
    let dir = std::env::temp_dir().join(format!("ductile_tetgen_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (node, ele) = write_tetgen(&mesh, 1, false);
    std::fs::write(dir.join("m.node"), node).unwrap();
    std::fs::write(dir.join("m.ele"), ele).unwrap();
    assert_eq!(load_mesh(&dir.join("m.node")).unwrap().mesh.num_tets(), mesh.num_tets());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn generated_box_is_conforming_and_exact() {
    let m = TetMesh::generate_box(Vector3::new(1.0, -1.0, 0.5), Vector3::new(0.3, 0.2, 0.1), [3, 4, 2]).unwrap();
    assert_eq!(m.num_tets(), 6 * 3 * 4 * 2);
    assert_eq!(m.num_vertices(), 4 * 5 * 3);
    assert!((m.total_volume() - 0.3 * 0.2 * 0.1).abs() < 1e-15);
    // Conforming: every interior face is shared by exactly two tets (else the surface would
    // contain interior faces and fail the closedness and volume checks).
    check_surface(&m, 2);
    // Boundary triangles: 2 per boundary quad.
    assert_eq!(m.boundary_faces().len(), 2 * 2 * (3 * 4 + 4 * 2 + 3 * 2));
    assert!(matches!(
        TetMesh::generate_box(Vector3::zeros(), Vector3::new(1.0, 0.0, 1.0), [1, 1, 1]),
        Err(MeshError::BadBox { .. })
    ));
    assert!(matches!(
        TetMesh::generate_box(Vector3::zeros(), Vector3::repeat(1.0), [1, 0, 1]),
        Err(MeshError::BadBox { .. })
    ));
}

#[test]
fn invalid_meshes_name_the_element() {
    let v = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
    ];
    let e = TetMesh::new(v.clone(), vec![[0, 2, 1, 3]]).unwrap_err();
    assert_eq!(
        e,
        MeshError::Inverted {
            tet: 0,
            volume: -1.0 / 6.0
        }
    );
    assert!(e.to_string().contains("tet 0 is inverted"), "{e}");
    let mut flat = v.clone();
    flat[3] = Vector3::new(0.2, 0.2, 1e-13);
    assert!(matches!(
        TetMesh::new(flat, vec![[0, 1, 2, 3]]),
        Err(MeshError::Degenerate { tet: 0, .. })
    ));
    assert_eq!(
        TetMesh::new(v.clone(), vec![[0, 1, 2, 4]]).unwrap_err(),
        MeshError::IndexOutOfRange {
            tet: 0,
            vertex: 4,
            count: 4
        }
    );
    assert_eq!(
        TetMesh::new(v.clone(), vec![[0, 1, 1, 3]]).unwrap_err(),
        MeshError::RepeatedVertex { tet: 0, vertex: 1 }
    );
    let mut extra = v.clone();
    extra.push(Vector3::new(5.0, 5.0, 5.0));
    assert_eq!(
        TetMesh::new(extra, vec![[0, 1, 2, 3]]).unwrap_err(),
        MeshError::OrphanVertex { vertex: 4 }
    );
    let mut nan = v.clone();
    nan[2].y = f64::NAN;
    assert!(matches!(
        TetMesh::new(nan, vec![[0, 1, 2, 3]]),
        Err(MeshError::NonFiniteVertex { vertex: 2, .. })
    ));
    assert_eq!(TetMesh::new(v, vec![]).unwrap_err(), MeshError::Empty);
}

const GOOD_22: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n2 5 \"clamp\"\n$EndPhysicalNames\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n$Elements\n2\n1 2 2 5 1 1 2 3\n2 4 2 0 1 1 2 3 4\n$EndElements\n";

fn syntax_line(e: MeshFileError) -> (usize, String) {
    match e {
        MeshFileError::Syntax { line, expected, .. } => (line, expected),
        other => panic!("expected a syntax error, got {other}"),
    }
}

#[test]
fn malformed_gmsh_files_report_line_and_expectation() {
    let p = Path::new("t.msh");
    let ok = parse_gmsh(GOOD_22, p).unwrap();
    assert_eq!(ok.groups["clamp"], vec![0, 1, 2]);
    // Truncated inside $Nodes: the error is at the line after the last one, expecting a node.
    let cut: String = GOOD_22.lines().take(11).map(|l| format!("{l}\n")).collect();
    let (line, expected) = syntax_line(parse_gmsh(&cut, p).unwrap_err());
    assert_eq!(line, 12);
    assert!(expected.contains("node line"), "{expected}");
    // A bad coordinate.
    let bad = GOOD_22.replace("2 1 0 0\n", "2 1 zero 0\n");
    let (line, expected) = syntax_line(parse_gmsh(&bad, p).unwrap_err());
    assert_eq!(line, 11);
    assert!(expected.contains("<x>"), "{expected}");
    // Binary files are refused with the reason.
    let (line, expected) = syntax_line(parse_gmsh(&GOOD_22.replace("2.2 0 8", "2.2 1 8"), p).unwrap_err());
    assert_eq!(line, 2);
    assert!(expected.contains("ASCII"));
    // Unknown version.
    let (_, expected) = syntax_line(parse_gmsh(&GOOD_22.replace("2.2 0 8", "3.0 0 8"), p).unwrap_err());
    assert!(expected.contains("2.2 or 4.1"));
    // A tet that refers to a missing node.
    let e = parse_gmsh(&GOOD_22.replace("1 1 2 3 4\n", "1 1 2 3 9\n"), p).unwrap_err();
    assert!(e.to_string().contains("node 9"), "{e}");
    // An inverted tet is reported by element and volume.
    let e = parse_gmsh(&GOOD_22.replace("1 1 2 3 4\n", "1 1 3 2 4\n"), p).unwrap_err();
    assert!(
        matches!(
            e,
            MeshFileError::Mesh {
                source: MeshError::Inverted { tet: 0, .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("t.msh") && e.to_string().contains("inverted"),
        "{e}"
    );
    // Not a mesh at all.
    assert!(parse_gmsh("hello\n", p).is_err());
    assert!(matches!(parse_gmsh("", p), Err(MeshFileError::Content { .. })));
}

#[test]
fn malformed_gmsh41_and_tetgen_files_report_line() {
    let text = std::fs::read_to_string(meshes_dir().join("clamped_bar.msh")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let start = lines.iter().position(|l| *l == "$Elements").unwrap();
    // Cut the file in the middle of the element section.
    let cut = lines[..start + 40].join("\n");
    let (line, expected) = syntax_line(parse_gmsh(&cut, Path::new("c.msh")).unwrap_err());
    assert_eq!(line, start + 41);
    assert!(expected.contains("element"), "{expected}");
    let p = Path::new("x.node");
    let q = Path::new("x.ele");
    let node = "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
    assert!(parse_tetgen(node, p, "1 4 0\n0 0 1 2 3\n", q).is_ok());
    let (line, expected) = syntax_line(parse_tetgen(node, p, "1 4 0\n0 0 1 2\n", q).unwrap_err());
    assert_eq!(line, 2);
    assert!(expected.contains("4 node indices"), "{expected}");
    let (line, _) = syntax_line(parse_tetgen("4 3 0 0\n0 0 0 0\n1 1 0\n", p, "", q).unwrap_err());
    assert_eq!(line, 3);
    assert!(matches!(
        load_mesh(Path::new("mesh.stl")),
        Err(MeshFileError::UnknownFormat { .. })
    ));
    assert!(matches!(
        load_mesh(Path::new("/nonexistent/m.msh")),
        Err(MeshFileError::Io { .. })
    ));
    // TET_FACES is the outward convention the surface relies on.
    assert_eq!(TET_FACES[3], [1, 2, 3]);
}

/// What went wrong: a mesh listing every tet twice was accepted (double mass and stiffness),
/// and a FIFO given as a mesh file blocked the loader forever.
#[test]
fn duplicated_tets_and_non_regular_files_are_refused() {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::repeat(1.0), [1, 1, 1]).unwrap();
    let mut tets = mesh.tets().to_vec();
    tets.push([tets[2][1], tets[2][0], tets[2][3], tets[2][2]]); // tet 2 again, reordered
    let e = TetMesh::new(mesh.vertices().to_vec(), tets).unwrap_err();
    assert_eq!(e, MeshError::DuplicateTet { tet: 6, first: 2 });

    let dir = std::env::temp_dir().join(format!("ductile_fifo_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe.msh");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let e = load_mesh(&fifo).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
    let e = load_mesh(&dir).unwrap_err().to_string(); // a directory named like a mesh
    assert!(e.contains("unsupported") || e.contains("not a regular file"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

/// What went wrong: a node id given twice silently replaced the first node, and the error that
/// followed blamed an inverted tet. Now the second use is the error, with its line.
#[test]
fn a_node_id_given_twice_is_an_error_at_its_line() {
    let text = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n2 0 0 1\n$EndNodes\n";
    let e = parse_gmsh(text, Path::new("twice.msh")).unwrap_err().to_string();
    assert!(e.contains("twice.msh:9") && e.contains("node 2 again"), "{e}");
}

/// What went wrong: an element type ductile does not know was skipped silently, so a hexahedral
/// or mistyped mesh lost volume without a word. Now every element line is checked against the
/// Gmsh types: another volume element, an unknown type or a wrong node count is an error at its line.
#[test]
fn unknown_and_non_tet_elements_are_errors_at_their_line() {
    let p = Path::new("t.msh");
    for (element, wanted) in [
        ("2 99 2 0 1 1 2 3 4\n", "Gmsh element type"),
        ("2 5 2 0 1 1 2 3 4 1 2 3 4\n", "tetrahedra only"),
        ("2 4 2 0 1 1 2 3 4 4\n", "4 nodes for a 4-node tetrahedron"),
        ("2 2 2 0 1 1 2\n", "3 nodes for a 3-node triangle"),
    ] {
        let text = GOOD_22.replace("2 4 2 0 1 1 2 3 4\n", element);
        let (line, expected) = syntax_line(parse_gmsh(&text, p).unwrap_err());
        assert_eq!(line, 18, "{element}");
        assert!(expected.contains(wanted), "{element}: {expected}");
    }
    // Gmsh 4.1: an element block of an unknown type.
    let text = std::fs::read_to_string(meshes_dir().join("clamped_bar.msh")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let block = lines.iter().position(|l| *l == "$Elements").unwrap() + 2;
    let mut bad: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut fields: Vec<&str> = lines[block].split_whitespace().collect();
    fields[2] = "77";
    bad[block] = fields.join(" ");
    let (line, expected) = syntax_line(parse_gmsh(&bad.join("\n"), Path::new("c.msh")).unwrap_err());
    assert_eq!(line, block + 2);
    assert!(expected.contains("Gmsh element type"), "{expected}");
}
