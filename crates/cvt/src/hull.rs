//! Convex hull of a small point set with plane tags, for the polyhedra of boundary cells.
//!
//! Points carry the cell planes they lie on (up to three tags). The hull is robust and
//! deterministic:
//! - points closer than the tolerance are merged first (keeping the union of their tags), in
//!   a canonical order (sorted by position, then tags), so the result does not depend on the
//!   order the points came in;
//! - the hull is built incrementally (randomised insertion in a fixed pseudo-random order of
//!   the canonical points, with conflict lists) on exact orientation predicates (Shewchuk's
//!   adaptive `orient3d` from the `robust` crate): a point is added exactly when it lies
//!   strictly outside, so rounding can never make the hull skip a point outside it or fold
//!   over itself, whatever the insertion order;
//! - its triangles are merged into polygon faces: triangles whose three corners share a tag
//!   lie on that cell plane and form one face; untagged (surface) triangles merge with
//!   edge-neighbours that are exactly coplanar, or coplanar within the tolerance.
//!
//! The work arrays live in a per-thread scratch, so building a hull allocates only its
//! output.

use std::cell::RefCell;

use glam::DVec3;
use robust::{Coord3D, orient3d};

/// No tag.
pub const NO_TAG: u8 = u8::MAX;

/// A hull face: corners (indices into [`Hull::points`]) counter-clockwise from outside, and
/// the cell plane it lies on, or [`NO_TAG`] for a surface face.
#[derive(Debug, Clone, PartialEq)]
pub struct HullFace {
    /// Corner indices.
    pub corners: Vec<u32>,
    /// The plane tag shared by every corner, or [`NO_TAG`].
    pub tag: u8,
}

/// A convex polyhedron from [`convex_hull`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Hull {
    /// The hull's vertices (a subset of the input, merged when closer than the tolerance).
    pub points: Vec<DVec3>,
    /// Their tags.
    pub tags: Vec<[u8; 3]>,
    /// Polygon faces.
    pub faces: Vec<HullFace>,
}

const NONE: u32 = u32::MAX;

/// A hull triangle: corners counter-clockwise from outside, the triangle across each edge
/// `(v[k], v[k + 1])` and that edge's index in it, and the head of its conflict list.
#[derive(Debug, Clone, Copy)]
struct Tri {
    v: [u32; 3],
    /// The tag shared by the three corners (the cell plane the triangle lies on).
    label: u8,
    nb: [u32; 3],
    nbk: [u8; 3],
    alive: bool,
    head: u32,
}

