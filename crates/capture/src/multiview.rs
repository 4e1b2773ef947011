//! The multi-view studio: a scan as a ring of cameras sees the actor.
//!
//! The ideal scanner ([`crate::sample_frame`]) spreads points evenly over the whole closed
//! surface with exact normals. Real performance-capture stages do not: each point is where
//! a camera's pixel ray meets the surface first, so there are points only where at least one
//! camera sees the body (none under the feet, few between the legs or under the arms), their
//! density falls with the distance to the camera and with the grazing angle, their error lies
//! along the viewing ray and grows with the distance, their normals are estimated from the
//! depth maps (noisy, worse at grazing angles, a few pointing the wrong way), the floor the
//! actor stands on is scanned too, and specks in the air (reflections, dust, a strand of
//! hair) come in clusters.
//!
//! [`StudioSettings`](crate::StudioSettings) (`[capture.studio]` in a scene file) says where the cameras are: by
//! default 8 on a ring of radius 3 m at 1.6 m height, one 3.5 m above the centre, all
//! looking at the actor's bounding-box centre (the ring follows the actor across the floor,
//! as a studio would be placed around the performance). Each camera casts rays through
//! uniformly drawn pixels of the image rectangle that frames the actor's bounding box (the
//! floor is scanned where it shows in that frame, within `floor_radius` of the actor); cameras draw rays in proportion to that rectangle's area, as cameras of one
//! resolution would. Rays are cast in fixed-size chunks, each from its own random stream, so
//! the points depend only on the seed and the frame, never on the thread count.

use glam::Vec3;
use rayon::prelude::*;
use tessera_core::{PointCloud, Rng, SurfacePoint, TriMesh};

use crate::raycast::RayMesh;
use crate::sampler::FrameSample;
use crate::{CaptureError, CaptureSettings};

/// Rays cast per random stream.
const CHUNK: usize = 4096;

/// Rounds of ray casting before a scan that keeps missing gives up.
const MAX_ROUNDS: usize = 64;

/// A camera: its centre and the image rectangle (in tangent units of its right and up
/// axes) that frames what it must see.
#[derive(Debug, Clone, Copy)]
struct Camera {
    centre: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    lo: [f32; 2],
    hi: [f32; 2],
}

impl Camera {
    /// A camera at `centre` looking at `target`, framing every point of `frame`.
    fn new(centre: Vec3, target: Vec3, frame: &[Vec3]) -> Option<Camera> {
        let forward = (target - centre).try_normalize()?;
        let helper = if forward.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y };
        let right = forward.cross(helper).try_normalize()?;
        let up = right.cross(forward);
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for &p in frame {
            let d = p - centre;
            let z = d.dot(forward);
            if z <= 1e-3 {
                return None; // the subject surrounds the camera
            }
            let uv = [d.dot(right) / z, d.dot(up) / z];
            for a in 0..2 {
                lo[a] = lo[a].min(uv[a]);
                hi[a] = hi[a].max(uv[a]);
            }
        }
        Some(Camera { centre, forward, right, up, lo, hi })
    }

    fn area(&self) -> f32 {
        (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])
    }

    /// The unit ray through a uniformly drawn point of the image rectangle.
    fn ray(&self, rng: &mut Rng) -> Vec3 {
        let u = self.lo[0] + (self.hi[0] - self.lo[0]) * rng.f32();
        let v = self.lo[1] + (self.hi[1] - self.lo[1]) * rng.f32();
        (self.forward + self.right * u + self.up * v).normalize()
    }
}

/// One ray's result: a point with its normal and where it lies on the surface (`None` on
/// the floor).
type Seen = (Vec3, Vec3, Option<SurfacePoint>);

