//! Implicit corotated step on the reference beam workload (1.0×0.1×0.1 m, clamped at x = 0,
//! gravity −z, E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³, h = 1 ms, CG at the default tolerance (1e-4), no
//! damping) at three resolutions, on one and two threads.
//!
//! Prints the median ms/step with the spread (p10–p90, the machine's noise), CG iterations per
//! step, the median time of each stage, the ratio to the reference simulator's published times
//! and to the 10× target, and the growth exponent of step cost with tet count.
//!
//! `cargo bench -p ductile-core --bench implicit_step` (env `DUCTILE_BENCH_STEPS`, default 200 measured steps
//! after 20 warm-up steps; `DUCTILE_BENCH_ONLY=0|1|2` runs one grid (time step `DUCTILE_BENCH_H` s, default 1e-3), on `DUCTILE_BENCH_THREADS` threads (default 1), with `DUCTILE_BENCH_TWO_LEVEL=1`
//! the two-level correction, with `DUCTILE_BENCH_PRECOND=factored` the factored preconditioner).

mod common;

use common::Samples;
use ductile_core::{Stage, StepInput};
use std::cell::Cell;
use std::time::{Duration, Instant};

/// The reference simulator's ms/step on this workload, and ductile's target (10× faster).
const REFERENCE_MS: [f64; 3] = [1.82, 23.6, 110.0];

struct Row {
    tets: usize,
    median: f64,
    p10: f64,
    p90: f64,
    cg: f64,
    stages: [f64; 5],
    /// The fastest tenth of the steps' element pass, refill and solve per CG iteration (ms):
    /// what the code costs with the least interference from the rest of the machine.
    quiet: [f64; 3],
    /// Mean step and self-contact times (ms): the candidate lists are made on some steps only.
    mean: [f64; 2],
}

fn run(cells: [usize; 3], threads: usize, warmup: usize, steps: usize) -> Row {
    run_with(cells, threads, warmup, steps, false)
}

fn run_with(cells: [usize; 3], threads: usize, warmup: usize, steps: usize, two_level: bool) -> Row {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut p = common::undamped();
        p.time_step = std::env::var("DUCTILE_BENCH_H")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1e-3);
        p.cg.max_iterations = 1000;
        p.cg.two_level = two_level;
        if std::env::var("DUCTILE_BENCH_PRECOND").is_ok_and(|v| v == "factored") {
            p.cg.preconditioner = ductile_core::Preconditioner::Factored;
        }
        if two_level {
            p.cg.two_level_min_vertices = 0;
        }
        let (mut sim, _) = common::cantilever(cells, p);
        let tets = sim.mesh().num_tets();
        for _ in 0..warmup {
            sim.step(&StepInput::default()).unwrap();
        }
        let mut total = Vec::with_capacity(steps);
        let mut st: [Vec<f64>; 5] = Default::default();
        let mut iters = 0;
        let mut per_iteration = Vec::with_capacity(steps);
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        for _ in 0..steps {
            // Stage times from the step's observer: contact (self-contact search; no collider
            // here), the element pass (rotations and forces), refill, solve, and the update with
            // the fracture stage (off here).
            let t = Cell::new([Duration::ZERO; 5]);
            let start = Instant::now();
            let last = Cell::new(start);
            let observer = |stage: Stage| {
                let now = Instant::now();
                let k = match stage {
                    Stage::Contact => 0,
                    Stage::Rotations | Stage::Forces => 1,
                    Stage::Refill => 2,
                    Stage::Solve => 3,
                    Stage::Update | Stage::Fracture => 4,
                };
                let mut times = t.get();
                times[k] += now - last.replace(now);
                t.set(times);
            };
            let r = sim
                .step(&StepInput {
                    forces: &[],
                    springs: &[],
                    observer: Some(&observer),
                })
                .unwrap();
            let elapsed = start.elapsed();
            let t = t.get();
            let cg = r.cg.unwrap();
            assert!(cg.converged(), "CG did not converge: {cg:?}");
            iters += cg.iterations;
            per_iteration.push(ms(t[3]) / cg.iterations.max(1) as f64);
            total.push(ms(elapsed));
            for k in 0..5 {
                st[k].push(ms(t[k]));
            }
        }
        let mean_step = total.iter().sum::<f64>() / steps as f64;
        let (median, p10, p90) = Samples::new(total).spread();
        Row {
            tets,
            median,
            p10,
            p90,
            cg: iters as f64 / steps as f64,
            quiet: [
                Samples::new(st[1].clone()).percentile(0.1),
                Samples::new(st[2].clone()).percentile(0.1),
                Samples::new(per_iteration).percentile(0.1),
            ],
            mean: [mean_step, st[0].iter().sum::<f64>() / steps as f64],
            stages: st.map(|v| Samples::new(v).median()),
        }
    })
}

