//! The capture folder: what `tessera capture` writes and every reader of a capture's ground
//! truth reads. A folder holds the scans (`frame.####.ply`, the pattern is free), the posed
//! true surfaces under `truth/` (same file names, one fixed topology), and `capture.json`
//! ([`CaptureInfo`]): the source, the frames, every setting, and where the clouds and the
//! truth are, relative to the folder.
//!
//! Files go through `tessera-io` (this crate touches no file itself); the description is
//! written whole or not at all.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tessera_core::{AnimatedMesh, FrameStamp};
use tessera_io::{FramePattern, IoError, read_mesh, read_text, write_atomic};

use crate::{AnimatedSource, CaptureSettings};

/// Name of the description written beside the clouds.
pub const INFO_FILE: &str = "capture.json";

/// The value of `format` in every capture description.
pub const FORMAT: &str = "tessera-capture";

/// What went wrong with a capture folder; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The description or a true surface could not be read or written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The description is not a tessera capture description.
    #[error("{path}: not a tessera capture description ({reason})")]
    NotACapture {
        /// The description.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The capture was made without ground truth.
    #[error("{path}: the capture has no ground truth (it was made with --no-truth)")]
    NoTruth {
        /// The description.
        path: PathBuf,
    },
    /// The true surfaces of two frames have different triangles.
    #[error("{path}: the true surface of frame {frame} changes topology")]
    TopologyChanges {
        /// The true surface's file.
        path: PathBuf,
        /// Its frame.
        frame: i64,
    },
}

/// The built-in actor's settings as written in a description.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ActorInfo {
    /// Grid spacing of the surface extraction, metres.
    pub resolution: f64,
    /// Height, metres.
    pub height: f64,
    /// Blend radius of the limbs, metres.
    pub blend_radius: f64,
    /// Skinning falloff, metres.
    pub skin_falloff: f64,
    /// Forward speed, metres per second.
    pub speed: f64,
    /// Gait cycle, seconds.
    pub cycle: f64,
}

/// `capture.json`: a capture's source, frames and settings, and where its files are. A field
/// missing from the file (one written by an older tessera) reads as its default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CaptureInfo {
    /// Always [`FORMAT`].
    pub format: String,
    /// Version of the description (1).
    pub version: u32,
    /// The source as given (`builtin:runner`, `clip.glb#walk`).
    pub source: String,
    /// The source's own name.
    pub source_name: String,
    /// The source's duration, seconds.
    pub source_duration: f64,
    /// Whether the source loops.
    pub source_periodic: bool,
    /// Capture rate, frames per second.
    pub fps: f64,
    /// The frame number at time 0.
    pub origin_frame: i64,
    /// The frames captured (sorted, each once; chunks of one capture add theirs).
    pub frames: Vec<i64>,
    /// Points per frame.
    pub points: usize,
    /// Positional noise, metres.
    pub noise: f64,
    /// Noise on the normals, radians.
    pub normal_noise: f64,
    /// Share of outliers.
    pub outliers: f64,
    /// How far outliers reach beyond the body, metres.
    pub outlier_margin: f64,
    /// Holes per frame.
    pub holes: usize,
    /// Radius of each hole, metres.
    pub hole_radius: f64,
    /// Whether the holes stay on the same part of the body.
    pub holes_follow_surface: bool,
    /// Seed of every random draw.
    pub seed: u64,
    /// Whether glTF clips loop.
    pub loop_clips: bool,
    /// The built-in actor's settings.
    pub actor: ActorInfo,
    /// The PLY encoding of the files (`binary_little_endian`, `ascii`).
    pub ply_format: String,
    /// The clouds' pattern, relative to the folder when inside it.
    pub clouds: String,
    /// The true surfaces' pattern, relative to the folder when inside it.
    pub truth: Option<String>,
    /// Vertices of the true surface.
    pub truth_vertices: usize,
    /// Triangles of the true surface.
    pub truth_triangles: usize,
}

/// An `f32` setting as the shortest decimal that reads back as it (0.002, not
/// 0.0020000000949949026).
fn short(x: f32) -> f64 {
    format!("{x}").parse::<f64>().unwrap_or(f64::from(x))
}

