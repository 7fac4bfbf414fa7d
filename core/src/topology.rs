//! Topology of brittle fracture: splitting a vertex along a plane, and separating
//! pieces that would otherwise hang together by a single vertex or edge. Vertex ids are stable:
//! new vertices are appended, and every tet keeps its orientation (a new vertex sits where its
//! original is), so rest volumes stay positive and the surface stays outward.

use nalgebra::Vector3;
use std::collections::BTreeMap;

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi] = lo;
    }
}

fn shared(a: &[usize; 4], b: &[usize; 4]) -> usize {
    a.iter().filter(|v| b.contains(v)).count()
}

/// Groups of `star` (tets around vertex `v`, ascending) connected through faces that contain
/// `v`, each ascending, ordered by their first tet.
fn star_components(tets: &[[usize; 4]], star: &[usize]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..star.len()).collect();
    for i in 0..star.len() {
        for j in i + 1..star.len() {
            // Both contain v; three shared vertices = a shared face through v.
            if shared(&tets[star[i]], &tets[star[j]]) == 3 {
                union(&mut parent, i, j);
            }
        }
    }
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for i in 0..star.len() {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(star[i]);
    }
    groups.into_values().collect()
}

fn replace(tet: &mut [usize; 4], from: usize, to: usize) {
    for v in tet.iter_mut() {
        if *v == from {
            *v = to;
        }
    }
}

/// Splits vertex `v` by the plane through `x[v]` with normal `n`: the tets around `v` whose
/// centroid (at positions `x`) lies on the positive side take a new vertex, appended as
/// `num_vertices`. `None` (nothing changed) when one side is empty.
pub fn split_vertex(tets: &mut [[usize; 4]], x: &[Vector3<f64>], v: usize, n: &Vector3<f64>) -> Option<usize> {
    let new = x.len();
    let star: Vec<usize> = (0..tets.len()).filter(|&t| tets[t].contains(&v)).collect();
    let positive: Vec<usize> = star
        .iter()
        .copied()
        .filter(|&t| {
            let c = tets[t].iter().map(|&i| x[i]).sum::<Vector3<f64>>() / 4.0;
            (c - x[v]).dot(n) > 0.0
        })
        .collect();
    if positive.is_empty() || positive.len() == star.len() {
        return None;
    }
    for &t in &positive {
        replace(&mut tets[t], v, new);
    }
    Some(new)
}

/// Separates pieces that touch only at a vertex or along an edge: every vertex in `check`
/// whose tets fall into several groups joined by faces keeps the group with the lowest tet and
/// gives each other group a new vertex (two pieces sharing only an edge are split at both its
/// ends this way), and the vertices of the moved tets are checked in turn. Returns
/// `(original, new)` for each vertex added, in order; `next_vertex` is the first new id.
///
/// An edge can still have four surface triangles where one piece folds back onto itself
/// around it (its tets are joined through faces elsewhere); the surface stays closed.
pub fn separate_pinches(tets: &mut [[usize; 4]], next_vertex: usize, check: &[usize]) -> Vec<(usize, usize)> {
    let mut added = Vec::new();
    let mut next = next_vertex;
    let mut work: Vec<usize> = check.to_vec();
    work.sort_unstable();
    work.dedup();
    while let Some(v) = work.pop() {
        let star: Vec<usize> = (0..tets.len()).filter(|&t| tets[t].contains(&v)).collect();
        let groups = star_components(tets, &star);
        if groups.len() > 1 {
            for g in &groups[1..] {
                for &t in g {
                    replace(&mut tets[t], v, next);
                }
                added.push((v, next));
                for &t in g {
                    work.extend(tets[t].iter().copied().filter(|&u| u != next));
                }
                next += 1;
            }
            continue;
        }
    }
    added
}

/// [`split_vertex`], then [`separate_pinches`] around it: appends to `x` the new vertex and
/// every vertex the separation adds (each at its original's position). Returns the new
/// vertex and the `(original, new)` pairs of the separation; `None` (nothing changed) when
/// one side of the plane is empty.
pub fn split_and_separate(
    tets: &mut [[usize; 4]],
    x: &mut Vec<Vector3<f64>>,
    v: usize,
    n: &Vector3<f64>,
) -> Option<(usize, Vec<(usize, usize)>)> {
    let new = split_vertex(tets, x, v, n)?;
    x.push(x[v]);
    let mut near: Vec<usize> = tets
        .iter()
        .filter(|q| q.contains(&v) || q.contains(&new))
        .flat_map(|q| q.iter().copied())
        .collect();
    near.sort_unstable();
    near.dedup();
    let separated = separate_pinches(tets, x.len(), &near);
    for &(o, added) in &separated {
        debug_assert_eq!(added, x.len());
        x.push(x[o]);
    }
    Some((new, separated))
}

/// Connected pieces of a tet mesh, joined through shared faces: the piece of each tet
/// (numbered by their lowest tet) and the number of pieces.
pub fn pieces_by_faces(tets: &[[usize; 4]]) -> (Vec<usize>, usize) {
    let mut faces: BTreeMap<[usize; 3], usize> = BTreeMap::new();
    let mut parent: Vec<usize> = (0..tets.len()).collect();
    for (t, tet) in tets.iter().enumerate() {
        for skip in 0..4 {
            let f = crate::mesh::face_opposite(tet, skip);
            if let Some(&o) = faces.get(&f) {
                union(&mut parent, o, t);
            } else {
                faces.insert(f, t);
            }
        }
    }
    number(&mut parent)
}

/// Connected pieces joined through shared vertices.
pub fn pieces_by_vertices(tets: &[[usize; 4]], num_vertices: usize) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..tets.len()).collect();
    let mut first = vec![usize::MAX; num_vertices];
    for (t, tet) in tets.iter().enumerate() {
        for &v in tet {
            if first[v] == usize::MAX {
                first[v] = t;
            } else {
                union(&mut parent, first[v], t);
            }
        }
    }
    number(&mut parent)
}

fn number(parent: &mut [usize]) -> (Vec<usize>, usize) {
    let mut id = BTreeMap::new();
    let mut out = Vec::with_capacity(parent.len());
    for t in 0..parent.len() {
        let r = find(parent, t);
        let n = id.len();
        out.push(*id.entry(r).or_insert(n));
    }
    (out, id.len())
}
