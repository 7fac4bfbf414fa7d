//! The cost of gripper contact on the 980-tet clamped bar (0.2 × 0.02 × 0.02 m, the Gmsh mesh
//! of `data/meshes`, nothing fixed, turned to lie along y on a static table): two box fingers
//! squeeze its middle across x and lift it 5 cm. From the held state (cloned for each sample),
//! one step with the grasp against the same step with the contact forces of that step applied
//! as plain loads (no detection, no contact terms in the matrix: what the step costs without
//! contact while the body does the same thing; target: contact adds ≤ 30%), and against the
//! same step with no collider at all (the bar let go: other dynamics, other CG work); with the
//! CG iterations of each and the contact stages alone (detection, springs, loads).
//!
//! Then the worst case the bounds allow on the built-in beam: 64 boxes of 100 m (the largest
//! collider count and size) engulfing it, one step against the same step with no collider, with
//! the contact points kept (at most `contact.max_points`) and left out.
//!
//! `cargo bench --bench contact` (medians over 200 samples, with p10–p90).

#[path = "../core/benches/common/mod.rs"]
mod common;

use common::spread as median;
use ductile::colliders::{ParallelGripper, collider};
use ductile::msgs::{GripperState, SolidPrimitive};
use ductile::session::Session;
use ductile_core::{SimParams, Stage, StepInput, TetMesh, load_mesh};
use nalgebra::Vector3;
use std::cell::Cell;
use std::time::Instant;

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/clamped_bar.msh");
    let bar = load_mesh(std::path::Path::new(path)).expect("clamped_bar.msh").mesh;
    // (x, y, z) → (0.01 − y, x − 0.1, z): along y, centred on the origin, on the table (z ≥ 0).
    let turned: Vec<Vector3<f64>> = bar
        .vertices()
        .iter()
        .map(|p| Vector3::new(0.01 - p.y, p.x - 0.1, p.z))
        .collect();
    let mesh = TetMesh::new(turned, bar.tets().to_vec()).unwrap();
    let (nv, nt) = (mesh.num_vertices(), mesh.num_tets());
    let mut p = SimParams::default();
    p.damping.mass = 5.0;
    p.contact.friction = 0.8;
    let mut s = Session::new(mesh, &[], p, "world", 1000.0).unwrap();
    s.set_static_colliders(&[collider(
        "table",
        SolidPrimitive::BOX,
        &[0.5, 0.5, 0.02],
        Vector3::new(0.0, 0.0, -0.01),
    )])
    .unwrap();
    for _ in 0..300 {
        s.step().unwrap();
    }
    let g = ParallelGripper {
        finger: Vector3::new(0.02, 0.03, 0.03),
        friction: -1.0,
    };
    let (t0, centre) = (s.time(), Vector3::new(0.0, 0.0, 0.01));
    for (stamp, c, opening) in [
        (0.0, centre, 0.02),
        (t0 + 0.2, centre, 0.0195),
        (t0 + 0.7, centre + Vector3::z() * 0.05, 0.0195),
    ] {
        s.apply_gripper(&g.state(stamp, c, opening)).unwrap();
    }
    for _ in 0..1000 {
        s.step().unwrap();
    }
    let l = s.sim().collider_loads();
    let held = l[0].count + l[1].count;
    assert!(held > 0 && l[2].count == 0, "the bar is not held up: {l:?}");
    let mut free = s.clone();
    free.apply_gripper(&GripperState::default()).unwrap();
    free.set_static_colliders(&[]).unwrap();
    assert!(free.sim().collider_names().next().is_none());

    // The contact springs of the next step; their forces at its start, as loads.
    let next = s.clone().step().unwrap().0.springs;
    let mut loads = vec![Vector3::zeros(); nv];
    for sp in &next {
        for a in 0..4 {
            loads[sp.vertices[a]] += sp.force * sp.weights[a];
        }
    }
    let (mut as_loads, mut it_loads) = (Vec::new(), Vec::new());
    let (mut with, mut without, mut it_with, mut it_without) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..200 {
        let mut l = s.sim().clone();
        let t = Instant::now();
        let r = l.step(&StepInput::forces(&loads)).unwrap();
        as_loads.push(t.elapsed().as_secs_f64() * 1e3);
        it_loads.push(r.cg.unwrap().iterations as f64);
        let mut a = s.clone();
        let t = Instant::now();
        let (r, _) = a.step().unwrap();
        with.push(t.elapsed().as_secs_f64() * 1e3);
        it_with.push(r.cg.unwrap().iterations as f64);
        let mut b = free.clone();
        let t = Instant::now();
        let (r, _) = b.step().unwrap();
        without.push(t.elapsed().as_secs_f64() * 1e3);
        it_without.push(r.cg.unwrap().iterations as f64);
    }
    // The contact stages alone: detection and springs (up to the end of the contact stage),
    // then the loads after the step (from the end of the update; fracture is off).
    let mut stages = Vec::new();
    for _ in 0..200 {
        let mut c = s.sim().clone();
        let (start, contact, update) = (Cell::new(Instant::now()), Cell::new(0.0), Cell::new(None));
        let observer = |stage: Stage| match stage {
            Stage::Contact => contact.set(start.get().elapsed().as_secs_f64() * 1e3),
            Stage::Update => update.set(Some(Instant::now())),
            _ => {}
        };
        start.set(Instant::now());
        let r = c
            .step(&StepInput {
                forces: &[],
                springs: &[],
                observer: Some(&observer),
            })
            .unwrap();
        let loads_ms = update.get().unwrap().elapsed().as_secs_f64() * 1e3;
        stages.push(contact.get() + loads_ms);
        assert_eq!(r.springs.len() as u32, held);
    }
    // Steady holding, consecutive steps: by the grasp, and by fixing the vertices the fingers
    // touch where they are (Dirichlet; no contact at all).
    let touched: Vec<usize> = {
        let mut v: Vec<usize> = next
            .iter()
            .filter(|sp| sp.force.z.abs() < sp.force.norm())
            .flat_map(|sp| (0..4).filter(|&a| sp.weights[a] != 0.0).map(|a| sp.vertices[a]))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let mut pinned = ductile_core::Simulation::new(s.sim().mesh().clone(), &touched, *s.sim().params()).unwrap();
    pinned.set_state(s.sim().positions(), s.sim().velocities()).unwrap();
    let mut grasp = s.clone();
    let (mut steady_grasp, mut steady_pinned, mut it_sg, mut it_sp) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..50 {
        grasp.step().unwrap();
        pinned.step(&StepInput::default()).unwrap();
    }
    for _ in 0..300 {
        let t = Instant::now();
        let (r, _) = grasp.step().unwrap();
        steady_grasp.push(t.elapsed().as_secs_f64() * 1e3);
        it_sg.push(r.cg.unwrap().iterations as f64);
        let t = Instant::now();
        let r = pinned.step(&StepInput::default()).unwrap();
        steady_pinned.push(t.elapsed().as_secs_f64() * 1e3);
        it_sp.push(r.cg.unwrap().iterations as f64);
    }
    let (w, w10, w90) = median(with);
    let (f, f10, f90) = median(as_loads);
    let (o, o10, o90) = median(without);
    let (c, c10, c90) = median(stages);
    println!(
        "clamped bar held by two fingers: {nv} vertices, {nt} tets, {held} vertices in contact, 2 threads available"
    );
    println!(
        "  step with the grasp                      {w:6.3} ms ({w10:.3}–{w90:.3}), CG iterations {:.0}",
        median(it_with).0
    );
    println!(
        "  same step, contact forces as plain loads {f:6.3} ms ({f10:.3}–{f90:.3}), CG iterations {:.0}",
        median(it_loads).0
    );
    println!(
        "  same step, no collider (let go)          {o:6.3} ms ({o10:.3}–{o90:.3}), CG iterations {:.0}",
        median(it_without).0
    );
    let (g, g10, g90) = median(steady_grasp);
    let (d, d10, d90) = median(steady_pinned);
    println!(
        "  steady hold, 300 steps, by the grasp     {g:6.3} ms ({g10:.3}–{g90:.3}), CG iterations {:.0}",
        median(it_sg).0
    );
    println!(
        "  steady hold, {} touched vertices fixed  {d:6.3} ms ({d10:.3}–{d90:.3}), CG iterations {:.0}  → contact adds {:+.1}%",
        touched.len(),
        median(it_sp).0,
        (g / d - 1.0) * 100.0
    );
    println!(
        "  contact adds {:+.1}% to the step with the same loads (target ≤ 30%); {:+.1}% against letting go; detection + springs + loads alone {c:.3} ms ({c10:.3}–{c90:.3}) = {:.1}% of the step",
        (w / f - 1.0) * 100.0,
        (w / o - 1.0) * 100.0,
        c / f * 100.0
    );
    engulfed();
}

