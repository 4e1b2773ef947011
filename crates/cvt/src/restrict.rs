//! Restriction of a convex cell to the shape: exact integrals over `C ∩ S`.
//!
//! By the divergence theorem, the integrals of 1, x and |x|^2 (about the site) over `C ∩ S`
//! are sums of signed tetrahedra from the site over the oriented boundary of `C ∩ S`, which
//! has two kinds of pieces:
//! - `C ∩ ∂S`: every surface triangle near the cell clipped by the cell's planes
//!   (Sutherland-Hodgman), oriented like the (outward) triangle. Each clipped vertex carries
//!   the cell planes it lies on (its tags).
//! - `∂C ∩ S`: for each face `F_j`, the planar region `P_j = F_j ∩ S`, integrated as a fan
//!   from the point of plane `j` nearest the site over its oriented boundary. That boundary
//!   is made of (ii) the clipped-polygon edges lying on plane `j` (both ends tagged `j`),
//!   traversed backwards, and (i) the parts of the face's perimeter (cell edges) inside `S`.
//!   A cell edge between planes `a` and `b` crosses the surface exactly at the clipped
//!   vertices tagged `a` and `b`; walking the edge from a vertex whose side is known, the
//!   side flips at each crossing. Vertex sides come from one segment test from the site to
//!   a vertex, then spread along the edges; any disagreement (rounding in degenerate
//!   configurations) falls back to a direct inside test of every vertex and is counted.
//!
//! Cells that meet no surface triangle are entirely inside or outside, like their site.
//!
//! The phases are separate functions: candidate triangles from the voxel grid
//! ([`gather_candidates`]), surface pieces ([`clip_surface`]), crossings per cell edge
//! ([`assign_crossings`]), vertex sides ([`vertex_sides`]) and face pieces ([`perimeter`]).

use glam::DVec3;

use crate::cell::{ConvexCell, ID_LOCAL_BOX, MAX_PLANES, MAX_VERTICES, STORE};
use crate::geom::{Crossing, Moments, fmax, segment_crosses_triangle};
use crate::shape::{SURFACE, Shape};

const NO_TAG: u8 = u8::MAX;
/// Most vertices of one clipped triangle (3 plus one per plane, bounded).
const MAX_POLY: usize = 3 + MAX_PLANES;

/// What restricting one cell found.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Restricted {
    /// Integrals over `C ∩ S` about the site.
    pub moments: Moments,
    /// Largest squared distance from the site to a point of `C ∩ S`.
    pub radius2: f64,
    /// Whether `C ∩ S` touches a face of the local box (the cell was truncated).
    pub truncated: bool,
    /// Whether the cell meets the surface.
    pub boundary: bool,
    /// Whether rounding forced the fallback path.
    pub degenerate: bool,
}

/// Per-thread buffers for restriction (grown once, reused for every cell).
#[derive(Debug, Default)]
pub(crate) struct RestrictScratch {
    tri_stamp: Vec<u32>,
    vert_stamp: Vec<u32>,
    vert_slot: Vec<u32>,
    stamp: u32,
    cands: Vec<u32>,
    /// Plane masks of the mesh vertices classified for this cell: (beyond, beyond or near).
    local: Vec<(u128, u128)>,
    /// Clipped polygons of the last cell: positions (relative to the site), tags, starts.
    pub poly_pos: Vec<DVec3>,
    pub poly_tag: Vec<[u8; 2]>,
    pub poly_start: Vec<u32>,
    crossings: Vec<(u16, DVec3)>,
    matched: Vec<bool>,
    /// Side of each cell vertex of the last cell: 1 inside, 0 outside.
    pub vflag: Vec<u8>,
    /// Twice the area vector of each face's restricted part (when areas are asked for).
    pub face_area: Vec<DVec3>,
    edge_cross: Vec<[u8; 3]>,
    edge_first: Vec<[u16; 3]>,
    edge_pts: Vec<(u16, f64, DVec3)>,
    bfs: Vec<u8>,
    /// Triangles that meet the cell, relative to the site.
    survivors: Vec<[DVec3; 3]>,
    bufs: Option<Box<PolyBufs>>,
    planes: Option<Box<ActivePlanes>>,
}

