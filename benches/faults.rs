//! The fault suite: every decoder of outside data fed generated damage, to show that none of
//! them panics or aborts (a clear error, or a bounded result, is the only way out).
//!
//! - bags (`replay::read_inputs`): the committed grasp bag with 1–3 flipped bytes, a byte
//!   inserted or removed, a cut, or a copied span;
//! - CDR of every input type (`AppliedForce`, `GripperState`): random bytes and damaged
//!   valid encodings;
//! - mesh files: damaged Gmsh (the clamped bar) and TetGen (a generated box) texts;
//! - parameter files: damaged `config/default.yaml`, and a launch-style file (sections `/**`,
//!   `/**/soft`, `/lab/*`, the full name) read for node `/lab/soft`;
//! - URDFs (`robot::parse`): the robot demo's gripper damaged (a tenth of the cases keep its
//!   mesh finger: the hull is the costly part), and one of primitives only;
//! - COLLADA (`collada::points`, then the hull): a cube in millimetres, Y_UP, moved by its node;
//! - TF: CDR of `tf2_msgs/TFMessage` (random and damaged), each decoded one put into a
//!   transform buffer and looked up;
//! - `.vtu` files of `ductile render`: a damaged grid of a box, drawn when accepted;
//! - surface files: the bunny as OBJ, binary STL, binary PLY, and ASCII STL and PLY written
//!   here, damaged (a tenth of the cases each: meshing is the costly part); an accepted one is
//!   meshed (10 cells across, at most 200,000 tets) and its vertices embedded;
//! - surface geometry as scanners and exporters get it wrong: the bunny as a PLY with stray and
//!   sentinel vertices (FLT_MAX, 1e6 m, NaN: used or not), triangles turned (some, or all),
//!   a thin slab or a flat sheet added, or squashed flat, imported as the node imports it
//!   (placed, wound, meshed, embedded): accepted ones must carry every vertex and contact point
//!   within `MAX_CARRIED_WEIGHT`, at finite positions.
//!
//! `cargo bench --bench faults` (env `DUCTILE_FAULT_CASES`, default 100,000 per decoder).
//! Prints cases, clean errors and accepted inputs per decoder, and the failures (panics, or a
//! bag read to a timeline beyond its duration); exits non-zero if there is any. A case that
//! aborted the process would end the run: its absence is part of the result.

use ductile::colliders::ParallelGripper;
use ductile::config::Params;
use ductile::msgs::{AppliedForce, GripperState, TFMessage};
use ductile::record::serialize;
use ductile::replay::{decode, read_inputs};
use ductile_core::{TetMesh, parse_gmsh, parse_tetgen};
use nalgebra::Vector3;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::Instant;

/// Seeded xorshift64.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One generated damage of `base`.
fn damage(base: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng.below(6) {
        0..=1 => {
            for _ in 0..1 + rng.below(3) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
        }
        2 => {
            let i = rng.below(b.len() + 1);
            b.insert(i, rng.next() as u8);
        }
        3 => {
            if !b.is_empty() {
                b.remove(rng.below(b.len()));
            }
        }
        4 => b.truncate(rng.below(b.len() + 1)),
        _ => {
            let (from, len) = (rng.below(b.len()), 1 + rng.below(64));
            let span: Vec<u8> = b[from..(from + len).min(b.len())].to_vec();
            let at = rng.below(b.len() + 1);
            b.splice(at..at, span);
        }
    }
    b
}

/// Cases run, clean errors, accepted inputs and failures of one decoder.
#[derive(Default)]
struct Tally {
    cases: u64,
    errors: u64,
    accepted: u64,
    failures: Vec<String>,
}

impl Tally {
    /// Runs one case: `Ok(true)` accepted, `Ok(false)` refused with an error, `Err` a failure.
    fn run(&mut self, what: impl FnOnce() -> Result<bool, String>) {
        self.cases += 1;
        match catch_unwind(AssertUnwindSafe(what)) {
            Ok(Ok(true)) => self.accepted += 1,
            Ok(Ok(false)) => self.errors += 1,
            Ok(Err(f)) => self.failures.push(f),
            Err(_) => self.failures.push(format!("case {}: panicked", self.cases)),
        }
    }
}

