//! What the benchmarks print of their timing samples: the median and the spread (p10–p90,
//! the machine's noise). Shared by the core's and the node's benchmarks.
#![allow(dead_code)]

/// Samples, sorted.
#[derive(Debug, Clone)]
pub struct Samples(Vec<f64>);

impl Samples {
    pub fn new(mut v: Vec<f64>) -> Self {
        assert!(!v.is_empty(), "no samples");
        v.sort_by(f64::total_cmp);
        Samples(v)
    }

    /// The `q`-quantile (nearest rank: the sample at `round((n − 1)·q)`).
    pub fn percentile(&self, q: f64) -> f64 {
        self.0[((self.0.len() - 1) as f64 * q).round() as usize]
    }

    pub fn median(&self) -> f64 {
        self.percentile(0.5)
    }

    /// `(median, p10, p90)`.
    pub fn spread(&self) -> (f64, f64, f64) {
        (self.median(), self.percentile(0.1), self.percentile(0.9))
    }

    pub fn max(&self) -> f64 {
        self.0[self.0.len() - 1]
    }

    /// `(median, min, max)`.
    pub fn range(&self) -> (f64, f64, f64) {
        (self.median(), self.0[0], self.max())
    }
}

/// `(median, p10, p90)` of `v`.
pub fn spread(v: Vec<f64>) -> (f64, f64, f64) {
    Samples::new(v).spread()
}

/// The benchmark cantilever: a 1.0×0.1×0.1 m box of `cells` hex cells (6 tets each) clamped at
/// x = 0, with `p`; and its tip vertices (x = 1 m).
pub fn cantilever(cells: [usize; 3], p: ductile_core::SimParams) -> (ductile_core::Simulation, Vec<usize>) {
    let size = nalgebra::Vector3::new(1.0, 0.1, 0.1);
    let mesh = ductile_core::TetMesh::generate_box(nalgebra::Vector3::zeros(), size, cells).unwrap();
    let at = |x: f64| -> Vec<usize> {
        (0..mesh.num_vertices())
            .filter(|&i| (mesh.vertices()[i].x - x).abs() < 1e-9)
            .collect()
    };
    let (clamp, tip) = (at(0.0), at(1.0));
    (ductile_core::Simulation::new(mesh, &clamp, p).unwrap(), tip)
}

/// The parameters of the benchmark cantilever: the defaults with no damping.
pub fn undamped() -> ductile_core::SimParams {
    ductile_core::SimParams {
        damping: ductile_core::Rayleigh::NONE,
        ..ductile_core::SimParams::default()
    }
}
