use ductile::sim::*;
use ductile::sim::solver::CholeskyFactor;
use nalgebra::Vector3;
fn main() {
    let (l, b) = (1.0, 0.1);
    for (n, m) in [(32usize, 4usize), (64, 8), (40, 10), (80, 10), (100,10), (60,12)] {
        let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(l, b, b), [n, m, m]).unwrap();
        let clamp = mesh.vertices_in_box(&Vector3::repeat(-1e-9), &Vector3::new(1e-9, 1.0, 1.0));
        let mut p = SimParams::default();
        p.model = ModelKind::Linear; p.gravity = Vector3::zeros();
        let t = std::time::Instant::now();
        let mut sim = Simulation::new(mesh.clone(), &clamp, p).unwrap();
        sim.assemble_stiffness(Tangent::Warped);
        let mf = sim.free_masses().to_vec();
        let fac = CholeskyFactor::new(sim.stiffness(), &mf, 0.0, 1.0).unwrap();
        let nn = mf.len();
        let mut x: Vec<f64> = (0..3*nn).map(|i| if i%3==2 {1.0} else {0.0}).collect();
        let mut w2 = 0.0;
        for _ in 0..8 {
            let mx: Vec<f64> = x.iter().enumerate().map(|(i,v)| v*mf[i/3]).collect();
            let y = fac.solve(&mx).unwrap();
            // rayleigh: w2 = y.M x / y.M y  (since K y = M x)
            let ymx: f64 = y.iter().zip(&mx).map(|(a,b)| a*b).sum();
            let ymy: f64 = y.iter().enumerate().map(|(i,v)| v*v*mf[i/3]).sum();
            w2 = ymx / ymy;
            let nrm = ymy.sqrt();
            x = y.iter().map(|v| v / nrm).collect();
        }
        let f = w2.sqrt() / (2.0*std::f64::consts::PI);
        let eb = 1.8751f64.powi(2)/(2.0*std::f64::consts::PI*l*l) * (1e6*b.powi(4)/12.0/(1000.0*b*b)).sqrt();
        println!("{n}x{m}x{m} tets {} f {f:.5} eb {eb:.5} ratio {:.4} {:?}", mesh.num_tets(), f/eb, t.elapsed());
    }
}
