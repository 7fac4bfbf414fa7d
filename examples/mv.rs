use ductile::sim::*;
use ductile::sim::solver::*;
use nalgebra::Vector3;
use std::time::Instant;
fn main() {
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(1.0, 0.1, 0.1), [90, 9, 9]).unwrap();
    let clamp: Vec<usize> = (0..mesh.num_vertices()).filter(|&i| mesh.vertices()[i].x.abs() < 1e-9).collect();
    let mut sim = Simulation::new(mesh, &clamp, SimParams::default()).unwrap();
    let mut k = sim.assemble_stiffness(Tangent::Warped).clone();
    let m = sim.free_masses().to_vec();
    let n = 3 * m.len();
    let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
    let mut y = vec![0.0; n];
    let mut s = Vec::new();
    for single in [false, true] {
        k.single = single;
        k.vals32 = k.vals.iter().map(ductile::sim::sparse::narrow).collect();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(std::env::var("T").map(|t| t.parse().unwrap()).unwrap_or(1)).build().unwrap();
        pool.install(|| {
            let t = Instant::now();
            for _ in 0..100 { k.mul_shifted(&x, &mut y, 1.0, &m, 1e-6, &mut s); }
            println!("single {single}: matvec {:.3} ms, blocks {}", t.elapsed().as_secs_f64() * 10.0, k.num_blocks());
        });
    }
    let b: Vec<f64> = (0..n).map(|i| ((i % 3) as f64 - 1.0) * m[i / 3]).collect();
    let op = ShiftedOperator { k: &k, mass: &m, a: 1.0, b: 1e-6 };
    let mut ws = CgWorkspace::default();
    op.block_jacobi(&mut ws.precond);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(std::env::var("T").map(|t| t.parse().unwrap()).unwrap_or(1)).build().unwrap();
    pool.install(|| {
        let mut xx = vec![0.0; n];
        let t = Instant::now();
        let out = pcg(&op, &b, &mut xx, &CgParams { tolerance: 1e-6, max_iterations: 1000 }, &mut ws);
        let el = t.elapsed().as_secs_f64() * 1e3;
        println!("pcg {out:?} {el:.3} ms, per it {:.3}", el / out.iterations as f64);
    });
}