/// One table line: size, threads, median and spread, CG iterations, stages, ratios to the
/// reference simulator and to the 10× target.
fn print_row(r: &Row, threads: usize, grid: usize) {
    println!(
        "{:>7} {:>3} {:>9.3} {:>8.3}-{:<8.3} {:>6.1} | {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} | {:>7.2}x {:>7.2}x",
        r.tets,
        threads,
        r.median,
        r.p10,
        r.p90,
        r.cg,
        r.stages[0],
        r.stages[1],
        r.stages[2],
        r.stages[3],
        r.stages[4],
        REFERENCE_MS[grid] / r.median,
        REFERENCE_MS[grid] / 10.0 / r.median
    );
}

fn main() {
    let steps: usize = std::env::var("DUCTILE_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let warmup = 20;
    let grids = [[30, 3, 3], [60, 6, 6], [90, 9, 9]];
    // DUCTILE_BENCH_ONLY=g runs only grid g (0, 1, 2) on one thread, for profiling.
    if let Some(g) = std::env::var("DUCTILE_BENCH_ONLY")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        let threads = std::env::var("DUCTILE_BENCH_THREADS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1);
        let two_level = std::env::var("DUCTILE_BENCH_TWO_LEVEL")
            .map(|v| v != "0")
            .unwrap_or(false);
        let r = run_with(grids[g.min(2)], threads, warmup, steps, two_level);
        println!(
            "{} tets: {:.3} ms/step (p10-p90 {:.3}-{:.3}), {:.1} CG iterations; contact {:.3} elements {:.3} refill {:.3} solve {:.3} update {:.3}",
            r.tets, r.median, r.p10, r.p90, r.cg, r.stages[0], r.stages[1], r.stages[2], r.stages[3], r.stages[4]
        );
        println!(
            "  p10: elements {:.3} refill {:.3} solve per CG iteration {:.4}; mean: step {:.3} contact {:.3}",
            r.quiet[0], r.quiet[1], r.quiet[2], r.mean[0], r.mean[1]
        );
        return;
    }
    println!(
        "implicit corotated step, beam 1.0x0.1x0.1 m, h = 1 ms, CG {:e}; {warmup} warm-up + {steps} measured steps",
        ductile_core::CgParams::default().tolerance
    );
    println!(
        "{:>7} {:>3} {:>9} {:>17} {:>6} | {:>8} {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8}",
        "tets",
        "thr",
        "ms/step",
        "p10-p90 ms",
        "CG it",
        "contact",
        "elements",
        "refill",
        "solve",
        "update",
        "vs ref",
        "target"
    );
    for threads in [1, 2] {
        let mut rows = Vec::new();
        for (g, cells) in grids.iter().enumerate() {
            let r = run(*cells, threads, warmup, steps);
            print_row(&r, threads, g);
            rows.push(r);
        }
        let (a, b) = (&rows[0], &rows[2]);
        let exponent = (b.median / a.median).ln() / (b.tets as f64 / a.tets as f64).ln();
        println!("        step cost grows like tets^{exponent:.2} on {threads} thread(s) (target <= 1.15)");
    }
    println!(
        "'vs ref': reference simulator ms/step divided by ductile's; 'target': 10x goal divided by ductile's (>= 1 meets it)"
    );
    println!("with the two-level coarse correction (solver.two_level = true), 2 threads:");
    for (g, cells) in grids.iter().enumerate() {
        let r = run_with(*cells, 2, warmup, steps, true);
        print_row(&r, 2, g);
    }
}
