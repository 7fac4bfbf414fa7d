//! Several objects in one body, each with its own material and damping: every object answers as
//! it would alone. Two free bars in uniaxial tension side by side carry their own analytic
//! strains (ε_x = σ/E_k, ε_y = ε_z = −ν_k σ/E_k), each object's mass is its own ρ_k V_k, each
//! slows down by its own mass damping exactly, and each vibrates as it does alone in a scene of
//! its own damping.

mod common;
use common::{distorted_box, fitted_strain, quiet_params, traction_loads};
use ductile_core::{
    Integrator, Material, ModelKind, ObjectParams, Rayleigh, Simulation, StaticSolver, StepInput, TetMesh,
};
use nalgebra::Vector3;

const SIZE: Vector3<f64> = Vector3::new(0.2, 0.05, 0.04);
const SIGMA: f64 = 1.0e3; // [Pa]: strains near 1e-3 and below, small for the linear model
/// The second bar lies beside the first, 5 cm apart in y.
const GAP: f64 = 0.1;

/// Two distorted bars as one mesh: object 0 at the origin, object 1 shifted by `GAP` in y.
fn two_bars() -> (TetMesh, Vec<u32>, usize) {
    let a = distorted_box(SIZE, [8, 3, 3], 0.3, 17);
    let b = distorted_box(SIZE, [8, 3, 3], 0.3, 41);
    let n = a.num_vertices();
    let mut v = a.vertices().to_vec();
    v.extend(b.vertices().iter().map(|p| p + Vector3::new(0.0, GAP, 0.0)));
    let mut tets = a.tets().to_vec();
    tets.extend(b.tets().iter().map(|t| t.map(|i| i + n)));
    let labels: Vec<u32> = (0..tets.len()).map(|t| (t >= a.num_tets()) as u32).collect();
    (TetMesh::new(v, tets).unwrap(), labels, n)
}

fn materials() -> [Material; 2] {
    [
        Material {
            youngs_modulus: 2.0e5,
            poisson_ratio: 0.25,
            density: 1000.0,
        },
        Material {
            youngs_modulus: 1.5e6,
            poisson_ratio: 0.45,
            density: 400.0,
        },
    ]
}

fn simulation() -> (Simulation, usize) {
    let (mesh, labels, n) = two_bars();
    let mut p = quiet_params();
    p.model = ModelKind::Linear;
    // As for the single free bar: CG on the singular, consistent system to 1e-10 relative
    // bounds the strain error near 1e-9 relative; 1e-7 is the tolerance below.
    p.newton.tolerance = 1e-9;
    p.cg.tolerance = 1e-10;
    let mut sim = Simulation::new(mesh, &[], p).unwrap();
    let objects = materials().map(|material| ObjectParams {
        material,
        ..ObjectParams::of(&p)
    });
    sim.set_objects(&labels).unwrap();
    sim.set_object_params(&objects).unwrap();
    (sim, n)
}

#[test]
fn two_bars_of_different_materials_each_carry_their_own_uniaxial_strain() {
    let (mut sim, n) = simulation();
    let mesh = sim.mesh().clone();
    // ±σ on the end faces of both bars (x = 0 and x = L).
    let end = |x: f64| move |p: &Vector3<f64>| (p.x - x).abs() < 1e-12;
    let plus = traction_loads(&mesh, Vector3::new(SIGMA, 0.0, 0.0), end(SIZE.x));
    let minus = traction_loads(&mesh, Vector3::new(-SIGMA, 0.0, 0.0), end(0.0));
    let f: Vec<_> = plus.iter().zip(&minus).map(|(a, b)| a + b).collect();
    let rep = sim.solve_static(&f, StaticSolver::Cg).unwrap();
    assert!(rep.converged, "{rep:?}");
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    for (k, m) in materials().iter().enumerate() {
        let idx = if k == 0 { 0..n } else { n..mesh.num_vertices() };
        let eps = fitted_strain(&mesh.vertices()[idx.clone()], &sim.positions()[idx]);
        let (exx, lat) = (SIGMA / m.youngs_modulus, -m.poisson_ratio * SIGMA / m.youngs_modulus);
        assert!(rel(eps[(0, 0)], exx) < 1e-7, "object {k}: ε_x {} vs {exx}", eps[(0, 0)]);
        assert!(rel(eps[(1, 1)], lat) < 1e-7, "object {k}: ε_y {} vs {lat}", eps[(1, 1)]);
        assert!(rel(eps[(2, 2)], lat) < 1e-7, "object {k}: ε_z {} vs {lat}", eps[(2, 2)]);
        for (i, j) in [(0, 1), (1, 2), (0, 2)] {
            assert!(
                eps[(i, j)].abs() < 1e-7 * exx,
                "object {k}: shear ε_{i}{j} = {}",
                eps[(i, j)]
            );
        }
    }
    // The stresses reported per tet are σ_xx = σ in both bars (each with its own E and ν).
    for (t, st) in sim.tet_stresses().iter().enumerate() {
        assert!(
            (st.stress[(0, 0)] - SIGMA).abs() < 1e-6 * SIGMA,
            "tet {t}: σ_xx {}",
            st.stress[(0, 0)]
        );
    }
}

