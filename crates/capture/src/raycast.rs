//! Rays against a triangle mesh: a bounding-volume hierarchy (median splits on the longest
//! axis, four triangles a leaf) and the first hit along a ray (Möller–Trumbore), for the
//! cameras of the multi-view studio. Both children's boxes are tested at their parent and
//! only those the ray meets are visited, the one it enters first first, so that a hit found
//! early culls the farther subtrees; the hit does not depend on that order (equal distances go
//! to the lower triangle index). Each leaf's triangles are stored beside it (a corner and two
//! edges, in leaf order), so a leaf is read without going through the mesh's indices.

use glam::Vec3;
use tessera_core::TriMesh;

/// Triangles per leaf at most.
const LEAF: usize = 4;

/// A node: its box, and either two children (`count == 0`: `first` is the left child, the
/// right one follows it, split along the longest axis with the lower centres on the left) or
/// `count` triangles from `first` in [`RayMesh::order`].
#[derive(Debug, Clone, Copy)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    first: u32,
    count: u32,
}

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray, metres.
    pub t: f32,
    /// The triangle.
    pub triangle: u32,
    /// Barycentric weights of its corners.
    pub barycentric: [f32; 3],
}

/// A triangle as the intersection test reads it: a corner and the edges from it to the other
/// two (computed as the test computed them from the mesh, so the hits are the same).
#[derive(Debug, Clone, Copy)]
struct Tri {
    a: Vec3,
    e1: Vec3,
    e2: Vec3,
}

/// A mesh prepared for ray casting.
#[derive(Debug, Clone)]
pub struct RayMesh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    /// The triangles of `order`, in its order.
    tris: Vec<Tri>,
}

impl RayMesh {
    /// Builds the hierarchy of `mesh` (valid indices expected: [`TriMesh::validate`]).
    pub fn new(mesh: &TriMesh) -> RayMesh {
        let centres: Vec<Vec3> =
            (0..mesh.triangles.len()).map(|t| mesh.corners(t).iter().sum::<Vec3>() / 3.0).collect();
        let mut order: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * mesh.triangles.len() / LEAF + 1);
        nodes.push(Node { lo: Vec3::ZERO, hi: Vec3::ZERO, first: 0, count: 0 });
        // (node, range start, range end), built depth first.
        let mut todo = vec![(0usize, 0usize, order.len())];
        while let Some((n, start, end)) = todo.pop() {
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for &t in &order[start..end] {
                for p in mesh.corners(t as usize) {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            nodes[n].lo = lo;
            nodes[n].hi = hi;
            if end - start <= LEAF {
                nodes[n].first = start as u32;
                nodes[n].count = (end - start) as u32;
                continue;
            }
            let axis = (hi - lo)
                .to_array()
                .iter()
                .enumerate()
                .fold(0, |best, (a, &e)| if e > (hi - lo)[best] { a } else { best });
            let mid = (start + end) / 2;
            order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
                centres[a as usize][axis].total_cmp(&centres[b as usize][axis]).then(a.cmp(&b))
            });
            let left = nodes.len();
            nodes.push(Node { lo: Vec3::ZERO, hi: Vec3::ZERO, first: 0, count: 0 });
            nodes.push(Node { lo: Vec3::ZERO, hi: Vec3::ZERO, first: 0, count: 0 });
            nodes[n].first = left as u32;
            todo.push((left + 1, mid, end));
            todo.push((left, start, mid));
        }
        let tris = order
            .iter()
            .map(|&t| {
                let [a, b, c] = mesh.corners(t as usize);
                Tri { a, e1: b - a, e2: c - a }
            })
            .collect();
        RayMesh { nodes, order, tris }
    }

    /// The first triangle the ray from `origin` along the unit `direction` meets, within
    /// `max_t`.
    pub fn first_hit(&self, origin: Vec3, direction: Vec3, max_t: f32) -> Option<Hit> {
        let root = self.nodes.first().filter(|_| !self.order.is_empty())?;
        let inv = direction.recip();
        let mut best: Option<Hit> = None;
        let mut limit = max_t;
        // Nodes to visit with the distance at which the ray enters their box.
        let mut stack = [(0u32, 0.0f32); 64];
        stack[0] = (0, entry(root.lo, root.hi, origin, inv, limit)?);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (n, enters) = stack[top];
            // A hit found since it was pushed may lie before its box.
            if enters > limit {
                continue;
            }
            let node = self.nodes[n as usize];
            if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                for (tri, &t) in self.tris[range.clone()].iter().zip(&self.order[range]) {
                    if let Some(hit) = hit_of(tri, t, origin, direction, limit) {
                        // A tie goes to the lower index, whatever order the leaves came in.
                        if hit.t < limit || best.is_some_and(|b| t < b.triangle) {
                            limit = hit.t;
                            best = Some(hit);
                        }
                    }
                }
            } else if top + 2 <= stack.len() {
                let (l, r) = (node.first, node.first + 1);
                let at = |c: u32| {
                    let child = &self.nodes[c as usize];
                    entry(child.lo, child.hi, origin, inv, limit).map(|t| (c, t))
                };
                match (at(l), at(r)) {
                    (Some(a), Some(b)) => {
                        // The nearer is popped first.
                        let (near, far) = if b.1 < a.1 { (b, a) } else { (a, b) };
                        stack[top] = far;
                        stack[top + 1] = near;
                        top += 2;
                    }
                    (Some(only), None) | (None, Some(only)) => {
                        stack[top] = only;
                        top += 1;
                    }
                    (None, None) => {}
                }
            }
        }
        best
    }

    /// Where the ray meets triangle `t` alone (the hierarchy's answer checked against it).
    #[cfg(test)]
    fn triangle_hit(&self, t: u32, origin: Vec3, direction: Vec3, limit: f32) -> Option<Hit> {
        let k = self.order.iter().position(|&o| o == t)?;
        hit_of(&self.tris[k], t, origin, direction, limit)
    }
}