/// Work arrays, reused from hull to hull on each thread.
#[derive(Debug, Default)]
struct Scratch {
    order: Vec<u32>,
    pts: Vec<DVec3>,
    tg: Vec<[u8; 3]>,
    tris: Vec<Tri>,
    /// Per point: next point in the same conflict list.
    next: Vec<u32>,
    /// Per triangle: stamp of the last visibility test and its answer.
    seen: Vec<u32>,
    seen_visible: Vec<bool>,
    stamp: u32,
    horizon: Vec<(u32, u8)>,
    dead: Vec<u32>,
    created: Vec<u32>,
    stack: Vec<(u32, u8, u8)>,
    /// Whether a point on a triangle's cell plane counts as on it without an exact test.
    shortcut: bool,
    // Face merging.
    parent: Vec<u32>,
    labels: Vec<u8>,
    normals: Vec<(DVec3, f64)>,
    alive_ids: Vec<u32>,
    /// Per point: the triangle whose conflict list holds it.
    slot: Vec<u32>,
    by_root: Vec<(u32, u32)>,
    boundary: Vec<(u32, u32)>,
    remap: Vec<u32>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

#[inline]
fn c3(p: DVec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

/// Whether `p` lies strictly on the outer side of the plane through `a`, `b`, `c`
/// (counter-clockwise seen from outside), exactly.
#[inline]
fn above(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> bool {
    // orient3d is positive when `p` is below the plane, seen so that a, b, c turn
    // counter-clockwise: above is negative.
    orient3d(c3(a), c3(b), c3(c), c3(p)) < 0.0
}

/// Whether point `q` lies strictly outside triangle `t`. With `shortcut`, a point tagged
/// with the cell plane the triangle lies on is on it: that plane supports the whole set, so
/// only rounding could put the point outside, and the exact test (slow for such nearly
/// coplanar points) is skipped. The result is checked (the horizon must be one loop) and
/// the hull rebuilt without the shortcut when it fails.
#[inline]
fn sees(s: &Scratch, pts: &[DVec3], t: &Tri, q: u32) -> bool {
    if s.shortcut && t.label != NO_TAG && s.tg[q as usize].contains(&t.label) {
        return false;
    }
    above(pts[t.v[0] as usize], pts[t.v[1] as usize], pts[t.v[2] as usize], pts[q as usize])
}

fn merge_tags(a: &mut [u8; 3], b: [u8; 3]) {
    for t in b {
        if t == NO_TAG || a.contains(&t) {
            continue;
        }
        if let Some(slot) = a.iter_mut().find(|s| **s == NO_TAG) {
            *slot = t;
        }
    }
}

fn common(a: [u8; 3], b: [u8; 3], c: [u8; 3]) -> u8 {
    for t in a {
        if t != NO_TAG && b.contains(&t) && c.contains(&t) {
            return t;
        }
    }
    NO_TAG
}

fn find(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        let up = p[p[x as usize] as usize];
        p[x as usize] = up;
        x = up;
    }
    x
}

/// A fixed pseudo-random key for insertion order (a multiplicative hash).
#[inline]
fn shuffle_key(k: u32) -> u32 {
    (k.wrapping_add(1).wrapping_mul(0x9E37_79B1)).rotate_left(13) ^ k
}

/// The convex hull of `points` (with their tags), or `None` when they span no volume.
/// `rel_tol` is the tolerance relative to the largest distance from the points' centre:
/// points closer than four times it are merged, and a set flatter than it spans no volume.
///
/// The hull depends only on the set of (point, tags) pairs, not on their order.
pub fn convex_hull(points: &[DVec3], tags: &[[u8; 3]], rel_tol: f64) -> Option<Hull> {
    if points.len() < 4 || tags.len() != points.len() {
        return None;
    }
    SCRATCH.with(|s| build(&mut s.borrow_mut(), points, tags, rel_tol))
}

fn build(s: &mut Scratch, points: &[DVec3], tags: &[[u8; 3]], rel_tol: f64) -> Option<Hull> {
    if !points.iter().all(|p| p.is_finite()) || rel_tol.is_nan() || rel_tol < 0.0 {
        return None;
    }
    let centre = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let scale = points.iter().map(|p| (*p - centre).length()).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let eps = rel_tol * scale;

    // Canonical order: by position, then tags. Merge points closer than the tolerance,
    // comparing each with the kept points of the last few x-neighbours only.
    let merge = 4.0 * eps;
    let merge2 = merge * merge;
    s.order.clear();
    s.order.extend(0..points.len() as u32);
    s.order.sort_unstable_by(|&a, &b| {
        let (p, q) = (points[a as usize], points[b as usize]);
        p.x.total_cmp(&q.x)
            .then(p.y.total_cmp(&q.y))
            .then(p.z.total_cmp(&q.z))
            .then(tags[a as usize].cmp(&tags[b as usize]))
    });
    s.pts.clear();
    s.tg.clear();
    for &i in &s.order {
        let p = points[i as usize];
        let mut found = None;
        for j in (0..s.pts.len()).rev() {
            if p.x - s.pts[j].x > merge {
                break;
            }
            if (s.pts[j] - p).length_squared() <= merge2 {
                found = Some(j);
                break;
            }
        }
        match found {
            Some(j) => merge_tags(&mut s.tg[j], tags[i as usize]),
            None => {
                s.pts.push(p);
                s.tg.push(tags[i as usize]);
            }
        }
    }
    let n = s.pts.len();
    if n < 4 {
        return None;
    }
    let pts = std::mem::take(&mut s.pts);
    s.shortcut = true;
    let mut result = hull_of_canonical(s, &pts, eps);
    if result.is_none() {
        s.shortcut = false;
        result = hull_of_canonical(s, &pts, eps);
    }
    s.pts = pts;
    result
}

/// The hull of the merged, canonically ordered points `pts` (tags in `s.tg`).
fn hull_of_canonical(s: &mut Scratch, pts: &[DVec3], eps: f64) -> Option<Hull> {
    let n = pts.len();
    // Initial tetrahedron from extreme points (index 0 has the smallest x).
    let i0 = 0usize;
    let i1 = (0..n).max_by(|&a, &b| {
        (pts[a] - pts[i0]).length_squared().total_cmp(&(pts[b] - pts[i0]).length_squared())
    })?;
    let axis = pts[i1] - pts[i0];
    if axis.length() <= eps {
        return None;
    }
    let i2 = (0..n).max_by(|&a, &b| {
        axis.cross(pts[a] - pts[i0])
            .length_squared()
            .total_cmp(&axis.cross(pts[b] - pts[i0]).length_squared())
    })?;
    let nrm = axis.cross(pts[i2] - pts[i0]);
    if nrm.length() <= eps * axis.length() {
        return None;
    }
    let nrm = nrm.normalize();
    let i3 = (0..n).max_by(|&a, &b| {
        nrm.dot(pts[a] - pts[i0]).abs().total_cmp(&nrm.dot(pts[b] - pts[i0]).abs())
    })?;
    let h = nrm.dot(pts[i3] - pts[i0]);
    if h.abs() <= eps {
        return None;
    }
    let (p0, p1, p2, p3) = (pts[i0], pts[i1], pts[i2], pts[i3]);
    let o = orient3d(c3(p0), c3(p1), c3(p2), c3(p3));
    if o == 0.0 {
        return None;
    }
    // (a, b, c) faces away from d.
    let (a, b, c, d) = if o > 0.0 {
        (i0 as u32, i1 as u32, i2 as u32, i3 as u32)
    } else {
        (i0 as u32, i2 as u32, i1 as u32, i3 as u32)
    };
    s.tris.clear();
    for v in [[a, b, c], [b, a, d], [c, b, d], [a, c, d]] {
        let label = common(s.tg[v[0] as usize], s.tg[v[1] as usize], s.tg[v[2] as usize]);
        s.tris.push(Tri { v, label, nb: [NONE; 3], nbk: [0; 3], alive: true, head: NONE });
    }
    // Adjacency of the tetrahedron: match each edge with its reverse.
    for f in 0..4 {
        for k in 0..3 {
            let (u, w) = (s.tris[f].v[k], s.tris[f].v[(k + 1) % 3]);
            for g in 0..4 {
                if g == f {
                    continue;
                }
                for m in 0..3 {
                    if s.tris[g].v[m] == w && s.tris[g].v[(m + 1) % 3] == u {
                        s.tris[f].nb[k] = g as u32;
                        s.tris[f].nbk[k] = m as u8;
                    }
                }
            }
        }
    }

    // Conflict lists: every other point goes to the first initial face it sees.
    s.next.clear();
    s.next.resize(n, NONE);
    s.slot.clear();
    s.slot.resize(n, NONE);
    // Insertion order: a fixed shuffle of the canonical order.
    s.order.clear();
    s.order.extend((0..n as u32).filter(|&k| k != a && k != b && k != c && k != d));
    s.order.sort_unstable_by_key(|&k| (shuffle_key(k), k));
    // Conflict lists are built in reverse insertion order so each list runs in insertion
    // order.
    for idx in (0..s.order.len()).rev() {
        let q = s.order[idx];
        for f in 0..4 {
            let t = s.tris[f];
            if sees(s, pts, &t, q) {
                s.next[q as usize] = t.head;
                s.tris[f].head = q;
                s.slot[q as usize] = f as u32;
                break;
            }
        }
    }
    s.seen.clear();
    s.seen_visible.clear();
    s.seen.resize(4, 0);
    s.seen_visible.resize(4, false);
    s.stamp = 0;

    // Insert the points in order: each sees the triangle whose conflict list holds it, or
    // lies inside (or on) the hull and is skipped.
    for cursor in 0..s.order.len() {
        let q = s.order[cursor];
        let Some(f0) = owner_of(s, q) else { continue };
        insert(s, pts, q, f0)?;
    }

    // Triangles into polygon faces.
    faces_of(s, pts, eps)
}

/// The alive triangle whose conflict list holds point `q`, if any.
fn owner_of(s: &Scratch, q: u32) -> Option<u32> {
    let f = *s.slot.get(q as usize)?;
    if f == NONE || !s.tris[f as usize].alive {
        return None;
    }
    Some(f)
}

/// Inserts point `q`, which sees triangle `f0`.
fn insert(s: &mut Scratch, pts: &[DVec3], q: u32, f0: u32) -> Option<()> {
    s.stamp = s.stamp.wrapping_add(1);
    if s.stamp == 0 {
        s.seen.fill(0);
        s.stamp = 1;
    }
    let stamp = s.stamp;
    // Horizon by a depth-first walk over visible triangles, which lists the horizon edges
    // in counter-clockwise order around the visible region.
    s.horizon.clear();
    s.dead.clear();
    s.stack.clear();
    mark_seen(s, f0, true, stamp);
    s.tris[f0 as usize].alive = false;
    s.dead.push(f0);
    s.stack.push((f0, 0, 0));
    while let Some(&(f, start, step)) = s.stack.last() {
        if step == 3 {
            s.stack.pop();
            continue;
        }
        if let Some(top) = s.stack.last_mut() {
            top.2 += 1;
        }
        let k = ((start + step) % 3) as usize;
        let t = s.tris[f as usize];
        let g = t.nb[k];
        let gk = t.nbk[k];
        let gt = s.tris[g as usize];
        if !gt.alive {
            // Already removed in this insertion: an interior edge of the visible region.
            continue;
        }
        let visible = if s.seen[g as usize] == stamp {
            s.seen_visible[g as usize]
        } else {
            let v = sees(s, pts, &gt, q);
            mark_seen(s, g, v, stamp);
            v
        };
        if visible {
            s.tris[g as usize].alive = false;
            s.dead.push(g);
            // Continue around g from the edge after the one we came through.
            s.stack.push((g, (gk + 1) % 3, 0));
        } else {
            s.horizon.push((f, k as u8));
        }
    }
    let nh = s.horizon.len();
    if nh < 3 {
        return None;
    }
    // New triangles (u, w, q) over the horizon edges.
    s.created.clear();
    let base = s.tris.len() as u32;
    for (i, &(f, k)) in s.horizon.iter().enumerate() {
        let t = s.tris[f as usize];
        let k = k as usize;
        let (u, w) = (t.v[k], t.v[(k + 1) % 3]);
        let (g, gk) = (t.nb[k], t.nbk[k]);
        let id = base + i as u32;
        let next = base + ((i + 1) % nh) as u32;
        let prev = base + ((i + nh - 1) % nh) as u32;
        let label = common(s.tg[u as usize], s.tg[w as usize], s.tg[q as usize]);
        s.tris.push(Tri {
            v: [u, w, q],
            label,
            nb: [g, next, prev],
            nbk: [gk, 2, 1],
            alive: true,
            head: NONE,
        });
        s.tris[g as usize].nb[gk as usize] = id;
        s.tris[g as usize].nbk[gk as usize] = 0;
        s.created.push(id);
    }
    // The horizon must be one closed loop: each edge ends where the next starts.
    for i in 0..nh {
        let t = s.tris[(base + i as u32) as usize];
        let tn = s.tris[(base + ((i + 1) % nh) as u32) as usize];
        if t.v[1] != tn.v[0] {
            return None;
        }
    }
    s.seen.resize(s.tris.len(), 0);
    s.seen_visible.resize(s.tris.len(), false);
    // Reassign the points of the removed triangles to the new ones that they see.
    for di in 0..s.dead.len() {
        let f = s.dead[di] as usize;
        let mut p = s.tris[f].head;
        s.tris[f].head = NONE;
        while p != NONE {
            let after = s.next[p as usize];
            if p != q {
                let mut owner = NONE;
                for &c in &s.created {
                    let t = s.tris[c as usize];
                    if sees(s, pts, &t, p) {
                        owner = c;
                        break;
                    }
                }
                s.slot[p as usize] = owner;
                if owner != NONE {
                    s.next[p as usize] = s.tris[owner as usize].head;
                    s.tris[owner as usize].head = p;
                }
            }
            p = after;
        }
    }
    Some(())
}

#[inline]
fn mark_seen(s: &mut Scratch, f: u32, visible: bool, stamp: u32) {
    s.seen[f as usize] = stamp;
    s.seen_visible[f as usize] = visible;
}

/// Merges the alive triangles into polygon faces and numbers the points used.
fn faces_of(s: &mut Scratch, pts: &[DVec3], eps: f64) -> Option<Hull> {
    s.alive_ids.clear();
    s.alive_ids.extend((0..s.tris.len() as u32).filter(|&f| s.tris[f as usize].alive));
    let nt = s.alive_ids.len();
    if nt < 4 {
        return None;
    }
    // Triangle id -> position among the alive ones.
    s.remap.clear();
    s.remap.resize(s.tris.len(), NONE);
    for (k, &f) in s.alive_ids.iter().enumerate() {
        s.remap[f as usize] = k as u32;
    }
    s.labels.clear();
    s.normals.clear();
    for &f in &s.alive_ids {
        let v = s.tris[f as usize].v;
        s.labels.push(s.tris[f as usize].label);
        let (a, b, c) = (pts[v[0] as usize], pts[v[1] as usize], pts[v[2] as usize]);
        let nrm = (b - a).cross(c - a);
        let l = nrm.length();
        let nrm = if l > 0.0 { nrm / l } else { nrm };
        s.normals.push((nrm, nrm.dot(a)));
    }
    s.parent.clear();
    s.parent.extend(0..nt as u32);
    for k in 0..nt {
        let t = s.tris[s.alive_ids[k] as usize];
        for e in 0..3 {
            let o = s.remap[t.nb[e] as usize];
            if o == NONE || (o as usize) < k {
                continue;
            }
            let o = o as usize;
            let same = if s.labels[k] != NO_TAG {
                s.labels[o] == s.labels[k]
            } else if s.labels[o] == NO_TAG {
                // Coplanar: each triangle's far corner within the tolerance of the other's
                // plane, or exactly on it.
                let ot = s.tris[s.alive_ids[o] as usize];
                let far_o = pts[ot.v[(t.nbk[e] as usize + 2) % 3] as usize];
                let far_k = pts[t.v[(e + 2) % 3] as usize];
                let (n1, d1) = s.normals[k];
                let (n2, d2) = s.normals[o];
                let near = (n1.dot(far_o) - d1).abs() <= eps && (n2.dot(far_k) - d2).abs() <= eps;
                near || orient3d(
                    c3(pts[t.v[0] as usize]),
                    c3(pts[t.v[1] as usize]),
                    c3(pts[t.v[2] as usize]),
                    c3(far_o),
                ) == 0.0
            } else {
                false
            };
            if same {
                let (ra, rb) = (find(&mut s.parent, k as u32), find(&mut s.parent, o as u32));
                if ra != rb {
                    s.parent[ra.max(rb) as usize] = ra.min(rb);
                }
            }
        }
    }
    // Triangles grouped by root, groups in order of their first triangle.
    s.by_root.clear();
    for k in 0..nt as u32 {
        let r = find(&mut s.parent, k);
        s.by_root.push((r, k));
    }
    s.by_root.sort_unstable();
    let mut faces: Vec<HullFace> = Vec::with_capacity(nt);
    let mut gi = 0;
    while gi < nt {
        let root = s.by_root[gi].0;
        let g0 = gi;
        while gi < nt && s.by_root[gi].0 == root {
            gi += 1;
        }
        let tag = s.labels[root as usize];
        if gi - g0 == 1 {
            let t = s.tris[s.alive_ids[s.by_root[g0].1 as usize] as usize];
            faces.push(HullFace { corners: t.v.to_vec(), tag });
            continue;
        }
        // Boundary edges of the group: edges whose neighbour is in another group.
        s.boundary.clear();
        for m in g0..gi {
            let k = s.by_root[m].1 as usize;
            let t = s.tris[s.alive_ids[k] as usize];
            for e in 0..3 {
                let o = s.remap[t.nb[e] as usize];
                if find(&mut s.parent, o) != root {
                    s.boundary.push((t.v[e], t.v[(e + 1) % 3]));
                }
            }
        }
        // Chain them into one loop; fall back to triangles if they are not one.
        let nb = s.boundary.len();
        let mut corners = Vec::with_capacity(nb);
        let mut ok = nb >= 3;
        if ok {
            let (first, mut cur) = s.boundary[0];
            corners.push(first);
            while cur != first {
                corners.push(cur);
                if corners.len() > nb {
                    ok = false;
                    break;
                }
                let mut hits = s.boundary.iter().filter(|&&(x, _)| x == cur);
                match (hits.next(), hits.next()) {
                    (Some(&(_, w)), None) => cur = w,
                    _ => {
                        ok = false;
                        break;
                    }
                }
            }
            ok &= corners.len() == nb;
        }
        if ok {
            faces.push(HullFace { corners, tag });
        } else {
            for m in g0..gi {
                let k = s.by_root[m].1 as usize;
                let t = s.tris[s.alive_ids[k] as usize];
                faces.push(HullFace { corners: t.v.to_vec(), tag: s.labels[k] });
            }
        }
    }

    // Keep only the points used, renumbered in first-use order.
    s.remap.clear();
    s.remap.resize(pts.len(), NONE);
    let mut out = Hull::default();
    for f in &mut faces {
        for c in &mut f.corners {
            if s.remap[*c as usize] == NONE {
                s.remap[*c as usize] = out.points.len() as u32;
                out.points.push(pts[*c as usize]);
                out.tags.push(s.tg[*c as usize]);
            }
            *c = s.remap[*c as usize];
        }
    }
    out.faces = faces;
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_core::Rng;

    fn volume(h: &Hull) -> f64 {
        let mut v = 0.0;
        for f in &h.faces {
            let o = h.points[f.corners[0] as usize];
            for k in 1..f.corners.len() - 1 {
                let (b, c) = (h.points[f.corners[k] as usize], h.points[f.corners[k + 1] as usize]);
                v += o.dot(b.cross(c)) / 6.0;
            }
        }
        v
    }

    /// Every point lies behind every face (within `tol`), faces are counter-clockwise from
    /// outside (positive volume) and every edge is shared by exactly two faces.
    fn check_hull(h: &Hull, pts: &[DVec3], tol: f64) {
        let mut edges = Vec::new();
        for f in &h.faces {
            let c = &f.corners;
            assert!(c.len() >= 3);
            // Newell normal.
            let mut n = DVec3::ZERO;
            for k in 0..c.len() {
                let (a, b) = (h.points[c[k] as usize], h.points[c[(k + 1) % c.len()] as usize]);
                n += a.cross(b);
                edges.push((c[k], c[(k + 1) % c.len()]));
            }
            let n = n.normalize();
            let o = h.points[c[0] as usize];
            for p in pts {
                // Within the tolerance (merged points), or exactly behind a triangle (maybe a
                // sliver, whose rounded normal means little).
                let exact = c.len() == 3 && {
                    let [a, b, cc] = [0, 1, 2].map(|k| h.points[c[k] as usize]);
                    !above(a, b, cc, *p)
                };
                let s = n.dot(*p - o);
                assert!(exact || s <= tol, "point {p} is {s} in front of {f:?}");
            }
        }
        for &(u, w) in &edges {
            let back = edges.iter().filter(|&&(x, y)| x == w && y == u).count();
            assert_eq!(back, 1, "edge {u}-{w} is not shared by exactly two faces");
        }
        assert!(volume(h) > 0.0);
    }

    #[test]
    fn orientation_convention() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        assert!(above(a, b, c, DVec3::Z));
        assert!(!above(a, b, c, -DVec3::Z));
        assert!(!above(a, b, c, DVec3::new(0.3, 0.3, 0.0)));
    }

    #[test]
    fn cube_corners_and_face_points() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64));
        }
        // Points on faces and inside must not change the hull.
        pts.push(DVec3::new(0.5, 0.5, 1.0));
        pts.push(DVec3::new(0.3, 0.6, 0.0));
        pts.push(DVec3::splat(0.5));
        let tags = vec![[NO_TAG; 3]; pts.len()];
        let h = convex_hull(&pts, &tags, 1e-9).unwrap();
        assert!((volume(&h) - 1.0).abs() < 1e-12);
        // Coplanar surface triangles merge into six quads.
        assert_eq!(h.faces.len(), 6, "{:?}", h.faces);
        assert!(h.faces.iter().all(|f| f.corners.len() == 4), "{:?}", h.faces);
        check_hull(&h, &pts, 1e-12);
    }

    #[test]
    fn random_points_hull_contains_all() {
        let mut r = Rng::new(4);
        let pts: Vec<DVec3> =
            (0..200).map(|_| r.unit_vec3().as_dvec3() * r.range(0.5, 1.0)).collect();
        let tags = vec![[NO_TAG; 3]; pts.len()];
        let h = convex_hull(&pts, &tags, 1e-10).unwrap();
        check_hull(&h, &pts, 1e-12);
        assert!(volume(&h) > 0.5);
    }

    #[test]
    fn tagged_faces_are_labelled() {
        // A unit cube whose x = 1 face carries tag 3.
        let mut pts = Vec::new();
        let mut tags = Vec::new();
        for i in 0..8 {
            let p = DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64);
            pts.push(p);
            tags.push(if p.x == 1.0 { [3, NO_TAG, NO_TAG] } else { [NO_TAG; 3] });
        }
        let h = convex_hull(&pts, &tags, 1e-9).unwrap();
        let tagged: Vec<_> = h.faces.iter().filter(|f| f.tag == 3).collect();
        assert_eq!(tagged.len(), 1);
        assert_eq!(tagged[0].corners.len(), 4);
        assert!(convex_hull(&pts[..3], &tags[..3], 1e-9).is_none());
    }

    #[test]
    fn flat_and_degenerate_sets_span_no_volume() {
        let tags = vec![[NO_TAG; 3]; 6];
        let flat: Vec<DVec3> =
            (0..6).map(|i| DVec3::new(i as f64, (i * i) as f64, 1e-14 * i as f64)).collect();
        assert!(convex_hull(&flat, &tags, 1e-11).is_none());
        let same = vec![DVec3::splat(0.25); 6];
        assert!(convex_hull(&same, &tags, 1e-11).is_none());
        let mut nan = flat.clone();
        nan[2].y = f64::NAN;
        assert!(convex_hull(&nan, &tags, 1e-11).is_none());
    }

    /// Point sets that break hulls built on rounded predicates.
    fn adversarial_sets() -> Vec<(&'static str, Vec<DVec3>)> {
        let mut r = Rng::new(17);
        let mut sets = Vec::new();
        sets.push((
            "random",
            (0..150).map(|_| r.unit_vec3().as_dvec3() * r.range(0.2, 1.0)).collect(),
        ));
        // A lattice: many exactly coplanar and collinear points.
        let mut lattice = Vec::new();
        for x in 0..5 {
            for y in 0..5 {
                for z in 0..4 {
                    lattice.push(DVec3::new(x as f64, y as f64, z as f64) * 0.25);
                }
            }
        }
        sets.push(("lattice", lattice));
        // Cube faces sampled with rounding-level noise off their planes.
        let mut near = Vec::new();
        for _ in 0..200 {
            let mut p = r.in_box(DVec3::ZERO, DVec3::ONE);
            let axis = (r.f64() * 3.0) as usize % 3;
            p[axis] = if r.f64() < 0.5 { 0.0 } else { 1.0 } + (r.f64() - 0.5) * 1e-15;
            near.push(p);
        }
        sets.push(("near-coplanar", near));
        // Every point three times over, some with a tiny offset.
        let base: Vec<DVec3> = (0..40).map(|_| r.unit_vec3().as_dvec3()).collect();
        let mut dup = Vec::new();
        for &p in &base {
            dup.push(p);
            dup.push(p);
            dup.push(p + DVec3::splat(1e-17));
        }
        sets.push(("duplicated", dup));
        // Tight clusters around a few centres, plus a sliver of points on a circle.
        let mut clustered = Vec::new();
        for c in 0..6 {
            let centre = DVec3::new((c % 2) as f64, ((c / 2) % 2) as f64, (c / 4) as f64 + 0.3);
            for _ in 0..20 {
                clustered.push(centre + r.unit_vec3().as_dvec3() * 1e-9 * r.f64());
            }
        }
        for k in 0..30 {
            let a = k as f64 * std::f64::consts::TAU / 30.0;
            clustered.push(DVec3::new(0.5 + 0.2 * a.cos(), 0.5 + 0.2 * a.sin(), 0.5));
        }
        sets.push(("clustered", clustered));
        sets
    }

    #[test]
    fn hull_does_not_depend_on_insertion_order() {
        let mut r = Rng::new(99);
        for (name, pts) in adversarial_sets() {
            // Tags as a restricted cell gives them: a few planes, shared by some points.
            let tags: Vec<[u8; 3]> = pts
                .iter()
                .map(|p| {
                    if p.x.abs() <= 1e-12 {
                        [1, NO_TAG, NO_TAG]
                    } else if (p.z - 1.0).abs() <= 1e-12 {
                        [2, NO_TAG, NO_TAG]
                    } else {
                        [NO_TAG; 3]
                    }
                })
                .collect();
            let reference = convex_hull(&pts, &tags, 1e-11).unwrap();
            let scale = pts.iter().map(|p| p.length()).fold(0.0, f64::max);
            check_hull(&reference, &pts, 1e-10 * scale);
            let v0 = volume(&reference);
            if name == "lattice" {
                // A 1 x 1 x 0.75 box whose faces are full of coplanar and collinear points.
                assert!((v0 - 0.75).abs() < 1e-12, "{v0}");
                assert_eq!(reference.faces.len(), 6);
            }
            for trial in 0..12 {
                let mut idx: Vec<usize> = (0..pts.len()).collect();
                // Fisher-Yates, and sorted orders (by x, by -z) for the first trials.
                match trial {
                    0 => idx.sort_by(|&a, &b| pts[a].x.total_cmp(&pts[b].x)),
                    1 => idx.sort_by(|&a, &b| pts[b].z.total_cmp(&pts[a].z)),
                    _ => {
                        for i in (1..idx.len()).rev() {
                            let j = (r.f64() * (i + 1) as f64) as usize % (i + 1);
                            idx.swap(i, j);
                        }
                    }
                }
                let p2: Vec<DVec3> = idx.iter().map(|&i| pts[i]).collect();
                let t2: Vec<[u8; 3]> = idx.iter().map(|&i| tags[i]).collect();
                let h = convex_hull(&p2, &t2, 1e-11).unwrap();
                let v = volume(&h);
                assert!((v - v0).abs() <= 1e-12 * v0.abs(), "{name} trial {trial}: {v} vs {v0}");
                assert_eq!(h.faces.len(), reference.faces.len(), "{name} trial {trial}");
                check_hull(&h, &pts, 1e-10 * scale);
            }
        }
    }
}
