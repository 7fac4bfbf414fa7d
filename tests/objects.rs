//! Scenes of several named objects (`objects: [a, b]`): per-object keys with fallback, one body
//! of all objects, per-object messages by the objects' own indices, forces on a named object,
//! `a|b` entries in `~/contacts`, and a grasp that picks one of two objects.
mod common;

use ductile::colliders::{ParallelGripper, mesh_bounds};
use ductile::config::{ConfigError, Params, Scene};
use ductile::msgs::AppliedForce;
use ductile::session::Session;
use nalgebra::Vector3;

const DEMO: &str = "config/two_objects_demo.yaml";
const G: f64 = 9.81;

fn params(more: &[&str]) -> Params {
    let mut p = Params::defaults()
        .with_file(std::path::Path::new(DEMO), "ductile")
        .unwrap();
    for o in more {
        p.apply_override(o).unwrap();
    }
    p
}

fn session(more: &[&str]) -> Session {
    Session::from_scene(&Scene::from_params(&params(more)).unwrap(), None, 1000.0).unwrap()
}

/// Mass of each object [kg] (the body's lumped masses, summed by object).
fn object_masses(s: &Session) -> [f64; 2] {
    let mut m = [0.0; 2];
    for (&o, &mass) in s.sim().vertex_objects().iter().zip(s.sim().masses()) {
        m[o as usize] += mass;
    }
    m
}

/// Centroid of the object `k`'s vertices, weighted by mass.
fn object_centroid(s: &Session, k: u32) -> Vector3<f64> {
    let sim = s.sim();
    let (mut sum, mut total) = (Vector3::zeros(), 0.0);
    for ((&o, &m), x) in sim.vertex_objects().iter().zip(sim.masses()).zip(sim.positions()) {
        if o == k {
            sum += x * m;
            total += m;
        }
    }
    sum / total
}

#[test]
fn each_object_takes_its_own_keys_and_falls_back_to_the_top_level_ones() {
    let scene = Scene::from_params(&params(&[])).unwrap();
    let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["soft", "firm"]);
    let (soft, firm) = (&scene.objects[0], &scene.objects[1]);
    assert_eq!(soft.mesh.box_origin, Vector3::new(-0.025, -0.06, 0.0));
    assert_eq!(firm.mesh.box_origin, Vector3::new(-0.025, 0.02, 0.0));
    // Own keys, else the top-level ones.
    assert_eq!(soft.params.material.youngs_modulus, 2.0e5);
    assert_eq!(firm.params.material.youngs_modulus, 1.0e6);
    assert_eq!(firm.params.material.poisson_ratio, 0.3);
    assert_eq!(
        (soft.params.material.density, firm.params.material.density),
        (1000.0, 500.0)
    );
    assert_eq!(firm.mesh.box_size, soft.mesh.box_size);
    // Damping too: the top-level 5/s for both, unless an object sets its own.
    assert_eq!((soft.params.damping.mass, firm.params.damping.mass), (5.0, 5.0));
    let own = Scene::from_params(&params(&["firm.damping.mass:=20.0", "firm.damping.stiffness:=0.001"])).unwrap();
    assert_eq!(own.objects[0].params.damping, soft.params.damping);
    assert_eq!(
        (
            own.objects[1].params.damping.mass,
            own.objects[1].params.damping.stiffness
        ),
        (20.0, 0.001)
    );

    // The body holds both blocks; each object's mass is its density times its volume
    // (5 × 4 × 4 cm = 8e-5 m³) to rounding: the lumped masses sum by tet to ρV exactly.
    let s = session(&[]);
    assert_eq!(s.sim().mesh().num_tets(), 2 * 480);
    let [m_soft, m_firm] = object_masses(&s);
    assert!(
        (m_soft - 0.08).abs() < 1e-12 && (m_firm - 0.04).abs() < 1e-12,
        "{m_soft} {m_firm}"
    );
    // The firm block is five times stiffer: its stable explicit step is shorter by √(5·2)
    // (c² = E/ρ, ten times larger), and the estimate is the smaller of the two.
    let alone = |e: f64, rho: f64| {
        let mut p = Params::defaults();
        for o in [
            "mesh.box_size:=[0.05, 0.04, 0.04]".to_string(),
            "mesh.box_cells:=[5, 4, 4]".into(),
            "mesh.fixed_box_min:=[]".into(),
            "mesh.fixed_box_max:=[]".into(),
            format!("material.youngs_modulus:={e}"),
            format!("material.density:={rho}"),
        ] {
            p.apply_override(&o).unwrap();
        }
        Session::from_scene(&Scene::from_params(&p).unwrap(), None, 1.0)
            .unwrap()
            .sim()
            .estimate_stable_time_step()
    };
    let (h_soft, h_firm) = (alone(2.0e5, 1000.0), alone(1.0e6, 500.0));
    assert!((h_soft / h_firm - 10f64.sqrt()).abs() < 1e-9, "{h_soft} / {h_firm}");
    assert!((s.sim().estimate_stable_time_step() - h_firm).abs() < 1e-15);
}

