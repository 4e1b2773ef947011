//! The stages of a shot and their cache: capture -> per-frame CVT -> template and tracking ->
//! simulation with effects -> export.
//!
//! | stage | unit | cached as | key (stable hash of) |
//! |---|---|---|---|
//! | `capture` | frame | not stored: regenerated when a CVT needs it | input, capture settings, frame (file size and time for `pattern` inputs) |
//! | `cvt` | frame | the frame's observations (CVT sites with depth, surface points); the template frame's tessellation | capture key, CVT and observation settings |
//! | `track` | shot | the track file (tessera-io `tracks` format); while tracking, the tracker's state after the last fitted frame (`track-progress`) | template key, every frame's CVT key, tracking settings |
//! | `simulate` | shot | the recording (tessera-sim `encode`) | track key, simulation, props, effects |
//! | `export` | shot | a manifest of the files written (size, checksum) | simulation key, outputs, frame range |
//!
//! A stage whose key is in the cache is not run; a changed setting changes the keys of its
//! stage and of every later stage only. Per-frame results are written as each frame finishes,
//! so a run that is killed (or stopped through the progress callback) resumes where it
//! stopped. See [`crate::cache`] for the file format and its checks.
//!
//! Tracking is sequential: after each fitted frame the tracker's state
//! ([`tessera_track::TrackerState`], encoded by [`tessera_track::codec`]) is written to the
//! `track-progress` entry of the track key (overwritten frame by frame, removed when the
//! tracks are cached), and a resumed run continues from it with
//! [`Tracker::resume`](tessera_track::Tracker::resume), fitting only the frames not fitted yet. The
//! result is the same, bit for bit, as an uninterrupted run's. A damaged or unfitting state
//! entry is counted as corrupt and the tracking starts again from the template.
//!
//! Each stage is a module of the crate's private `stages` folder (`capture`, `cvt`, `track`,
//! `simulate`, `export`, with `shot` for the run's plan and `keys` for every key), and every
//! stage goes through one cached-stage helper: look the key up (hit, corrupt or miss),
//! compute, store, report progress, honour a stop asked by the progress callback.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use tessera_core::Tessellation;
use tessera_io::TrackRecord;

use crate::PipelineError;
use crate::cache::write_atomic;
use crate::scene::Scene;
use crate::stages::{self, Run};

pub use crate::stages::track::track_record;

/// A stage of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// Capturing (or reading) each frame's oriented cloud.
    Capture,
    /// Each frame's clipped CVT and observations, and the template frame's tessellation.
    Cvt,
    /// Fitting the template through the frames.
    Track,
    /// The simulation with props and effects.
    Simulate,
    /// Writing the output files.
    Export,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 5] =
        [Stage::Capture, Stage::Cvt, Stage::Track, Stage::Simulate, Stage::Export];

    /// Its name (`capture`, `cvt`, `track`, `simulate`, `export`).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Capture => "capture",
            Stage::Cvt => "cvt",
            Stage::Track => "track",
            Stage::Simulate => "simulate",
            Stage::Export => "export",
        }
    }

    /// The stage of a name (also `tracking`, `simulation`, `sim`).
    pub fn parse(name: &str) -> Option<Stage> {
        Some(match name.trim().to_ascii_lowercase().as_str() {
            "capture" => Stage::Capture,
            "cvt" => Stage::Cvt,
            "track" | "tracking" => Stage::Track,
            "simulate" | "simulation" | "sim" => Stage::Simulate,
            "export" => Stage::Export,
            _ => return None,
        })
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How a stage ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageStatus {
    /// Everything was computed in this run.
    Computed,
    /// Everything came from the cache.
    Cached,
    /// Some items came from the cache, the others were computed (a resumed run).
    Partial,
    /// The stage did not run (`--only`, a frame chunk, or nothing needed it).
    Skipped,
}

impl StageStatus {
    /// The status of a stage that computed `computed` items and took `cached` from the cache.
    pub(crate) fn of(computed: usize, cached: usize) -> StageStatus {
        match (computed, cached) {
            (0, 0) => StageStatus::Skipped,
            (0, _) => StageStatus::Cached,
            (_, 0) => StageStatus::Computed,
            _ => StageStatus::Partial,
        }
    }

    /// Its name (`computed`, `cached`, `partial`, `skipped`).
    pub fn name(self) -> &'static str {
        match self {
            StageStatus::Computed => "computed",
            StageStatus::Cached => "cached",
            StageStatus::Partial => "partial",
            StageStatus::Skipped => "skipped",
        }
    }
}

/// A progress event: `done` of `total` items of `stage`; `finished` is set on the stage's last
/// event.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// The stage.
    pub stage: Stage,
    /// Items done (frames, steps, files).
    pub done: u64,
    /// Items in the stage.
    pub total: u64,
    /// What just happened (`frame 12: computed`, ...).
    pub message: String,
    /// The stage's report, on its last event.
    pub finished: Option<StageReport>,
}

/// What one stage did.
#[derive(Debug, Clone, PartialEq)]
pub struct StageReport {
    /// The stage.
    pub stage: Stage,
    /// How it ended.
    pub status: StageStatus,
    /// Items computed in this run.
    pub computed: usize,
    /// Items taken from the cache.
    pub cached: usize,
    /// Cache entries found corrupt (deleted and recomputed).
    pub corrupt: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// A line about it (cells, bodies, files, warnings).
    pub detail: String,
}

