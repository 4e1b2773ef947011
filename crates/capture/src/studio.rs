//! The studio: captures a source frame by frame, with its ground truth.

use glam::Vec3;
use tessera_core::{
    AnimatedMesh, CaptureFrame, CaptureSequence, CellTracks, FrameGeometry, FrameStamp, PointCloud,
    SurfacePoint, TriMesh,
};

use crate::multiview::scan_multiview;
use crate::sampler::{SurfaceSampler, fixed_hole_centers, frame_hole_centers, sample_frame};
use crate::settings::StudioKind;
use crate::{AnimatedSource, CaptureError, CaptureSettings};

/// One captured frame and its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameCapture {
    /// Frame number and time.
    pub stamp: FrameStamp,
    /// The scan: points with unit normals.
    pub cloud: PointCloud,
    /// For each point, the surface point it was drawn at (`None` for outliers); evaluate it on
    /// `surface` to measure the noise.
    pub truth: Vec<Option<SurfacePoint>>,
    /// The posed reference surface of this frame (the source's fixed topology).
    pub surface: TriMesh,
    /// Centres of the holes of this frame, metres.
    pub hole_centers: Vec<Vec3>,
}

/// Captures frame number `frame` of `source`: poses the surface at the frame's time and scans
/// it with the scanner `settings.studio` names (the ideal one, [`sample_frame`], or the
/// multi-view studio, [`scan_multiview`]).
pub fn capture_frame<S: AnimatedSource + ?Sized>(
    source: &S,
    frame: i64,
    settings: &CaptureSettings,
) -> Result<FrameCapture, CaptureError> {
    settings.validate_sampling()?;
    let stamp = settings.stamp(frame);
    let surface = source.mesh(stamp.time as f32)?;
    if surface.triangles.is_empty() || surface.area() <= 0.0 {
        return Err(CaptureError::EmptySurface {
            source_name: source.name().to_string(),
            frame,
            time: stamp.time,
        });
    }
    let fixed = if settings.holes_follow_surface && settings.holes > 0 {
        Some(fixed_hole_centers(source.rest_mesh(), settings)?)
    } else {
        None
    };
    let sample = match settings.studio.kind {
        StudioKind::Ideal => sample_frame(&surface, frame, settings, fixed.as_deref())?,
        StudioKind::Multiview => {
            let sampler = SurfaceSampler::new(&surface)?;
            let holes = frame_hole_centers(&sampler, frame, settings, fixed.as_deref());
            scan_multiview(&surface, frame, settings, &holes)?
        }
    };
    Ok(FrameCapture {
        stamp,
        cloud: sample.cloud,
        truth: sample.truth,
        surface,
        hole_centers: sample.hole_centers,
    })
}

/// A whole capture held in memory: the frames, the reference surfaces and the true surface
/// point of every sample. For long or dense captures, call [`capture_frame`] per frame and
/// write each one out instead.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// The captured frames, as later stages read them.
    pub sequence: CaptureSequence,
    /// The posed reference surfaces of every frame (fixed topology).
    pub truth: AnimatedMesh,
    /// Per frame, per point, the surface point it was drawn at (`None` for outliers).
    pub samples: Vec<Vec<Option<SurfacePoint>>>,
}

/// Captures every frame of `settings.frames`, calling `progress(done, total)` after each.
pub fn capture<S: AnimatedSource + ?Sized>(
    source: &S,
    settings: &CaptureSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Capture, CaptureError> {
    settings.validate()?;
    let total = settings.frames.len();
    let mut sequence = CaptureSequence { fps: settings.fps, frames: Vec::with_capacity(total) };
    let mut truth = AnimatedMesh {
        triangles: source.triangles().to_vec(),
        stamps: Vec::with_capacity(total),
        frames: Vec::with_capacity(total),
    };
    let mut samples = Vec::with_capacity(total);
    for (i, &frame) in settings.frames.iter().enumerate() {
        let f = capture_frame(source, frame, settings)?;
        sequence
            .frames
            .push(CaptureFrame { stamp: f.stamp, geometry: FrameGeometry::Points(f.cloud) });
        truth.stamps.push(f.stamp);
        truth.frames.push(f.surface.positions);
        samples.push(f.truth);
        progress(i + 1, total);
    }
    Ok(Capture { sequence, truth, samples })
}

/// The posed reference surfaces at every frame of `settings.frames`, without scanning.
pub fn ground_truth<S: AnimatedSource + ?Sized>(
    source: &S,
    settings: &CaptureSettings,
) -> Result<AnimatedMesh, CaptureError> {
    settings.validate()?;
    let mut truth = AnimatedMesh {
        triangles: source.triangles().to_vec(),
        stamps: settings.stamps(),
        frames: Vec::with_capacity(settings.frames.len()),
    };
    for stamp in &truth.stamps {
        truth.frames.push(source.mesh(stamp.time as f32)?.positions);
    }
    Ok(truth)
}

/// Ground-truth cell kinematics: for points given at time `t0` (seconds; for example cell
/// centroids of a tessellation of the surface at that time), a rigid pose per point per frame
/// of `settings.frames` following the source's motion, each mapping the point's `t0` position
/// to its position at that frame. Lets simulation and effects run without tracking.
pub fn cell_tracks<S: AnimatedSource + ?Sized>(
    source: &S,
    points: &[Vec3],
    t0: f64,
    settings: &CaptureSettings,
) -> Result<CellTracks, CaptureError> {
    settings.validate()?;
    if !t0.is_finite() {
        return Err(CaptureError::InvalidSetting {
            name: "t0",
            value: format!("{t0}"),
            reason: "the reference time must be finite",
        });
    }
    let stamps = settings.stamps();
    let times: Vec<f32> = stamps.iter().map(|s| s.time as f32).collect();
    let poses = source.point_poses(points, t0 as f32, &times)?;
    Ok(CellTracks { cell_count: points.len(), fps: settings.fps, stamps, poses })
}
