//! Tracking accuracy against ground truth.
//!
//! Points are drawn on the true surface of a reference frame (area-uniform, seeded), each is
//! attached to the nearest cell (its centroid posed at that frame) and carried by that cell's
//! tracked poses to every other frame, where it is compared with the same surface point of
//! the true surface (fixed topology). Errors are given in metres and as fractions of the
//! diagonal of the true surface's bounding box at the reference frame (one body's extent,
//! not the whole run's path: a stricter scale for a moving actor).
//!
//! The shape fit measures the surface alone, not the correspondences: at every frame, the
//! carried points (the posed template's surface) against the same number of points on the
//! true surface, each side's mean point-to-plane distance to the nearest point of the other
//! (through that point's normal: the true triangle's, or the carried one turned by its cell),
//! averaged over both sides. A track whose points slide along the body fits its shape and
//! still has large errors above; one that loses a limb has both.
//!
//! The stretch metric measures how much neighbouring cells of different patches disagree:
//! for every pair of adjacent cells on a patch border, the distance between the images of
//! their shared point (the midpoint of their rest centroids) under the two cells' poses.

use tessera_core::glam::{DVec3, Vec3};
use tessera_core::{AnimatedMesh, CellTracks, Rng, SurfacePoint, Tessellation};

use rayon::prelude::*;

use crate::TrackError;
use crate::geometry::{Grid, V3, v3f};

/// What [`evaluate`] measures.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalSettings {
    /// Surface points drawn on the reference frame. Default 5000.
    pub points: usize,
    /// Seed of the draw. Default 1.
    pub seed: u64,
    /// Index (in the tracks) of the reference frame whose surface is sampled. Default 0 (the
    /// first frame).
    pub reference: usize,
    /// Frames at the start and at the end compared by the drift ratio. Default 10 (frames 2
    /// to 11 against the last 10).
    pub drift_frames: usize,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings { points: 5000, seed: 1, reference: 0, drift_frames: 10 }
    }
}

/// Tracking errors against ground truth. Lengths in metres; `*_fraction` divides by the
/// bounding-box diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingMetrics {
    /// Points compared per frame.
    pub points: usize,
    /// Frames compared (every frame but the reference).
    pub frames: usize,
    /// Diagonal of the true surface's bounding box at the reference frame, metres.
    pub diagonal: f64,
    /// Mean error over every point and compared frame, metres.
    pub mean: f64,
    /// Root mean square error, metres.
    pub rms: f64,
    /// 95th percentile of the error, metres.
    pub p95: f64,
    /// 99th percentile of the error, metres.
    pub p99: f64,
    /// Largest error, metres.
    pub max: f64,
    /// Frame numbers of the per-frame curves (all frames, the reference included).
    pub frame_numbers: Vec<i64>,
    /// Mean error per frame, metres (the drift curve; 0 at the reference).
    pub frame_mean: Vec<f64>,
    /// RMS error per frame, metres.
    pub frame_rms: Vec<f64>,
    /// Largest error per frame, metres.
    pub frame_max: Vec<f64>,
    /// Where the point of each frame's largest error truly is in that frame (metres; the
    /// origin at the reference frame), to tell which part of the body was lost.
    pub frame_worst_at: Vec<Vec3>,
    /// Mean error over the first `drift_frames` frames after the first, metres.
    pub early_mean: f64,
    /// Mean error over the last `drift_frames` frames, metres.
    pub late_mean: f64,
    /// `late_mean / early_mean`: above 1 when errors grow along the sequence.
    pub drift_ratio: f64,
    /// Cell pairs on patch borders that the stretch figures cover.
    pub border_pairs: usize,
    /// Mean disagreement of border cell pairs, metres.
    pub stretch_mean: f64,
    /// 95th percentile of it, metres.
    pub stretch_p95: f64,
    /// Largest, metres.
    pub stretch_max: f64,
    /// Mean cell size of the template, metres (the scale of the stretch figures).
    pub cell_size: f64,
    /// Two-sided shape fit per frame, metres (0 at the reference): how far the posed
    /// template's surface lies from the true surface, whichever points carry which (see the
    /// module docs).
    pub frame_shape_fit: Vec<f64>,
    /// Mean of the shape fit over the compared frames, metres.
    pub shape_fit_mean: f64,
    /// The worst frame's shape fit, metres.
    pub shape_fit_max: f64,
}

