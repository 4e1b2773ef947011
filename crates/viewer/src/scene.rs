//! What the viewer opens: a pipeline scene file, the built-in runner, a tessellation with its
//! track file, a folder holding them, or a viewer scene file naming one of those plus the
//! run's settings.
//!
//! **Pipeline scene files** (the TOML file of `tessera run`, [`tessera_pipeline::Scene`], e.g.
//! `assets/demo.toml`; told apart by their `[input]` table) are opened through the pipeline:
//! [`Scene::load_shot_with`] runs its capture, CVT and tracking stages (each cached on disk,
//! so a second opening reads them back) and reports the pipeline's progress events; the
//! scene's `[simulation]` and `[[effects]]` become the live settings
//! ([`crate::pipeline::live_settings`]). [`Scene::save`] writes the edited settings back into
//! the file's `[simulation]` and `[[effects]]`, keeping every other table as written, through
//! a temporary file and a rename; [`Scene::export`] runs the pipeline's simulation and export
//! of the edited settings into the scene's output folder. Errors in a pipeline scene are the
//! pipeline's, naming the key and its line. Relative paths in a pipeline scene are relative to
//! the working directory, as for `tessera run`.
//!
//! **Viewer scene files** are the viewer's own small format: a `[scene]` table saying where
//! the shot comes from, then the settings of [`crate::settings`] (`[sim]`,
//! `[effects.NAME]`):
//!
//! ```toml
//! [scene]
//! source = "builtin"      # or "files"
//! cells = 5000            # builtin: cells of the runner
//! duration = 2.5          # builtin: seconds of tracks
//! pendulum = true         # builtin: the pendulum prop
//! # tracks = "run.tracks"            # files: a track file (`tessera track --out`)
//! # tessellation = "run.template.ply" # files: its template (default: beside the tracks)
//!
//! [effects.erosion]
//! enabled = true
//! speed = 0.2
//! ```
//!
//! Relative paths in a viewer scene are taken from the scene file's folder.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use tessera_pipeline::{Progress, RunOptions, RunReport};

use crate::ViewerError;
use crate::live::{BuiltinSettings, LiveSettings, Shot};
use crate::settings::{settings_from_table, settings_table};

/// The progress callback of the pipeline's runs: return `ControlFlow::Break(())` to stop.
pub type ProgressCallback<'a> = &'a mut dyn FnMut(&Progress) -> ControlFlow<()>;

/// A pipeline scene file, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineSource {
    /// The scene as read (its `[simulation]` and `[[effects]]` as in the file: the viewer's
    /// edits are [`Scene::settings`]).
    pub scene: tessera_pipeline::Scene,
    /// The file's text as read: saving keeps its other tables (and their comments).
    pub text: String,
}

/// Where a shot comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneSource {
    /// The built-in runner ([`Shot::builtin_runner`]).
    Builtin(BuiltinSettings),
    /// A template tessellation (PLY, `tessera-io`'s tessellation layout) and its track file.
    Files {
        /// The tessellation PLY.
        tessellation: PathBuf,
        /// The track file.
        tracks: PathBuf,
    },
    /// A pipeline scene file ([`Scene::path`] names it).
    Pipeline(Box<PipelineSource>),
}

impl Default for SceneSource {
    fn default() -> Self {
        SceneSource::Builtin(BuiltinSettings::default())
    }
}

/// A scene: where the shot comes from and the run's settings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// The shot's source.
    pub source: SceneSource,
    /// The simulation and effect settings.
    pub settings: LiveSettings,
    /// The scene file it was read from, if any (where "save" writes by default).
    pub path: Option<PathBuf>,
}

fn scene_error(path: &Path, reason: impl Into<String>) -> ViewerError {
    ViewerError::Scene { path: path.to_owned(), reason: reason.into() }
}

/// `run.tracks` -> `run.template.ply`, as `tessera track` writes them.
pub fn template_beside(tracks: &Path) -> PathBuf {
    let stem = tracks.file_stem().map_or_else(|| "track".into(), |s| s.to_string_lossy());
    tracks.with_file_name(format!("{stem}.template.ply"))
}