/// The bunny's surface as an ASCII PLY with one generated fault of geometry (see the module's
/// text).
fn wrong_geometry(bunny: &ductile_core::surface::Surface, rng: &mut Rng) -> String {
    let mut v: Vec<[f64; 3]> = bunny.vertices().iter().map(|p| [p.x, p.y, p.z]).collect();
    let mut t: Vec<[usize; 3]> = bunny.triangles().to_vec();
    let far = [f32::MAX as f64, -(f32::MAX as f64), 1e6, 1e3, f64::NAN, 1e-30];
    let n = bunny.vertices().len();
    match rng.below(7) {
        0 | 1 => {
            // Stray vertices, some used by a triangle with two of the bunny's.
            for _ in 0..1 + rng.below(4) {
                let c = far[rng.below(far.len())];
                v.push([c, c * (rng.below(3) as f64 - 1.0), 0.5]);
                if rng.below(3) == 0 {
                    t.push([v.len() - 1, rng.below(n), rng.below(n)]);
                }
            }
        }
        2 => {
            // Some triangles turned (one to all).
            for _ in 0..1 + rng.below(t.len()) {
                let k = rng.below(t.len());
                t[k].swap(1, 2);
            }
        }
        3 => t.iter_mut().for_each(|x| x.swap(1, 2)),
        4 | 5 => {
            // A box 1 m across of 1 µm to 1 cm thickness (a thin slab), or of none (a flat
            // sheet), beside the bunny, wound either way.
            let thick = [0.0, 1e-6, 1e-4, 1e-2][rng.below(4)];
            let base = v.len();
            let slab = ductile_core::surface::Surface::cuboid(Vector3::z(), Vector3::new(1.0, 1.0, thick));
            v.extend(slab.vertices().iter().map(|p| [p.x, p.y, p.z]));
            let turn = rng.below(2) == 0;
            for tri in slab.triangles() {
                let tri = if turn { [tri[0], tri[2], tri[1]] } else { *tri };
                t.push(tri.map(|i| base + i));
            }
        }
        _ => {
            // Squashed toward a plane (to flat).
            let s = [0.0, 1e-9, 1e-6, 1e-3][rng.below(4)];
            v.iter_mut().for_each(|p| p[2] *= s);
        }
    }
    let mut text = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        t.len()
    );
    for p in &v {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for x in &t {
        text += &format!("3 {} {} {}\n", x[0], x[1], x[2]);
    }
    text
}

/// `path` imported as the node imports a surface (the bunny's scale, automatic cells, nothing
/// fixed): `Ok(false)` refused, `Ok(true)` accepted and carried within bounds, `Err` otherwise.
fn import_checked(path: &Path) -> Result<bool, String> {
    let mut p = Params::defaults();
    for o in [
        format!("mesh.file:={}", path.display()),
        "mesh.scale:=0.05".into(),
        "mesh.fixed_box_min:=[]".into(),
        "mesh.fixed_box_max:=[]".into(),
    ] {
        p.apply_override(&o).map_err(|e| e.to_string())?;
    }
    let scene = ductile::config::Scene::from_params(&p).map_err(|e| e.to_string())?;
    let Ok(built) = scene.objects[0].mesh.build(None) else {
        return Ok(false);
    };
    let s = built.surface.ok_or("no surface")?;
    let bounded = |w: &[f64; 4]| {
        w.iter()
            .all(|x| x.is_finite() && x.abs() <= ductile_core::MAX_CARRIED_WEIGHT)
    };
    if !s
        .embedding
        .weights
        .iter()
        .chain(&s.contact_embedding.weights)
        .all(bounded)
    {
        return Err(format!("carried beyond MAX_CARRIED_WEIGHT: {}", s.summary()));
    }
    let (x, _) = s.carried(
        &built.mesh,
        built.mesh.vertices(),
        &vec![0.0; built.mesh.num_vertices()],
    );
    if !x.iter().all(|p| p.iter().all(|c| c.is_finite() && c.abs() <= 1e4)) {
        return Err(format!("a carried vertex not finite or beyond 1e4 m: {}", s.summary()));
    }
    Ok(true)
}

