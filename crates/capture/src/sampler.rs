//! The virtual scanner: oriented points drawn afresh on a surface, with noise, holes and
//! outliers.
//!
//! Points are drawn uniformly by area (a cumulative search over triangle areas, then uniform
//! barycentric weights), take the interpolated vertex normal of the surface, and are moved by
//! isotropic Gaussian noise. Random draws come from streams derived from the seed and the
//! frame number, split in fixed chunks of points, so the result does not depend on the thread
//! count or on which other frames are captured.

use glam::Vec3;
use rayon::prelude::*;
use tessera_core::{PointCloud, Rng, SurfacePoint, TriMesh};

use crate::{CaptureError, CaptureSettings};

/// Points drawn per random stream. Fixed, so that chunks (and the result) do not depend on
/// the thread count.
const CHUNK: usize = 4096;

/// Attempts to draw a point outside every hole before giving up.
const MAX_ATTEMPTS: usize = 10_000;

/// Draws points uniformly by area on one mesh.
#[derive(Debug, Clone)]
pub struct SurfaceSampler<'a> {
    mesh: &'a TriMesh,
    cumulative: Vec<f64>,
    normals: Vec<Vec3>,
}

impl<'a> SurfaceSampler<'a> {
    /// Prepares sampling on `mesh`: area prefix sums and vertex normals. Fails when the mesh
    /// is invalid or has no area.
    pub fn new(mesh: &'a TriMesh) -> Result<SurfaceSampler<'a>, CaptureError> {
        mesh.validate().map_err(|cause| CaptureError::Geometry {
            source_name: "mesh".into(),
            time: 0.0,
            cause,
        })?;
        let mut total = 0.0;
        let cumulative: Vec<f64> = (0..mesh.triangles.len())
            .map(|t| {
                let [a, b, c] = mesh.corners(t).map(|p| p.as_dvec3());
                total += 0.5 * (b - a).cross(c - a).length();
                total
            })
            .collect();
        if !total.is_finite() || total <= 0.0 {
            return Err(CaptureError::Geometry {
                source_name: "mesh".into(),
                time: 0.0,
                cause: tessera_core::GeometryError::Empty { what: "surface (zero area)" },
            });
        }
        Ok(SurfaceSampler { mesh, cumulative, normals: mesh.vertex_normals() })
    }

    /// Total area, square metres.
    pub fn area(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// The mesh sampled.
    pub fn mesh(&self) -> &TriMesh {
        self.mesh
    }

    /// One point uniform by area: where it is, its position and its unit normal.
    pub fn draw(&self, rng: &mut Rng) -> (SurfacePoint, Vec3, Vec3) {
        let u = rng.f64() * self.area();
        let t = self.cumulative.partition_point(|&c| c <= u).min(self.cumulative.len() - 1);
        let s = rng.f32().sqrt();
        let r = rng.f32();
        let barycentric = [1.0 - s, s * (1.0 - r), s * r];
        let point = SurfacePoint { triangle: t as u32, barycentric };
        let tri = self.mesh.triangles[t];
        let position =
            point.position(&self.mesh.triangles, &self.mesh.positions).unwrap_or_default();
        let mut n = Vec3::ZERO;
        for k in 0..3 {
            n += self.normals[tri[k] as usize] * barycentric[k];
        }
        let normal = n.try_normalize().unwrap_or_else(|| {
            let [a, b, c] = self.mesh.corners(t);
            (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::Y)
        });
        (point, position, normal)
    }
}

/// One frame's scan.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSample {
    /// The points, with unit normals.
    pub cloud: PointCloud,
    /// For each point, the surface point it was drawn at before noise (`None` for outliers).
    pub truth: Vec<Option<SurfacePoint>>,
    /// Centres of this frame's holes on the surface, metres.
    pub hole_centers: Vec<Vec3>,
}

/// One drawn point: position, normal, and where on the surface it was drawn.
type Drawn = (Vec3, Vec3, Option<SurfacePoint>);

/// The random stream of frame number `frame`.
fn frame_key(seed: u64, frame: i64) -> u64 {
    Rng::stream(seed, frame as u64).next_u64()
}

/// The hole centres that stay on the body (for `holes_follow_surface`): chosen once from the
/// seed on `rest`, a mesh with the same topology as every frame.
pub fn fixed_hole_centers(
    rest: &TriMesh,
    settings: &CaptureSettings,
) -> Result<Vec<SurfacePoint>, CaptureError> {
    if settings.holes == 0 {
        return Ok(Vec::new());
    }
    let sampler = SurfaceSampler::new(rest)?;
    // A stream no frame uses: frames derive theirs through `frame_key`.
    let mut rng = Rng::stream(settings.seed ^ 0x686F_6C65_735F_6669, u64::MAX);
    Ok((0..settings.holes).map(|_| sampler.draw(&mut rng).0).collect())
}

/// The centres of frame `frame`'s holes on the surface `sampler` draws on: `fixed_holes`
/// posed on it, or drawn for this frame.
pub(crate) fn frame_hole_centers(
    sampler: &SurfaceSampler<'_>,
    frame: i64,
    settings: &CaptureSettings,
    fixed_holes: Option<&[SurfacePoint]>,
) -> Vec<Vec3> {
    let mesh = sampler.mesh();
    match fixed_holes {
        Some(points) => points
            .iter()
            .map(|s| s.position(&mesh.triangles, &mesh.positions).unwrap_or(Vec3::NAN))
            .collect(),
        None => {
            let mut rng = Rng::stream(frame_key(settings.seed, frame), 1);
            (0..settings.holes).map(|_| sampler.draw(&mut rng).1).collect()
        }
    }
}

/// Scans `mesh` (the surface at frame number `frame`) as `settings` say, evenly over the
/// whole surface: the ideal scanner, whatever `settings.studio` says (the studio's
/// [`crate::capture_frame`] picks the scanner). `fixed_holes`, when
/// given, places the holes at those surface points instead of drawing them for this frame
/// (see [`fixed_hole_centers`]).
pub fn sample_frame(
    mesh: &TriMesh,
    frame: i64,
    settings: &CaptureSettings,
    fixed_holes: Option<&[SurfacePoint]>,
) -> Result<FrameSample, CaptureError> {
    settings.validate_sampling()?;
    let sampler = SurfaceSampler::new(mesh)?;
    let n = settings.points;
    let key = frame_key(settings.seed, frame);

    // Which points are outliers: an exact count, at random places in the list.
    let outlier_count = ((f64::from(settings.outliers) * n as f64).round() as usize).min(n);
    let mut is_outlier = vec![false; n];
    if outlier_count > 0 {
        let mut rng = Rng::stream(key, 0);
        let mut order: Vec<u32> = (0..n as u32).collect();
        for i in 0..outlier_count {
            let j = i + rng.below((n - i) as u64) as usize;
            order.swap(i, j);
            is_outlier[order[i] as usize] = true;
        }
    }

    let hole_centers = frame_hole_centers(&sampler, frame, settings, fixed_holes);
    let r2 = settings.hole_radius * settings.hole_radius;
    let in_hole = |p: Vec3| hole_centers.iter().any(|c| c.distance_squared(p) < r2);

    let bounds = mesh.aabb().expanded(settings.outlier_margin);
    let (lo, hi) = (bounds.min.as_dvec3(), bounds.max.as_dvec3());

    let chunks: Vec<Result<Vec<Drawn>, CaptureError>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut rng = Rng::stream(key, 2 + c as u64);
            let range = c * CHUNK..((c + 1) * CHUNK).min(n);
            let mut out = Vec::with_capacity(range.len());
            for i in range {
                if is_outlier[i] {
                    let p = rng.in_box(lo, hi.max(lo)).as_vec3();
                    out.push((p, rng.unit_vec3(), None));
                    continue;
                }
                let mut attempts = 0;
                let (point, position, normal) = loop {
                    let drawn = sampler.draw(&mut rng);
                    if !in_hole(drawn.1) {
                        break drawn;
                    }
                    attempts += 1;
                    if attempts >= MAX_ATTEMPTS {
                        return Err(CaptureError::HolesCoverSurface {
                            frame,
                            holes: settings.holes,
                            radius: settings.hole_radius,
                        });
                    }
                };
                let p = position + rng.normal_vec3(settings.noise);
                let nrm = if settings.normal_noise > 0.0 {
                    (normal + rng.normal_vec3(settings.normal_noise))
                        .try_normalize()
                        .unwrap_or(normal)
                } else {
                    normal
                };
                out.push((p, nrm, Some(point)));
            }
            Ok(out)
        })
        .collect();

    let mut positions = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    for chunk in chunks {
        for (p, nrm, t) in chunk? {
            positions.push(p);
            normals.push(nrm);
            truth.push(t);
        }
    }
    Ok(FrameSample {
        cloud: PointCloud { positions, normals: Some(normals), colors: None },
        truth,
        hole_centers,
    })
}
