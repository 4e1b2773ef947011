//! The capture stage: the input (a virtual capture of a source, or a pattern of frame files:
//! clouds with or without normals, or meshes) and each frame's oriented cloud. Clouds are not
//! cached: the CVT stage captures a frame when it has to tessellate it, and the tracking when
//! it builds the template.

use std::cell::OnceCell;

use std::path::Path;
use tessera_capture::{
    AnimatedSource, CaptureSettings, SourceSpec, capture_frame, check_frames, open_source,
};

use tessera_core::glam::Vec3;
use tessera_core::{FrameGeometry, PointCloud, Rng, TriMesh};
use tessera_io::FramePattern;
use tessera_surface::{NormalSettings, OutlierSettings, clutter, estimate_normals};

use crate::PipelineError;
use crate::scene::InputSection;

/// What the scene's input names.
pub(crate) enum InputKind {
    /// A capture source (`builtin:runner`, a glTF clip).
    Source(String),
    /// A frame pattern of cloud files.
    Pattern(FramePattern),
}

/// An opened input.
pub(crate) enum Input {
    Source(Box<dyn AnimatedSource>),
    Pattern(FramePattern),
}

/// The input of a run, opened when a frame is first needed.
pub(crate) struct Capture {
    /// What the scene names.
    pub kind: InputKind,
    /// The capture settings of the whole shot.
    pub settings: CaptureSettings,
    opened: OnceCell<Input>,
}

impl Capture {
    /// The capture of the scene's `input`.
    ///
    /// # Errors
    /// An input with neither a source nor a pattern, or a pattern that does not parse.
    pub(crate) fn new(
        input: &InputSection,
        settings: CaptureSettings,
    ) -> Result<Capture, PipelineError> {
        let kind = match (&input.source, &input.pattern) {
            (Some(s), _) => InputKind::Source(s.clone()),
            (None, Some(p)) => InputKind::Pattern(
                FramePattern::parse(p).map_err(|e| PipelineError::Options(e.to_string()))?,
            ),
            (None, None) => {
                return Err(PipelineError::Options("the scene has no input".into()));
            }
        };
        Ok(Capture { kind, settings, opened: OnceCell::new() })
    }

    /// The opened input (opened on the first call).
    ///
    /// # Errors
    /// A source that does not parse or cannot be opened.
    pub(crate) fn input(&self) -> Result<&Input, PipelineError> {
        if let Some(input) = self.opened.get() {
            return Ok(input);
        }
        let input = match &self.kind {
            InputKind::Source(s) => {
                let spec = SourceSpec::parse(s)
                    .map_err(|e| PipelineError::Capture { frame: 0, source: e })?;
                let source = open_source(&spec, &self.settings)
                    .map_err(|e| PipelineError::Capture { frame: 0, source: e })?;
                // A mesh sequence holds only its own frames: say so before any is captured.
                check_frames(source.as_ref(), &self.settings)
                    .map_err(|e| PipelineError::Capture { frame: 0, source: e })?;
                Input::Source(source)
            }
            InputKind::Pattern(p) => Input::Pattern(p.clone()),
        };
        Ok(self.opened.get_or_init(|| input))
    }
}

/// The oriented cloud of `frame`: captured from a source, or read from the pattern's file
/// ([`read_oriented_frame`], with its warning when the file was not an oriented cloud).
///
/// # Errors
/// A failing capture, an unreadable file, or a frame that cannot be made an oriented cloud.
pub(crate) fn frame_cloud(
    input: &Input,
    capture: &CaptureSettings,
    frame: i64,
) -> Result<(PointCloud, Option<String>), PipelineError> {
    match input {
        Input::Source(source) => {
            let cloud = capture_frame(source.as_ref(), frame, capture)
                .map_err(|e| PipelineError::Capture { frame, source: e })?
                .cloud;
            Ok(without_clutter(cloud, &format!("frame {frame}")))
        }
        Input::Pattern(p) => {
            let path = p.path(frame);
            let seed = capture.seed.wrapping_add(frame as u64);
            read_oriented_frame(&path, capture.points, seed)
        }
    }
}

/// Reads one captured frame as a capture stage delivers it and makes it the oriented cloud
/// the CVT and tracking take, without stray points or a floor ([`without_clutter`]), with a
/// warning saying what was done when it was not one:
///
/// - a cloud with normals is taken as it is;
/// - a cloud without normals gets normals estimated and consistently oriented
///   (tessera-surface's `estimate_normals`);
/// - a mesh (any file with faces: OBJ, PLY, OFF, glTF) is sampled, `points` points
///   area-uniform (seeded by `seed`), after welding the vertices split along seams; a closed,
///   consistently wound mesh gives each sample its triangle's outward normal, an open or
///   non-manifold one (holes under the feet, scanned edges shared by three triangles) has
///   normals estimated from the samples, and the reconstruction makes it whole.
///
/// # Errors
/// An unreadable file, an empty mesh or cloud, a mesh without area, or a cloud whose normals
/// cannot be estimated (too few points, points on a line or a plane): bad input.
pub fn read_oriented_frame(
    path: &Path,
    points: usize,
    seed: u64,
) -> Result<(PointCloud, Option<String>), PipelineError> {
    let (cloud, note) = read_frame_as_cloud(path, points, seed)?;
    let (cloud, clutter) = without_clutter(cloud, &path.display().to_string());
    let note = match (note, clutter) {
        (Some(a), Some(b)) => Some(format!("{a}; {b}")),
        (a, b) => a.or(b),
    };
    Ok((cloud, note))
}