impl TrackingMetrics {
    /// `x` as a fraction of the bounding-box diagonal.
    pub fn fraction(&self, x: f64) -> f64 {
        if self.diagonal > 0.0 { x / self.diagonal } else { f64::NAN }
    }
}

/// Area-uniform points on a mesh (seeded), as surface points of its triangles.
pub fn sample_surface_points(
    triangles: &[[u32; 3]],
    positions: &[Vec3],
    count: usize,
    seed: u64,
) -> Vec<SurfacePoint> {
    let mut cdf = Vec::with_capacity(triangles.len());
    let mut acc = 0.0f64;
    for t in triangles {
        let p = |i: u32| positions.get(i as usize).copied().unwrap_or(Vec3::ZERO);
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        let area = 0.5 * f64::from((b - a).cross(c - a).length());
        acc += if area.is_finite() { area } else { 0.0 };
        cdf.push(acc);
    }
    if acc <= 0.0 || triangles.is_empty() {
        return Vec::new();
    }
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|_| {
            let u = rng.f64() * acc;
            let t = cdf.partition_point(|&c| c < u).min(triangles.len() - 1);
            let (mut r1, mut r2) = (rng.f32(), rng.f32());
            if r1 + r2 > 1.0 {
                r1 = 1.0 - r1;
                r2 = 1.0 - r2;
            }
            SurfacePoint { triangle: t as u32, barycentric: [1.0 - r1 - r2, r1, r2] }
        })
        .collect()
}

fn triangle_normal(triangles: &[[u32; 3]], positions: &[Vec3], t: usize) -> Vec3 {
    let p = |i: u32| positions.get(i as usize).copied().unwrap_or(Vec3::ZERO);
    let [a, b, c] = triangles[t];
    (p(b) - p(a)).cross(p(c) - p(a)).normalize_or_zero()
}