/// Möller–Trumbore: where the ray meets triangle `t` (`tri`), if within `limit`.
#[inline(always)]
fn hit_of(tri: &Tri, t: u32, origin: Vec3, direction: Vec3, limit: f32) -> Option<Hit> {
    let (e1, e2) = (tri.e1, tri.e2);
    let p = direction.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - tri.a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = direction.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let d = e2.dot(q) * inv;
    (d > 1e-6 && d <= limit).then_some(Hit { t: d, triangle: t, barycentric: [1.0 - u - v, u, v] })
}

/// Where the ray enters the box, if it meets it before `limit` (0 when it starts inside; a
/// ray in one of the box's planes, whose distances are not numbers, is taken to meet it).
#[inline(always)]
fn entry(lo: Vec3, hi: Vec3, origin: Vec3, inv: Vec3, limit: f32) -> Option<f32> {
    let t0 = (lo - origin) * inv;
    let t1 = (hi - origin) * inv;
    let near = t0.min(t1).max_element().max(0.0);
    let far = t0.max(t1).min_element().min(limit);
    match near.partial_cmp(&far) {
        Some(std::cmp::Ordering::Greater) => None,
        Some(_) => Some(near),
        None => Some(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_core::Rng;

    #[test]
    fn hits_agree_with_testing_every_triangle() {
        let mut rng = Rng::new(4);
        // A soup of random triangles in the unit box.
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        for t in 0..300u32 {
            let c = rng.in_box(glam::DVec3::ZERO, glam::DVec3::ONE).as_vec3();
            for _ in 0..3 {
                positions.push(c + rng.unit_vec3() * 0.08);
            }
            triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        let mesh = TriMesh::new(positions, triangles);
        let rays = RayMesh::new(&mesh);
        let mut hits = 0;
        for _ in 0..500 {
            let origin = Vec3::new(0.5, 0.5, -2.0) + rng.unit_vec3() * 0.3;
            let target = rng.in_box(glam::DVec3::ZERO, glam::DVec3::ONE).as_vec3();
            let d = (target - origin).normalize();
            let brute = (0..mesh.triangles.len() as u32)
                .filter_map(|t| rays.triangle_hit(t, origin, d, f32::INFINITY))
                .min_by(|a, b| a.t.total_cmp(&b.t));
            let fast = rays.first_hit(origin, d, f32::INFINITY);
            assert_eq!(fast.map(|h| h.triangle), brute.map(|h| h.triangle));
            hits += usize::from(fast.is_some());
        }
        assert!(hits > 50, "{hits}");
    }

    #[test]
    fn a_ray_through_a_shared_edge_takes_the_lower_triangle_index() {
        // Two triangles of the plane z = 0 sharing the edge x = 0; a ray straight down onto
        // a point of that edge meets both at the same distance, with either order of storage.
        let positions = vec![
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        for triangles in [vec![[0, 1, 2], [1, 0, 3]], vec![[1, 0, 3], [0, 1, 2]]] {
            // Padding triangles far away, so that the two land in different leaves.
            let mut positions = positions.clone();
            let mut triangles = triangles.clone();
            for k in 0..40u32 {
                let c = Vec3::new(5.0 + k as f32, 5.0, 0.0);
                positions.extend([c, c + Vec3::X * 0.5, c + Vec3::Y * 0.5]);
                triangles.push([4 + 3 * k, 5 + 3 * k, 6 + 3 * k]);
            }
            let mesh = TriMesh::new(positions, triangles);
            let rays = RayMesh::new(&mesh);
            for d in [Vec3::NEG_Z, Vec3::new(0.3, 0.0, -1.0).normalize()] {
                let origin = Vec3::new(0.0, 0.25, 0.0) - d * 2.0;
                let hit = rays.first_hit(origin, d, f32::INFINITY).unwrap();
                assert_eq!(hit.triangle, 0, "{d:?}");
            }
        }
    }
}