#[test]
fn bad_object_keys_are_refused_with_the_key_and_the_reason() {
    let err = |over: &[&str]| -> String {
        let mut p = params(&[]);
        for o in over {
            if let Err(e) = p.apply_override(o) {
                return e.to_string();
            }
        }
        match Scene::from_params(&p) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{over:?} was accepted"),
        }
    };
    let e = err(&["stiff.material.youngs_modulus:=1.0e6"]);
    assert!(
        e.contains("stiff.material.youngs_modulus") && e.contains("not one of objects"),
        "{e}"
    );
    let e = err(&["soft.contact.stiffness:=1.0"]);
    assert!(e.contains("whole scene") && e.contains("contact.stiffness"), "{e}");
    let e = err(&["objects:=[soft, soft]"]);
    assert!(e.contains("named twice"), "{e}");
    let e = err(&["objects:=[mesh, firm]"]);
    assert!(e.contains("'mesh'") && e.contains("section"), "{e}");
    let e = err(&["objects:=['a-b', firm]"]);
    assert!(e.contains("'a-b'") && e.contains("not a name"), "{e}");
    // An object's own value is checked as the top-level one is, and the error names the object.
    let e = err(&["firm.material.poisson_ratio:=0.5"]);
    assert!(
        e.contains("firm.material.poisson_ratio") || e.contains("object 'firm'"),
        "{e}"
    );
    let mut p = params(&[]);
    p.apply_override("firm.mesh.file:=no_such_file.msh").unwrap();
    let Err(ConfigError::Object { name, .. }) = Scene::from_params(&p).and_then(|s| s.build(None)) else {
        panic!("a missing file of one object is its error");
    };
    assert_eq!(name, "firm");
}

