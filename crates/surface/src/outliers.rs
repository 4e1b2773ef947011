//! What a real scan holds besides the surface: stray points far from every other (sensor
//! noise, reflections, specks in the air) and the small closed pieces the reconstruction
//! wraps around a cluster of them.
//!
//! Screened Poisson pulls its surface through every point it is given and takes its level
//! from the mean of the indicator over them, so stray points cost twice: each one (with a
//! normal that agrees with nothing) becomes a small bubble of surface, and the estimate of
//! the point spacing, hence the voxel size, grows with the empty space they occupy. Measured
//! on the built-in runner, 100 000 points of which 1% are strays in the bounding box: 336
//! pieces of surface instead of one, voxels of 11.6 mm instead of 10.0 mm.
//!
//! [`stray_points`] finds the strays before the reconstruction, by density: a point with
//! fewer than [`OutlierSettings::min_neighbours`] others in the block of 3 x 3 x 3 buckets
//! around it (buckets [`OutlierSettings::block_spacings`] point spacings wide) lies in empty
//! space. A surface sample has hundreds of points in that block even where the scan is
//! sparse; a stray in a room-sized box has none. Clusters of strays pass that test; the
//! pieces they make are dropped after the reconstruction by [`small_pieces`], which keeps
//! every connected piece of surface holding at least [`OutlierSettings::min_piece_area`] of
//! the whole area.
//!
//! A studio also scans the floor the actor stands on. [`floor_points`] finds it: the densest
//! thin horizontal layer (+Y up) just above the lowest point, when it reaches well past what
//! stands on it; its points are left out, so the reconstruction closes the feet a centimetre
//! or so above it instead of gluing the actor to a slab. [`clutter`] finds both, and is what
//! [`crate::reconstruct`] and the capture stages call.

use glam::Vec3;
use rayon::prelude::*;
use tessera_core::{Aabb, PointCloud, TriMesh};

use crate::SurfaceError;
use crate::knn::estimate_spacing;

/// How [`crate::reconstruct`] leaves out stray points and stray pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct OutlierSettings {
    /// A point with fewer than this many other points in the 3 x 3 x 3 buckets around it is
    /// a stray and is left out. Default 4; 0 keeps every point.
    pub min_neighbours: usize,
    /// Bucket width in mean point spacings (the spacing estimated from the cloud). Default 4:
    /// the block is 12 spacings wide, where a surface sample holds about a hundred points.
    pub block_spacings: f32,
    /// A connected piece of the reconstructed surface with less than this fraction of the
    /// whole surface's area is left out of the mesh (a bubble around a cluster of strays, or
    /// a speck inside the body). Default 0.002 (on an adult actor, about 30 cm², a patch
    /// 5.5 cm square); 0 keeps every piece.
    pub min_piece_area: f64,
    /// Thickness of the floor layer left out, metres: the points within it of a floor found
    /// under the subject (see [`floor_points`]), and every point below. Default 0.015; 0
    /// keeps the floor.
    pub floor_tolerance: f32,
}

impl Default for OutlierSettings {
    fn default() -> Self {
        OutlierSettings {
            min_neighbours: 4,
            block_spacings: 4.0,
            min_piece_area: 0.002,
            floor_tolerance: 0.015,
        }
    }
}

