//! Plasticity: the update rule on one tet against a hand computation, the permanent
//! set it leaves against the hand-solved equilibrium, the clamp at `max`, and a beam that
//! stays bent after a load beyond yield while one loaded below yield springs back.

mod common;

use ductile_core::StepInput;
use ductile_core::{Integrator, ModelKind, Plasticity, SimParams, Simulation, TetMesh};
use nalgebra::Vector3;

use common::{L, hand_case, one_step, plastic_params};

#[test]
fn one_update_follows_the_rule_applied_by_hand() {
    // Apex moved by (0.001, 0, 0.002)·L: ε_zz = 0.002, γ_zx = ∂u_x/∂z = 0.001, the rest 0.
    // ‖ε‖ = 2.236e-3 > yield 1e-3, so ε_pl = h·creep·ε = 0.1·ε (h = 1 ms, creep 100 1/s).
    let (d, pl) = hand_case();
    let expected = [0.0, 0.0, 2e-4, 0.0, 0.0, 1e-4];
    for integrator in [Integrator::ImplicitEuler, Integrator::ExplicitEuler] {
        for model in [ModelKind::Linear, ModelKind::Corotated] {
            let (_, p) = one_step(model, integrator, pl, d);
            for k in 0..6 {
                // Linear: exact up to round-off. Corotated: the strain of the unrotated frame
                // differs from the linear one by O(‖∇u‖²) ≈ 5e-6, times h·creep = 0.1: 5e-7.
                let tol = if model == ModelKind::Linear { 1e-15 } else { 1e-6 };
                assert!(
                    (p[k] - expected[k]).abs() < tol,
                    "{model:?} {integrator:?}: ε_pl {p:?} vs {expected:?}"
                );
            }
        }
    }
    // Below yield nothing flows.
    let small = Plasticity {
        yield_strain: 3e-3,
        ..pl
    };
    let (_, p) = one_step(ModelKind::Corotated, Integrator::ImplicitEuler, small, d);
    assert_eq!(p, [0.0; 6]);
    // h·creep is clamped to 1 and ‖ε_pl‖ to max.
    let fast = Plasticity {
        yield_strain: 1e-3,
        creep: 1e6,
        max: 1e-3,
    };
    let (_, p) = one_step(ModelKind::Linear, Integrator::ImplicitEuler, fast, d);
    let norm = p.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((norm - 1e-3).abs() < 1e-15, "‖ε_pl‖ = {norm}");
    // Direction kept: ε_pl ∥ ε.
    assert!((p[5] / p[2] - 0.5).abs() < 1e-12);
}

#[test]
fn the_permanent_set_is_the_equilibrium_of_the_plastic_strain() {
    let d = Vector3::new(0.001, 0.0, 0.002) * L;
    let pl = Plasticity {
        yield_strain: 1e-3,
        creep: 100.0,
        max: 1.0,
    };
    for model in [ModelKind::Linear, ModelKind::Corotated] {
        let (mut sim, p) = one_step(model, Integrator::ImplicitEuler, pl, d);
        // Freeze the plastic strain (no further flow), then let the apex settle: backward Euler
        // with h = 10 s and heavy damping is a damped fixed-point iteration on the statics.
        let mut q = *sim.params();
        q.plasticity.yield_strain = 1e9;
        q.time_step = 10.0;
        q.damping.mass = 1.0;
        sim.set_params(q).unwrap();
        for _ in 0..200 {
            sim.step(&StepInput::default()).unwrap();
        }
        assert_eq!(sim.plastic_strains()[0], p, "frozen plastic strain changed");
        let u = sim.positions()[3] - Vector3::z() * L;
        // By hand: the apex is in equilibrium when V·σ(ε(u) − ε_pl)·b3 = 0 with ε(u) =
        // sym(u ⊗ b3), b3 = e_z/L, i.e. (μ u_x, μ u_y, (λ+2μ) u_z)/L = σ_pl·e_z with
        // σ_pl = 2μ ε_pl + λ tr(ε_pl) I.
        let (lambda, mu) = sim.params().material.lame();
        let (exx, eyy, ezz) = (p[0], p[1], p[2]);
        let (exz, eyz) = (0.5 * p[5], 0.5 * p[4]);
        let tr = exx + eyy + ezz;
        let s_xz = 2.0 * mu * exz;
        let s_yz = 2.0 * mu * eyz;
        let s_zz = 2.0 * mu * ezz + lambda * tr;
        let expected = Vector3::new(s_xz / mu, s_yz / mu, s_zz / (lambda + 2.0 * mu)) * L;
        // Linear: the fixed point is exact (1e-12 of the set after 200 contraction steps).
        // Corotated: the unrotated-frame strain differs from the linear one by O(‖∇u‖) ≈ 3e-4
        // relative at this set.
        let tol = if model == ModelKind::Linear { 1e-12 } else { 1e-3 };
        assert!(
            (u - expected).norm() < tol * expected.norm(),
            "{model:?}: permanent set {u:?} vs {expected:?} by hand"
        );
        assert!(expected.norm() > 1e-5, "the test needs a visible set");
    }
}