impl CaptureInfo {
    /// The description of a capture of `source` (given as `spec`) with `settings`, whose
    /// clouds and truth patterns are `clouds` and `truth` (relative to the folder).
    pub fn new(
        spec: &str,
        source: &dyn AnimatedSource,
        settings: &CaptureSettings,
        clouds: String,
        truth: Option<String>,
        ply_format: &str,
    ) -> CaptureInfo {
        let s = settings;
        CaptureInfo {
            format: FORMAT.to_string(),
            version: 1,
            source: spec.to_string(),
            source_name: source.name().to_string(),
            source_duration: short(source.duration()),
            source_periodic: source.is_periodic(),
            fps: s.fps,
            origin_frame: s.origin_frame,
            frames: s.frames.clone(),
            points: s.points,
            noise: short(s.noise),
            normal_noise: short(s.normal_noise),
            outliers: short(s.outliers),
            outlier_margin: short(s.outlier_margin),
            holes: s.holes,
            hole_radius: short(s.hole_radius),
            holes_follow_surface: s.holes_follow_surface,
            seed: s.seed,
            loop_clips: s.loop_clips,
            actor: ActorInfo {
                resolution: short(s.actor.resolution),
                height: short(s.actor.height),
                blend_radius: short(s.actor.blend_radius),
                skin_falloff: short(s.actor.skin_falloff),
                speed: short(s.actor.speed),
                cycle: short(s.actor.cycle),
            },
            ply_format: ply_format.to_string(),
            clouds,
            truth,
            truth_vertices: source.rest_mesh().positions.len(),
            truth_triangles: source.triangles().len(),
        }
    }

    /// The description as pretty JSON, ending with a newline.
    pub fn to_json(&self) -> String {
        // Through a JSON value, so that the keys come in the order serde_json gives maps.
        let mut text = serde_json::to_value(self)
            .and_then(|v| serde_json::to_string_pretty(&v))
            .unwrap_or_default();
        text.push('\n');
        text
    }

    /// Parses a description; `path` names it in the error.
    ///
    /// # Errors
    /// [`FolderError::NotACapture`] when the text is not JSON, lacks a field, or is another
    /// format.
    pub fn from_json(text: &str, path: &Path) -> Result<CaptureInfo, FolderError> {
        let not = |reason: String| FolderError::NotACapture { path: path.to_path_buf(), reason };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| not(format!("not JSON: {e}")))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(not(format!("its `format` is not \"{FORMAT}\"")));
        }
        serde_json::from_value(value).map_err(|e| not(e.to_string()))
    }

    /// The frame number and time of every captured frame.
    pub fn stamps(&self) -> Vec<FrameStamp> {
        self.frames
            .iter()
            .map(|&number| FrameStamp {
                number,
                time: (number - self.origin_frame) as f64 / self.fps,
            })
            .collect()
    }

    /// Whether `other` describes the same capture (every field equal but the frames), so that
    /// the two frame lists belong in one description.
    pub fn same_capture(&self, other: &CaptureInfo) -> bool {
        CaptureInfo { frames: Vec::new(), ..self.clone() }
            == CaptureInfo { frames: Vec::new(), ..other.clone() }
    }
}

/// The true surfaces' pattern for a clouds pattern: the same file names in a `truth` folder
/// beside them (`cap/frame.####.ply` gives `cap/truth/frame.####.ply`); `None` when the
/// pattern has no file name.
pub fn truth_beside(clouds: &str) -> Option<String> {
    let path = Path::new(clouds);
    let name = path.file_name()?;
    let dir = path.parent().unwrap_or(Path::new(""));
    Some(dir.join("truth").join(name).to_string_lossy().into_owned())
}

/// `pattern` relative to `dir` when it lies inside it, as a description stores it.
pub fn relative_to(pattern: &str, dir: &Path) -> String {
    Path::new(pattern)
        .strip_prefix(dir)
        .map(|r| r.to_string_lossy().into_owned())
        .unwrap_or_else(|_| pattern.to_string())
}

/// A capture folder and its description.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureFolder {
    /// The folder.
    pub dir: PathBuf,
    /// Its `capture.json`.
    pub info: CaptureInfo,
}

impl CaptureFolder {
    /// The description file of `dir`.
    pub fn info_path(dir: &Path) -> PathBuf {
        dir.join(INFO_FILE)
    }

    /// Reads the folder's description.
    ///
    /// # Errors
    /// [`FolderError::Io`] when `capture.json` cannot be read, [`FolderError::NotACapture`]
    /// when it is not a capture description.
    pub fn open(dir: &Path) -> Result<CaptureFolder, FolderError> {
        let path = Self::info_path(dir);
        let info = CaptureInfo::from_json(&read_text(&path)?, &path)?;
        Ok(CaptureFolder { dir: dir.to_path_buf(), info })
    }

    /// Reads the folder's description when it has one (`None` when `capture.json` is absent).
    ///
    /// # Errors
    /// As [`CaptureFolder::open`] for a description that is there but unreadable.
    pub fn open_if_any(dir: &Path) -> Result<Option<CaptureFolder>, FolderError> {
        if Self::info_path(dir).is_file() { Self::open(dir).map(Some) } else { Ok(None) }
    }