impl Scene {
    /// Opens `path`: a pipeline or viewer scene file (`.toml`), a track file (its template
    /// beside it), or a folder holding one track file (and its template). Nothing is run yet:
    /// [`Scene::load_shot`] does that.
    ///
    /// # Errors
    /// [`ViewerError::Scene`] when the path is none of these or a viewer scene file is
    /// malformed; [`ViewerError::Pipeline`] naming the key and line of a bad pipeline scene.
    pub fn open(path: &Path) -> Result<Scene, ViewerError> {
        if path.is_dir() {
            let entries = std::fs::read_dir(path).map_err(|e| scene_error(path, e.to_string()))?;
            let mut tracks: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "tracks"))
                .collect();
            tracks.sort();
            let Some(first) = tracks.first() else {
                return Err(scene_error(
                    path,
                    "the folder holds no track file (*.tracks); pass a scene file, a track \
                     file, or a folder written by `tessera track`",
                ));
            };
            let tessellation = template_beside(first);
            return Ok(Scene {
                source: SceneSource::Files { tessellation, tracks: first.clone() },
                ..Scene::default()
            });
        }
        match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => {
                let text =
                    std::fs::read_to_string(path).map_err(|e| scene_error(path, e.to_string()))?;
                if crate::pipeline::is_pipeline_scene(&text) {
                    Scene::from_pipeline_text(text, path)
                } else {
                    Scene::from_toml(&text, path)
                }
            }
            Some("tracks") => Ok(Scene {
                source: SceneSource::Files {
                    tessellation: template_beside(path),
                    tracks: path.to_owned(),
                },
                ..Scene::default()
            }),
            _ => Err(scene_error(
                path,
                "expected a scene file (.toml), a track file (.tracks) or a folder",
            )),
        }
    }

    /// Reads a scene file's text; `path` names it in errors and anchors relative paths.
    ///
    /// # Errors
    /// [`ViewerError::Scene`] for bad TOML, an unknown source or key, or a value of the
    /// wrong type.
    pub fn from_toml(text: &str, path: &Path) -> Result<Scene, ViewerError> {
        let mut root: toml::Table =
            text.parse().map_err(|e: toml::de::Error| scene_error(path, e.to_string()))?;
        let scene = root.remove("scene");
        let settings = settings_from_table(&root, path)?;
        if let Some(key) = root
            .keys()
            .find(|k| !["record_every", "extra_time", "sim", "effects"].contains(&k.as_str()))
        {
            return Err(scene_error(path, format!("unknown top-level key `{key}`")));
        }
        let base = path.parent().unwrap_or(Path::new(""));
        let source = match scene {
            None => SceneSource::default(),
            Some(toml::Value::Table(t)) => source_from_table(&t, base, path)?,
            Some(_) => return Err(scene_error(path, "[scene] must be a table")),
        };
        Ok(Scene { source, settings, path: Some(path.to_owned()) })
    }

    /// Reads a pipeline scene file's text; `path` names it in errors and is the file "save"
    /// writes to by default.
    ///
    /// # Errors
    /// [`ViewerError::Pipeline`] with the pipeline's message (file, line, key).
    pub fn from_pipeline_text(text: String, path: &Path) -> Result<Scene, ViewerError> {
        let scene = tessera_pipeline::Scene::parse(&text, &path.display().to_string())?;
        let settings = crate::pipeline::live_settings(&scene, path)?;
        Ok(Scene {
            source: SceneSource::Pipeline(Box::new(PipelineSource { scene, text })),
            settings,
            path: Some(path.to_owned()),
        })
    }

    /// For a pipeline scene, the pipeline's scene with [`Scene::settings`] written into it
    /// (see [`crate::pipeline::apply_settings`]); `None` for the other sources.
    ///
    /// # Errors
    /// An enabled effect that a scene file cannot hold (a morph in a scene without `[target]`).
    pub fn pipeline_scene(&self) -> Result<Option<tessera_pipeline::Scene>, ViewerError> {
        let SceneSource::Pipeline(p) = &self.source else { return Ok(None) };
        let mut scene = p.scene.clone();
        crate::pipeline::apply_settings(&mut scene, &self.settings)?;
        Ok(Some(scene))
    }

    /// The scene as a scene file's text: for a pipeline scene, the file as read with its
    /// `[simulation]` and `[[effects]]` replaced by the settings; otherwise the viewer's
    /// format, paths written as given.
    ///
    /// # Errors
    /// For a pipeline scene, as [`Scene::pipeline_scene`] and
    /// [`crate::pipeline::scene_text`].
    pub fn to_toml(&self) -> Result<String, ViewerError> {
        let mut root = toml::Table::new();
        let mut scene = toml::Table::new();
        match &self.source {
            SceneSource::Builtin(b) => {
                scene.insert("source".into(), "builtin".into());
                scene.insert("cells".into(), toml::Value::Integer(b.cells as i64));
                scene.insert("duration".into(), toml::Value::Float(b.duration));
                scene.insert("pendulum".into(), toml::Value::Boolean(b.pendulum));
            }
            SceneSource::Files { tessellation, tracks } => {
                scene.insert("source".into(), "files".into());
                scene.insert("tracks".into(), tracks.to_string_lossy().into_owned().into());
                scene.insert(
                    "tessellation".into(),
                    tessellation.to_string_lossy().into_owned().into(),
                );
            }
            SceneSource::Pipeline(p) => {
                let mut scene = p.scene.clone();
                crate::pipeline::apply_settings(&mut scene, &self.settings)?;
                return crate::pipeline::scene_text(&p.text, &scene);
            }
        }
        root.insert("scene".into(), toml::Value::Table(scene));
        root.extend(settings_table(&self.settings));
        Ok(toml::Table::to_string(&root))
    }

    /// Writes the scene file to `path` atomically (a temporary file, then a rename).
    ///
    /// # Errors
    /// [`ViewerError::Write`] when the file cannot be written; for a pipeline scene, an
    /// enabled morph in a scene without `[target]`.
    pub fn save(&self, path: &Path) -> Result<(), ViewerError> {
        let text = self.to_toml()?;
        crate::pipeline::write_atomic(path, &text)
    }

    /// Runs the pipeline's simulation and export of the edited settings (the earlier stages
    /// from the cache) into the scene's output folder, reporting progress.
    ///
    /// # Errors
    /// [`ViewerError::Scene`] for a scene that is not a pipeline scene (the built-in runner
    /// or track files have no pipeline scene to export); the pipeline's errors, or
    /// `Cancelled` when `progress` asked to stop.
    pub fn export(&self, progress: ProgressCallback<'_>) -> Result<RunReport, ViewerError> {
        let Some(scene) = self.pipeline_scene()? else {
            return Err(scene_error(
                self.path.as_deref().unwrap_or(Path::new("(scene)")),
                "exporting runs the pipeline, which needs a pipeline scene file (a TOML file \
                 with [input], as `tessera run` takes): open one",
            ));
        };
        Ok(tessera_pipeline::run_scene(&scene, &RunOptions::default(), progress)?)
    }

    /// Loads the shot the scene names (builds the runner, reads the files, or runs a
    /// pipeline scene's capture, CVT and tracking, reusing its cache).
    ///
    /// # Errors
    /// [`ViewerError::Scene`] naming the file that could not be read or that does not match
    /// (a track file for another cell count); [`ViewerError::Pipeline`] when a stage fails.
    pub fn load_shot(&self) -> Result<Shot, ViewerError> {
        self.load_shot_with(&mut |_| ControlFlow::Continue(()))
    }

    /// [`Scene::load_shot`], reporting the pipeline's progress events (a pipeline scene
    /// only; the other sources load at once) and stopping when `progress` breaks.
    ///
    /// # Errors
    /// As [`Scene::load_shot`], and the pipeline's `Cancelled` when stopped.
    pub fn load_shot_with(&self, progress: ProgressCallback<'_>) -> Result<Shot, ViewerError> {
        match &self.source {
            SceneSource::Pipeline(p) => {
                let tracked =
                    tessera_pipeline::track_scene(&p.scene, &RunOptions::default(), progress)?;
                let name = self.path.as_ref().and_then(|f| f.file_name()).map_or_else(
                    || "pipeline scene".to_owned(),
                    |n| n.to_string_lossy().into_owned(),
                );
                Ok(crate::pipeline::shot_of(&p.scene, tracked, &name))
            }
            other => load_shot(other),
        }
    }
}