#[test]
fn each_objects_mass_is_its_own_density_times_its_volume() {
    let (sim, n) = simulation();
    let volume = SIZE.x * SIZE.y * SIZE.z;
    for (k, m) in materials().iter().enumerate() {
        let range = if k == 0 { 0..n } else { n..sim.positions().len() };
        let mass: f64 = sim.masses()[range].iter().sum();
        let want = m.density * volume;
        // Lumped masses sum to ρ·(sum of tet volumes), which is the box's volume to round-off.
        assert!(rel_err(mass, want) < 1e-12, "object {k}: {mass} kg vs {want}");
    }
    // Without per-object parameters, both take the scene's density.
    let (mesh, labels, _) = two_bars();
    let mut p = quiet_params();
    p.model = ModelKind::Linear;
    let mut plain = Simulation::new(mesh, &[], p).unwrap();
    plain.set_objects(&labels).unwrap();
    let total: f64 = plain.masses().iter().sum();
    assert!(rel_err(total, 2.0 * p.material.density * volume) < 1e-12);
}

fn rel_err(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn object_parameters_that_do_not_fit_are_refused_and_change_nothing() {
    let (mut sim, _) = simulation();
    let before = sim.masses().to_vec();
    let p = *sim.params();
    // One entry for two labelled objects.
    let one = [ObjectParams::of(&p)];
    let e = sim.set_object_params(&one).unwrap_err().to_string();
    assert!(e.contains("parameters for 1 objects") && e.contains("2"), "{e}");
    // An invalid material.
    let mut bad = [ObjectParams::of(&p), ObjectParams::of(&p)];
    bad[1].material.poisson_ratio = 0.5;
    assert!(sim.set_object_params(&bad).is_err());
    assert_eq!(sim.masses(), &before[..]);
    assert_eq!(sim.object_params()[1].material.youngs_modulus, 1.5e6);
}

/// Damping of the two bars: the first mass damping alone, the second both kinds. Explicit
/// integration takes stiffness damping only while h·β·ω_max² stays below ~2: β is 100 times
/// smaller there.
fn damping(integrator: Integrator) -> [Rayleigh; 2] {
    let beta = match integrator {
        Integrator::ImplicitEuler => 2e-3,
        Integrator::ExplicitEuler => 2e-5,
    };
    [
        Rayleigh {
            mass: 5.0,
            stiffness: 0.0,
        },
        Rayleigh {
            mass: 40.0,
            stiffness: beta,
        },
    ]
}

fn damped(integrator: Integrator, h: f64) -> (Simulation, usize) {
    let (mut sim, n) = simulation();
    let mut p = *sim.params();
    p.integrator = integrator;
    p.time_step = h;
    p.cg.tolerance = 1e-12;
    sim.set_params(p).unwrap();
    let objects: Vec<ObjectParams> = sim
        .object_params()
        .iter()
        .zip(damping(integrator))
        .map(|(o, damping)| ObjectParams { damping, ..*o })
        .collect();
    sim.set_object_params(&objects).unwrap();
    (sim, n)
}

/// A rigid translation feels no elastic force and no stiffness damping (K annihilates it), so
/// each object's velocity decays by its own mass damping alone: by 1/(1 + h·α) a step with
/// backward Euler, by (1 − h·α) with symplectic Euler.
#[test]
fn each_object_slows_down_by_its_own_mass_damping() {
    for (integrator, h, steps) in [
        (Integrator::ImplicitEuler, 1e-3, 20),
        (Integrator::ExplicitEuler, 1e-5, 200),
    ] {
        let (mut sim, n) = damped(integrator, h);
        let v0 = Vector3::new(0.3, -0.2, 0.1);
        let x0 = sim.positions().to_vec();
        sim.set_state(&x0, &vec![v0; x0.len()]).unwrap();
        for _ in 0..steps {
            sim.step(&StepInput::default()).unwrap();
        }
        for (k, d) in damping(integrator).iter().enumerate() {
            let factor = match integrator {
                Integrator::ImplicitEuler => (1.0 / (1.0 + h * d.mass)).powi(steps),
                Integrator::ExplicitEuler => (1.0 - h * d.mass).powi(steps),
            };
            let range = if k == 0 { 0..n } else { n..x0.len() };
            let worst = sim.velocities()[range]
                .iter()
                .map(|v| (v - v0 * factor).norm())
                .fold(0.0, f64::max);
            // CG to 1e-12 relative each step (implicit), round-off alone (explicit).
            assert!(
                worst < 1e-9 * v0.norm(),
                "{integrator:?}, object {k}: off the decay {factor} by {worst:e} m/s"
            );
        }
    }
}

/// Each bar, stretched by 1% and let go, vibrates in the two-object body as it does alone in a
/// scene whose material and damping are its own (the scene-wide damping of a single object).
#[test]
fn each_object_vibrates_as_it_does_alone_with_its_own_damping() {
    let stretch =
        |x: &[Vector3<f64>]| -> Vec<Vector3<f64>> { x.iter().map(|p| Vector3::new(p.x * 1.01, p.y, p.z)).collect() };
    for (integrator, h, steps) in [
        (Integrator::ImplicitEuler, 1e-3, 30),
        (Integrator::ExplicitEuler, 1e-5, 300),
    ] {
        let (mut both, n) = damped(integrator, h);
        let x0 = both.positions().to_vec();
        let nv = x0.len();
        both.set_state(&stretch(&x0), &vec![Vector3::zeros(); nv]).unwrap();
        for _ in 0..steps {
            both.step(&StepInput::default()).unwrap();
        }
        let (mesh, labels, _) = two_bars();
        for k in 0..2 {
            let range = if k == 0 { 0..n } else { n..nv };
            // The bar alone: its own tets, renumbered from 0.
            let tets: Vec<[usize; 4]> = mesh
                .tets()
                .iter()
                .zip(&labels)
                .filter(|(_, l)| **l as usize == k)
                .map(|(t, _)| t.map(|i| i - range.start))
                .collect();
            let alone_mesh = TetMesh::new(mesh.vertices()[range.clone()].to_vec(), tets).unwrap();
            let mut p = *both.params();
            p.material = materials()[k];
            p.damping = damping(integrator)[k];
            let mut alone = Simulation::new(alone_mesh, &[], p).unwrap();
            alone
                .set_state(&stretch(&x0[range.clone()]), &vec![Vector3::zeros(); range.len()])
                .unwrap();
            for _ in 0..steps {
                alone.step(&StepInput::default()).unwrap();
            }
            let moved = alone
                .positions()
                .iter()
                .zip(&x0[range.clone()])
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            let off = alone
                .positions()
                .iter()
                .zip(&both.positions()[range.clone()])
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            // The 1% stretch moves the ends by 1 mm; each solve (to 1e-12 relative, of the whole
            // body's right-hand side in one, of the bar's in the other) leaves differences far
            // below 1e-9 of that.
            assert!(moved > 1e-4, "{integrator:?}, object {k}: moved only {moved} m");
            eprintln!("{integrator:?}, object {k}: moved {moved:.3e} m, {off:.3e} m from the bar alone");
            assert!(
                off < 1e-9 * moved,
                "{integrator:?}, object {k}: {off:e} m from the bar alone"
            );
        }
    }
}