/// `cloud` without what a scan holds besides its subject (stray points, the floor under it:
/// tessera-surface's [`clutter`]), and a note saying what was left out of `what`, if anything.
/// The reconstruction would leave them out too; the tracking's surface observations must not
/// see them either.
pub fn without_clutter(cloud: PointCloud, what: &str) -> (PointCloud, Option<String>) {
    let found = clutter(&cloud.positions, &OutlierSettings::default());
    if found.count() == 0 {
        return (cloud, None);
    }
    let note = format!("{what}: {}", found.warnings().join("; "));
    (found.apply(&cloud), Some(note))
}

/// [`read_oriented_frame`] before the clutter is left out.
fn read_frame_as_cloud(
    path: &Path,
    points: usize,
    seed: u64,
) -> Result<(PointCloud, Option<String>), PipelineError> {
    let bad = |what: String| PipelineError::Options(format!("{}: {what}", path.display()));
    match tessera_io::read_frame_geometry(path)? {
        FrameGeometry::Points(cloud) if cloud.normals.is_some() => Ok((cloud, None)),
        FrameGeometry::Points(cloud) => {
            if cloud.is_empty() {
                return Err(bad("the cloud has no points".into()));
            }
            let cloud = with_estimated_normals(cloud.positions).map_err(bad)?;
            let note = format!(
                "{}: the cloud has no normals; they were estimated and oriented",
                path.display()
            );
            Ok((cloud, Some(note)))
        }
        FrameGeometry::Mesh(mesh) => {
            let (welded, _) = mesh.merge_by_position(1e-6);
            if is_closed_solid(&welded) {
                let (positions, normals) = sample_mesh(&welded, points.max(1), seed)
                    .ok_or_else(|| bad("the mesh has no triangle with an area".into()))?;
                let outward = if welded.signed_volume() > 0.0 { 1.0 } else { -1.0 };
                let normals = normals.into_iter().map(|n| n * outward).collect();
                Ok((PointCloud { positions, normals: Some(normals), colors: None }, None))
            } else {
                let cloud = open_mesh_cloud(&welded, points, seed).map_err(bad)?;
                let note = format!(
                    "{}: the mesh is open or not manifold; {points} points sampled on it, their \
                     normals estimated, and the surface rebuilt from them",
                    path.display()
                );
                Ok((cloud, Some(note)))
            }
        }
    }
}

/// Whether a (welded) mesh bounds a solid the CVT can clip to as it is: watertight (closed,
/// every edge between two triangles) with a non-zero volume.
pub fn is_closed_solid(mesh: &TriMesh) -> bool {
    let volume = mesh.signed_volume();
    mesh.topology().is_watertight() && volume.is_finite() && volume != 0.0
}

/// An open or non-manifold mesh (holes under the feet, scanned edges shared by three
/// triangles, parts that do not join) as an oriented cloud the surface reconstruction makes
/// whole: `points` points area-uniform on it (seeded by `seed`), their normals estimated and
/// consistently oriented rather than taken from the triangles' windings, which such meshes
/// seldom agree on.
///
/// # Errors
/// A mesh without area, or samples whose normals cannot be estimated (on a line or a plane),
/// as a message.
pub fn open_mesh_cloud(mesh: &TriMesh, points: usize, seed: u64) -> Result<PointCloud, String> {
    let (positions, _) = sample_mesh(mesh, points.max(1), seed)
        .ok_or_else(|| "the mesh has no triangle with an area".to_string())?;
    with_estimated_normals(positions)
}

/// The cloud of `positions` with normals estimated and oriented.
fn with_estimated_normals(positions: Vec<Vec3>) -> Result<PointCloud, String> {
    let estimated =
        estimate_normals(&positions, &NormalSettings::default()).map_err(|e| e.to_string())?;
    Ok(PointCloud { positions, normals: Some(estimated.normals), colors: None })
}

/// `count` points area-uniform on `mesh` and the unit normal of each one's triangle (by its
/// winding); `None` when no triangle has an area.
fn sample_mesh(mesh: &TriMesh, count: usize, seed: u64) -> Option<(Vec<Vec3>, Vec<Vec3>)> {
    let corner = |t: &[u32; 3], k: usize| mesh.positions.get(t[k] as usize).copied();
    let mut cdf = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for t in &mesh.triangles {
        let area = match (corner(t, 0), corner(t, 1), corner(t, 2)) {
            (Some(a), Some(b), Some(c)) => 0.5 * f64::from((b - a).cross(c - a).length()),
            _ => 0.0,
        };
        total += if area.is_finite() { area } else { 0.0 };
        cdf.push(total);
    }
    if total <= 0.0 || !total.is_finite() {
        return None;
    }
    let mut rng = Rng::new(seed);
    let (mut positions, mut normals) = (Vec::with_capacity(count), Vec::with_capacity(count));
    for _ in 0..count {
        let u = rng.f64() * total;
        let i = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
        let t = &mesh.triangles[i];
        let (Some(a), Some(b), Some(c)) = (corner(t, 0), corner(t, 1), corner(t, 2)) else {
            continue;
        };
        let (mut r1, mut r2) = (rng.f32(), rng.f32());
        if r1 + r2 > 1.0 {
            (r1, r2) = (1.0 - r1, 1.0 - r2);
        }
        positions.push(a + (b - a) * r1 + (c - a) * r2);
        normals.push((b - a).cross(c - a).normalize_or_zero());
    }
    Some((positions, normals))
}