/// Capacity of a clipped polygon: a power of two at least `MAX_POLY`, so masked indices
/// need no bounds checks.
const POLY: usize = 128;
const _: () = assert!(POLY >= MAX_POLY && POLY.is_power_of_two());

/// A polygon being clipped: corner positions (relative to the site) and tags.
#[derive(Debug)]
struct Poly {
    pos: [DVec3; POLY],
    tag: [[u8; 2]; POLY],
    n: usize,
}

impl Poly {
    fn new() -> Self {
        Poly { pos: [DVec3::ZERO; POLY], tag: [[NO_TAG; 2]; POLY], n: 0 }
    }
}

/// What clipping a polygon by one plane did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PolyClip {
    /// Nothing beyond the plane (corners near it were tagged).
    Kept,
    /// Cut: the result is in the other buffer.
    Cut,
    /// Nothing left.
    Gone,
}

/// Clips `src` by `n·x <= d` (Sutherland-Hodgman) into `dst`. Corners on the inner side
/// within `tol` of the plane are tagged with it; new corners get the plane's tag and the tag
/// their edge's ends share.
#[inline(always)]
fn clip_poly(
    src: &mut Poly,
    dst: &mut Poly,
    sides: &mut [f64; POLY],
    n: DVec3,
    d: f64,
    tag: u8,
    tol: f64,
) -> PolyClip {
    let m = src.n;
    let mut n_out_side = 0usize;
    for i in 0..m {
        let i = i & (POLY - 1);
        let s = n.dot(src.pos[i]) - d;
        sides[i] = s;
        n_out_side += (s > 0.0) as usize;
        if s <= 0.0 && s >= -tol {
            // On the plane within rounding: tag it so the face's boundary is found.
            let tg = &mut src.tag[i];
            if tg[0] != tag && tg[1] != tag {
                if tg[0] == NO_TAG {
                    tg[0] = tag;
                } else if tg[1] == NO_TAG {
                    tg[1] = tag;
                }
            }
        }
    }
    if n_out_side == m {
        return PolyClip::Gone;
    }
    if n_out_side == 0 {
        return PolyClip::Kept;
    }
    let mut k = 0usize;
    for i in 0..m {
        let i = i & (POLY - 1);
        let j = if i + 1 == m { 0 } else { (i + 1) & (POLY - 1) };
        let (sa, sb) = (sides[i], sides[j]);
        if sa <= 0.0 && k < MAX_POLY {
            dst.pos[k & (POLY - 1)] = src.pos[i];
            dst.tag[k & (POLY - 1)] = src.tag[i];
            k += 1;
        }
        if (sa <= 0.0) != (sb <= 0.0) && k < MAX_POLY {
            let (a, b) = (src.pos[i], src.pos[j]);
            dst.pos[k & (POLY - 1)] = a + (b - a) * (sa / (sa - sb));
            dst.tag[k & (POLY - 1)] = [tag, common_tag(src.tag[i], src.tag[j])];
            k += 1;
        }
    }
    dst.n = k;
    if k < 3 { PolyClip::Gone } else { PolyClip::Cut }
}

/// Ping-pong buffers of Sutherland-Hodgman clipping.
#[derive(Debug)]
struct PolyBufs {
    a: Poly,
    b: Poly,
    sides: [f64; POLY],
}

/// The faces of a cell as plain arrays, for the triangle loops.
#[derive(Debug)]
struct ActivePlanes {
    nx: [f64; MAX_PLANES],
    ny: [f64; MAX_PLANES],
    nz: [f64; MAX_PLANES],
    d: [f64; MAX_PLANES],
    tol: [f64; MAX_PLANES],
    /// `d - tol`: a point past it is beyond or within rounding of the plane.
    d_near: [f64; MAX_PLANES],
    /// Half the voxel edge times the plane normal's 1-norm: how far a voxel reaches along
    /// the normal from its centre.
    reach: [f64; MAX_PLANES],
    /// The cell plane of each face.
    index: [u8; MAX_PLANES],
    count: usize,
    is_face: [bool; STORE],
}

