//! The generalized winding number of a surface (Jacobson et al. 2013), fast by a tree of its
//! triangles whose far nodes count as one dipole (Barill et al. 2018).

use super::Surface;
use nalgebra::Vector3;

/// Signed solid angle of triangle `abc` seen from the origin (Van Oosterom & Strackee 1983):
/// positive when the triangle is counter-clockwise seen from the origin's side... that is, when
/// its normal points away from the origin.
fn solid_angle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let numerator = a.dot(&b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * numerator.atan2(denominator)
}

/// Far nodes of the tree count as one dipole when the query is at least this many node radii
/// from their centre. At β = 2 the dipole's relative error is below (1/β)² = 25% of a node
/// whose own contribution is at most its solid angle, well inside the ½ margin of the
/// inside test away from the surface (Barill et al. 2018 use β = 2 for the same purpose).
const FAR: f64 = 2.0;

/// Triangles per leaf of the tree.
const LEAF: usize = 8;

struct Node {
    /// Area-weighted centroid of the node's triangles.
    centre: Vector3<f64>,
    /// Largest distance from `centre` to a vertex of the node's triangles.
    radius: f64,
    /// Sum of the node's triangle area vectors (area × unit normal): its dipole moment.
    dipole: Vector3<f64>,
    /// Children (`None` for a leaf), else the node's range of `order`.
    children: Option<[usize; 2]>,
    range: (usize, usize),
}

/// The generalized winding number of a surface, fast by a tree of its triangles.
pub struct WindingNumber<'s> {
    surface: &'s Surface,
    /// Triangle indices, grouped by node.
    order: Vec<usize>,
    nodes: Vec<Node>,
}

impl<'s> WindingNumber<'s> {
    pub fn new(surface: &'s Surface) -> Self {
        let v = &surface.vertices;
        let centroid = |t: usize| {
            let [a, b, c] = surface.triangles[t].map(|i| v[i]);
            (a + b + c) / 3.0
        };
        let mut w = Self {
            surface,
            order: (0..surface.triangles.len()).collect(),
            nodes: Vec::new(),
        };
        let centroids: Vec<Vector3<f64>> = (0..surface.triangles.len()).map(centroid).collect();
        w.build(0, surface.triangles.len(), &centroids);
        w
    }

    /// Builds the node of `order[lo..hi]` (split at the median of the widest axis of the
    /// triangle centroids) and returns its index.
    fn build(&mut self, lo: usize, hi: usize, centroids: &[Vector3<f64>]) -> usize {
        let v = &self.surface.vertices;
        let mut area_sum = 0.0;
        let mut weighted = Vector3::zeros();
        let mut dipole = Vector3::zeros();
        for &t in &self.order[lo..hi] {
            let [a, b, c] = self.surface.triangles[t].map(|i| v[i]);
            let n = (b - a).cross(&(c - a)) / 2.0;
            area_sum += n.norm();
            weighted += centroids[t] * n.norm();
            dipole += n;
        }
        let centre = if area_sum > 0.0 {
            weighted / area_sum
        } else {
            centroids[self.order[lo]]
        };
        let radius = self.order[lo..hi]
            .iter()
            .flat_map(|&t| self.surface.triangles[t])
            .map(|i| (v[i] - centre).norm())
            .fold(0.0, f64::max);
        let me = self.nodes.len();
        self.nodes.push(Node {
            centre,
            radius,
            dipole,
            children: None,
            range: (lo, hi),
        });
        if hi - lo > LEAF {
            let (mut cmin, mut cmax) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
            for &t in &self.order[lo..hi] {
                cmin = cmin.inf(&centroids[t]);
                cmax = cmax.sup(&centroids[t]);
            }
            let axis = (cmax - cmin).imax();
            let mid = lo + (hi - lo) / 2;
            self.order[lo..hi]
                .select_nth_unstable_by(mid - lo, |&p, &q| centroids[p][axis].total_cmp(&centroids[q][axis]));
            let left = self.build(lo, mid, centroids);
            let right = self.build(mid, hi, centroids);
            self.nodes[me].children = Some([left, right]);
        }
        me
    }

    /// The winding number at `p`: 1 inside a closed outward-oriented surface, 0 outside.
    pub fn at(&self, p: &Vector3<f64>) -> f64 {
        let v = &self.surface.vertices;
        let mut total = 0.0;
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n];
            let r = node.centre - p;
            let d = r.norm();
            if d > FAR * node.radius {
                total += node.dipole.dot(&r) / (d * d * d);
                continue;
            }
            match node.children {
                Some([a, b]) => stack.extend([a, b]),
                None => {
                    for &t in &self.order[node.range.0..node.range.1] {
                        let [a, b, c] = self.surface.triangles[t].map(|i| v[i] - p);
                        total += solid_angle(&a, &b, &c);
                    }
                }
            }
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// The exact winding number at `p`, triangle by triangle (for checking the tree).
    pub fn exact(&self, p: &Vector3<f64>) -> f64 {
        let v = &self.surface.vertices;
        self.surface
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| v[i] - p);
                solid_angle(&a, &b, &c)
            })
            .sum::<f64>()
            / (4.0 * std::f64::consts::PI)
    }
}
