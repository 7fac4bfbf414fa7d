//! Helpers shared by the validation tests.
#![allow(dead_code)]

use ductile_core::{
    CgParams, Collider, Integrator, ModelKind, Plasticity, Shape, SimParams, Simulation, StepInput, TetMesh,
};
use nalgebra::{Isometry3, Matrix3, Matrix4, Vector3, Vector4};
use std::path::PathBuf;

/// Deterministic pseudo-random numbers in [-1, 1) (64-bit LCG), so tests are repeatable.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    pub fn vec3(&mut self) -> Vector3<f64> {
        Vector3::new(self.next(), self.next(), self.next())
    }
}

/// A box mesh whose interior vertices are moved randomly by up to `amount` × cell size, so
/// that no result can lean on the regular grid.
pub fn distorted_box(size: Vector3<f64>, cells: [usize; 3], amount: f64, seed: u64) -> TetMesh {
    let mesh = TetMesh::generate_box(Vector3::zeros(), size, cells).unwrap();
    let boundary = mesh.boundary_vertices();
    let h = Vector3::new(
        size.x / cells[0] as f64,
        size.y / cells[1] as f64,
        size.z / cells[2] as f64,
    );
    let mut rng = Lcg(seed);
    let mut v = mesh.vertices().to_vec();
    for (i, p) in v.iter_mut().enumerate() {
        let d = rng.vec3();
        if boundary.binary_search(&i).is_err() {
            *p += d.component_mul(&h) * amount;
        }
    }
    TetMesh::new(v, mesh.tets().to_vec()).unwrap()
}

pub fn meshes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/meshes")
}

/// A box of `size` [m] in `cells` hex cells clamped at x = 0, with the default parameters
/// but no damping.
pub fn clamped_beam(size: Vector3<f64>, cells: [usize; 3]) -> Simulation {
    let mesh = TetMesh::generate_box(Vector3::zeros(), size, cells).unwrap();
    let clamp = on_plane(&mesh, 0, 0.0);
    let p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    Simulation::new(mesh, &clamp, p).unwrap()
}

/// Parameters with no gravity and a tight CG tolerance.
pub fn quiet_params() -> SimParams {
    let mut p = SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..SimParams::default()
    };
    p.gravity = Vector3::zeros();
    p.cg.tolerance = 1e-12;
    p.cg.max_iterations = 10_000;
    p
}

/// Area-weighted nodal loads of a uniform traction `t` [Pa] on the boundary triangles whose
/// vertices all satisfy `on_face` (consistent loads of linear triangles: 1/3 of t·A each).
pub fn traction_loads(mesh: &TetMesh, t: Vector3<f64>, on_face: impl Fn(&Vector3<f64>) -> bool) -> Vec<Vector3<f64>> {
    let x = mesh.vertices();
    let mut f = vec![Vector3::zeros(); x.len()];
    for tri in mesh.boundary_faces() {
        if tri.iter().all(|&i| on_face(&x[i])) {
            let area = 0.5 * (x[tri[1]] - x[tri[0]]).cross(&(x[tri[2]] - x[tri[0]])).norm();
            for &i in &tri {
                f[i] += t * (area / 3.0);
            }
        }
    }
    f
}

/// Vertices with |x_axis − value| ≤ 1e-9.
pub fn on_plane(mesh: &TetMesh, axis: usize, value: f64) -> Vec<usize> {
    (0..mesh.num_vertices())
        .filter(|&i| (mesh.vertices()[i][axis] - value).abs() <= 1e-9)
        .collect()
}

/// CG settings with block-Jacobi alone.
pub fn cg_params(tolerance: f64, max_iterations: usize) -> CgParams {
    CgParams {
        tolerance,
        max_iterations,
        two_level: false,
        ..CgParams::default()
    }
}

/// One tet with plasticity, for the plasticity tests.
pub const L: f64 = 0.1;

/// The corner tet x0 = 0, x1 = L·e_x, x2 = L·e_y, x3 = L·e_z with its base fixed: only the
/// apex (vertex 3) moves. Its shape gradients are b1 = e_x/L, b2 = e_y/L, b3 = e_z/L.
pub fn corner_tet(params: SimParams) -> Simulation {
    let mesh = TetMesh::new(
        vec![Vector3::zeros(), Vector3::x() * L, Vector3::y() * L, Vector3::z() * L],
        vec![[0, 1, 2, 3]],
    )
    .unwrap();
    Simulation::new(mesh, &[0, 1, 2], params).unwrap()
}

pub fn plastic_params(model: ModelKind, integrator: Integrator, plasticity: Plasticity) -> SimParams {
    SimParams {
        model,
        integrator,
        plasticity,
        gravity: Vector3::zeros(),
        damping: ductile_core::Rayleigh::NONE,
        ..Default::default()
    }
}

/// Apex displaced by `d` at rest; one step; returns the tet's plastic strain.
pub fn one_step(model: ModelKind, integrator: Integrator, pl: Plasticity, d: Vector3<f64>) -> (Simulation, [f64; 6]) {
    let mut sim = corner_tet(plastic_params(model, integrator, pl));
    let mut x = sim.mesh().vertices().to_vec();
    x[3] += d;
    sim.set_state(&x, &[Vector3::zeros(); 4]).unwrap();
    sim.step(&StepInput::default()).unwrap();
    let p = sim.plastic_strains()[0];
    (sim, p)
}

/// The apex displacement and plasticity of the hand-computed update (yield 1e-3, creep 100/s).
pub fn hand_case() -> (Vector3<f64>, Plasticity) {
    let pl = Plasticity {
        yield_strain: 1e-3,
        creep: 100.0,
        max: 1.0,
    };
    (Vector3::new(0.001, 0.0, 0.002) * L, pl)
}

/// Least-squares affine fit `u ≈ G·X + c` of the displacement; returns sym(G).
pub fn fitted_strain(x0: &[Vector3<f64>], x: &[Vector3<f64>]) -> Matrix3<f64> {
    let mut ata = Matrix4::zeros();
    let mut atb = [Vector4::zeros(); 3];
    for (p, q) in x0.iter().zip(x) {
        let row = Vector4::new(p.x, p.y, p.z, 1.0);
        ata += row * row.transpose();
        let u = q - p;
        for k in 0..3 {
            atb[k] += row * u[k];
        }
    }
    let inv = ata.try_inverse().unwrap();
    let mut g = Matrix3::zeros();
    for k in 0..3 {
        let sol = inv * atb[k];
        for j in 0..3 {
            g[(k, j)] = sol[j];
        }
    }
    (g + g.transpose()) * 0.5
}

/// A 1 × 1 m table whose top is the plane z = 0 (0.1 m thick), with the body's friction.
pub fn table() -> Collider {
    Collider {
        name: "table".into(),
        shape: Shape::Box {
            size: Vector3::new(1.0, 1.0, 0.1),
        },
        pose: Isometry3::translation(0.0, 0.0, -0.05),
        friction: -1.0,
    }
}

/// A cube of `edge` with its lowest corner at `origin`, `cells` cells a side (6 tets each).
pub fn cube(origin: Vector3<f64>, edge: f64, cells: usize) -> TetMesh {
    TetMesh::generate_box(origin, Vector3::repeat(edge), [cells; 3]).unwrap()
}
