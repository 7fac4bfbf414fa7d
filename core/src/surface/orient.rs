//! One winding for a whole surface. Files mix windings: a shell exported inside-out, or some of
//! its triangles turned (by a tool that does not track orientation, or a scanner's patches). The
//! winding number then cancels where such triangles are, and the inside it finds is wrong: a
//! surface with part of its triangles turned became a body a thousandth of its size.
//!
//! Triangles that share an edge (two triangles on it: a manifold edge) must run it in opposite
//! directions. Each connected patch is walked from one triangle, each neighbour turned to agree;
//! in each patch the winding of the majority is kept (the few that disagree are turned). Then a
//! surface whose enclosed volume is negative is wound inward and is turned whole.

use super::Surface;

/// What [`Surface::orient`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Orientation {
    /// Triangles wound against most of their patch, turned.
    pub turned: usize,
    /// The surface was wound inward (inside-out): every triangle was turned.
    pub inside_out: bool,
}

impl Surface {
    /// Each vertex's id among the distinct positions: vertices at one position share one.
    pub(super) fn welded(&self) -> Vec<u32> {
        let bits = |i: u32| {
            let p = self.vertices[i as usize];
            [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
        };
        let mut order: Vec<u32> = (0..self.vertices.len() as u32).collect();
        order.sort_unstable_by_key(|&i| bits(i));
        let mut weld = vec![0u32; order.len()];
        let mut id = 0u32;
        for (k, &i) in order.iter().enumerate() {
            if k > 0 && bits(i) != bits(order[k - 1]) {
                id += 1;
            }
            weld[i as usize] = id;
        }
        weld
    }

    /// Every edge of every triangle, sorted: the (low, high) welded ids as one key, and the
    /// triangle (shifted left by one) with whether it runs the edge from low to high.
    pub(super) fn edges(&self, weld: &[u32]) -> Vec<(u64, u32)> {
        let mut edges: Vec<(u64, u32)> = Vec::with_capacity(3 * self.triangles.len());
        for (i, t) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (weld[t[k]], weld[t[(k + 1) % 3]]);
                let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
                edges.push((key, ((i as u32) << 1) | u32::from(a < b)));
            }
        }
        edges.sort_unstable();
        edges
    }

    /// Winds every triangle as most of its edge-connected patch is wound, then the whole surface
    /// outward (see the module's text). Edges used by more than two triangles join nothing.
    pub fn orient(&mut self) -> Orientation {
        let n = self.triangles.len();
        // Vertices at one position are one: seams split in the vertex list still join.
        let edges = self.edges(&self.welded());
        // Neighbours across manifold edges, with whether the pair runs its edge the same way
        // (then one of the two is turned against the other), in compressed rows. (An edge
        // whose ends are at one position joins nothing.)
        let mut pairs: Vec<(u32, u32, bool)> = Vec::with_capacity(3 * n / 2);
        for group in edges.chunk_by(|x, y| x.0 == y.0) {
            if group[0].0 >> 32 == group[0].0 & 0xffff_ffff {
                continue;
            }
            if let [(_, p), (_, q)] = group {
                let same = (p & 1) == (q & 1);
                pairs.push((p >> 1, q >> 1, same));
            }
        }
        drop(edges);
        let mut start = vec![0u32; n + 1];
        for &(p, q, _) in &pairs {
            start[p as usize + 1] += 1;
            start[q as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut next = vec![(0u32, false); 2 * pairs.len()];
        for &(p, q, same) in &pairs {
            next[fill[p as usize] as usize] = (q, same);
            fill[p as usize] += 1;
            next[fill[q as usize] as usize] = (p, same);
            fill[q as usize] += 1;
        }
        drop(pairs);
        // Walk each patch; `turn[t]`: t is wound against the patch's first triangle.
        const UNSEEN: u8 = 2;
        let mut turn = vec![UNSEEN; n];
        let mut patch = Vec::new();
        let mut stack = Vec::new();
        let mut turned = 0;
        for seed in 0..n {
            if turn[seed] != UNSEEN {
                continue;
            }
            turn[seed] = 0;
            patch.clear();
            stack.push(seed as u32);
            while let Some(t) = stack.pop() {
                patch.push(t);
                let mine = turn[t as usize];
                for &(u, same) in &next[start[t as usize] as usize..start[t as usize + 1] as usize] {
                    if turn[u as usize] == UNSEEN {
                        turn[u as usize] = mine ^ u8::from(same);
                        stack.push(u);
                    }
                }
            }
            // Keep the majority's winding.
            let against = patch.iter().filter(|&&t| turn[t as usize] == 1).count();
            let keep = u8::from(2 * against > patch.len());
            for &t in &patch {
                if turn[t as usize] == keep {
                    continue;
                }
                self.triangles[t as usize].swap(1, 2);
                turned += 1;
            }
        }
        let inside_out = self.enclosed_volume() < 0.0;
        if inside_out {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
        Orientation { turned, inside_out }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit cube, outward, 12 triangles (the parent's test cube).
    fn cube() -> Surface {
        super::super::tests::cube()
    }

    #[test]
    fn an_outward_surface_is_left_as_it_is() {
        let mut s = cube();
        let before = s.clone();
        assert_eq!(s.orient(), Orientation::default());
        assert_eq!(s, before);
    }

    #[test]
    fn turned_triangles_and_an_inside_out_surface_are_wound_outward() {
        // Three of the twelve triangles turned: they are turned back, and the volume is 1
        // again (exact: a closed outward cube).
        let mut s = cube();
        for t in [0, 5, 9] {
            s.triangles[t].swap(0, 1);
        }
        assert!((s.enclosed_volume() - 1.0).abs() > 0.1);
        let o = s.orient();
        assert_eq!(
            o,
            Orientation {
                turned: 3,
                inside_out: false
            }
        );
        assert!((s.enclosed_volume() - 1.0).abs() < 1e-15);
        // All twelve turned: the surface is inside-out, and is turned whole.
        let mut s = cube();
        for t in &mut s.triangles {
            t.swap(0, 2);
        }
        assert!((s.enclosed_volume() + 1.0).abs() < 1e-15);
        let o = s.orient();
        assert_eq!(
            o,
            Orientation {
                turned: 0,
                inside_out: true
            }
        );
        assert!((s.enclosed_volume() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_seam_split_in_the_vertex_list_still_joins() {
        // Face 0's triangles use their own copies of the corner vertices (a seam): the patch is
        // still one, so a turned triangle there is found.
        let s = cube();
        let mut v = s.vertices.clone();
        let mut t = s.triangles.clone();
        for k in 0..2 {
            let copy = t[k].map(|i| {
                v.push(v[i]);
                v.len() - 1
            });
            t[k] = copy;
        }
        t[1].swap(1, 2);
        let mut seamed = Surface::new(v, t).unwrap();
        assert_eq!(seamed.orient().turned, 1);
        assert!((seamed.enclosed_volume() - 1.0).abs() < 1e-15);
    }
}