impl ActivePlanes {
    fn new() -> Self {
        ActivePlanes {
            nx: [0.0; MAX_PLANES],
            ny: [0.0; MAX_PLANES],
            nz: [0.0; MAX_PLANES],
            d: [0.0; MAX_PLANES],
            tol: [0.0; MAX_PLANES],
            d_near: [0.0; MAX_PLANES],
            reach: [0.0; MAX_PLANES],
            index: [0; MAX_PLANES],
            count: 0,
            is_face: [false; STORE],
        }
    }

    /// Loads the faces of `cell`, with the rounding tolerance `snap` (a length) and the half
    /// voxel edge `half`.
    fn load(&mut self, cell: &ConvexCell, snap: f64, half: f64) {
        cell.active_planes(&mut self.is_face);
        let mut k = 0;
        for f in 0..cell.plane_count {
            if self.is_face[f] && k < MAX_PLANES {
                let n = cell.plane_n[f];
                self.nx[k] = n.x;
                self.ny[k] = n.y;
                self.nz[k] = n.z;
                self.d[k] = cell.plane_d[f];
                self.tol[k] = snap * n.length();
                self.d_near[k] = self.d[k] - self.tol[k];
                self.reach[k] = half * (n.x.abs() + n.y.abs() + n.z.abs());
                self.index[k] = f as u8;
                k += 1;
            }
        }
        self.count = k;
    }

    /// Masks of the planes `p` is beyond, and beyond or within rounding of.
    #[inline]
    fn classify(&self, p: DVec3) -> (u128, u128) {
        let n = self.count.min(MAX_PLANES);
        let mut masks = [(0u64, 0u64); 2];
        for (w, word) in masks.iter_mut().enumerate() {
            let (k0, k1) = (64 * w, n.min(64 * w + 64));
            if k0 >= k1 {
                break;
            }
            let (nx, ny, nz) = (&self.nx[k0..k1], &self.ny[k0..k1], &self.nz[k0..k1]);
            let (d, dn) = (&self.d[k0..k1], &self.d_near[k0..k1]);
            let (mut out, mut near) = (0u64, 0u64);
            for k in 0..nx.len() {
                let s = nx[k] * p.x + ny[k] * p.y + nz[k] * p.z;
                out |= ((s > d[k]) as u64) << k;
                near |= ((s > dn[k]) as u64) << k;
            }
            *word = (out, near);
        }
        (
            masks[0].0 as u128 | (masks[1].0 as u128) << 64,
            masks[0].1 as u128 | (masks[1].1 as u128) << 64,
        )
    }
}

#[inline(always)]
fn key(a: u8, b: u8) -> u16 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (lo as u16) << 8 | hi as u16
}

#[inline(always)]
fn common_tag(a: [u8; 2], b: [u8; 2]) -> u8 {
    if a[0] != NO_TAG && (a[0] == b[0] || a[0] == b[1]) {
        a[0]
    } else if a[1] != NO_TAG && (a[1] == b[0] || a[1] == b[1]) {
        a[1]
    } else {
        NO_TAG
    }
}

fn clear_polygons(scratch: &mut RestrictScratch) {
    scratch.poly_pos.clear();
    scratch.poly_tag.clear();
    scratch.poly_start.clear();
    scratch.poly_start.push(0);
}