fn source_from_table(
    t: &toml::Table,
    base: &Path,
    path: &Path,
) -> Result<SceneSource, ViewerError> {
    let get_str = |k: &str| -> Result<Option<PathBuf>, ViewerError> {
        match t.get(k) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(base.join(s))),
            Some(v) => Err(scene_error(path, format!("[scene] {k} = {v}: expected a path"))),
        }
    };
    let source = match t.get("source") {
        None => "builtin".to_owned(),
        Some(toml::Value::String(s)) => s.clone(),
        Some(v) => return Err(scene_error(path, format!("[scene] source = {v}: expected a name"))),
    };
    let known: &[&str] = match source.as_str() {
        "builtin" => &["source", "cells", "duration", "pendulum"],
        "files" => &["source", "tracks", "tessellation"],
        other => {
            return Err(scene_error(
                path,
                format!("[scene] source = \"{other}\": expected \"builtin\" or \"files\""),
            ));
        }
    };
    if let Some(k) = t.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(scene_error(path, format!("[scene] has an unknown key `{k}` for {source}")));
    }
    if source == "files" {
        let tracks = get_str("tracks")?
            .ok_or_else(|| scene_error(path, "[scene] source = \"files\" needs `tracks`"))?;
        let tessellation = get_str("tessellation")?.unwrap_or_else(|| template_beside(&tracks));
        return Ok(SceneSource::Files { tessellation, tracks });
    }
    let mut b = BuiltinSettings::default();
    if let Some(v) = t.get("cells") {
        b.cells = v
            .as_integer()
            .and_then(|i| usize::try_from(i).ok())
            .filter(|&c| (1..=1_000_000).contains(&c))
            .ok_or_else(|| scene_error(path, format!("[scene] cells = {v}: expected 1 to 1e6")))?;
    }
    if let Some(v) = t.get("duration") {
        b.duration = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .filter(|d| d.is_finite() && *d > 0.0 && *d <= 600.0)
            .ok_or_else(|| {
                scene_error(path, format!("[scene] duration = {v}: expected seconds in (0, 600]"))
            })?;
    }
    if let Some(v) = t.get("pendulum") {
        b.pendulum = v
            .as_bool()
            .ok_or_else(|| scene_error(path, format!("[scene] pendulum = {v}: expected a bool")))?;
    }
    Ok(SceneSource::Builtin(b))
}