fn signed_volume(triangles: &[[u32; 3]], positions: &[Vec3]) -> f64 {
    let p = |i: u32| positions.get(i as usize).copied().unwrap_or(Vec3::ZERO).as_dvec3();
    triangles.iter().map(|t| p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0).sum()
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Scores `tracks` of the cells of `template` against the true surfaces `truth` (matched by
/// frame number). `cell_patch` (the patch of each cell) selects the border pairs of the
/// stretch figures; without it every adjacent pair counts.
///
/// # Errors
/// [`TrackError::Mismatch`] when the cell counts differ, a tracked frame has no true surface,
/// or the reference frame is out of range.
pub fn evaluate(
    tracks: &CellTracks,
    template: &Tessellation,
    cell_patch: Option<&[u32]>,
    truth: &AnimatedMesh,
    settings: &EvalSettings,
) -> Result<TrackingMetrics, TrackError> {
    let cells = template.len();
    if tracks.cell_count != cells || tracks.poses.len() != tracks.frame_count() * cells {
        return Err(TrackError::Mismatch(format!(
            "tracks have {} cells and {} poses for {} frames, the template has {cells} cells",
            tracks.cell_count,
            tracks.poses.len(),
            tracks.frame_count()
        )));
    }
    let nf = tracks.frame_count();
    let r = settings.reference;
    if r >= nf {
        return Err(TrackError::FrameOutOfRange { index: r, count: nf });
    }
    if let Some(cp) = cell_patch
        && cp.len() != cells
    {
        return Err(TrackError::Mismatch(format!("{} patch labels for {cells} cells", cp.len())));
    }
    // The truth frame of every tracked frame.
    let truth_of: Vec<usize> = tracks
        .stamps
        .iter()
        .map(|s| {
            truth.stamps.iter().position(|t| t.number == s.number).ok_or_else(|| {
                TrackError::Mismatch(format!("no ground truth for frame number {}", s.number))
            })
        })
        .collect::<Result<_, _>>()?;
    let vertices = truth.frames.first().map_or(0, Vec::len);
    if let Some(f) = truth.frames.iter().position(|v| v.len() != vertices) {
        return Err(TrackError::Mismatch(format!(
            "true surface {f} has {} vertices, the first {vertices}",
            truth.frames[f].len()
        )));
    }
    if let Some(t) = truth.triangles.iter().position(|t| t.iter().any(|&v| v as usize >= vertices))
    {
        return Err(TrackError::Mismatch(format!("true triangle {t} refers to a missing vertex")));
    }
    let ref_mesh = &truth.frames[truth_of[r]];
    let samples = sample_surface_points(&truth.triangles, ref_mesh, settings.points, settings.seed);
    let mut rest_points = Vec::with_capacity(samples.len());
    let mut kept = Vec::with_capacity(samples.len());
    for s in &samples {
        if let Some(p) = s.position(&truth.triangles, ref_mesh) {
            rest_points.push(p);
            kept.push(*s);
        }
    }
    if kept.is_empty() {
        return Err(TrackError::Mismatch("the reference truth surface has no area".into()));
    }
    let lo = ref_mesh.iter().fold(Vec3::splat(f32::INFINITY), |a, &b| a.min(b));
    let hi = ref_mesh.iter().fold(Vec3::splat(f32::NEG_INFINITY), |a, &b| a.max(b));
    let diagonal = f64::from((hi - lo).length());

    // Attach each point to the nearest cell as posed at the reference frame, and express it in
    // the template's rest frame.
    let ref_poses = tracks.frame(r).unwrap_or(&[]);
    let posed_centroids: Vec<V3> = (0..cells)
        .map(|c| v3f(ref_poses[c].transform_point(template.centroids[c].as_vec3())))
        .collect();
    let h = template.mean_cell_size().max(1e-6);
    let grid = Grid::new(&posed_centroids, h);
    // The cell must lie behind the point, against the surface normal (so that a point on the
    // inner side of a thigh is not carried by the other leg); the mesh's winding gives the
    // normal, turned outward by the sign of the enclosed volume.
    let outward = if signed_volume(&truth.triangles, ref_mesh) < 0.0 { -1.0 } else { 1.0 };
    let attach: Vec<(usize, Vec3)> = rest_points
        .iter()
        .zip(&kept)
        .map(|(&p, s)| {
            let n = triangle_normal(&truth.triangles, ref_mesh, s.triangle as usize) * outward;
            let q = v3f(p);
            let n = v3f(n);
            let c = grid
                .nearest(&posed_centroids, &q, |c| (posed_centroids[c] - q).dot(&n) < 0.25 * h)
                .or_else(|| grid.nearest(&posed_centroids, &q, |_| true))
                .unwrap_or(0);
            (c, ref_poses[c].inverse().transform_point(p))
        })
        .collect();

    let mut frame_mean = vec![0.0; nf];
    let mut frame_rms = vec![0.0; nf];
    let mut frame_max = vec![0.0; nf];
    let mut frame_worst_at = vec![Vec3::ZERO; nf];
    let mut all = Vec::with_capacity(kept.len() * nf.saturating_sub(1));
    for f in 0..nf {
        let poses = tracks.frame(f).unwrap_or(&[]);
        let mesh = &truth.frames[truth_of[f]];
        let (errs, at): (Vec<f64>, Vec<Vec3>) = kept
            .iter()
            .zip(&attach)
            .map(|(s, &(c, x))| {
                let tracked = poses[c].transform_point(x);
                let truth = s.position(&truth.triangles, mesh).unwrap_or(tracked);
                (f64::from(tracked.distance(truth)), truth)
            })
            .unzip();
        let n = errs.len() as f64;
        frame_mean[f] = errs.iter().sum::<f64>() / n;
        frame_rms[f] = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        // The first of the largest, so that ties do not depend on anything but the order.
        let worst = errs.iter().enumerate().fold(0, |w, (i, &e)| if e > errs[w] { i } else { w });
        frame_max[f] = errs.get(worst).copied().unwrap_or(0.0);
        frame_worst_at[f] = at.get(worst).copied().unwrap_or(Vec3::ZERO);
        if f != r {
            all.extend(errs);
        }
    }
    let frame_shape_fit = shape_fit(tracks, truth, &truth_of, &kept, &attach, r, outward, h);
    let fits: Vec<f64> = (0..nf).filter(|&f| f != r).map(|f| frame_shape_fit[f]).collect();
    let shape_fit_mean =
        if fits.is_empty() { 0.0 } else { fits.iter().sum::<f64>() / fits.len() as f64 };
    let shape_fit_max = fits.iter().copied().fold(0.0, f64::max);
    all.sort_by(f64::total_cmp);
    let count = all.len().max(1) as f64;
    let mean = all.iter().sum::<f64>() / count;
    let rms = (all.iter().map(|e| e * e).sum::<f64>() / count).sqrt();
    let d = settings.drift_frames.max(1);
    let early: Vec<f64> = (1..nf).take(d).map(|f| frame_mean[f]).collect();
    let late: Vec<f64> = (0..nf).rev().take(d).filter(|&f| f != r).map(|f| frame_mean[f]).collect();
    let avg = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    let (early_mean, late_mean) = (avg(&early), avg(&late));
    let drift_ratio = if early_mean > 0.0 { late_mean / early_mean } else { f64::NAN };

    // Stretch across patch borders.
    let mut pairs = Vec::new();
    for a in 0..cells {
        for &b in template.adjacency.of(a).0 {
            let b = b as usize;
            if b > a && b < cells && cell_patch.is_none_or(|cp| cp[a] != cp[b]) {
                let mid: DVec3 = (template.centroids[a] + template.centroids[b]) * 0.5;
                pairs.push((a, b, mid.as_vec3()));
            }
        }
    }
    let mut stretch = Vec::with_capacity(pairs.len() * nf);
    for f in 0..nf {
        if f == r {
            continue;
        }
        let poses = tracks.frame(f).unwrap_or(&[]);
        for &(a, b, x) in &pairs {
            stretch
                .push(f64::from(poses[a].transform_point(x).distance(poses[b].transform_point(x))));
        }
    }
    stretch.sort_by(f64::total_cmp);
    let stretch_mean =
        if stretch.is_empty() { 0.0 } else { stretch.iter().sum::<f64>() / stretch.len() as f64 };
    Ok(TrackingMetrics {
        points: kept.len(),
        frames: nf.saturating_sub(1),
        diagonal,
        mean,
        rms,
        p95: percentile(&all, 0.95),
        p99: percentile(&all, 0.99),
        max: all.last().copied().unwrap_or(0.0),
        frame_numbers: tracks.stamps.iter().map(|s| s.number).collect(),
        frame_mean,
        frame_rms,
        frame_max,
        frame_worst_at,
        early_mean,
        late_mean,
        drift_ratio,
        border_pairs: pairs.len(),
        stretch_mean,
        stretch_p95: percentile(&stretch, 0.95),
        stretch_max: stretch.last().copied().unwrap_or(0.0),
        cell_size: template.mean_cell_size(),
        frame_shape_fit,
        shape_fit_mean,
        shape_fit_max,
    })
}

/// The two-sided shape fit of every frame (module docs): carried points `attach` (cell and
/// rest position) of the samples `kept` against the samples on each frame's true surface.
#[allow(clippy::too_many_arguments)]
fn shape_fit(
    tracks: &CellTracks,
    truth: &AnimatedMesh,
    truth_of: &[usize],
    kept: &[SurfacePoint],
    attach: &[(usize, Vec3)],
    reference: usize,
    outward: f32,
    h: f64,
) -> Vec<f64> {
    let ref_poses = tracks.frame(reference).unwrap_or(&[]);
    let ref_mesh = &truth.frames[truth_of[reference]];
    let normal_on = |mesh: &[Vec3], s: &SurfacePoint| {
        triangle_normal(&truth.triangles, mesh, s.triangle as usize) * outward
    };
    let rest_normals: Vec<Vec3> = kept.iter().map(|s| normal_on(ref_mesh, s)).collect();
    // Mean point-to-plane distance from each of `from` to the nearest of `to`.
    let one_way = |from: &[V3], to: &[V3], to_normals: &[V3]| -> f64 {
        let grid = Grid::new(to, h);
        let sum: f64 = from
            .par_iter()
            .map(|q| {
                grid.nearest(to, q, |_| true).map_or(0.0, |j| (q - to[j]).dot(&to_normals[j]).abs())
            })
            .sum();
        sum / from.len().max(1) as f64
    };
    (0..tracks.frame_count())
        .map(|f| {
            if f == reference {
                return 0.0;
            }
            let poses = tracks.frame(f).unwrap_or(&[]);
            let mesh = &truth.frames[truth_of[f]];
            let carried: Vec<V3> =
                attach.iter().map(|&(c, x)| v3f(poses[c].transform_point(x))).collect();
            let carried_normals: Vec<V3> = attach
                .iter()
                .zip(&rest_normals)
                .map(|(&(c, _), &n)| v3f(poses[c].rotation * (ref_poses[c].rotation.inverse() * n)))
                .collect();
            let on_truth: Vec<V3> = kept
                .iter()
                .map(|s| v3f(s.position(&truth.triangles, mesh).unwrap_or(Vec3::ZERO)))
                .collect();
            let truth_normals: Vec<V3> = kept.iter().map(|s| v3f(normal_on(mesh, s))).collect();
            0.5 * (one_way(&carried, &on_truth, &truth_normals)
                + one_way(&on_truth, &carried, &carried_normals))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_core::{Adjacency, FrameStamp, RigidPose};

    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * 0.5)
            .collect();
        let quads =
            [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
        (p, t)
    }

    fn cells() -> Tessellation {
        let c: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64) * 0.25
                    + 0.125
            })
            .collect();
        let pairs: Vec<(u32, u32, f64)> =
            (0..8u32).flat_map(|a| [(a, a ^ 1, 0.01), (a, a ^ 2, 0.01)]).collect();
        let mut t = Tessellation {
            sites: c.clone(),
            centroids: c,
            volumes: vec![0.125 * 0.125; 8],
            boundary: vec![true; 8],
            depth: vec![0.125; 8],
            adjacency: Adjacency::from_pairs(8, &pairs),
            ..Default::default()
        };
        for _ in 0..8 {
            t.polyhedra.push::<[u32; 3]>(&[], &[], &[]);
        }
        t
    }

    #[test]
    fn errors_of_known_motions() {
        let (p, tris) = cube();
        let shift = |d: f32| p.iter().map(|&v| v + Vec3::new(d, 0.0, 0.0)).collect::<Vec<_>>();
        let stamps: Vec<FrameStamp> =
            (0..3).map(|f| FrameStamp { number: f + 1, time: f as f64 * 0.02 }).collect();
        let truth = AnimatedMesh {
            triangles: tris,
            stamps: stamps.clone(),
            frames: vec![shift(0.0), shift(0.1), shift(0.2)],
        };
        let t = cells();
        let tracks = |d: f32| CellTracks {
            cell_count: 8,
            fps: 50.0,
            stamps: stamps.clone(),
            poses: (0..3)
                .flat_map(|f| vec![RigidPose::from_translation(Vec3::X * d * f as f32); 8])
                .collect(),
        };
        let settings = EvalSettings { points: 500, drift_frames: 1, ..Default::default() };
        // Perfect tracks.
        let m = evaluate(&tracks(0.1), &t, None, &truth, &settings).unwrap();
        assert!(m.max < 1e-5, "{m:?}");
        assert!(m.shape_fit_max < 1e-5, "{m:?}");
        assert!((m.diagonal - 0.5 * 3f64.sqrt()).abs() < 1e-6);
        assert_eq!(m.frames, 2);
        // Tracks that never move: every point lags by the true displacement.
        let m = evaluate(&tracks(0.0), &t, None, &truth, &settings).unwrap();
        assert!((m.frame_mean[1] - 0.1).abs() < 1e-5 && (m.frame_mean[2] - 0.2).abs() < 1e-5);
        assert!((m.mean - 0.15).abs() < 1e-5 && (m.max - 0.2).abs() < 1e-5);
        assert!((m.rms - (0.025f64).sqrt()).abs() < 1e-5);
        assert!((m.drift_ratio - 2.0).abs() < 1e-4);
        // Rigid tracks: neighbouring cells agree everywhere.
        assert!(m.stretch_max < 1e-6);
        // The shape of a cube that did not move lies off the true one where its faces face
        // the motion: some, not all, of the lag.
        assert!(m.frame_shape_fit[2] > 0.02 && m.frame_shape_fit[2] < 0.2, "{m:?}");
        // Tracks that turn the (symmetric) cube a quarter about its centre while it stands
        // still: every point slides to another face, the shape fits exactly.
        let still = AnimatedMesh { frames: vec![shift(0.0); 3], ..truth.clone() };
        let centre = Vec3::splat(0.25);
        let turned = |f: usize| {
            let q = tessera_core::glam::Quat::from_rotation_y(
                std::f32::consts::FRAC_PI_2 * f.min(1) as f32,
            );
            RigidPose::new(centre - q * centre, q)
        };
        let sliding =
            CellTracks { poses: (0..3).flat_map(|f| vec![turned(f); 8]).collect(), ..tracks(0.0) };
        let m = evaluate(&sliding, &t, None, &still, &settings).unwrap();
        assert!(m.mean > 0.1, "{m:?}");
        assert!(m.shape_fit_max < 0.01, "{m:?}");
        // A frame number without ground truth is an error.
        let mut bad = tracks(0.1);
        bad.stamps[2].number = 99;
        assert!(matches!(
            evaluate(&bad, &t, None, &truth, &settings),
            Err(TrackError::Mismatch(_))
        ));
    }
}