/// Integrates the whole cell (no surface inside it) and reports its radius.
fn whole(cell: &ConvexCell, scratch: &mut RestrictScratch, want_areas: bool) -> Restricted {
    let moments = cell.moments();
    let mut truncated = false;
    for v in 0..cell.vertex_count {
        for &f in &cell.vplanes[v] {
            truncated |= cell.plane_id[f as usize] == ID_LOCAL_BOX;
        }
    }
    scratch.vflag.clear();
    scratch.vflag.resize(cell.vertex_count, 1);
    clear_polygons(scratch);
    if want_areas {
        scratch.face_area.clear();
        scratch.face_area.resize(cell.plane_count, DVec3::ZERO);
        for v in 0..cell.vertex_count {
            let pv = cell.vertex(v);
            for k in 0..3 {
                let w = cell.vnext[v][k] as usize;
                if w < v {
                    continue;
                }
                let pw = cell.vertex(w);
                let f1 = cell.vplanes[v][(k + 1) % 3] as usize;
                let f0 = cell.vplanes[v][k] as usize;
                let (o1, o0) = (cell.plane_origin(f1), cell.plane_origin(f0));
                scratch.face_area[f1] += (pv - o1).cross(pw - o1);
                scratch.face_area[f0] += (pw - o0).cross(pv - o0);
            }
        }
    }
    Restricted { moments, radius2: cell.radius2, truncated, boundary: false, degenerate: false }
}

fn empty(cell: &ConvexCell, scratch: &mut RestrictScratch, want_areas: bool) -> Restricted {
    scratch.vflag.clear();
    scratch.vflag.resize(cell.vertex_count, 0);
    clear_polygons(scratch);
    if want_areas {
        scratch.face_area.clear();
        scratch.face_area.resize(cell.plane_count, DVec3::ZERO);
    }
    Restricted::default()
}

/// Restricts `cell` (around `site`, whose side is `site_inside`) to the shape.
pub(crate) fn restrict(
    cell: &ConvexCell,
    site: DVec3,
    site_inside: bool,
    shape: &Shape,
    scratch: &mut RestrictScratch,
    want_areas: bool,
) -> Restricted {
    if cell.vertex_count == 0 {
        return empty(cell, scratch, want_areas);
    }
    let g = &shape.grid;
    let (vlo, vhi) = g.range(site + cell.lo, site + cell.hi);
    if g.all_inside(vlo, vhi) {
        return whole(cell, scratch, want_areas);
    }
    let scale = cell.radius2.sqrt();
    let mut planes = scratch.planes.take().unwrap_or_else(|| Box::new(ActivePlanes::new()));
    planes.load(cell, 1e-13 * scale, 0.5 * g.size * (1.0 + 1e-9));
    gather_candidates(site, shape, &planes, vlo, vhi, scratch);
    let surface = clip_surface(cell, site, shape, &planes, scratch, want_areas);
    scratch.planes = Some(planes);
    let Some(mut out) = surface else {
        // No surface in the cell: all inside or all outside, like the site.
        return if site_inside {
            whole(cell, scratch, want_areas)
        } else {
            empty(cell, scratch, want_areas)
        };
    };
    assign_crossings(cell, scratch, 1e-9 * scale);
    out.degenerate = vertex_sides(cell, site, site_inside, shape, scratch);
    perimeter(cell, scratch, want_areas, &mut out);
    out
}