#[test]
fn each_object_has_its_own_mesh_message_and_marker_and_forces_name_their_object() {
    let mut s = session(&[]);
    let out = s.outputs(Some((0.0, 0.0))).unwrap();
    assert_eq!(out.objects.len(), 2);
    for o in &out.objects {
        // 6 × 5 × 5 grid vertices and 480 tets each, by the object's own indices.
        assert_eq!(o.mesh.positions.len(), 3 * 150);
        assert_eq!(o.mesh.tets.len(), 4 * 480);
        assert!(o.mesh.tets.iter().chain(&o.mesh.surface_triangles).all(|&v| v < 150));
        assert!(o.surface.is_none());
    }
    let (lo, _) = mesh_bounds(&out.objects[1].mesh);
    assert!(
        (lo.y - 0.02).abs() < 1e-6,
        "the firm block's mesh is the firm block: {lo:?}"
    );
    let markers = out.markers.unwrap();
    let ns: Vec<&str> = markers.markers.iter().map(|m| m.ns.as_str()).collect();
    assert_eq!(ns, ["soft", "firm", "colliders"]);
    // Apart, nothing but the table touches them: ~/contacts has the table alone.
    let names: Vec<String> = out.contacts.unwrap().colliders.into_iter().map(|c| c.name).collect();
    assert_eq!(names, ["table"]);

    // A force on the firm block's vertex 0 acts on body vertex 150, and an unknown object is
    // refused, changing nothing.
    let f = AppliedForce::new(1, 0, [0.0; 3], 0.0, [0.0, 0.0, 1.0], 0.0).on("firm");
    let Ok(ductile::session::ForceChange::Set { vertices, .. }) = s.apply_force(&f) else {
        panic!("refused");
    };
    assert_eq!(vertices, [150]);
    let bad = s.apply_force(&f.clone().on("glass")).unwrap_err();
    assert_eq!(bad.field, "object");
    assert!(bad.reason.contains("soft, firm"), "{}", bad.reason);
    // By point: the surface vertices of the named object only (the soft block's corner is
    // nearer, but the force names the firm block).
    let by_point = AppliedForce::new(2, -1, [0.0, -0.02, 0.04], 0.0, [0.0, 0.0, 1.0], 0.0).on("firm");
    let Ok(ductile::session::ForceChange::Set { vertices, .. }) = s.apply_force(&by_point) else {
        panic!("refused");
    };
    assert!(
        vertices.iter().all(|&v| s.sim().vertex_objects()[v] == 1),
        "{vertices:?}"
    );
}

#[test]
fn two_stacked_objects_report_their_contact_as_a_pair() {
    // The firm block 1 mm above the soft one, both on the table; 1.5 s to land and settle
    // (mass damping 5/s).
    let mut s = session(&[
        "soft.mesh.box_origin:=[-0.025, -0.02, 0.0]",
        "firm.mesh.box_origin:=[-0.025, -0.02, 0.041]",
    ]);
    let [m_soft, m_firm] = object_masses(&s);
    let (mut table_z, mut pair_z, mut pen, mut n) = (0.0, 0.0, 0.0f64, 0);
    for step in 0..1500 {
        let stepped = s.tick([], (0.0, 0.0)).stepped.unwrap();
        assert!(stepped.report.energy.total().is_finite());
        if step >= 1300 {
            let c = s.contact_message().unwrap();
            let table = c.colliders.iter().find(|c| c.name == "table").unwrap();
            let pair = c
                .colliders
                .iter()
                .find(|c| c.name == "soft|firm")
                .expect("the blocks touch");
            table_z += table.wrench.force.z;
            pair_z += pair.wrench.force.z;
            pen = pen.max(pair.max_penetration);
            n += 1;
        }
    }
    let (table_z, pair_z) = (table_z / n as f64, pair_z / n as f64);
    let (w_soft, w_firm) = (m_soft * G, m_firm * G);
    eprintln!(
        "stacked: table {table_z:.5} N (weights {:.5}), soft|firm {pair_z:.5} N (firm {w_firm:.5}), penetration {pen:.3e} m",
        w_soft + w_firm
    );
    // At rest the table carries both weights (the force on it is down) and the soft block the
    // firm one's (the force on the soft block from the firm one is down); 1% allows the
    // residual ringing averaged over the last 0.2 s, as in the core's stacked-block test.
    assert!(
        (-table_z - (w_soft + w_firm)).abs() < 0.01 * (w_soft + w_firm),
        "table {table_z} N, weights {}",
        w_soft + w_firm
    );
    assert!(
        (-pair_z - w_firm).abs() < 0.01 * w_firm,
        "soft|firm {pair_z} N, firm weight {w_firm}"
    );
    // No point deeper than W/k: all of the upper weight on a single point.
    let k = s.sim().params().contact.stiffness;
    assert!(
        pen > 0.0 && pen < w_firm / k,
        "penetration {pen} vs W/k = {}",
        w_firm / k
    );
}

