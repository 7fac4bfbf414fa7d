use ductile::sim::*;
use nalgebra::Vector3;
fn main() {
    let size = Vector3::new(0.2, 0.05, 0.04);
    let mesh = TetMesh::generate_box(Vector3::zeros(), size, [8, 3, 3]).unwrap();
    let x = mesh.vertices();
    let mut f = vec![Vector3::zeros(); x.len()];
    for tri in mesh.boundary_faces() {
        for (xv, s) in [(size.x, 1.0), (0.0, -1.0)] {
            if tri.iter().all(|&i| (x[i].x - xv).abs() < 1e-12) {
                let area = 0.5 * (x[tri[1]] - x[tri[0]]).cross(&(x[tri[2]] - x[tri[0]])).norm();
                for &i in &tri { f[i] += Vector3::new(s * 1e3, 0.0, 0.0) * (area / 3.0); }
            }
        }
    }
    let net: Vector3<f64> = f.iter().sum();
    let mom: Vector3<f64> = f.iter().zip(x).map(|(f, p)| p.cross(f)).sum();
    println!("net {net:?} mom {mom:?}");
    for tol in [1e-6, 1e-9, 1e-12] {
        let mut p = SimParams::default();
        p.model = ModelKind::Linear; p.gravity = Vector3::zeros(); p.cg.tolerance = tol; p.newton.tolerance = tol;
        let mut sim = Simulation::new(mesh.clone(), &[], p).unwrap();
        let r = sim.solve_static(&f, StaticSolver::Cg);
        println!("{tol} {r:?}");
    }
}
