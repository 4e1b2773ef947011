//! The stages of a shot and their cache: capture -> per-frame CVT -> template and tracking ->
//! simulation with effects -> export.
//!
//! | stage | unit | cached as | key (stable hash of) |
//! |---|---|---|---|
//! | `capture` | frame | not stored: regenerated when a CVT needs it | input, capture settings, frame (file size and time for `pattern` inputs) |
//! | `cvt` | frame | the frame's observations (CVT sites with depth, surface points); the template frame's tessellation | capture key, CVT and observation settings |
//! | `track` | shot | the track file (tessera-io `tracks` format); while tracking, the tracker's state every 5 s (`track-progress`) | template key, every frame's CVT key, tracking settings |
//! | `simulate` | shot | the recording (tessera-sim `encode`) | track key, simulation, props, effects |
//! | `export` | shot | a manifest of the files written (size, checksum) | simulation key, outputs, frame range |
//!
//! A stage whose key is in the cache is not run; a changed setting changes the keys of its
//! stage and of every later stage only. Per-frame results are written as each frame finishes,
//! so a run that is killed (or stopped through the progress callback) resumes where it
//! stopped. See [`crate::cache`] for the file format and its checks.
//!
//! Tracking is sequential: every 5 seconds of tracking (and before a stop asked through the
//! progress callback) the tracker's state ([`tessera_track::TrackerState`], encoded by
//! [`tessera_track::codec`]) is written to the `track-progress` entry of the track key
//! (overwritten each time, removed when the tracks are cached; the state holds every pose
//! fitted so far, so a store per frame would cost more per frame as a long take goes on),
//! and a resumed run continues from it with
//! [`Tracker::resume`](tessera_track::Tracker::resume), fitting only the frames not fitted yet. The
//! result is the same, bit for bit, as an uninterrupted run's. A damaged or unfitting state
//! entry is counted as corrupt and the tracking starts again from the template.
//!
//! Each stage is a module of the crate's private `stages` folder (`capture`, `cvt`, `track`,
//! `simulate`, `export`, with `shot` for the run's plan and `keys` for every key), and every
//! stage goes through one cached-stage helper: look the key up (hit, corrupt or miss),
//! compute, store, report progress, honour a stop asked by the progress callback.

use std::path::Path;

use tessera_core::Tessellation;
use tessera_io::TrackRecord;

use crate::PipelineError;
use crate::cache::write_atomic;
use crate::scene::Scene;
use crate::stages::{self, Run};

pub use crate::report::{
    Progress, ProgressFn, RunOptions, RunReport, Stage, StageReport, StageStatus,
};
pub use crate::stages::capture::{
    is_closed_solid, open_mesh_cloud, read_oriented_frame, without_clutter,
};
pub use crate::stages::cvt::{frame_sites, tessellate_frame};
pub use crate::stages::track::{recorded_truth, track_record};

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
    /// A morph's target performance (`[target]`): its template tessellation and its tracks.
    pub target: Option<(Tessellation, TrackRecord)>,
}

/// Runs a scene's capture, CVT and tracking stages (reusing the cache as [`run_scene`] does)
/// and returns the template and its tracks, without simulating or exporting: what an
/// interactive tool needs to simulate the shot itself. A scene with a morph tracks its target
/// performance too.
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
        (report, Some((tessellation, tracks, target))) => {
            Ok(TrackedShot { report, tessellation, tracks, target })
        }
        (_, None) => Err(PipelineError::Options(
            "the run stopped before tracking (--only cvt): run the tracking too".into(),
        )),
    }
}

/// What [`run_stages`] returns after the tracking: the template, its tracks, and the morph
/// target's.
type Tracked = (Tessellation, TrackRecord, Option<(Tessellation, TrackRecord)>);