/// Fills `scratch.cands` with the triangles listed in the surface voxels of the range that
/// are not entirely beyond one of the cell's faces (each triangle once).
#[inline(never)]
fn gather_candidates(
    site: DVec3,
    shape: &Shape,
    planes: &ActivePlanes,
    vlo: [usize; 3],
    vhi: [usize; 3],
    scratch: &mut RestrictScratch,
) {
    let g = &shape.grid;
    if scratch.tri_stamp.len() != shape.tris.len() || scratch.vert_stamp.len() != shape.verts.len()
    {
        scratch.tri_stamp.clear();
        scratch.tri_stamp.resize(shape.tris.len(), 0);
        scratch.vert_stamp.clear();
        scratch.vert_stamp.resize(shape.verts.len(), 0);
        scratch.vert_slot.clear();
        scratch.vert_slot.resize(shape.verts.len(), 0);
        scratch.stamp = 0;
    }
    scratch.stamp = scratch.stamp.wrapping_add(1);
    if scratch.stamp == 0 {
        scratch.tri_stamp.fill(0);
        scratch.vert_stamp.fill(0);
        scratch.stamp = 1;
    }
    let stamp = scratch.stamp;
    scratch.cands.clear();
    // Plane offsets at the centre of voxel row (y, z), computed when the row has a surface
    // voxel: then a voxel costs one multiply-add per plane.
    let mut row_off = [0.0f64; MAX_PLANES];
    let nk = planes.count;
    for z in vlo[2]..=vhi[2] {
        let cz = g.origin.z + (z as f64 + 0.5) * g.size - site.z;
        for y in vlo[1]..=vhi[1] {
            let cy = g.origin.y + (y as f64 + 0.5) * g.size - site.y;
            let row = g.index(0, y, z);
            let mut row_ready = false;
            for x in vlo[0]..=vhi[0] {
                let v = row + x;
                if g.label[v] != SURFACE {
                    continue;
                }
                if !row_ready {
                    for (k, off) in row_off.iter_mut().enumerate().take(nk) {
                        *off =
                            planes.ny[k] * cy + planes.nz[k] * cz - planes.reach[k] - planes.d[k];
                    }
                    row_ready = true;
                }
                // Skip voxels that lie beyond one of the cell's faces.
                let cx = g.origin.x + (x as f64 + 0.5) * g.size - site.x;
                let beyond = (0..nk).any(|k| planes.nx[k] * cx + row_off[k] > 0.0);
                if beyond {
                    continue;
                }
                for &t in g.triangles(v) {
                    let s = &mut scratch.tri_stamp[t as usize];
                    if *s != stamp {
                        *s = stamp;
                        scratch.cands.push(t);
                    }
                }
            }
        }
    }
}