/// Loads the shot of `source`.
///
/// # Errors
/// As [`Scene::load_shot`].
pub fn load_shot(source: &SceneSource) -> Result<Shot, ViewerError> {
    match source {
        SceneSource::Builtin(b) => Ok(Shot::builtin_runner(b)),
        SceneSource::Pipeline(_) => {
            Scene { source: source.clone(), settings: LiveSettings::default(), path: None }
                .load_shot()
        }
        SceneSource::Files { tessellation, tracks } => {
            let tess = tessera_io::read_tessellation(tessellation)
                .map_err(|e| scene_error(tessellation, e.to_string()))?;
            let record =
                tessera_io::read_tracks(tracks).map_err(|e| scene_error(tracks, e.to_string()))?;
            if record.tracks.cell_count != tess.len() {
                return Err(scene_error(
                    tracks,
                    format!(
                        "the tracks are for {} cells but {} has {}",
                        record.tracks.cell_count,
                        tessellation.display(),
                        tess.len()
                    ),
                ));
            }
            let n = tess.len();
            let patch_of_cell = if record.cell_patch.len() == n {
                record.cell_patch.clone()
            } else {
                crate::live::grid_patches(&tess.centroids, 0.12)
            };
            let tracking_error = if record.cell_error.len() == n {
                record.cell_error.iter().map(|e| if e.is_finite() { *e } else { 0.0 }).collect()
            } else {
                Vec::new()
            };
            let name = tracks
                .file_name()
                .map_or_else(|| tracks.display().to_string(), |s| s.to_string_lossy().into_owned());
            Ok(Shot {
                name: format!("{name} ({n} cells)"),
                tessellation: tess,
                tracks: record.tracks,
                props: Vec::new(),
                patch_of_cell,
                tracking_error,
                morph_target: None,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_files_round_trip_and_resolve_paths() {
        let mut scene = Scene {
            source: SceneSource::Builtin(BuiltinSettings {
                cells: 800,
                duration: 1.5,
                pendulum: false,
            }),
            ..Scene::default()
        };
        scene.settings.effect_mut("heat").unwrap().enabled = true;
        let back = Scene::from_toml(&scene.to_toml().unwrap(), Path::new("s.toml")).unwrap();
        assert_eq!(back.source, scene.source);
        assert_eq!(back.settings, scene.settings);

        let text = "[scene]\nsource = \"files\"\ntracks = \"run.tracks\"\n";
        let s = Scene::from_toml(text, Path::new("/shots/a/scene.toml")).unwrap();
        assert_eq!(
            s.source,
            SceneSource::Files {
                tessellation: PathBuf::from("/shots/a/run.template.ply"),
                tracks: PathBuf::from("/shots/a/run.tracks"),
            }
        );
        let err = Scene::from_toml("[scene]\nsource = \"ftp\"\n", Path::new("x.toml"));
        assert!(err.unwrap_err().to_string().contains("ftp"));
        let err = Scene::from_toml("[scene]\ncells = 0\n", Path::new("x.toml"));
        assert!(err.unwrap_err().to_string().contains("cells"));
    }

    #[test]
    fn a_folder_or_track_file_opens_with_its_template() {
        let dir = tempfile::tempdir().unwrap();
        let tess = crate::sample::figure_tessellation(60);
        let tracks = tessera_core::CellTracks {
            cell_count: tess.len(),
            fps: 10.0,
            stamps: (0..3)
                .map(|i| tessera_core::FrameStamp { number: i, time: i as f64 * 0.1 })
                .collect(),
            poses: vec![tessera_core::RigidPose::IDENTITY; 3 * tess.len()],
        };
        let tracks_path = dir.path().join("run.tracks");
        tessera_io::write_tessellation(
            &template_beside(&tracks_path),
            &tess,
            tessera_io::PlyFormat::BinaryLittleEndian,
        )
        .unwrap();
        let n = tess.len();
        let record = tessera_io::TrackRecord {
            tracks,
            cell_patch: (0..n as u32).map(|c| c / 10).collect(),
            cell_error: vec![0.002; n],
            frame_status: vec![0, 1, 1],
            frame_surface_rms: vec![0.0; 3],
            frame_inner_rms: vec![0.0; 3],
            frame_outlier_fraction: vec![0.0; 3],
            ..Default::default()
        };
        tessera_io::write_tracks(&tracks_path, &record).unwrap();
        let scene = Scene::open(dir.path()).unwrap();
        let shot = scene.load_shot().unwrap();
        assert_eq!(shot.tessellation.len(), tess.len());
        assert_eq!(shot.tracks.frame_count(), 3);
        assert_eq!(shot.patch_of_cell, record.cell_patch);
        assert_eq!(shot.tracking_error, record.cell_error);
        assert!(Scene::open(&dir.path().join("nothing.obj")).is_err());
    }
}
