//! Fracture topology invariants after many random vertex splits: every tet keeps a
//! positive rest volume, total volume (so mass) is conserved, no vertex is orphaned, the
//! surface of every piece is closed and outward, and pieces joined only by a vertex or an edge
//! are separated (pieces by shared faces = pieces by shared vertices).

mod common;

use common::{Lcg, meshes_dir};
use ductile_core::topology::{pieces_by_faces, pieces_by_vertices, split_and_separate};
use ductile_core::{TetMesh, boundary_faces, load_mesh};
use nalgebra::Vector3;
use std::collections::BTreeMap;

fn check(x: &[Vector3<f64>], tets: &[[usize; 4]], volume0: f64, what: &str) {
    // Positive volumes, indices in range, no orphan vertex: the mesh validator checks them.
    let mesh = TetMesh::new(x.to_vec(), tets.to_vec()).unwrap_or_else(|e| panic!("{what}: {e}"));
    // Lumped mass is ρ·V/4 per tet corner: conserved with the volume (1e-12: summation order).
    let v = mesh.total_volume();
    assert!((v - volume0).abs() < 1e-12 * volume0, "{what}: volume {v} vs {volume0}");
    let (piece, n_faces) = pieces_by_faces(tets);
    let (_, n_vertices) = pieces_by_vertices(tets, x.len());
    assert_eq!(
        n_faces, n_vertices,
        "{what}: pieces touching by a vertex or an edge were not separated"
    );
    // Closed and consistently oriented: every surface edge is used by an even number of
    // surface triangles, as often in each direction (two, once each way, except where a piece
    // folds back onto itself around the edge).
    let faces = boundary_faces(tets);
    let mut edges: BTreeMap<(usize, usize), i32> = BTreeMap::new();
    for f in &faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
        }
    }
    let mut uses: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for f in &faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    for (e, n) in &uses {
        assert!(*n >= 2 && n % 2 == 0, "{what}: surface edge {e:?} has {n} triangles");
        assert_eq!(edges[e], 0, "{what}: surface edge {e:?} is not used once each way");
    }
    // Outward, per piece: the volume enclosed by a piece's surface (divergence theorem) equals
    // the sum of its tets' volumes, which is positive.
    let mut tet_piece_volume = vec![0.0; n_faces];
    for t in 0..tets.len() {
        tet_piece_volume[piece[t]] += mesh.rest_volume(t);
    }
    let mut vertex_piece = vec![usize::MAX; x.len()];
    for (t, tet) in tets.iter().enumerate() {
        for &v in tet {
            vertex_piece[v] = piece[t];
        }
    }
    let mut enclosed = vec![0.0; n_faces];
    for f in &faces {
        let (a, b, c) = (x[f[0]], x[f[1]], x[f[2]]);
        enclosed[vertex_piece[f[0]]] += a.dot(&(b - a).cross(&(c - a))) / 6.0;
    }
    for p in 0..n_faces {
        let (e, t) = (enclosed[p], tet_piece_volume[p]);
        assert!(
            t > 0.0 && (e - t).abs() < 1e-9 * volume0,
            "{what}: piece {p} encloses {e}, holds {t}"
        );
    }
}

fn random_splits(mesh: TetMesh, splits: usize, seed: u64, name: &str) {
    let mut x = mesh.vertices().to_vec();
    let mut tets = mesh.tets().to_vec();
    let volume0 = mesh.total_volume();
    let mut rng = Lcg(seed);
    let (mut done, mut tries, mut separated) = (0, 0, 0);
    while done < splits {
        tries += 1;
        assert!(
            tries < 200 * splits,
            "{name}: too few splits succeed ({done} of {tries})"
        );
        let v = ((rng.next() * 0.5 + 0.5) * x.len() as f64) as usize % x.len();
        let n = rng.vec3();
        if n.norm() < 1e-3 {
            continue;
        }
        let Some((new, sep)) = split_and_separate(&mut tets, &mut x, v, &n.normalize()) else {
            continue;
        };
        assert_eq!(x[new], x[v]);
        for (orig, added) in &sep {
            assert_eq!(x[*added], x[*orig]);
        }
        separated += sep.len();
        done += 1;
        if done % 50 == 0 || done == splits {
            check(&x, &tets, volume0, &format!("{name} after {done} splits"));
        }
    }
    let (_, pieces) = pieces_by_faces(&tets);
    eprintln!(
        "{name}: {done} splits ({tries} tries), {separated} pinch separations, {} → {} vertices, {pieces} pieces",
        mesh.num_vertices(),
        x.len()
    );
}

#[test]
fn a_thousand_random_splits_keep_every_invariant_on_a_box() {
    // 1,536 tets: a thousand splits leave it in many pieces but not yet all loose tets.
    let mesh = TetMesh::generate_box(Vector3::zeros(), Vector3::new(0.4, 0.1, 0.1), [16, 4, 4]).unwrap();
    random_splits(mesh, 1000, 7, "box 16x4x4");
}

#[test]
fn random_splits_keep_every_invariant_on_the_gmsh_meshes() {
    // 980 tets for the bar; each mesh is split until it is well shattered (1,900 splits in all).
    for (file, splits) in [
        ("clamped_bar.msh", 700),
        ("sphere.msh", 400),
        ("torus.msh", 400),
        ("cylinder.msh", 400),
    ] {
        let mesh = load_mesh(&meshes_dir().join(file)).unwrap().mesh;
        random_splits(mesh, splits, 11, file);
    }
}