/// Clips the candidate triangles by the cell's faces and integrates the surface pieces and
/// the face-boundary edges (ii). Records the polygons, their crossings of cell edges and the
/// triangles meeting the cell. `None` when no surface lies in the cell.
#[inline(never)]
fn clip_surface(
    cell: &ConvexCell,
    site: DVec3,
    shape: &Shape,
    planes: &ActivePlanes,
    scratch: &mut RestrictScratch,
    want_areas: bool,
) -> Option<Restricted> {
    let scale = cell.radius2.sqrt();
    let slack = DVec3::splat(1e-12 * scale);
    let (clo, chi) = (cell.lo - slack, cell.hi + slack);
    let origins = &cell.plane_o;
    let stamp = scratch.stamp;
    let mut out = Restricted::default();
    let mut m = Moments::default();
    let mut r2: f64 = 0.0;
    clear_polygons(scratch);
    scratch.crossings.clear();
    scratch.survivors.clear();
    scratch.local.clear();
    if want_areas {
        scratch.face_area.clear();
        scratch.face_area.resize(cell.plane_count, DVec3::ZERO);
    }
    let mut bufs = scratch.bufs.take().unwrap_or_else(|| {
        Box::new(PolyBufs { a: Poly::new(), b: Poly::new(), sides: [0.0; POLY] })
    });
    let PolyBufs { a: bufa, b: bufb, sides } = &mut *bufs;

    for ci in 0..scratch.cands.len() {
        let t = scratch.cands[ci] as usize;
        let tri = shape.tris[t];
        let p = [tri[0] - site, tri[1] - site, tri[2] - site];
        let tlo = p[0].min(p[1]).min(p[2]);
        let thi = p[0].max(p[1]).max(p[2]);
        if tlo.cmpgt(chi).any() || thi.cmplt(clo).any() {
            continue;
        }
        // Each mesh vertex near the cell is classified once against every face.
        let mut out_all = u128::MAX;
        let mut near_any = 0u128;
        for (corner, &vi) in shape.tri_verts[t].iter().enumerate() {
            let vi = vi as usize;
            let (o, n) = if scratch.vert_stamp[vi] == stamp {
                scratch.local[scratch.vert_slot[vi] as usize]
            } else {
                scratch.vert_stamp[vi] = stamp;
                let on = planes.classify(p[corner]);
                scratch.vert_slot[vi] = scratch.local.len() as u32;
                scratch.local.push(on);
                on
            };
            out_all &= o;
            near_any |= n;
        }
        if out_all != 0 {
            continue; // all three corners beyond one face
        }
        scratch.survivors.push(p);
        if near_any == 0 {
            // Inside every face and clear of them all: the whole triangle, untagged.
            out.boundary = true;
            m.add_tet(p[0], p[1], p[2]);
            let l2 = [p[0].length_squared(), p[1].length_squared(), p[2].length_squared()];
            r2 = fmax(r2, fmax(l2[0], fmax(l2[1], l2[2])));
            scratch.poly_pos.extend_from_slice(&p);
            scratch.poly_tag.extend_from_slice(&[[NO_TAG; 2]; 3]);
            scratch.poly_start.push(scratch.poly_pos.len() as u32);
            continue;
        }
        // Sutherland-Hodgman by the faces that cut (or touch) the triangle.
        let (mut cur, mut other) = (&mut *bufa, &mut *bufb);
        cur.pos[..3].copy_from_slice(&p);
        cur.tag[..3].copy_from_slice(&[[NO_TAG; 2]; 3]);
        cur.n = 3;
        let mut dead = false;
        let mut bits = near_any;
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let n = DVec3::new(planes.nx[k], planes.ny[k], planes.nz[k]);
            match clip_poly(cur, other, sides, n, planes.d[k], planes.index[k], planes.tol[k]) {
                PolyClip::Kept => {}
                PolyClip::Cut => std::mem::swap(&mut cur, &mut other),
                PolyClip::Gone => {
                    dead = true;
                    break;
                }
            }
        }
        if dead {
            continue;
        }
        out.boundary = true;
        let n_cur = cur.n;
        let (pos, tags) = (&cur.pos, &cur.tag);
        // Surface piece: a fan of tetrahedra from the site.
        let p0 = pos[0];
        for i in 1..n_cur - 1 {
            m.add_tet(p0, pos[i & (POLY - 1)], pos[(i + 1) & (POLY - 1)]);
        }
        for i in 0..n_cur {
            let i = i & (POLY - 1);
            let j = if i + 1 == n_cur { 0 } else { (i + 1) & (POLY - 1) };
            let (a, ta) = (pos[i], tags[i]);
            r2 = fmax(r2, a.length_squared());
            if ta[0] != NO_TAG {
                out.truncated |= cell.plane_id[ta[0] as usize] == ID_LOCAL_BOX;
                if ta[1] != NO_TAG {
                    scratch.crossings.push((key(ta[0], ta[1]), a));
                    out.truncated |= cell.plane_id[ta[1] as usize] == ID_LOCAL_BOX;
                }
                // An edge on plane f bounds P_f, traversed the other way.
                let f = common_tag(ta, tags[j]);
                if f != NO_TAG {
                    let (b, o) = (pos[j], origins[f as usize]);
                    m.add_tet(o, b, a);
                    if want_areas {
                        scratch.face_area[f as usize] += (b - o).cross(a - o);
                    }
                }
            }
        }
        scratch.poly_pos.extend_from_slice(&pos[..n_cur]);
        scratch.poly_tag.extend_from_slice(&tags[..n_cur]);
        scratch.poly_start.push(scratch.poly_pos.len() as u32);
    }
    scratch.bufs = Some(bufs);
    out.moments = m;
    out.radius2 = r2;
    out.boundary.then_some(out)
}

