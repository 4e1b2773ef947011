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

use glam::Vec3;
use rayon::prelude::*;
use tessera_core::{Aabb, TriMesh};

use crate::SurfaceError;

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
}

impl Default for OutlierSettings {
    fn default() -> Self {
        OutlierSettings { min_neighbours: 4, block_spacings: 4.0, min_piece_area: 0.002 }
    }
}

impl OutlierSettings {
    /// Keeps every point and every piece.
    pub fn keep_all() -> Self {
        OutlierSettings { min_neighbours: 0, block_spacings: 4.0, min_piece_area: 0.0 }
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
        Ok(())
    }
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