/// Scans `mesh` (the surface at frame number `frame`) from the cameras of
/// `settings.studio`: `settings.points` points in all, the surface's, the floor's and the
/// strays' (`settings.outliers` of them spread in the box around the actor as the ideal
/// scanner does, plus the studio's clusters). `settings.noise` and `settings.normal_noise`
/// are not used: the studio's own `depth_noise` and `normal_noise` are. Holes of `settings`
/// apply as for the ideal scanner (`fixed_holes` as there).
///
/// # Errors
/// [`CaptureError::InvalidSetting`] for bad settings; [`CaptureError::Geometry`] for an
/// invalid mesh; [`CaptureError::EmptySurface`] when no camera sees anything.
pub fn scan_multiview(
    mesh: &TriMesh,
    frame: i64,
    settings: &CaptureSettings,
    hole_centers: &[Vec3],
) -> Result<FrameSample, CaptureError> {
    let studio = &settings.studio;
    studio.validate()?;
    mesh.validate().map_err(|cause| CaptureError::Geometry {
        source_name: "mesh".into(),
        time: 0.0,
        cause,
    })?;
    let bounds = mesh.aabb();
    let centre = bounds.center();
    let ground = Vec3::new(centre.x, studio.floor_height, centre.z);
    // What the cameras frame: the actor's box (the floor shows where it lies behind and
    // below the actor in that frame, out to `floor_radius`).
    let frame_points: Vec<Vec3> = (0..8)
        .map(|i| {
            let pick = |bit: usize, a: f32, b: f32| if i & bit == 0 { a } else { b };
            Vec3::new(
                pick(1, bounds.min.x, bounds.max.x),
                pick(2, bounds.min.y, bounds.max.y),
                pick(4, bounds.min.z, bounds.max.z),
            )
        })
        .collect();
    let mut cameras = Vec::new();
    for k in 0..studio.ring_cameras {
        let a = k as f32 * std::f32::consts::TAU / studio.ring_cameras as f32;
        let at = Vec3::new(
            centre.x + a.cos() * studio.ring_radius,
            studio.floor_height + studio.ring_height,
            centre.z + a.sin() * studio.ring_radius,
        );
        cameras.extend(Camera::new(at, centre, &frame_points));
    }
    if studio.top_height > 0.0 {
        let at = Vec3::new(centre.x, studio.floor_height + studio.top_height, centre.z);
        cameras.extend(Camera::new(at, centre, &frame_points));
    }
    let empty = || CaptureError::EmptySurface {
        source_name: "mesh".into(),
        frame,
        time: settings.time_of(frame),
    };
    if cameras.is_empty() {
        return Err(empty());
    }
    let mut weights = Vec::with_capacity(cameras.len());
    let mut total = 0.0f32;
    for c in &cameras {
        total += c.area();
        weights.push(total);
    }

    let n = settings.points;
    let strays = ((f64::from(settings.outliers) * n as f64).round() as usize).min(n);
    let clustered = (studio.clusters * studio.cluster_points).min(n - strays);
    let wanted = n - strays - clustered;
    let key = Rng::stream(settings.seed, frame as u64).next_u64();
    let rays = RayMesh::new(mesh);
    let vertex_normals = mesh.vertex_normals();
    let r2 = settings.hole_radius * settings.hole_radius;
    let in_hole = |p: Vec3| hole_centers.iter().any(|c| c.distance_squared(p) < r2);
    let floor_r2 = studio.floor_radius * studio.floor_radius;

    // One ray: the first of the actor and the floor it meets.
    let cast = |rng: &mut Rng| -> Option<Seen> {
        let pick = rng.f32() * total;
        let camera = &cameras[weights.partition_point(|&w| w <= pick).min(cameras.len() - 1)];
        let d = camera.ray(rng);
        let o = camera.centre;
        let floor_t = if floor_r2 > 0.0 && d.y < 0.0 {
            let t = (studio.floor_height - o.y) / d.y;
            let p = o + d * t;
            ((p - ground).length_squared() <= floor_r2).then_some(t)
        } else {
            None
        };
        let hit = rays.first_hit(o, d, floor_t.unwrap_or(f32::INFINITY));
        let (t, normal, truth) = match (hit, floor_t) {
            (Some(h), _) => {
                let tri = mesh.triangles[h.triangle as usize];
                let mut nrm = Vec3::ZERO;
                for k in 0..3 {
                    nrm += vertex_normals[tri[k] as usize] * h.barycentric[k];
                }
                let nrm = nrm.try_normalize().unwrap_or(-d);
                (h.t, nrm, Some(SurfacePoint { triangle: h.triangle, barycentric: h.barycentric }))
            }
            (None, Some(t)) if rng.f32() < studio.floor_density => (t, Vec3::Y, None),
            (None, Some(_)) => return None,
            (None, None) => return None,
        };
        let exact = o + d * t;
        if truth.is_some() && in_hole(exact) {
            return None;
        }
        // Depth error along the ray, growing with the square of the distance.
        let sigma = studio.depth_noise * (t / 3.0) * (t / 3.0);
        let p = exact + d * (rng.normal() as f32 * sigma);
        // The normal as a depth map gives it: noisy, worse at grazing angles, facing the
        // camera; a few the wrong way.
        let facing = if normal.dot(d) > 0.0 { -normal } else { normal };
        let cos = (-facing.dot(d)).max(0.2);
        let mut est = (facing + rng.normal_vec3(studio.normal_noise / cos)).try_normalize();
        if est.is_none_or(|e| e.dot(d) > 0.0) {
            est = Some(facing);
        }
        let mut est = est.unwrap_or(facing);
        if rng.f32() < studio.flipped_normals {
            est = -est;
        }
        Some((p, est, truth))
    };

    let mut seen: Vec<Seen> = Vec::with_capacity(wanted);
    let mut next_chunk = 0u64;
    let mut rounds = 0;
    while seen.len() < wanted {
        rounds += 1;
        // Cameras that see nothing after a few rounds will not (a surface too small for
        // the frame, or behind the floor): an error, not minutes of rays.
        if seen.is_empty() && rounds > 3 {
            return Err(empty());
        }
        if rounds > MAX_ROUNDS {
            break;
        }
        // Enough chunks for what is missing at the hit rate so far (at least 2 at first).
        let rate = if next_chunk == 0 {
            0.5
        } else {
            (seen.len() as f64 / (next_chunk as f64 * CHUNK as f64)).max(0.01)
        };
        let missing = wanted - seen.len();
        let chunks = ((missing as f64 / rate / CHUNK as f64).ceil() as u64).clamp(1, 4096);
        let batch: Vec<Vec<Seen>> = (next_chunk..next_chunk + chunks)
            .into_par_iter()
            .map(|c| {
                let mut rng = Rng::stream(key, 16 + c);
                (0..CHUNK).filter_map(|_| cast(&mut rng)).collect()
            })
            .collect();
        next_chunk += chunks;
        for b in batch {
            seen.extend(b);
        }
    }
    seen.truncate(wanted);
    let mut positions = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    for (p, nrm, t) in seen {
        positions.push(p);
        normals.push(nrm);
        truth.push(t);
    }
    // Strays: in the box around the actor, and in tight clusters near it.
    let mut rng = Rng::stream(key, 3);
    let around = bounds.expanded(settings.outlier_margin.max(0.05));
    let (lo, hi) = (around.min.as_dvec3(), around.max.as_dvec3());
    for _ in 0..strays {
        positions.push(rng.in_box(lo, hi.max(lo)).as_vec3());
        normals.push(rng.unit_vec3());
        truth.push(None);
    }
    let per = studio.cluster_points.max(1);
    for k in 0..clustered {
        if k % per == 0 {
            let c = rng.in_box(lo, hi.max(lo)).as_vec3();
            positions.push(c);
        } else {
            let c = positions[positions.len() - k % per];
            positions.push(c + rng.unit_vec3() * (studio.cluster_radius * rng.f32().cbrt()));
        }
        normals.push(rng.unit_vec3());
        truth.push(None);
    }
    Ok(FrameSample {
        cloud: PointCloud { positions, normals: Some(normals), colors: None },
        truth,
        hole_centers: hole_centers.to_vec(),
    })
}