/// A 0.3 m beam (E = 1 MPa) clamped at x = 0, pushed down at the tip for 1 s, then released;
/// returns the tip deflection under load and 2 s after the release.
fn push_and_release(pl: Plasticity) -> (f64, f64, Simulation) {
    let mesh = TetMesh::generate_box(
        Vector3::new(0.0, -0.025, 0.0),
        Vector3::new(0.3, 0.05, 0.05),
        [18, 3, 3],
    )
    .unwrap();
    let clamp = mesh.vertices_in_box(&Vector3::new(-1e-6, -1.0, -1.0), &Vector3::new(1e-6, 1.0, 1.0));
    let tip: Vec<usize> = (0..mesh.num_vertices())
        .filter(|&v| (mesh.vertices()[v].x - 0.3).abs() < 1e-9)
        .collect();
    let mut p = plastic_params(ModelKind::Corotated, Integrator::ImplicitEuler, pl);
    p.damping.mass = 30.0;
    let mut sim = Simulation::new(mesh, &clamp, p).unwrap();
    let mut ext = vec![Vector3::zeros(); sim.positions().len()];
    for &v in &tip {
        ext[v] = Vector3::new(0.0, 0.0, -2.0 / tip.len() as f64);
    }
    let z0: f64 = tip.iter().map(|&v| sim.positions()[v].z).sum::<f64>() / tip.len() as f64;
    let mean_z = |sim: &Simulation| tip.iter().map(|&v| sim.positions()[v].z).sum::<f64>() / tip.len() as f64;
    for _ in 0..1000 {
        sim.step(&StepInput::forces(&ext)).unwrap();
    }
    let loaded = z0 - mean_z(&sim);
    for _ in 0..2000 {
        sim.step(&StepInput::default()).unwrap();
    }
    (loaded, z0 - mean_z(&sim), sim)
}

#[test]
fn a_beam_loaded_beyond_yield_stays_bent_and_below_yield_springs_back() {
    // 2 N at the tip bends the beam ~3 cm: strains near the clamp reach ~1e-2.
    let (loaded, after, sim) = push_and_release(Plasticity {
        yield_strain: 2e-3,
        creep: 20.0,
        max: 0.05,
    });
    assert!(loaded > 0.01, "loaded deflection {loaded}");
    // Permanent set: after 2 s unloaded (ζ ≈ 0.85, many time constants) the beam keeps a
    // sizeable part of its deflection, and it is settled.
    assert!(after > 0.2 * loaded, "set {after} m of {loaded} m");
    let vmax = sim.velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(vmax < 1e-4, "still moving at {vmax} m/s");
    let max_pl = sim
        .plastic_strains()
        .iter()
        .map(|p| p.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    assert!(
        max_pl > 2e-3 && max_pl <= 0.05 + 1e-15,
        "largest plastic strain {max_pl}"
    );

    // Yield above every strain the load causes: no plastic strain, back to rest.
    let (loaded, after, sim) = push_and_release(Plasticity {
        yield_strain: 0.5,
        creep: 20.0,
        max: 0.05,
    });
    assert!(sim.plastic_strains().iter().all(|p| *p == [0.0; 6]));
    // Elastic: the residual is the decay of the damped motion after 2 s, ~e^{-15·2}.
    assert!(after.abs() < 1e-6 * loaded, "residual {after} m of {loaded} m");
}

#[test]
fn plasticity_is_refused_with_stvk_and_reset_clears_it() {
    let bad = SimParams {
        model: ModelKind::Stvk,
        plasticity: Plasticity {
            yield_strain: 1e-3,
            creep: 1.0,
            max: 1.0,
        },
        damping: ductile_core::Rayleigh::NONE,
        ..Default::default()
    };
    assert!(bad.validate().unwrap_err().to_string().contains("stvk"));
    let (mut sim, p) = one_step(
        ModelKind::Linear,
        Integrator::ImplicitEuler,
        Plasticity {
            yield_strain: 1e-3,
            creep: 100.0,
            max: 1.0,
        },
        Vector3::new(0.0, 0.0, 0.003),
    );
    assert_ne!(p, [0.0; 6]);
    sim.reset();
    assert_eq!(sim.plastic_strains()[0], [0.0; 6]);
}