impl OutlierSettings {
    /// Keeps every point and every piece.
    pub fn keep_all() -> Self {
        OutlierSettings {
            min_neighbours: 0,
            block_spacings: 4.0,
            min_piece_area: 0.0,
            floor_tolerance: 0.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SurfaceError> {
        if !(self.block_spacings.is_finite() && self.block_spacings > 0.0) {
            return Err(SurfaceError::InvalidSetting {
                name: "outliers.block_spacings",
                value: self.block_spacings.to_string(),
                reason: "must be a positive number of spacings",
            });
        }
        if !(self.min_piece_area.is_finite() && (0.0..1.0).contains(&self.min_piece_area)) {
            return Err(SurfaceError::InvalidSetting {
                name: "outliers.min_piece_area",
                value: self.min_piece_area.to_string(),
                reason: "must be a fraction of the area, at least 0 and below 1",
            });
        }
        if !(self.floor_tolerance.is_finite() && self.floor_tolerance >= 0.0) {
            return Err(SurfaceError::InvalidSetting {
                name: "outliers.floor_tolerance",
                value: self.floor_tolerance.to_string(),
                reason: "must be a thickness of at least 0 metres",
            });
        }
        Ok(())
    }
}

/// What a scan holds besides its subject, found by [`clutter`].
#[derive(Debug, Clone, PartialEq)]
pub struct Clutter {
    /// For every point, whether it is left out.
    pub removed: Vec<bool>,
    /// How many of them are strays.
    pub strays: usize,
    /// The floor found under the subject: its height, metres, and how many points lay on it
    /// (or under it).
    pub floor: Option<(f32, usize)>,
}

impl Clutter {
    /// How many points are left out in all.
    pub fn count(&self) -> usize {
        self.removed.iter().filter(|&&r| r).count()
    }

    /// `cloud` without the points left out.
    pub fn apply(&self, cloud: &PointCloud) -> PointCloud {
        let kept: Vec<usize> = (0..cloud.len()).filter(|&i| !self.removed[i]).collect();
        let pick = |v: &[Vec3]| kept.iter().map(|&i| v[i]).collect::<Vec<Vec3>>();
        PointCloud {
            positions: pick(&cloud.positions),
            normals: cloud.normals.as_deref().map(pick),
            colors: cloud.colors.as_ref().map(|c| kept.iter().map(|&i| c[i]).collect()),
        }
    }

    /// What was left out, in words (nothing when nothing was).
    pub fn warnings(&self) -> Vec<String> {
        let n = self.removed.len().max(1) as f64;
        let mut out = Vec::new();
        if self.strays > 0 {
            out.push(format!(
                "{} of {} points ({:.2}%) lie far from every other and were left out as strays",
                self.strays,
                self.removed.len(),
                100.0 * self.strays as f64 / n
            ));
        }
        if let Some((height, points)) = self.floor {
            out.push(format!(
                "a floor at y = {height:.3} m was found under the subject; its {points} points \
                 ({:.1}%) were left out",
                100.0 * points as f64 / n
            ));
        }
        out
    }
}

/// The strays ([`stray_points`]) and the floor ([`floor_points`]) of a scan, as `settings`
/// say; nothing when the cloud has fewer than 100 points or a point that is not finite.
pub fn clutter(positions: &[Vec3], settings: &OutlierSettings) -> Clutter {
    let n = positions.len();
    let mut out = Clutter { removed: vec![false; n], strays: 0, floor: None };
    if n < 100 || positions.iter().any(|p| !p.is_finite()) {
        return out;
    }
    if settings.min_neighbours > 0 {
        let (spacing, _) = estimate_spacing(positions, &Aabb::from_points(positions));
        out.removed = stray_points(positions, spacing, settings);
        out.strays = out.count();
    }
    if settings.floor_tolerance > 0.0 {
        let kept: Vec<usize> = (0..n).filter(|&i| !out.removed[i]).collect();
        let rest: Vec<Vec3> = kept.iter().map(|&i| positions[i]).collect();
        if let Some((on_floor, height)) = floor_points(&rest, settings.floor_tolerance) {
            let mut count = 0;
            for (k, &i) in kept.iter().enumerate() {
                if on_floor[k] {
                    out.removed[i] = true;
                    count += 1;
                }
            }
            out.floor = Some((height, count));
        }
    }
    out
}

/// How far above the lowest point a floor is looked for, metres.
const FLOOR_SEARCH: f32 = 0.1;

/// How many times the horizontal area of what stands on it a floor's points must cover.
const FLOOR_SPREAD: f64 = 3.0;

/// How high above the search range the points that stand on a floor are taken, metres: the
/// feet and lower legs, not the arms (spread out in a T pose, they span as much as a capture
/// stage's floor).
const FLOOR_STANDING: f32 = 0.4;

/// Which points lie on a floor under the subject (`true`), and the floor's height: the
/// densest thin horizontal layer within [`FLOOR_SEARCH`] of the lowest point, when its points
/// spread over at least [`FLOOR_SPREAD`] times the horizontal area of what stands on it, the
/// points from [`FLOOR_SEARCH`] to [`FLOOR_STANDING`] above it (a floor reaches past the feet
/// and legs; the soles of the feet do not). `None` when there is no such layer. The up axis is
/// +Y (tessera's frame).
pub fn floor_points(positions: &[Vec3], tolerance: f32) -> Option<(Vec<bool>, f32)> {
    let n = positions.len();
    if n < 100 || tolerance.is_nan() || tolerance <= 0.0 {
        return None;
    }
    let lowest = positions.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
    // Layers a tolerance thick over the search range; the densest is the floor candidate.
    let bins = ((FLOOR_SEARCH / tolerance).ceil() as usize).max(1);
    let mut counts = vec![0usize; bins];
    for p in positions {
        let b = ((p.y - lowest) / tolerance).floor();
        if b >= 0.0 && (b as usize) < bins {
            counts[b as usize] += 1;
        }
    }
    let (best, _) = counts.iter().enumerate().max_by_key(|&(b, &c)| (c, std::cmp::Reverse(b)))?;
    // The layer's height: the median of the points in the best bin and its two neighbours.
    let (from, to) = (
        lowest + (best.saturating_sub(1)) as f32 * tolerance,
        lowest + (best + 2) as f32 * tolerance,
    );
    let mut ys: Vec<f32> =
        positions.iter().map(|p| p.y).filter(|y| (from..to).contains(y)).collect();
    if ys.len() < n / 200 {
        return None;
    }
    let mid = ys.len() / 2;
    ys.select_nth_unstable_by(mid, f32::total_cmp);
    let height = ys[mid];
    let on_floor: Vec<bool> = positions.iter().map(|p| p.y < height + tolerance).collect();
    let spread = |keep: &dyn Fn(usize) -> bool| {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for (i, p) in positions.iter().enumerate() {
            if keep(i) {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        let size = (hi - lo).max(Vec3::ZERO);
        f64::from(size.x) * f64::from(size.z)
    };
    let floor_area = spread(&|i| on_floor[i]);
    let standing = (height + FLOOR_SEARCH)..(height + FLOOR_STANDING);
    let above = spread(&|i| standing.contains(&positions[i].y));
    (floor_area > FLOOR_SPREAD * above.max(1e-6)).then_some((on_floor, height))
}

/// Which points are strays (`true`), by the density test of the module docs, with buckets
/// `block_spacings * spacing` wide. Deterministic; every point `false` when
/// `min_neighbours` is 0.
pub fn stray_points(positions: &[Vec3], spacing: f32, settings: &OutlierSettings) -> Vec<bool> {
    let n = positions.len();
    if settings.min_neighbours == 0 || n == 0 {
        return vec![false; n];
    }
    let bounds = Aabb::from_points(positions);
    let size = bounds.size();
    // Buckets of the asked width, widened only to keep the key within 21 bits an axis.
    let mut cell = (settings.block_spacings * spacing).max(f32::MIN_POSITIVE);
    cell = cell.max(size.max_element() / ((1 << 20) as f32));
    let key_of = |c: [i64; 3]| (c[0] as u64) | ((c[1] as u64) << 21) | ((c[2] as u64) << 42);
    let coords = |p: Vec3| {
        let q = ((p - bounds.min) / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    // Occupied buckets and their counts, sorted by key for binary search.
    let mut keys: Vec<u64> = positions.par_iter().map(|&p| key_of(coords(p))).collect();
    keys.par_sort_unstable();
    let mut counts: Vec<(u64, u32)> = Vec::new();
    for k in keys {
        match counts.last_mut() {
            Some((last, c)) if *last == k => *c += 1,
            _ => counts.push((k, 1)),
        }
    }
    let count_at = |c: [i64; 3]| -> usize {
        if c.iter().any(|&v| !(0..(1 << 21)).contains(&v)) {
            return 0;
        }
        counts.binary_search_by_key(&key_of(c), |&(k, _)| k).map_or(0, |i| counts[i].1 as usize)
    };
    // A block's count is the same for every point of a bucket: computed once per bucket.
    let sparse: Vec<bool> = counts
        .par_iter()
        .map(|&(k, _)| {
            let c = [(k & 0x1f_ffff) as i64, ((k >> 21) & 0x1f_ffff) as i64, (k >> 42) as i64];
            let mut total = 0;
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        total += count_at([c[0] + dx, c[1] + dy, c[2] + dz]);
                    }
                }
            }
            // The point itself is in the block; its neighbours are the others.
            total - 1 < settings.min_neighbours
        })
        .collect();
    positions
        .par_iter()
        .map(|&p| {
            let k = key_of(coords(p));
            counts.binary_search_by_key(&k, |&(key, _)| key).is_ok_and(|i| sparse[i])
        })
        .collect()
}

/// The mesh without its connected pieces (through shared vertices) whose area is below
/// `min_piece_area` times the whole area, and how many pieces and what fraction of the area
/// were left out. Unused vertices are dropped and the rest renumbered in order.
pub fn small_pieces(mesh: &TriMesh, min_piece_area: f64) -> (TriMesh, usize, f64) {
    if min_piece_area <= 0.0 || mesh.triangles.is_empty() {
        return (mesh.clone(), 0, 0.0);
    }
    let n = mesh.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    for t in &mesh.triangles {
        for k in 1..3 {
            let (a, b) = (root(&mut parent, t[0]), root(&mut parent, t[k]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let areas: Vec<f64> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.corners(t).map(|p| p.as_dvec3());
            0.5 * (b - a).cross(c - a).length()
        })
        .collect();
    let total: f64 = areas.iter().sum();
    let mut piece_area = vec![0.0f64; n];
    let mut piece_of = Vec::with_capacity(mesh.triangles.len());
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let r = root(&mut parent, tri[0]);
        piece_area[r as usize] += areas[t];
        piece_of.push(r);
    }
    let keep_piece = |r: u32| piece_area[r as usize] >= min_piece_area * total;
    let dropped_pieces = (0..n as u32)
        .filter(|&v| parent[v as usize] == v && piece_area[v as usize] > 0.0 && !keep_piece(v))
        .count();
    if dropped_pieces == 0 {
        return (mesh.clone(), 0, 0.0);
    }
    let mut renumber = vec![u32::MAX; n];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut dropped_area = 0.0;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if !keep_piece(piece_of[t]) {
            dropped_area += areas[t];
            continue;
        }
        triangles.push(tri.map(|v| {
            if renumber[v as usize] == u32::MAX {
                renumber[v as usize] = positions.len() as u32;
                positions.push(mesh.positions[v as usize]);
            }
            renumber[v as usize]
        }));
    }
    let fraction = if total > 0.0 { dropped_area / total } else { 0.0 };
    (TriMesh::new(positions, triangles), dropped_pieces, fraction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_core::Rng;

    #[test]
    fn strays_in_empty_space_are_found_and_surface_points_kept() {
        let mut rng = Rng::new(3);
        let mut pts: Vec<Vec3> = (0..20_000).map(|_| rng.unit_vec3() * 0.5).collect();
        let strays: Vec<Vec3> = (0..200)
            .map(|_| rng.in_box(glam::DVec3::splat(-1.0), glam::DVec3::splat(1.0)).as_vec3() * 1.5)
            .filter(|p| (p.length() - 0.5).abs() > 0.15)
            .collect();
        pts.extend(&strays);
        // About 7 mm between the sphere's points.
        let spacing = (4.0 * std::f32::consts::PI * 0.25 / 20_000.0).sqrt();
        let stray = stray_points(&pts, spacing, &OutlierSettings::default());
        assert_eq!(stray[..20_000].iter().filter(|&&s| s).count(), 0, "surface points kept");
        let found = stray[20_000..].iter().filter(|&&s| s).count();
        assert_eq!(found, strays.len(), "every stray found");
        let none = stray_points(&pts, spacing, &OutlierSettings::keep_all());
        assert!(none.iter().all(|&s| !s));
    }

    #[test]
    fn small_pieces_are_dropped_and_large_ones_kept() {
        let tetra = |c: Vec3, r: f32, base: u32| {
            let p = [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::ONE].map(|d| c + d * r);
            let t = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]].map(|t| t.map(|v| v + base));
            (p.to_vec(), t.to_vec())
        };
        let (mut positions, mut triangles) = tetra(Vec3::ZERO, 1.0, 0);
        let (p, t) = tetra(Vec3::splat(5.0), 0.01, 4);
        positions.extend(p);
        triangles.extend(t);
        let mesh = TriMesh::new(positions, triangles);
        let (kept, pieces, fraction) = small_pieces(&mesh, 0.002);
        assert_eq!((kept.positions.len(), kept.triangles.len(), pieces), (4, 4, 1));
        assert!(fraction > 0.0 && fraction < 1e-3, "{fraction}");
        assert!(kept.topology().is_watertight());
        let (same, none, _) = small_pieces(&mesh, 0.0);
        assert_eq!((same, none), (mesh, 0));
    }
}