/// Assigns the crossings to cell edges, sorted along each edge. A crossing tagged (a, b)
/// lies on the cell edge between planes a and b; where more than three planes meet at a
/// line or point, that edge may not exist (or be a zero-length edge elsewhere), and the
/// crossing goes to every cell edge through it. Crossings that coincide on one edge (a mesh
/// edge or vertex exactly on the cell edge, seen by several triangles) count once.
#[inline(never)]
fn assign_crossings(cell: &ConvexCell, scratch: &mut RestrictScratch, tol: f64) {
    scratch.crossings.sort_unstable_by_key(|c| c.0);
    let nv = cell.vertex_count;
    scratch.edge_cross.clear();
    scratch.edge_cross.resize(nv, [0; 3]);
    scratch.edge_first.clear();
    scratch.edge_first.resize(nv, [0; 3]);
    scratch.edge_pts.clear();
    scratch.matched.clear();
    scratch.matched.resize(scratch.crossings.len(), false);
    let tol2 = tol * tol;
    for v in 0..nv {
        for k in 0..3 {
            let w = cell.vnext[v][k] as usize;
            if w < v {
                continue;
            }
            let kk = key(cell.vplanes[v][k], cell.vplanes[v][(k + 1) % 3]);
            let lo = scratch.crossings.partition_point(|c| c.0 < kk);
            let hi = scratch.crossings[lo..].partition_point(|c| c.0 == kk) + lo;
            if lo == hi {
                continue;
            }
            let pv = cell.vertex(v);
            let dir = cell.vertex(w) - pv;
            let inv = 1.0 / dir.length_squared().max(1e-300);
            for c in lo..hi {
                let x = scratch.crossings[c].1;
                let t = ((x - pv).dot(dir) * inv).clamp(0.0, 1.0);
                if (pv + dir * t - x).length_squared() <= tol2 {
                    scratch.edge_pts.push(((v * 3 + k) as u16, t, x));
                    scratch.matched[c] = true;
                }
            }
        }
    }
    for c in 0..scratch.crossings.len() {
        if scratch.matched[c] {
            continue;
        }
        let x = scratch.crossings[c].1;
        for v in 0..nv {
            for k in 0..3 {
                let w = cell.vnext[v][k] as usize;
                if w < v {
                    continue;
                }
                let pv = cell.vertex(v);
                let dir = cell.vertex(w) - pv;
                let inv = 1.0 / dir.length_squared().max(1e-300);
                let t = ((x - pv).dot(dir) * inv).clamp(0.0, 1.0);
                if (pv + dir * t - x).length_squared() <= tol2 {
                    scratch.edge_pts.push(((v * 3 + k) as u16, t, x));
                }
            }
        }
    }
    scratch.edge_pts.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    scratch.edge_pts.dedup_by(|b, a| a.0 == b.0 && (a.2 - b.2).length_squared() <= tol2);
    let mut i = 0;
    while i < scratch.edge_pts.len() {
        let e = scratch.edge_pts[i].0 as usize;
        let mut j = i;
        while j < scratch.edge_pts.len() && scratch.edge_pts[j].0 as usize == e {
            j += 1;
        }
        let (v, k) = (e / 3, e % 3);
        let w = cell.vnext[v][k] as usize;
        let count = (j - i).min(255) as u8;
        scratch.edge_cross[v][k] = count;
        scratch.edge_first[v][k] = i as u16;
        if let Some(m) = (0..3).find(|&m| cell.vnext[w][m] as usize == v) {
            scratch.edge_cross[w][m] = count;
        }
        i = j;
    }
}

/// Decides the side of every cell vertex: one segment test from the site to a vertex, then
/// a walk along the edges flipping at each crossing. Returns whether the walk disagreed with
/// itself (or no vertex could be reached robustly), in which case every vertex was tested
/// directly instead.
#[inline(never)]
fn vertex_sides(
    cell: &ConvexCell,
    site: DVec3,
    site_inside: bool,
    shape: &Shape,
    scratch: &mut RestrictScratch,
) -> bool {
    let nv = cell.vertex_count;
    scratch.vflag.clear();
    scratch.vflag.resize(nv, 2);
    let mut root = None;
    'roots: for v in 0..nv {
        let q = cell.vertex(v);
        let mut parity = false;
        for tri in &scratch.survivors {
            match segment_crosses_triangle(DVec3::ZERO, q, tri[0], tri[1], tri[2]) {
                Crossing::Yes => parity = !parity,
                Crossing::No => {}
                Crossing::Unsure => continue 'roots,
            }
        }
        root = Some((v, site_inside != parity));
        break;
    }
    let consistent = match root {
        None => false,
        Some((v0, inside0)) => {
            scratch.vflag[v0] = inside0 as u8;
            scratch.bfs.clear();
            scratch.bfs.push(v0 as u8);
            let mut ok = true;
            let mut head = 0;
            while head < scratch.bfs.len() {
                let v = scratch.bfs[head] as usize;
                head += 1;
                for k in 0..3 {
                    let w = cell.vnext[v][k] as usize;
                    let f = scratch.vflag[v] ^ (scratch.edge_cross[v][k] & 1);
                    if scratch.vflag[w] == 2 {
                        scratch.vflag[w] = f;
                        scratch.bfs.push(w as u8);
                    } else if scratch.vflag[w] != f {
                        ok = false;
                    }
                }
            }
            ok
        }
    };
    if !consistent {
        for v in 0..nv {
            scratch.vflag[v] = shape.contains(site + cell.vertex(v)) as u8;
        }
    }
    !consistent
}

