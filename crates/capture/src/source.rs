//! Animated sources: anything with a closed surface of fixed topology that moves over time.
//!
//! [`AnimatedSource`] is the one interface the studio samples; the procedural actor and glTF
//! clips implement it; [`crate::spec`] names and opens them.

use glam::{Mat3, Mat4, Quat, Vec3};
use rayon::prelude::*;
use tessera_core::{RigidPose, TriMesh};

use crate::actor::ProceduralActor;
use crate::truth::SurfaceLocator;
use crate::{CaptureError, CaptureSettings, Motion};

/// A moving closed surface with a fixed topology, and the motion of the space around it.
///
/// Times are seconds from the start of the motion. Implementations must be deterministic: the
/// same time gives the same positions bit for bit, whatever the thread count.
pub trait AnimatedSource: Send + Sync {
    /// A name for messages and metadata (`builtin:runner`, `CesiumMan.glb#0`).
    fn name(&self) -> &str;

    /// Length of the motion, seconds: the clip's duration, or one cycle of a periodic motion
    /// (0 for a still source).
    fn duration(&self) -> f32;

    /// Whether the motion repeats with period [`duration`](AnimatedSource::duration), so that
    /// any time is meaningful. Clips that do not repeat hold their last pose.
    fn is_periodic(&self) -> bool;

    /// The times the source can be posed at, seconds, first and last; `None` (the default):
    /// any time (periodic motions, and clips that hold their ends). A mesh sequence is only
    /// defined between its first and last files.
    fn time_range(&self) -> Option<(f32, f32)> {
        None
    }

    /// The surface in its rest pose: the fixed triangle list and the rest positions that
    /// [`vertex_transforms`](AnimatedSource::vertex_transforms) act on.
    fn rest_mesh(&self) -> &TriMesh;

    /// The fixed triangles (those of the rest mesh).
    fn triangles(&self) -> &[[u32; 3]] {
        &self.rest_mesh().triangles
    }

    /// Vertex positions at time `t`, one per rest vertex.
    fn positions(&self, t: f32) -> Result<Vec<Vec3>, CaptureError>;

    /// Per-vertex rest-to-posed transforms at time `t`: `positions(t)[v]` is
    /// `transforms[v].transform_point3(rest[v])`.
    fn vertex_transforms(&self, t: f32) -> Result<Vec<Mat4>, CaptureError>;

    /// Rigid poses carrying points given at time `t0` (anywhere near or inside the surface)
    /// along the source's motion to each of `times`, frame-major
    /// (`poses[f * points.len() + i]`); each pose maps the point's `t0` position to its
    /// position at that time. The default follows the vertex transforms of the closest point
    /// of the surface at `t0` (blended with its barycentric weights), with the rotation taken
    /// by polar decomposition.
    fn point_poses(
        &self,
        points: &[Vec3],
        t0: f32,
        times: &[f32],
    ) -> Result<Vec<RigidPose>, CaptureError> {
        surface_point_poses(self, points, t0, times)
    }

    /// The posed surface at time `t`, checked (finite coordinates, one position per vertex).
    fn mesh(&self, t: f32) -> Result<TriMesh, CaptureError> {
        let positions = self.positions(t)?;
        let expected = self.rest_mesh().positions.len();
        if positions.len() != expected {
            return Err(CaptureError::VertexCountChanged {
                source_name: self.name().to_string(),
                what: "positions",
                time: t,
                expected,
                found: positions.len(),
            });
        }
        let mesh = TriMesh { positions, triangles: self.triangles().to_vec() };
        mesh.validate().map_err(|cause| CaptureError::Geometry {
            source_name: self.name().to_string(),
            time: t,
            cause,
        })?;
        Ok(mesh)
    }
}

impl AnimatedSource for ProceduralActor {
    fn name(&self) -> &str {
        ProceduralActor::name(self)
    }

    fn duration(&self) -> f32 {
        if self.motion() == Motion::Rest { 0.0 } else { self.settings().cycle }
    }

    fn is_periodic(&self) -> bool {
        true
    }

    fn rest_mesh(&self) -> &TriMesh {
        ProceduralActor::rest_mesh(self)
    }

    fn positions(&self, t: f32) -> Result<Vec<Vec3>, CaptureError> {
        check_time(self, t)?;
        Ok(self.skinned_positions(t))
    }

    fn vertex_transforms(&self, t: f32) -> Result<Vec<Mat4>, CaptureError> {
        check_time(self, t)?;
        Ok(self.skinned_transforms(t))
    }

    fn point_poses(
        &self,
        points: &[Vec3],
        t0: f32,
        times: &[f32],
    ) -> Result<Vec<RigidPose>, CaptureError> {
        check_time(self, t0)?;
        for &t in times {
            check_time(self, t)?;
        }
        self.carry_points(points, t0, times)
    }
}

fn check_time(source: &(impl AnimatedSource + ?Sized), t: f32) -> Result<(), CaptureError> {
    if t.is_finite() {
        Ok(())
    } else {
        Err(CaptureError::InvalidSetting {
            name: "time",
            value: format!("{t} (source {})", source.name()),
            reason: "must be finite",
        })
    }
}

