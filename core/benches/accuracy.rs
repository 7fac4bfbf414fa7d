//! Accuracy of the implicit step against a reference, per CG tolerance and time step, on the
//! benchmark cantilever (1.0×0.1×0.1 m clamped at x = 0, gravity −z, E = 1 MPa, ν = 0.3,
//! ρ = 1000 kg/m³, no damping, from rest; r1 30×3×3 cells = 1,620 tets, r2 60×6×6 = 12,960,
//! r3 90×9×9 = 43,740).
//!
//! The reference is the same mesh at h = 0.1 ms with CG 1e-10. Each run simulates 1 s and
//! samples the tip's mean z every 5 ms; printed: the largest tip error over the second
//! relative to the reference's peak deflection, the first-mode period (twice the time of the
//! tip's first lowest point), the largest difference of the peak von Mises stress from the CG
//! 1e-10 run at the same time step (relative to its largest value), CG iterations per step
//! and the median ms per step. The default
//! `solver.cg_tolerance` is the loosest whose tip error stays within 10% of the
//! tolerance-1e-10 run's at the same time step.
//!
//! `cargo bench -p ductile-core --bench accuracy` (env `DUCTILE_BENCH_ONLY=0|1|2` one grid,
//! default 0 and 1; `DUCTILE_BENCH_H` the time steps to try, comma-separated, each dividing 5 ms, default 0.001;
//! `DUCTILE_BENCH_TOLERANCES`, default 1e-10,1e-6,1e-5,1e-4,1e-3).

mod common;

use common::Samples;
use ductile_core::StepInput;
use std::time::Instant;

const GRIDS: [[usize; 3]; 3] = [[30, 3, 3], [60, 6, 6], [90, 9, 9]];
const DURATION: f64 = 1.0;
/// The sampling interval of the tip [s]: a multiple of every time step tried.
const SAMPLE: f64 = 5e-3;

struct Run {
    /// The tip's mean z at every `SAMPLE` of simulated time (the first at `SAMPLE`).
    tip: Vec<f64>,
    /// The largest von Mises stress of any tet at the same times [Pa].
    stress: Vec<f64>,
    iterations: f64,
    median_ms: f64,
}

fn run(cells: [usize; 3], h: f64, tolerance: f64) -> Run {
    let mut p = common::undamped();
    p.time_step = h;
    p.cg.tolerance = tolerance;
    p.cg.max_iterations = 10_000;
    let (mut sim, tip) = common::cantilever(cells, p);
    let steps = (DURATION / h).round() as usize;
    let every = (SAMPLE / h).round() as usize;
    assert!(
        every >= 1 && (every as f64 * h - SAMPLE).abs() < 1e-9 * SAMPLE,
        "h = {h} s does not divide {SAMPLE} s"
    );
    let (mut out, mut stress, mut iterations, mut ms) = (Vec::new(), Vec::new(), 0, Vec::with_capacity(steps));
    for k in 1..=steps {
        let t = Instant::now();
        let r = sim.step(&StepInput::default()).unwrap();
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        iterations += r.cg.unwrap().iterations;
        if k % every == 0 {
            out.push(tip.iter().map(|&v| sim.positions()[v].z).sum::<f64>() / tip.len() as f64);
            stress.push(sim.tet_von_mises().into_iter().fold(0.0, f64::max));
        }
    }
    Run {
        tip: out,
        stress,
        iterations: iterations as f64 / steps as f64,
        median_ms: Samples::new(ms).median(),
    }
}

/// The first-mode period: twice the time of the tip's first lowest point (it starts at rest at
/// the top of its swing), the minimum of a parabola through the lowest sample and its neighbours.
fn period(tip: &[f64]) -> f64 {
    let k = (1..tip.len().saturating_sub(1)).find(|&k| tip[k] <= tip[k - 1] && tip[k] < tip[k + 1]);
    let Some(k) = k else { return f64::NAN };
    let (a, b, c) = (tip[k - 1], tip[k], tip[k + 1]);
    let offset = 0.5 * (a - c) / (a - 2.0 * b + c);
    // Sample k is at (k + 1)·SAMPLE.
    2.0 * (k as f64 + 1.0 + offset) * SAMPLE
}

fn list(var: &str, default: &str) -> Vec<f64> {
    std::env::var(var)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|s| s.trim().parse().expect("a number"))
        .collect()
}

fn main() {
    let grids: Vec<usize> = match std::env::var("DUCTILE_BENCH_ONLY").ok().and_then(|s| s.parse().ok()) {
        Some(g) => vec![usize::min(g, 2)],
        None => vec![0, 1],
    };
    let steps = list("DUCTILE_BENCH_H", "0.001");
    let tolerances = list("DUCTILE_BENCH_TOLERANCES", "1e-10,1e-6,1e-5,1e-4,1e-3");
    println!("tip error over {DURATION} s relative to the peak deflection, against h = 0.1 ms, CG 1e-10");
    for g in grids {
        let cells = GRIDS[g];
        let reference = run(cells, 1e-4, 1e-10);
        // The tip starts at rest at mid-height of the section, z = 0.05 m.
        let z0 = 0.05;
        let peak = reference.tip.iter().map(|z| z0 - z).fold(0.0, f64::max);
        println!(
            "r{} ({} tets): reference peak deflection {:.3} mm, period {:.4} s",
            g + 1,
            6 * cells.iter().product::<usize>(),
            peak * 1e3,
            period(&reference.tip)
        );
        println!(
            "{:>8} {:>8} {:>12} {:>10} {:>13} {:>8} {:>9}",
            "h [s]", "CG tol", "tip error", "period", "stress diff.", "CG it", "ms/step"
        );
        let largest_difference = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        for &h in &steps {
            // The stress is compared with the CG 1e-10 run at the same step: what the tolerance
            // changes, not what the time step does.
            let tight = run(cells, h, 1e-10);
            let stress_peak = tight.stress.iter().copied().fold(0.0, f64::max);
            for &tol in &tolerances {
                let r = run(cells, h, tol);
                println!(
                    "{:>8.4} {:>8.0e} {:>11.4}% {:>10.4} {:>12.4}% {:>8.1} {:>9.3}",
                    h,
                    tol,
                    100.0 * largest_difference(&r.tip, &reference.tip) / peak,
                    period(&r.tip),
                    100.0 * largest_difference(&r.stress, &tight.stress) / stress_peak,
                    r.iterations,
                    r.median_ms
                );
            }
        }
    }
}