#[test]
fn the_grasp_example_picks_one_of_two_objects_and_the_other_stays() {
    let mut s = session(&[]);
    for _ in 0..500 {
        s.step().unwrap();
    }
    let out = s.outputs(None).unwrap();
    let firm_before: Vec<f32> = out.objects[1].mesh.positions.clone();
    let (lo, hi) = mesh_bounds(&out.objects[0].mesh);
    // The example's plan, for the soft block's bounds: 5 cm up.
    let (t0, lift) = (s.time() + 0.1, 0.05);
    let c0 = object_centroid(&s, 0);
    let (_, plan) = ParallelGripper::grasp(lo, hi, t0, lift, 0.012, -1.0);
    for g in &plan {
        s.apply_gripper(g).unwrap();
    }
    // To the end of the lift and 0.8 s of holding.
    while s.time() < t0 + 1.8 + 0.8 {
        s.step().unwrap();
    }
    let rise = object_centroid(&s, 0).z - c0.z;
    eprintln!(
        "grasp of soft: rise {rise:.5} m; fingers {:.5} N; table {:.5} N",
        s.sim().collider_loads()[..2].iter().map(|l| l.force.z).sum::<f64>(),
        s.sim().collider_loads()[2].force.z
    );
    // The soft block follows the fingers up; the bar on slip is the grasp test's, 2 mm.
    assert!((rise - lift).abs() < 2e-3, "the soft block rose {rise} m");
    // The fingers carry the soft block's weight (the table none of it), 1% as in the grasp test.
    let w_soft = object_masses(&s)[0] * G;
    let fingers: f64 = s.sim().collider_loads()[..2].iter().map(|l| l.force.z).sum();
    assert!(
        (-fingers - w_soft).abs() < 0.01 * w_soft,
        "fingers {fingers} N, weight {w_soft}"
    );
    // The firm block stayed where it was: no vertex moved by more than 0.1 mm.
    let out = s.outputs(None).unwrap();
    let moved = out.objects[1]
        .mesh
        .positions
        .iter()
        .zip(&firm_before)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!(
        "firm moved {moved:.3e} m; weights soft {:.5} N firm {:.5} N",
        w_soft,
        object_masses(&s)[1] * G
    );
    assert!(moved < 1e-4, "the firm block moved {moved} m");
    // And the table carries exactly it: its weight, 1%.
    let w_firm = object_masses(&s)[1] * G;
    let table = s.sim().collider_loads()[2].force.z;
    assert!(
        (-table - w_firm).abs() < 0.01 * w_firm,
        "table {table} N, firm weight {w_firm}"
    );
}

/// Objects that start inside one another cannot be parted by contact (they stayed merged, with
/// no `a|b` contact and no word): refused, naming the pair and the depth. Side by side, or
/// touching face to face, they are taken.
#[test]
fn objects_that_start_inside_one_another_are_refused_with_the_pair_and_depth() {
    // firm moved to y from -4 to 0 cm: 2 cm into soft (y from -6 to -2 cm).
    let e = Scene::from_params(&params(&["firm.mesh.box_origin:=[-0.025, -0.04, 0.0]"]))
        .unwrap()
        .simulation(None)
        .unwrap_err()
        .to_string();
    // The deepest boundary vertex of one inside the other: soft's face y = -2 cm at mid-height,
    // 2 cm from firm's faces y = -4 cm and z = 0 (exact for boxes, to round-off).
    assert!(
        e.contains("start inside one another") && e.contains("'soft'") && e.contains("'firm'"),
        "{e}"
    );
    assert!(
        e.contains("up to 2.000e-2 m deep") && e.contains("mesh.box_origin"),
        "{e}"
    );
    // Touching along y = -2 cm: one block resting against the other.
    Scene::from_params(&params(&["firm.mesh.box_origin:=[-0.025, -0.02, 0.0]"]))
        .unwrap()
        .simulation(None)
        .unwrap();
}