/// The stages of [`run_scene`]; with `until_track`, returns after the tracking with the
/// template and the tracks. A morph's target performance is captured and tessellated after
/// the first performance's CVT stage and tracked after its tracking (so the first
/// performance's stage reports come first).
fn run_stages(
    scene: &Scene,
    options: &RunOptions,
    until_track: bool,
    progress: ProgressFn<'_>,
) -> Result<(RunReport, Option<Tracked>), PipelineError> {
    let target = stages::target::plan(scene, options)?;
    let mut run = Run::new(scene, options, progress, target.as_ref().map(|t| t.keys))?;
    let only = options.only;
    stages::cvt::run(&mut run)?;
    if only == Some(Stage::Cvt) || (!run.shot.whole && !run.shot.export_chunk) {
        if let Some(t) = &target {
            stages::target::run(&mut run, t, false)?;
        }
        let why = if run.shot.whole { "--only cvt" } else { "frame chunk" };
        run.skip(&[Stage::Track, Stage::Simulate, Stage::Export], why);
        return Ok((run.end(), None));
    }
    let template = stages::track::template(&mut run)?;
    let record = stages::track::run(&mut run, &template)?;
    let morph = match &target {
        Some(t) => stages::target::run(&mut run, t, true)?,
        None => None,
    };
    if until_track {
        run.skip(&[Stage::Simulate, Stage::Export], "stopped after tracking");
        return Ok((run.end(), Some((template, record, morph))));
    }
    if only == Some(Stage::Track) {
        run.skip(&[Stage::Simulate, Stage::Export], "--only track");
        return Ok((run.end(), None));
    }
    let morph_target = morph.as_ref().map(|(t, r)| (t, r));
    let recording = stages::simulate::run(&mut run, &template, &record, morph_target)?;
    if only == Some(Stage::Simulate) {
        run.skip(&[Stage::Export], "--only simulate");
        return Ok((run.end(), None));
    }
    stages::export::run(&mut run, &template, &record, &recording, morph.as_ref().map(|m| &m.0))?;
    Ok((run.end(), None))
}

/// How a render farm splits a shot ([`plan_farm`]): the shot's frames, which the capture
/// and CVT stage takes in chunks, and the recording's frames, which per-frame exports take in
/// chunks.
#[derive(Debug, Clone, PartialEq)]
pub struct FarmPlan {
    /// The shot's frames, in order.
    pub frames: Vec<i64>,
    /// The frames the simulation records, numbered 0 to `recorded_frames - 1` (what
    /// `--frames` means with `--only export`).
    pub recorded_frames: u64,
    /// Whether the scene asks for per-frame outputs (meshes or points), which export in
    /// chunks.
    pub per_frame_outputs: bool,
    /// The output folder.
    pub out_dir: std::path::PathBuf,
    /// The cache folder.
    pub cache_dir: std::path::PathBuf,
}

/// Plans a shot for a render farm without running anything: its frames (the scene's, or
/// `options.shot`), the frames its recording will hold (the same count as the simulation
/// stage records: the shot's span at the step rate, plus `run.extra_time`), and its folders.
///
/// # Errors
/// As the planning of [`run_scene`]: a scene without input or frames, a `--shot` frame
/// outside the scene, bad run settings.
pub fn plan_farm(scene: &Scene, options: &RunOptions) -> Result<FarmPlan, PipelineError> {
    let shot = stages::shot::Shot::plan(scene, options)?;
    let run = scene.run_settings();
    run.validate()?;
    let settings = scene.sim_settings();
    let stamps = scene.capture_settings(shot.frames.clone()).stamps();
    let span = match (stamps.first(), stamps.last()) {
        (Some(a), Some(b)) => b.time - a.time,
        _ => 0.0,
    };
    let o = &scene.outputs;
    Ok(FarmPlan {
        frames: shot.frames,
        recorded_frames: run.recorded_frames(span, settings.dt()),
        per_frame_outputs: o.meshes != crate::scene::MeshesOutput::None || o.points,
        out_dir: shot.out_dir,
        cache_dir: shot.cache_dir,
    })
}

/// Writes `text` to `path` atomically (used by callers that save scenes next to outputs).
pub fn write_text_atomic(path: &Path, text: &str) -> Result<(), PipelineError> {
    write_atomic(path, text.as_bytes())
}