/// The frames of `source`'s [`time_range`](AnimatedSource::time_range) at the capture rate
/// of `settings`, first and last; `None` for a source defined at any time.
pub fn source_frames(
    source: &(impl AnimatedSource + ?Sized),
    settings: &CaptureSettings,
) -> Option<(i64, i64)> {
    let (a, b) = source.time_range()?;
    let frame = |t: f32| settings.origin_frame as f64 + f64::from(t) * settings.fps;
    // The times are f32: a frame within a thousandth of one counts as that frame.
    Some(((frame(a) - 1e-3).ceil() as i64, (frame(b) + 1e-3).floor() as i64))
}

/// Checks that every frame of `settings` lies where `source` is defined, before anything is
/// captured.
///
/// # Errors
/// [`CaptureError::FramesOutsideSource`] naming the first few frames outside.
pub fn check_frames(
    source: &(impl AnimatedSource + ?Sized),
    settings: &CaptureSettings,
) -> Result<(), CaptureError> {
    let Some((first, last)) = source_frames(source, settings) else { return Ok(()) };
    let outside: Vec<i64> =
        settings.frames.iter().copied().filter(|f| *f < first || *f > last).collect();
    if outside.is_empty() {
        return Ok(());
    }
    let mut frames: Vec<String> = outside.iter().take(5).map(i64::to_string).collect();
    if outside.len() > 5 {
        frames.push(format!("... ({} in all)", outside.len()));
    }
    Err(CaptureError::FramesOutsideSource {
        source_name: source.name().to_string(),
        frames: frames.join(", "),
        first,
        last,
    })
}

/// The default [`AnimatedSource::point_poses`]: each point follows the closest point of the
/// surface at `t0`.
pub fn surface_point_poses<S: AnimatedSource + ?Sized>(
    source: &S,
    points: &[Vec3],
    t0: f32,
    times: &[f32],
) -> Result<Vec<RigidPose>, CaptureError> {
    if let Some(i) = points.iter().position(|p| !p.is_finite()) {
        return Err(CaptureError::NonFinitePoint {
            what: "cell point",
            index: i,
            value: format!("{:?}", points[i]),
        });
    }
    let mesh0 = source.mesh(t0)?;
    let locator = SurfaceLocator::new(&mesh0)?;
    let anchors = locator.closest_many(points)?;
    // Vertices whose transform cannot be inverted (zero scale) do not take part.
    let m0_inv: Vec<Option<Mat4>> = transforms_checked(source, t0)?
        .iter()
        .map(|m| {
            let det = m.determinant();
            (det.is_finite() && det.abs() > 1e-12).then(|| m.inverse())
        })
        .collect();
    let n = points.len();
    let mut poses = vec![RigidPose::IDENTITY; n * times.len()];
    for (f, &t) in times.iter().enumerate() {
        let mt = transforms_checked(source, t)?;
        let frame: Vec<RigidPose> = anchors
            .par_iter()
            .zip(points.par_iter())
            .map(|(anchor, &p0)| {
                let tri = mesh0.triangles[anchor.surface.triangle as usize];
                let mut blend = Mat4::ZERO;
                let mut total = 0.0;
                for (&v, &w) in tri.iter().zip(&anchor.surface.barycentric) {
                    if let Some(inv) = m0_inv[v as usize] {
                        blend += (mt[v as usize] * inv) * w;
                        total += w;
                    }
                }
                if total <= 0.0 {
                    return RigidPose::IDENTITY;
                }
                let blend = blend * (1.0 / total);
                let p = blend.transform_point3(p0);
                let rotation = rotation_of(Mat3::from_mat4(blend));
                RigidPose::new(p - rotation * p0, rotation)
            })
            .collect();
        poses[f * n..(f + 1) * n].copy_from_slice(&frame);
    }
    Ok(poses)
}

fn transforms_checked<S: AnimatedSource + ?Sized>(
    source: &S,
    t: f32,
) -> Result<Vec<Mat4>, CaptureError> {
    let m = source.vertex_transforms(t)?;
    let expected = source.rest_mesh().positions.len();
    if m.len() != expected {
        return Err(CaptureError::VertexCountChanged {
            source_name: source.name().to_string(),
            what: "transforms",
            time: t,
            expected,
            found: m.len(),
        });
    }
    Ok(m)
}

/// The rotation of a linear map by polar decomposition (the orthogonal factor, by Higham's
/// averaging iteration), or the identity when the map is singular or reflects.
pub fn rotation_of(m: Mat3) -> Quat {
    let det = m.determinant();
    if !det.is_finite() || det <= 1e-12 {
        return Quat::IDENTITY;
    }
    let mut r = m;
    for _ in 0..30 {
        let inv_t = r.inverse().transpose();
        let next = (r + inv_t) * 0.5;
        let change = (next - r).abs_diff_eq(Mat3::ZERO, 1e-7);
        r = next;
        if change {
            break;
        }
    }
    let q = Quat::from_mat3(&r).normalize();
    if q.is_finite() { q } else { Quat::IDENTITY }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polar_decomposition_recovers_the_rotation() {
        let q = Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 0.7);
        let stretch = Mat3::from_diagonal(Vec3::new(1.3, 0.8, 1.1));
        // R * S with S symmetric positive definite.
        let sym = Mat3::from_quat(Quat::from_rotation_y(0.4));
        let s = sym * stretch * sym.transpose();
        let m = Mat3::from_quat(q) * s;
        let r = rotation_of(m);
        assert!(r.angle_between(q) < 1e-4, "{}", r.angle_between(q));
        assert_eq!(rotation_of(Mat3::ZERO), Quat::IDENTITY);
        assert_eq!(rotation_of(Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0))), Quat::IDENTITY);
    }
}