/// Integrates the parts of the cell's edges inside the shape into the fans of their two
/// faces, and adds the inside vertices to the radius.
#[inline(never)]
fn perimeter(
    cell: &ConvexCell,
    scratch: &mut RestrictScratch,
    want_areas: bool,
    out: &mut Restricted,
) {
    let origins = &cell.plane_o;
    let mut m = out.moments;
    let mut r2 = out.radius2;
    let nv = cell.vertex_count;
    for v in 0..nv {
        let pv = cell.vertex(v);
        let fv = scratch.vflag[v] == 1;
        if fv {
            r2 = fmax(r2, pv.length_squared());
            for &f in &cell.vplanes[v] {
                out.truncated |= cell.plane_id[f as usize] == ID_LOCAL_BOX;
            }
        }
        for k in 0..3 {
            let w = cell.vnext[v][k] as usize;
            if w < v {
                continue;
            }
            let pw = cell.vertex(w);
            let f1 = cell.vplanes[v][(k + 1) % 3] as usize;
            let f0 = cell.vplanes[v][k] as usize;
            let (o1, o0) = (origins[f1], origins[f0]);
            let fw = scratch.vflag[w] == 1;
            // v -> w runs counter-clockwise around face f1, clockwise around f0.
            let mut seg = |s: DVec3, e: DVec3| {
                m.add_tet(o1, s, e);
                m.add_tet(o0, e, s);
                if want_areas {
                    scratch.face_area[f1] += (s - o1).cross(e - o1);
                    scratch.face_area[f0] += (e - o0).cross(s - o0);
                }
            };
            let nc = scratch.edge_cross[v][k] as usize;
            if nc == 0 {
                if fv && fw {
                    seg(pv, pw);
                } else if fv != fw {
                    // Rounding lost the crossing: split the edge in the middle.
                    out.degenerate = true;
                    let mid = (pv + pw) * 0.5;
                    if fv { seg(pv, mid) } else { seg(mid, pw) }
                }
                continue;
            }
            let first = scratch.edge_first[v][k] as usize;
            let pts = &scratch.edge_pts[first..first + nc];
            if (nc % 2 == 1) != (fv != fw) {
                // The crossings disagree with the sides (a crossing counted twice or lost):
                // keep the sides and cut at the first (or last) crossing.
                out.degenerate = true;
                let (x0, x1) = (pts[0].2, pts[nc - 1].2);
                if fv && fw {
                    seg(pv, pw);
                } else if fv {
                    seg(pv, x0);
                } else if fw {
                    seg(x1, pw);
                }
                continue;
            }
            let mut inside = fv;
            let mut from = pv;
            for c in pts {
                if inside {
                    seg(from, c.2);
                }
                inside = !inside;
                from = c.2;
            }
            if inside {
                seg(from, pw);
            }
        }
    }
    out.moments = m;
    out.radius2 = r2;
}

const _: () = assert!(MAX_VERTICES <= 255);
const _: () = assert!(MAX_PLANES <= 128);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_and_keys() {
        assert_eq!(key(3, 7), key(7, 3));
        assert_eq!(common_tag([1, 4], [4, NO_TAG]), 4);
        assert_eq!(common_tag([1, NO_TAG], [2, 3]), NO_TAG);
        assert_eq!(crate::geom::fmin(1.0, 2.0), 1.0);
    }
}
