//! Cantilever beam L = 1 m, square section b = 0.1 m, E = 1 MPa, ν = 0.3, clamped at x = 0:
//! tip deflection under refinement against Timoshenko beam theory, and the first bending
//! frequency against Euler–Bernoulli.

mod common;
use common::traction_loads;
use ductile_core::linalg::CholeskyFactor;
use ductile_core::{ModelKind, SimParams, Simulation, StaticSolver, Tangent, TetMesh};
use nalgebra::Vector3;
use std::f64::consts::PI;

const L: f64 = 1.0;
const B: f64 = 0.1;
const E: f64 = 1.0e6;
const NU: f64 = 0.3;
const RHO: f64 = 1000.0;

fn beam(cells: [usize; 3]) -> (TetMesh, Vec<usize>, SimParams) {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(L, B, B), cells).unwrap();
    let clamp = common::on_plane(&mesh, 0, 0.0);
    let mut p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    p.model = ModelKind::Linear;
    p.gravity = Vector3::zeros();
    p.material.youngs_modulus = E;
    p.material.poisson_ratio = NU;
    p.material.density = RHO;
    (mesh, clamp, p)
}

/// Mean vertical displacement of the tip face under a total tip shear `load` [N].
fn tip_deflection(cells: [usize; 3], load: f64) -> f64 {
    let (mesh, clamp, p) = beam(cells);
    let f = traction_loads(&mesh, Vector3::new(0.0, 0.0, load / (B * B)), |x| {
        (x.x - L).abs() < 1e-9
    });
    let mut sim = Simulation::new(mesh.clone(), &clamp, p).unwrap();
    let rep = sim.solve_static(&f, StaticSolver::Direct).unwrap();
    assert!(rep.converged && rep.direct, "{rep:?}");
    let tip = common::on_plane(&mesh, 0, L);
    tip.iter()
        .map(|&i| sim.positions()[i].z - mesh.vertices()[i].z)
        .sum::<f64>()
        / tip.len() as f64
}

/// Timoshenko: `δ = PL³/(3EI) + PL/(κGA)`, κ = 10(1+ν)/(12+11ν) for a rectangle.
fn timoshenko(load: f64) -> f64 {
    let i = B.powi(4) / 12.0;
    let g = E / (2.0 * (1.0 + NU));
    let kappa = 10.0 * (1.0 + NU) / (12.0 + 11.0 * NU);
    load * (L.powi(3) / (3.0 * E * i) + L / (kappa * g * B * B))
}

/// Linear tets lock in bending, so the tip deflection approaches Timoshenko from below and
/// the error falls faster with each refinement (pre-asymptotic; the asymptotic order of the
/// energy norm squared is 2). The stored table was computed by this code; the checks are:
/// the deflections reproduce it (1e-6: the table keeps 7 digits; the direct solve's round-off
/// is ~1e-12), errors fall monotonically, the observed order between the two finest
/// meshes lies between 1.3 and 2.2 and exceeds the coarser pair's, and the finest mesh is
/// within 6% of Timoshenko (4.8% measured).
#[test]
fn cantilever_tip_deflection_converges_to_timoshenko() {
    let load = -1.0;
    let exact = timoshenko(load);
    // (cells, stored deflection [m])
    let table: [([usize; 3], f64); 3] = [([20, 2, 2], REF[0]), ([40, 4, 4], REF[1]), ([80, 8, 8], REF[2])];
    let mut errors = Vec::new();
    for (cells, stored) in table {
        let d = tip_deflection(cells, load);
        let err = (d - exact).abs() / exact.abs();
        println!(
            "{cells:?}: tip deflection {d:.6e} m, Timoshenko {exact:.6e} m, error {:.2}%",
            100.0 * err
        );
        assert!(
            ((d - stored) / stored).abs() < 1e-6,
            "{cells:?}: {d:e} differs from stored {stored:e}"
        );
        assert!(d.abs() < exact.abs(), "linear tets are too stiff, never too soft");
        errors.push(err);
    }
    let p1 = (errors[0] / errors[1]).log2();
    let p2 = (errors[1] / errors[2]).log2();
    println!("observed order: {p1:.3} (coarse pair), {p2:.3} (fine pair)");
    assert!(errors[0] > errors[1] && errors[1] > errors[2]);
    assert!(p2 > p1 && (1.3..2.2).contains(&p2), "orders {p1}, {p2}");
    assert!(errors[2] < 0.06, "finest error {}", errors[2]);
}

const REF: [f64; 3] = [-2.434330e-2, -3.427782e-2, -3.837805e-2];

/// First bending frequency of the refined cantilever (80×10×10 hexes, 48,000 tets) by inverse
/// iteration `K·y = M·x` with the sparse Cholesky of K, against Euler–Bernoulli
/// `f₁ = 1.8751²/(2πL²)·√(EI/ρA)`. The two (y and z) first modes are degenerate for a square
/// section; the Rayleigh quotient converges to their common eigenvalue. Tolerance 3% (1.3%
/// measured): linear tets are slightly too stiff (+), shear and rotary inertia (−1% at
/// L/b = 10) pull the other way.
#[test]
fn cantilever_first_bending_frequency_matches_euler_bernoulli() {
    let (mesh, clamp, p) = beam([80, 10, 10]);
    let mut sim = Simulation::new(mesh, &clamp, p).unwrap();
    sim.assemble_stiffness(Tangent::Warped);
    let m = sim.free_masses().to_vec();
    let k = CholeskyFactor::new(sim.stiffness(), &m, 0.0, 1.0).unwrap();
    let mut x: Vec<f64> = (0..3 * m.len()).map(|i| if i % 3 == 2 { 1.0 } else { 0.0 }).collect();
    let mut omega2 = Vec::new();
    for _ in 0..10 {
        let mx: Vec<f64> = x.iter().enumerate().map(|(i, v)| v * m[i / 3]).collect();
        let y = k.solve(&mx).unwrap();
        let ymx: f64 = y.iter().zip(&mx).map(|(a, b)| a * b).sum();
        let ymy: f64 = y.iter().enumerate().map(|(i, v)| v * v * m[i / 3]).sum();
        omega2.push(ymx / ymy);
        x = y.iter().map(|v| v / ymy.sqrt()).collect();
    }
    // The second bending mode is 39× higher in ω², so after 10 iterations only the degenerate
    // y/z pair is left and the Rayleigh quotient has settled: the last two agree to 1e-9.
    let (a, b) = (omega2[omega2.len() - 2], omega2[omega2.len() - 1]);
    assert!(((a - b) / b).abs() < 1e-9, "inverse iteration not converged: {a} {b}");
    let f = b.sqrt() / (2.0 * PI);
    let eb = 1.8751f64.powi(2) / (2.0 * PI * L * L) * (E * B.powi(4) / 12.0 / (RHO * B * B)).sqrt();
    println!(
        "first bending frequency {f:.5} Hz, Euler-Bernoulli {eb:.5} Hz ({:+.2}%)",
        100.0 * (f / eb - 1.0)
    );
    assert!((f / eb - 1.0).abs() < 0.03, "f = {f} Hz vs {eb} Hz");
}
