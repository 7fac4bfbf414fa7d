//! Which surface triangles each surface vertex is tested against: the tree over the surface
//! (built when the surface changes, refitted otherwise), the neighbourhoods a vertex never
//! touches, and the candidate lists, refreshed when the surface has moved enough.

use super::*;

impl SelfContact {
    pub(super) fn rebuild(&mut self, body: &BodyView) {
        let nv = body.x.len();
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(body.tets.len() * 12);
        for t in body.tets {
            for a in 0..4 {
                for b in 0..4 {
                    if a != b {
                        pairs.push((t[a] as u32, t[b] as u32));
                    }
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        self.ring_ptr.clear();
        self.ring_ptr.resize(nv + 1, 0);
        for &(a, _) in &pairs {
            self.ring_ptr[a as usize + 1] += 1;
        }
        for i in 0..nv {
            self.ring_ptr[i + 1] += self.ring_ptr[i];
        }
        self.ring = pairs.into_iter().map(|(_, b)| b).collect();
        (self.tets_ptr, self.tets_of) = crate::mesh::vertex_incidence(body.tets, nv);
        self.surface = body.surface.to_vec();
        self.surface_all = body.surface.iter().flatten().copied().collect();
        self.surface_all.sort_unstable();
        self.surface_all.dedup();
        self.cache_valid = false;
        self.surface_sorted = body
            .surface
            .iter()
            .map(|t| {
                let mut t = *t;
                t.sort_unstable();
                t
            })
            .collect();
        self.surface_sorted.sort_unstable();
        self.num_vertices = nv;
        self.bvh = Some(TriangleBvh::new(body.surface.iter().map(|t| t.map(|i| body.x[i]))));
    }

    /// Whether `xp` is inside one of the tets around the vertices of triangle `tri`: the point
    /// has gone into the body there, not merely behind the triangle's plane beyond a fold or a
    /// jagged edge. Inside means strictly inside across a tet's faces on the surface (not onto
    /// a face where two pieces' faces coincide) and inside or on its other faces, which it
    /// shares with another tet: a point that went in straight under a vertex of a grid lies on
    /// the edges between the tets there, and may be in a tet that holds no surface triangle.
    pub(super) fn under(&self, xp: &Vector3<f64>, tri: &[usize; 3], body: &BodyView) -> bool {
        tri.iter().enumerate().any(|(m, &v)| {
            self.tets_of[self.tets_ptr[v]..self.tets_ptr[v + 1]]
                .iter()
                .any(|&(t, _)| {
                    let tet = &body.tets[t as usize];
                    // A tet around an earlier vertex of the triangle was tested there.
                    if tri[..m].iter().any(|u| tet.contains(u)) {
                        return false;
                    }
                    let w = crate::mesh::tet_barycentric(xp, tet.map(|i| body.x[i]));
                    if !w.iter().all(|c| c.is_finite()) {
                        return false;
                    }
                    (0..4).all(|i| {
                        if w[i] > EDGE_TOLERANCE {
                            return true;
                        }
                        if w[i] < -EDGE_TOLERANCE {
                            return false;
                        }
                        // On the face opposite corner `i`: inside only if another tet is beyond it.
                        self.surface_sorted
                            .binary_search(&crate::mesh::face_opposite(tet, i))
                            .is_err()
                    })
                })
        })
    }

    /// Brings the candidate triangles of each surface vertex up to date: kept while every
    /// vertex of the surface, once the rigid motion fitted to the whole surface since they were
    /// listed is taken out, is within half the margin (`cache_reach − cache_widest`) of where
    /// it was then and the query reach `widest` has not grown past the room left for it; else
    /// listed anew from the tree with a longer reach. Taking out a rigid motion changes no
    /// distance, and with it out the vertices have moved by at most half the margin per
    /// coordinate, so a triangle whose box is within `widest` of a vertex now (all that the
    /// exact test below can accept: a point under a triangle by less than its window is within
    /// `widest` of it) was then within `widest` + margin of it, so the lists hold every
    /// triangle a query at the current positions would find, and the springs are the same; the
    /// triangles around the vertex never count and are left out. A body that falls, slides or
    /// turns as a whole keeps its lists.
    pub(super) fn refresh_candidates(&mut self, body: &BodyView, widest: f64, rebuilt: bool) {
        let x = body.x;
        let half_margin = 0.5 * (self.cache_reach - self.cache_widest);
        let still = self.cache_valid
            && !rebuilt
            && self.cache_vertices.as_slice() == body.surface_vertices
            && widest <= self.cache_widest
            && self.cache_x.len() == self.surface_all.len()
            && {
                let centre = mean(self.surface_all.iter().map(|&v| x[v]));
                // The best fit maps the listed shape onto the current one; any rotation keeps
                // the argument above sound.
                let offsets = self
                    .surface_all
                    .iter()
                    .zip(&self.cache_x)
                    .map(|(&v, c)| (x[v] - centre, *c));
                self.cache_rotation = fit_rotation(offsets, self.cache_rotation);
                let back = self.cache_rotation.inverse();
                self.surface_all
                    .iter()
                    .zip(&self.cache_x)
                    .all(|(&v, c)| (back * (x[v] - centre) - c).amax() <= half_margin)
            };
        if still {
            return;
        }
        let Some(bvh) = self.bvh.as_mut() else { return };
        if !rebuilt {
            bvh.update(body.surface.iter().map(|t| t.map(|i| x[i])));
        }
        let bvh = self.bvh.take().expect("present");
        #[cfg(test)]
        {
            self.listings += 1;
        }
        // Room for the reach to grow by a quarter (stretched edges) and for the vertices to
        // move by half of `widest` before the lists are made again.
        let cache_widest = 1.25 * widest;
        let reach = cache_widest + widest;
        // Each piece of surface vertices is listed on its own (in parallel on large surfaces)
        // and the pieces are joined in order: the lists do not depend on the thread count.
        let verts = body.surface_vertices;
        let npieces = verts.len().div_ceil(LIST_CHUNK);
        let (ring_ptr, ring, surface) = (&self.ring_ptr, &self.ring, body.surface);
        let r = Vector3::repeat(reach);
        verts
            .par_chunks(LIST_CHUNK)
            .zip(ListPiece::first(&mut self.pieces, npieces).par_iter_mut())
            .with_min_len(par::min_len_from(npieces, PARALLEL_PIECES, 1))
            .for_each(|(vs, piece)| {
                piece.cand.clear();
                piece.ends.clear();
                // Nothing in here hands work to the pool, so no other piece can start on this
                // thread while the marks are borrowed.
                NEIGHBOURHOOD_MARKS.with_borrow_mut(|mark| {
                    if mark.len() < x.len() {
                        mark.resize(x.len(), 0);
                    }
                    // Stamps no listing of any body used before: the marks need no clearing.
                    let first = STAMPS.fetch_add(vs.len() as u64, std::sync::atomic::Ordering::Relaxed);
                    for (stamp, &p) in (first..).zip(vs) {
                        // `p` and the vertices sharing a tet with it get `p`'s stamp.
                        mark[p] = stamp;
                        for &q in &ring[ring_ptr[p]..ring_ptr[p + 1]] {
                            mark[q as usize] = stamp;
                        }
                        bvh.overlapping(&(x[p] - r), &(x[p] + r), &mut piece.hits);
                        for &k in &piece.hits {
                            if !surface[k].iter().any(|&q| mark[q] == stamp) {
                                piece.cand.push(k as u32);
                            }
                        }
                        piece.ends.push(piece.cand.len() as u32);
                    }
                });
            });
        self.cand_ptr.clear();
        self.cand.clear();
        self.cand_ptr.push(0);
        for piece in &self.pieces[..npieces] {
            let base = self.cand.len();
            self.cand.extend_from_slice(&piece.cand);
            self.cand_ptr.extend(piece.ends.iter().map(|&e| base + e as usize));
        }
        self.bvh = Some(bvh);
        let centre = mean(self.surface_all.iter().map(|&v| x[v]));
        self.cache_x.clear();
        self.cache_x.extend(self.surface_all.iter().map(|&v| x[v] - centre));
        self.cache_rotation = UnitQuaternion::identity();
        self.cache_vertices.clear();
        self.cache_vertices.extend_from_slice(body.surface_vertices);
        self.cache_widest = cache_widest;
        self.cache_reach = reach;
        self.cache_valid = true;
    }
}