fn main() {
    let cases: u64 = std::env::var("DUCTILE_FAULT_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    // Panics are counted, not printed.
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let mut all: Vec<(&str, Tally, f64)> = Vec::new();

    // Bags.
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/grasp_demo");
    let bag = std::fs::read(src.join("grasp_demo_0.mcap")).unwrap();
    let dir = std::env::temp_dir().join(format!("ductile_faults_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(src.join("metadata.yaml"), dir.join("metadata.yaml")).unwrap();
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let b = damage(&bag, &mut rng);
        std::fs::write(dir.join("grasp_demo_0.mcap"), &b).unwrap();
        t.run(|| match read_inputs(&dir) {
            Ok(r) if r.end_time > 6_533_000_000 => Err(format!("timeline {} s", r.end_time as f64 * 1e-9)),
            Ok(_) => Ok(true),
            Err(_) => Ok(false),
        });
    }
    std::fs::remove_dir_all(&dir).ok();
    all.push(("bag (MCAP)", t, start.elapsed().as_secs_f64()));

    // CDR of the input types.
    let force = serialize(&AppliedForce {
        id: 7,
        vertex: -1,
        radius: 0.02,
        ..Default::default()
    })
    .unwrap();
    let g = ParallelGripper {
        finger: Vector3::new(0.02, 0.03, 0.03),
        friction: -1.0,
    };
    let gripper = serialize(&g.state(0.5, Vector3::zeros(), 0.02)).unwrap();
    for (name, valid) in [("CDR AppliedForce", &force), ("CDR GripperState", &gripper)] {
        let (mut t, start) = (Tally::default(), Instant::now());
        for k in 0..cases {
            let b = if k % 4 == 0 {
                (0..rng.below(256)).map(|_| rng.next() as u8).collect()
            } else {
                damage(valid, &mut rng)
            };
            t.run(|| {
                Ok(if name.ends_with("AppliedForce") {
                    decode::<AppliedForce>(&b).is_ok()
                } else {
                    decode::<GripperState>(&b).is_ok()
                })
            });
        }
        all.push((name, t, start.elapsed().as_secs_f64()));
    }

    // Mesh files.
    let msh = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/meshes/clamped_bar.msh")).unwrap();
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let text = String::from_utf8_lossy(&damage(&msh, &mut rng)).into_owned();
        t.run(|| Ok(parse_gmsh(&text, Path::new("damaged.msh")).is_ok()));
    }
    all.push(("Gmsh .msh", t, start.elapsed().as_secs_f64()));
    let bx = TetMesh::generate_box(Vector3::zeros(), Vector3::repeat(1.0), [3, 2, 2]).unwrap();
    let mut node = format!("{} 3 0 0\n", bx.num_vertices());
    for (i, p) in bx.vertices().iter().enumerate() {
        node.push_str(&format!("{i} {} {} {}\n", p.x, p.y, p.z));
    }
    let mut ele = format!("{} 4 0\n", bx.num_tets());
    for (i, t) in bx.tets().iter().enumerate() {
        ele.push_str(&format!("{i} {} {} {} {}\n", t[0], t[1], t[2], t[3]));
    }
    let (mut t, start) = (Tally::default(), Instant::now());
    for k in 0..cases {
        let (n, e) = if k % 2 == 0 {
            (
                String::from_utf8_lossy(&damage(node.as_bytes(), &mut rng)).into_owned(),
                ele.clone(),
            )
        } else {
            (
                node.clone(),
                String::from_utf8_lossy(&damage(ele.as_bytes(), &mut rng)).into_owned(),
            )
        };
        t.run(|| Ok(parse_tetgen(&n, Path::new("d.node"), &e, Path::new("d.ele")).is_ok()));
    }
    all.push(("TetGen .node/.ele", t, start.elapsed().as_secs_f64()));

    // `.vtu` files for `ductile render`, drawn when they are accepted.
    let vtu_path = std::env::temp_dir().join(format!("ductile_faults_{}.vtu", std::process::id()));
    let mut sim = ductile_core::Simulation::new(bx.clone(), &[0], ductile_core::SimParams::default()).unwrap();
    ductile::vtk::write_vtu(&mut sim, &vtu_path).unwrap();
    let vtu = std::fs::read(&vtu_path).unwrap();
    std::fs::remove_file(&vtu_path).ok();
    let view = ductile::render::View {
        width: 200,
        height: 100,
        ..Default::default()
    };
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let text = String::from_utf8_lossy(&damage(&vtu, &mut rng)).into_owned();
        t.run(
            || match ductile::render::Picture::from_vtu_text(&text, Path::new("damaged.vtu")) {
                Ok(p) => ductile::render::render(&p, &view)
                    .map(|_| true)
                    .map_err(|e| e.to_string())
                    .or(Ok(false)),
                Err(_) => Ok(false),
            },
        );
    }
    all.push(("render .vtu", t, start.elapsed().as_secs_f64()));

    // Surface files: loaded, and when accepted meshed and embedded.
    let surfaces = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/surfaces");
    let bunny = ductile_core::load_surface(&surfaces.join("bunny.obj")).unwrap();
    let mut ascii_stl = String::from("solid bunny\n");
    let mut ascii_ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        bunny.vertices().len(),
        bunny.triangles().len()
    );
    for v in bunny.vertices() {
        ascii_ply += &format!("{} {} {}\n", v.x, v.y, v.z);
    }
    for t in bunny.triangles() {
        ascii_ply += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
        ascii_stl += "facet normal 0 0 0\nouter loop\n";
        for &i in t {
            let v = bunny.vertices()[i];
            ascii_stl += &format!("vertex {} {} {}\n", v.x, v.y, v.z);
        }
        ascii_stl += "endloop\nendfacet\n";
    }
    ascii_stl += "endsolid bunny\n";
    let inputs: [(&str, &str, Vec<u8>); 5] = [
        (
            "surface .obj",
            "obj",
            std::fs::read(surfaces.join("bunny.obj")).unwrap(),
        ),
        (
            "surface .stl binary",
            "stl",
            std::fs::read(surfaces.join("bunny_binary.stl")).unwrap(),
        ),
        (
            "surface .ply binary",
            "ply",
            std::fs::read(surfaces.join("bunny.ply")).unwrap(),
        ),
        ("surface .stl ASCII", "stl", ascii_stl.into_bytes()),
        ("surface .ply ASCII", "ply", ascii_ply.into_bytes()),
    ];
    for (name, ext, valid) in &inputs {
        let path = std::path::PathBuf::from(format!("damaged.{ext}"));
        let (mut t, start) = (Tally::default(), Instant::now());
        for _ in 0..cases / 10 {
            let b = damage(valid, &mut rng);
            t.run(|| match ductile_core::parse_surface(&b, &path) {
                Ok(s) => {
                    let (lo, hi) = s.bounds();
                    match ductile_core::surface::voxelize(&s, (hi - lo).max() / 10.0, 200_000) {
                        Ok(v) => {
                            let e = ductile_core::surface::Embedding::new(&v.mesh, s.vertices());
                            let x = e.positions(&v.mesh, v.mesh.vertices());
                            if x.iter().all(|p| p.iter().all(|c| c.is_finite())) {
                                Ok(true)
                            } else {
                                Err("a non-finite embedded position".into())
                            }
                        }
                        Err(_) => Ok(false),
                    }
                }
                Err(_) => Ok(false),
            });
        }
        all.push((*name, t, start.elapsed().as_secs_f64()));
    }

    std::fs::create_dir_all(&dir).unwrap();
    let (mut t, start) = (Tally::default(), Instant::now());
    for k in 0..cases / 10 {
        let text = wrong_geometry(&bunny, &mut rng);
        std::fs::write(dir.join("wrong.ply"), &text).unwrap();
        t.run(|| import_checked(&dir.join("wrong.ply")).map_err(|e| format!("case {k}: {e}")));
    }
    std::fs::remove_dir_all(&dir).ok();
    all.push(("surface geometry", t, start.elapsed().as_secs_f64()));

    // Parameter files.
    let yaml = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.yaml")).unwrap();
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let text = String::from_utf8_lossy(&damage(&yaml, &mut rng)).into_owned();
        t.run(|| Ok(Params::parse_file_text(&text, "damaged.yaml", "ductile", Some(&Params::defaults())).is_ok()));
    }
    all.push(("parameter file", t, start.elapsed().as_secs_f64()));

    // Launch-style parameter files.
    let launch = b"/**:\n  ros__parameters:\n    use_sim_time: true\n    material: {density: 500.0}\n/**/soft:\n  ros__parameters:\n    material: {youngs_modulus: 2.0e6}\n/lab/*:\n  ros__parameters:\n    publish_rate: 10.0\n/lab/soft:\n  ros__parameters:\n    tf: {wait: 0.2}\ncamera:\n  ros__parameters:\n    exposure: 3\n";
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let text = String::from_utf8_lossy(&damage(launch, &mut rng)).into_owned();
        t.run(|| Ok(Params::parse_file_text(&text, "launch.yaml", "/lab/soft", Some(&Params::defaults())).is_ok()));
    }
    all.push(("launch param file", t, start.elapsed().as_secs_f64()));

    // URDFs.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let paths = ductile::robot::MeshPaths {
        base: Some(root.join("config")),
        ..Default::default()
    };
    let links = ["*".to_string()];
    let primitives = ductile::robot::demo::URDF.replace(
        r#"<mesh filename="../data/surfaces/l_finger.stl" scale="0.3 0.3 0.3"/>"#,
        r#"<capsule radius="0.008" length="0.02"/>"#,
    );
    let (mut t, start) = (Tally::default(), Instant::now());
    for k in 0..cases {
        let base = if k % 10 == 0 {
            ductile::robot::demo::URDF
        } else {
            primitives.as_str()
        };
        let text = String::from_utf8_lossy(&damage(base.as_bytes(), &mut rng)).into_owned();
        t.run(|| match ductile::robot::parse(&text, &links, &paths) {
            Ok(m) if m.colliders.len() > ductile_core::MAX_COLLIDERS => Err(format!("{} colliders", m.colliders.len())),
            Ok(_) => Ok(true),
            Err(_) => Ok(false),
        });
    }
    all.push(("URDF", t, start.elapsed().as_secs_f64()));

    // COLLADA meshes (their points, for a hull).
    let dae = ductile::collada::EXAMPLE_CUBE.as_bytes().to_vec();
    let (mut t, start) = (Tally::default(), Instant::now());
    for _ in 0..cases {
        let text = String::from_utf8_lossy(&damage(&dae, &mut rng)).into_owned();
        t.run(|| {
            Ok(ductile::collada::points(&text)
                .and_then(|p| ductile_core::ConvexHull::of(&p))
                .is_ok())
        });
    }
    all.push(("COLLADA .dae (hull)", t, start.elapsed().as_secs_f64()));

    // TF messages, decoded, buffered and looked up.
    let joints = ductile::robot::demo::joints_at(1.2);
    let tf_valid = serialize(&TFMessage {
        transforms: joints
            .iter()
            .map(|(a, b, p)| ductile::tf::stamped(a, b, 1_000_000_000, p))
            .collect(),
    })
    .unwrap();
    let (mut t, start) = (Tally::default(), Instant::now());
    let mut buffer = ductile::tf::TfBuffer::new(10.0);
    for k in 0..cases {
        let b = if k % 4 == 0 {
            (0..rng.below(512)).map(|_| rng.next() as u8).collect()
        } else {
            damage(&tf_valid, &mut rng)
        };
        if k % 1000 == 0 {
            buffer.clear();
        }
        t.run(|| {
            let Ok(m) = decode::<TFMessage>(&b) else {
                return Ok(false);
            };
            let mut taken = false;
            for tr in &m.transforms {
                taken |= buffer.insert(tr, k % 2 == 0).is_ok();
            }
            for tr in &m.transforms {
                if let Ok((p, _)) = buffer.lookup("world", &tr.child_frame_id, None)
                    && !p
                        .translation
                        .vector
                        .iter()
                        .chain(p.rotation.coords.iter())
                        .all(|x| x.is_finite())
                {
                    return Err(format!("case {k}: a non-finite pose was looked up"));
                }
            }
            Ok(taken)
        });
    }
    all.push(("CDR TFMessage + TF", t, start.elapsed().as_secs_f64()));

    println!(
        "{:<20} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "decoder", "cases", "errors", "accepted", "failures", "s"
    );
    let mut failed = 0;
    for (name, t, s) in &all {
        println!(
            "{name:<20} {:>9} {:>9} {:>9} {:>9} {s:>8.1}",
            t.cases,
            t.errors,
            t.accepted,
            t.failures.len()
        );
        for f in t.failures.iter().take(5) {
            println!("    {f}");
        }
        failed += t.failures.len();
    }
    if failed > 0 {
        std::process::exit(1);
    }
}