    /// Writes the description into the folder, whole or not at all. When the folder already
    /// describes the same capture (another chunk of a farm run: every field equal but the
    /// frames), the description lists the frames of both.
    ///
    /// # Errors
    /// [`FolderError::Io`] when it cannot be written.
    pub fn write(&self) -> Result<(), FolderError> {
        let mut info = self.info.clone();
        if let Ok(Some(old)) = Self::open_if_any(&self.dir)
            && old.info.same_capture(&info)
        {
            info.frames.extend(old.info.frames);
            info.frames.sort_unstable();
            info.frames.dedup();
        }
        write_atomic(&Self::info_path(&self.dir), info.to_json().as_bytes())?;
        Ok(())
    }

    /// A pattern of the description made into a path pattern under the folder.
    fn pattern(&self, relative: &str) -> Result<FramePattern, FolderError> {
        Ok(FramePattern::parse(&self.dir.join(relative).to_string_lossy())?)
    }

    /// The clouds' pattern.
    ///
    /// # Errors
    /// [`FolderError::Io`] when the description's pattern has no frame token.
    pub fn clouds(&self) -> Result<FramePattern, FolderError> {
        self.pattern(&self.info.clouds)
    }

    /// The true surfaces' pattern.
    ///
    /// # Errors
    /// [`FolderError::NoTruth`] for a capture without ground truth.
    pub fn truth_pattern(&self) -> Result<FramePattern, FolderError> {
        match &self.info.truth {
            Some(truth) => self.pattern(truth),
            None => Err(FolderError::NoTruth { path: Self::info_path(&self.dir) }),
        }
    }

    /// The true surfaces of `frames`, read from `truth/`.
    ///
    /// # Errors
    /// [`FolderError::NoTruth`] without ground truth, [`FolderError::Io`] for a missing or
    /// broken file, [`FolderError::TopologyChanges`] when the triangles differ between
    /// frames.
    pub fn truth(&self, frames: &[FrameStamp]) -> Result<AnimatedMesh, FolderError> {
        let pattern = self.truth_pattern()?;
        let mut anim = AnimatedMesh::default();
        for s in frames {
            let path = pattern.path(s.number);
            let mesh = read_mesh(&path)?;
            if anim.triangles.is_empty() {
                anim.triangles = mesh.triangles;
            } else if mesh.triangles != anim.triangles {
                return Err(FolderError::TopologyChanges { path, frame: s.number });
            }
            anim.stamps.push(*s);
            anim.frames.push(mesh.positions);
        }
        Ok(anim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ActorSettings, Motion, ProceduralActor};

    #[test]
    fn a_description_round_trips_and_chunks_merge_their_frames() {
        let settings = CaptureSettings { frames: vec![3, 4], ..Default::default() };
        let actor = ProceduralActor::new(
            Motion::Run,
            &ActorSettings { resolution: 0.04, ..Default::default() },
        )
        .unwrap();
        let info = CaptureInfo::new(
            "builtin:runner",
            &actor,
            &settings,
            "frame.####.ply".into(),
            truth_beside("frame.####.ply"),
            "binary_little_endian",
        );
        assert_eq!(info.truth.as_deref(), Some("truth/frame.####.ply"));
        assert_eq!(info.noise, 0.002, "f32 settings are written as their shortest decimal");
        let path = Path::new("cap/capture.json");
        assert_eq!(CaptureInfo::from_json(&info.to_json(), path).unwrap(), info);
        let err = CaptureInfo::from_json("{\"format\": \"other\"}", path).unwrap_err();
        assert!(err.to_string().starts_with("cap/capture.json: not a tessera capture"), "{err}");
        assert!(CaptureInfo::from_json("[", path).is_err());

        let dir = tempfile::tempdir().unwrap();
        let folder = CaptureFolder { dir: dir.path().to_path_buf(), info: info.clone() };
        folder.write().unwrap();
        let chunk = CaptureInfo { frames: vec![1, 4, 9], ..info.clone() };
        CaptureFolder { dir: dir.path().to_path_buf(), info: chunk }.write().unwrap();
        assert_eq!(CaptureFolder::open(dir.path()).unwrap().info.frames, [1, 3, 4, 9]);
        // Another capture into the same folder replaces the description.
        let other = CaptureInfo { seed: 99, frames: vec![2], ..info };
        CaptureFolder { dir: dir.path().to_path_buf(), info: other }.write().unwrap();
        assert_eq!(CaptureFolder::open(dir.path()).unwrap().info.frames, [2]);
        assert!(CaptureFolder::open_if_any(&dir.path().join("none")).unwrap().is_none());
        assert_eq!(relative_to("/a/b/frame.####.ply", Path::new("/a")), "b/frame.####.ply");
        assert_eq!(relative_to("/c/frame.####.ply", Path::new("/a")), "/c/frame.####.ply");
    }
}