/// 64 boxes of 100 m around the built-in beam: every surface vertex inside every box.
fn engulfed() {
    use ductile::colliders::gripper_state;
    use ductile::config::{Params, Scene};
    let scene = Scene::from_params(&Params::defaults()).expect("built-in scene");
    let mut free = Session::from_scene(&scene, None, 1e3).expect("built-in scene");
    for _ in 0..50 {
        free.step().unwrap();
    }
    let mut s = free.clone();
    let boxes = (0..ductile_core::MAX_COLLIDERS)
        .map(|i| collider(&format!("box{i}"), SolidPrimitive::BOX, &[100.0; 3], Vector3::zeros()))
        .collect();
    s.apply_gripper(&gripper_state(s.time(), boxes)).unwrap();
    for _ in 0..20 {
        s.step().unwrap();
    }
    let (mut with, mut without, mut kept, mut dropped) = (Vec::new(), Vec::new(), 0, 0);
    for _ in 0..200 {
        let mut a = s.clone();
        let t = Instant::now();
        let (r, _) = a.step().unwrap();
        with.push(t.elapsed().as_secs_f64() * 1e3);
        (kept, dropped) = (r.springs.len(), r.contacts_dropped);
        let mut b = free.clone();
        let t = Instant::now();
        b.step().unwrap();
        without.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let h = s.sim().params().time_step * 1e3;
    let (w, w10, w90) = median(with);
    let (o, o10, o90) = median(without);
    println!(
        "built-in beam engulfed by {} boxes of 100 m: {kept} contact points kept, {dropped} left out (contact.max_points)",
        ductile_core::MAX_COLLIDERS
    );
    println!(
        "  step engulfed                            {w:6.3} ms ({w10:.3}–{w90:.3})  → real-time factor {:.2}",
        h / w
    );
    println!(
        "  same step, no collider                   {o:6.3} ms ({o10:.3}–{o90:.3})  → real-time factor {:.2}; engulfed / free {:.1}×",
        h / o,
        w / o
    );
}
