//! The cost of importing a user's surface: the duck of `data/surfaces` (2,277 vertices, 4,212
//! triangles, open) at 40 cells across its longest extent — read, the winding number at every
//! cell centre (by the dipole tree), the tet mesh of the cells inside, and the embedding of the
//! surface's vertices — against the 0.5 s budget, with the stages apart and the exact
//! (triangle-by-triangle) winding number for the ratio the tree buys.
//!
//! `cargo bench -p ductile-core --bench surface` (medians over repeated runs, with the spread).

mod common;

use common::spread;
use ductile_core::load_surface;
use ductile_core::surface::{Embedding, WindingNumber, voxelize};
use nalgebra::Vector3;
use std::path::Path;
use std::time::Instant;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/surfaces/duck.obj");
    let (mut read, mut mesh, mut embed, mut total) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut tets = 0;
    for _ in 0..9 {
        let t0 = Instant::now();
        let s = load_surface(&path).unwrap();
        read.push(ms(t0));
        let (lo, hi) = s.bounds();
        let t = Instant::now();
        let v = voxelize(&s, (hi - lo).max() / 40.0, 10_000_000).unwrap();
        mesh.push(ms(t));
        let t = Instant::now();
        let e = Embedding::new(&v.mesh, s.vertices());
        embed.push(ms(t));
        total.push(ms(t0));
        tets = v.mesh.num_tets();
        assert_eq!(e.tet.len(), s.vertices().len());
    }
    // The winding number alone, tree against exact, at the cell centres of one grid row set.
    let s = load_surface(&path).unwrap();
    let w = WindingNumber::new(&s);
    let (lo, hi) = s.bounds();
    let points: Vec<Vector3<f64>> = (0..2000)
        .map(|i| {
            let f = Vector3::new((i % 13) as f64 / 12.0, (i % 17) as f64 / 16.0, (i % 19) as f64 / 18.0);
            lo + (hi - lo).component_mul(&f)
        })
        .collect();
    let (mut tree, mut exact) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let t = Instant::now();
        let a: f64 = points.iter().map(|p| w.at(p)).sum();
        tree.push(ms(t));
        let t = Instant::now();
        let b: f64 = points.iter().map(|p| w.exact(p)).sum();
        exact.push(ms(t));
        assert!((a - b).abs() < 0.05 * points.len() as f64);
    }
    let row = |name: &str, v: Vec<f64>| {
        let (m, lo, hi) = spread(v);
        println!("  {name:34} {m:8.2} ms ({lo:.2}–{hi:.2})");
        m
    };
    println!(
        "duck.obj (4,212 triangles) at 40 cells across: {tets} tets, {} threads",
        rayon::current_num_threads()
    );
    row("read (OBJ)", read);
    row("winding numbers + tet mesh", mesh);
    row("embedding", embed);
    let t = row("import, total", total);
    println!("  budget 500 ms: {:.2} of it", t / 500.0);
    println!("winding number at 2,000 points, one thread:");
    let a = row("dipole tree", tree);
    let b = row("exact, triangle by triangle", exact);
    println!("  the tree is {:.1}× faster", b / a);
}