/// Options of a run that are not part of the scene (the command line's).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOptions {
    /// Only these frames for the per-frame stages (a render-farm chunk), default all. With
    /// [`only`](RunOptions::only) = `Export`, they are output frame numbers (the recording's).
    /// Stages that need the whole shot (track, simulate, and the single-file exports) are
    /// skipped unless the chunk covers every frame.
    pub frames: Option<Vec<i64>>,
    /// Run only this stage; its inputs must be cached already (`capture` is part of `cvt`).
    pub only: Option<Stage>,
    /// Per-frame output files that exist already are left alone.
    pub skip_existing: bool,
    /// Cache folder instead of the scene's.
    pub cache_dir: Option<PathBuf>,
    /// Output folder instead of the scene's.
    pub out_dir: Option<PathBuf>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunReport {
    /// One report per stage, in order.
    pub stages: Vec<StageReport>,
    /// The output folder.
    pub out_dir: PathBuf,
    /// The cache folder.
    pub cache_dir: PathBuf,
    /// Files written or confirmed by the export stage.
    pub outputs: Vec<PathBuf>,
    /// Frames of the shot.
    pub frames: usize,
    /// Cells of the template.
    pub cells: usize,
    /// Bodies of the recording (cells and copies).
    pub bodies: usize,
    /// Frames of the recording.
    pub recorded_frames: usize,
    /// Bodies released by the end of the shot.
    pub released: usize,
    /// Warnings (frames that could not be tessellated, simulation warnings).
    pub warnings: Vec<String>,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
    /// The cache key of the recording, when the run reached the simulation: the entry
    /// `Cache::get("simulate", key)` decodes with `tessera_sim::decode`.
    pub sim_key: Option<u64>,
}

impl RunReport {
    /// The report of `stage`.
    pub fn stage(&self, stage: Stage) -> Option<&StageReport> {
        self.stages.iter().find(|s| s.stage == stage)
    }
}

/// The progress callback: return `ControlFlow::Break(())` to stop the run (what is finished
/// stays cached; [`PipelineError::Cancelled`] is returned).
pub type ProgressFn<'a> = &'a mut dyn FnMut(&Progress) -> ControlFlow<()>;

/// Runs a scene's stages, reusing what the cache holds.
///
/// # Errors
/// A bad scene or options ([`PipelineError::is_bad_input`]), a failing stage, a cache or
/// output folder that cannot be written, or [`PipelineError::Cancelled`] when `progress`
/// asked to stop.
pub fn run_scene(
    scene: &Scene,
    options: &RunOptions,
    progress: ProgressFn<'_>,
) -> Result<RunReport, PipelineError> {
    run_stages(scene, options, false, progress).map(|(report, _)| report)
}

/// A shot run up to its tracking: the template tessellation and the track file's record, as
/// the simulation and the viewer take them.
#[derive(Debug, Clone)]
pub struct TrackedShot {
    /// What the run did (the simulation and export stages are reported as skipped).
    pub report: RunReport,
    /// The template tessellation (the template frame's CVT).
    pub tessellation: Tessellation,
    /// The tracks, with the cell patches and per-cell errors.
    pub tracks: TrackRecord,
}

/// Runs a scene's capture, CVT and tracking stages (reusing the cache as [`run_scene`] does)
/// and returns the template and its tracks, without simulating or exporting: what an
/// interactive tool needs to simulate the shot itself.
///
/// # Errors
/// As [`run_scene`]; `options.only` must be `None`, `Cvt` or `Track`, and `options.frames`
/// (a chunk) is refused, since tracking needs every frame.
pub fn track_scene(
    scene: &Scene,
    options: &RunOptions,
    progress: ProgressFn<'_>,
) -> Result<TrackedShot, PipelineError> {
    if options.frames.is_some() || options.only.is_some_and(|o| o > Stage::Track) {
        return Err(PipelineError::Options(
            "tracking a scene needs every frame and stops before the simulation: give no \
             frame chunk and no --only after track"
                .into(),
        ));
    }
    match run_stages(scene, options, true, progress)? {
        (report, Some((tessellation, tracks))) => Ok(TrackedShot { report, tessellation, tracks }),
        (_, None) => Err(PipelineError::Options(
            "the run stopped before tracking (--only cvt): run the tracking too".into(),
        )),
    }
}

/// The stages of [`run_scene`]; with `until_track`, returns after the tracking with the
/// template and the tracks.
fn run_stages(
    scene: &Scene,
    options: &RunOptions,
    until_track: bool,
    progress: ProgressFn<'_>,
) -> Result<(RunReport, Option<(Tessellation, TrackRecord)>), PipelineError> {
    let mut run = Run::new(scene, options, progress)?;
    let only = options.only;
    stages::cvt::run(&mut run)?;
    if only == Some(Stage::Cvt) || (!run.shot.whole && !run.shot.export_chunk) {
        let why = if run.shot.whole { "--only cvt" } else { "frame chunk" };
        run.skip(&[Stage::Track, Stage::Simulate, Stage::Export], why);
        return Ok((run.end(), None));
    }
    let template = stages::track::template(&mut run)?;
    let record = stages::track::run(&mut run, &template)?;
    if until_track {
        run.skip(&[Stage::Simulate, Stage::Export], "stopped after tracking");
        return Ok((run.end(), Some((template, record))));
    }
    let recording = stages::simulate::run(&mut run, &template, &record)?;
    if only == Some(Stage::Simulate) {
        run.skip(&[Stage::Export], "--only simulate");
        return Ok((run.end(), None));
    }
    stages::export::run(&mut run, &template, &record, &recording)?;
    Ok((run.end(), None))
}

/// Writes `text` to `path` atomically (used by callers that save scenes next to outputs).
pub fn write_text_atomic(path: &Path, text: &str) -> Result<(), PipelineError> {
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_names_round_trip() {
        for s in Stage::ALL {
            assert_eq!(Stage::parse(s.name()), Some(s));
        }
        assert_eq!(Stage::parse("tracking"), Some(Stage::Track));
        assert_eq!(Stage::parse("paint"), None);
    }
}
