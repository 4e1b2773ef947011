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
//! ([`tessera_track::TrackerState`]) is written to the `track-progress` entry of the track key
//! (overwritten frame by frame, removed when the tracks are cached), and a resumed run
//! continues from it with [`Tracker::resume`], fitting only the frames not fitted yet. The
//! result is the same, bit for bit, as an uninterrupted run's. A damaged or unfitting state
//! entry is counted as corrupt and the tracking starts again from the template.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use tessera_capture::{AnimatedSource, SourceSpec, capture_frame, open_source};
use tessera_core::glam::{DVec3, Vec3};
use tessera_core::{CellState, FrameStamp, PointCloud, SimRecording, Tessellation};
use tessera_cvt::{CloudShapeSettings, CvtSettings, Shape, check_cells_for_cloud, tessellate};
use tessera_io::{FramePattern, PlyFormat, TrackRecord};
use tessera_track::{
    FrameStatus, Observations, TrackResult, Tracker, TrackerState, build_template, observe,
};

use crate::PipelineError;
use crate::cache::{Cache, Lookup, write_atomic};
use crate::export::{self, ExportInput, FrameRange};
use crate::hash::{StableHasher, fnv1a64};
use crate::scene::{MeshesOutput, Scene};

/// Bumped when a stage's encoding or meaning changes, so old cache entries are not read.
const PIPELINE_VERSION: &str = "tessera-pipeline/1";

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
    fn of(computed: usize, cached: usize) -> StageStatus {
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

/// Where the capture comes from.
enum Input {
    Source(Box<dyn AnimatedSource>),
    Pattern(FramePattern),
}

struct Run<'a, 'p> {
    scene: &'a Scene,
    cache: Cache,
    progress: ProgressFn<'p>,
    report: RunReport,
}

impl Run<'_, '_> {
    fn emit(&mut self, stage: Stage, done: u64, total: u64, message: String) -> ControlFlow<()> {
        (self.progress)(&Progress { stage, done, total, message, finished: None })
    }

    fn finish(&mut self, r: StageReport) {
        let total = (r.computed + r.cached) as u64;
        let _ = (self.progress)(&Progress {
            stage: r.stage,
            done: total,
            total,
            message: format!("{} ({})", r.status.name(), r.detail),
            finished: Some(r.clone()),
        });
        self.report.stages.push(r);
    }
}

fn skipped(stage: Stage, why: &str) -> StageReport {
    StageReport {
        stage,
        status: StageStatus::Skipped,
        computed: 0,
        cached: 0,
        corrupt: 0,
        seconds: 0.0,
        detail: why.into(),
    }
}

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
    let started = Instant::now();
    let input = scene.input()?;
    let frames = scene.frames()?;
    let out_dir = options.out_dir.clone().unwrap_or_else(|| PathBuf::from(&scene.outputs.dir));
    let cache_dir = options
        .cache_dir
        .clone()
        .or_else(|| scene.cache.dir.as_ref().map(PathBuf::from))
        .unwrap_or_else(|| out_dir.join("cache"));
    if options.only == Some(Stage::Capture) {
        return Err(PipelineError::Options(
            "captured clouds are not stored: `--only cvt` captures and tessellates".into(),
        ));
    }
    let export_chunk = options.only == Some(Stage::Export);
    let chunk: Vec<i64> = match (&options.frames, export_chunk) {
        (Some(list), false) => {
            if let Some(f) = list.iter().find(|f| !frames.contains(f)) {
                return Err(PipelineError::Options(format!(
                    "--frames: frame {f} is not in the shot (input.frames = \"{}\", {} to {})",
                    input.frames,
                    frames.first().copied().unwrap_or(0),
                    frames.last().copied().unwrap_or(0)
                )));
            }
            frames.iter().copied().filter(|f| list.contains(f)).collect()
        }
        _ => frames.clone(),
    };
    let whole = chunk.len() == frames.len();

    let capture = scene.capture_settings(frames.clone());
    let stamps: Vec<FrameStamp> = capture.stamps();
    let template_index = scene
        .tracking
        .template_frame
        .and_then(|t| frames.iter().position(|&f| f == t))
        .unwrap_or(0);
    let template_frame = frames[template_index];

    let mut run = Run {
        scene,
        cache: Cache::new(&cache_dir),
        progress,
        report: RunReport {
            out_dir: out_dir.clone(),
            cache_dir,
            frames: frames.len(),
            ..RunReport::default()
        },
    };

    // Keys. Library settings are hashed by their Debug text too, so that a changed default
    // in a stage crate invalidates its results.
    let input_kind = match (&input.source, &input.pattern) {
        (Some(s), _) => InputKind::Source(s.clone()),
        (None, Some(p)) => InputKind::Pattern(
            FramePattern::parse(p).map_err(|e| PipelineError::Options(e.to_string()))?,
        ),
        (None, None) => {
            return Err(PipelineError::Options("the scene has no input".into()));
        }
    };
    // The input section's frame list must not enter per-frame keys (a chunk or a longer shot
    // reuses the same frames): hash the input without it.
    let mut base = StableHasher::new();
    base.str(PIPELINE_VERSION)
        .str(input.source.as_deref().unwrap_or(""))
        .str(input.pattern.as_deref().unwrap_or(""))
        .f64(input.fps)
        .i64(input.origin_frame);
    if input.source.is_some() {
        base.json(&scene.capture).str(&format!("{:?}", capture_sans_frames(&capture)));
    }
    let capture_key = |f: i64| -> u64 {
        let mut k = base;
        k.str("capture").i64(f);
        if let InputKind::Pattern(p) = &input_kind {
            let path = p.path(f);
            if let Ok(m) = std::fs::metadata(&path) {
                k.u64(m.len());
                if let Ok(t) = m.modified()
                    && let Ok(d) = t.duration_since(std::time::UNIX_EPOCH)
                {
                    k.u64(d.as_secs()).u64(u64::from(d.subsec_nanos()));
                }
            }
        }
        k.finish()
    };
    let observe_settings = scene.observe_settings();
    let cvt_key = |f: i64| -> u64 {
        let mut k = StableHasher::new();
        k.u64(capture_key(f))
            .str("cvt")
            .str(&format!("{:?}", scene.cvt_settings(f, false)))
            .str(&format!("{:?}", CloudShapeSettings::default()))
            .str(&format!("{observe_settings:?}"))
            .i64(f);
        k.finish()
    };
    let template_key = {
        let mut k = StableHasher::new();
        k.u64(capture_key(template_frame))
            .str("template")
            .str(&format!("{:?}", scene.cvt_settings(template_frame, true)))
            .str(&format!("{:?}", CloudShapeSettings::default()));
        k.finish()
    };
    let track_key = {
        let mut k = StableHasher::new();
        k.u64(template_key).str("track").json(&scene.tracking);
        k.str(&format!("{:?}", scene.template_settings()))
            .str(&format!("{:?}", scene.track_settings()));
        for (i, s) in stamps.iter().enumerate() {
            k.i64(s.number).f64(s.time);
            if i != template_index {
                k.u64(cvt_key(s.number));
            }
        }
        k.finish()
    };
    let sim_key = {
        let mut k = StableHasher::new();
        let mut sim = scene.simulation.clone();
        sim.threads = 0; // results do not depend on it
        let mut settings = scene.sim_settings();
        settings.threads = 0;
        k.u64(track_key)
            .u64(template_key)
            .str("simulate")
            .json(&sim)
            .str(&format!("{settings:?}"))
            .json(&scene.props)
            .json(&scene.effects);
        if let Ok(e) = scene.effect_settings() {
            k.str(&format!("{e:?}"));
        }
        k.finish()
    };
    let export_key = {
        let mut k = StableHasher::new();
        k.u64(sim_key).str("export").json(&scene.outputs).str(&out_dir.to_string_lossy());
        if let (true, Some(list)) = (export_chunk, &options.frames) {
            for &f in list {
                k.i64(f);
            }
        }
        k.finish()
    };

    let source_input = || -> Result<Input, PipelineError> {
        Ok(match &input_kind {
            InputKind::Source(s) => {
                let spec = SourceSpec::parse(s)
                    .map_err(|e| PipelineError::Capture { frame: 0, source: e })?;
                Input::Source(
                    open_source(&spec, &capture)
                        .map_err(|e| PipelineError::Capture { frame: 0, source: e })?,
                )
            }
            InputKind::Pattern(p) => Input::Pattern(p.clone()),
        })
    };
    let mut opened: Option<Input> = None;

    // ---- capture + CVT, per frame.
    let only = options.only;
    let may_compute = |stage: Stage| only.is_none_or(|o| o == stage);
    let cvt_wanted = only.is_none_or(|o| o <= Stage::Cvt);
    let t_cvt = Instant::now();
    let mut capture_seconds = 0.0;
    let mut captured = 0usize;
    let (mut computed, mut cached, mut corrupt) = (0usize, 0usize, 0usize);
    let cvt_frames: Vec<i64> = if cvt_wanted || whole {
        // Stages after CVT need every frame; a chunk run needs its chunk.
        if cvt_wanted { chunk.clone() } else { frames.clone() }
    } else {
        Vec::new()
    };
    let total = cvt_frames.len() as u64;
    let mut todo: Vec<i64> = Vec::new();
    for &f in &cvt_frames {
        let (stage_name, key) =
            if f == template_frame { ("template", template_key) } else { ("cvt", cvt_key(f)) };
        match run.cache.get(stage_name, key) {
            Lookup::Hit(bytes) if decode_entry(f == template_frame, &bytes).is_ok() => cached += 1,
            Lookup::Hit(_) | Lookup::Corrupt(_) => {
                corrupt += 1;
                todo.push(f);
            }
            Lookup::Miss => todo.push(f),
        }
    }
    if !todo.is_empty() && !may_compute(Stage::Cvt) {
        return Err(missing(Stage::Cvt, only));
    }
    let mut done = cached as u64;
    if !todo.is_empty() {
        opened = Some(source_input()?);
    }
    let threads = rayon::current_num_threads().max(1);
    for batch in todo.chunks(threads) {
        let source = opened.as_ref().expect("the input is opened when frames are to do");
        let results: Vec<Result<FrameWork, PipelineError>> = batch
            .par_iter()
            .map(|&f| {
                frame_work(scene, source, &capture, f, f == template_frame, &observe_settings)
            })
            .collect();
        for (&f, result) in batch.iter().zip(results) {
            let work = result?;
            capture_seconds += work.capture_seconds;
            captured += 1;
            let (stage_name, key) =
                if f == template_frame { ("template", template_key) } else { ("cvt", cvt_key(f)) };
            run.cache.put(stage_name, key, &work.payload)?;
            if let Some(w) = work.warning {
                run.report.warnings.push(w);
            }
            computed += 1;
            done += 1;
            let msg = format!("frame {f}: {} cells", work.cells);
            if run.emit(Stage::Capture, done, total, format!("frame {f}")).is_break()
                | run.emit(Stage::Cvt, done, total, msg).is_break()
            {
                return Err(PipelineError::Cancelled { stage: "cvt", done, total });
            }
        }
    }
    let cvt_seconds = t_cvt.elapsed().as_secs_f64();
    run.finish(StageReport {
        stage: Stage::Capture,
        status: StageStatus::of(captured, cvt_frames.len() - captured),
        computed: captured,
        cached: cvt_frames.len() - captured,
        corrupt: 0,
        seconds: capture_seconds,
        detail: format!(
            "{captured} frames captured, {} not needed (their CVT is cached)",
            cvt_frames.len() - captured
        ),
    });
    run.finish(StageReport {
        stage: Stage::Cvt,
        status: StageStatus::of(computed, cached),
        computed,
        cached,
        corrupt,
        seconds: (cvt_seconds - capture_seconds).max(0.0),
        detail: format!(
            "{} cells per frame, {computed} frames computed, {cached} cached",
            scene.cvt.cells
        ),
    });
    if only == Some(Stage::Cvt) || (!whole && !export_chunk) {
        for s in [Stage::Track, Stage::Simulate, Stage::Export] {
            run.finish(skipped(s, if whole { "--only cvt" } else { "frame chunk" }));
        }
        run.report.seconds = started.elapsed().as_secs_f64();
        return Ok((run.report, None));
    }

    // ---- template tessellation (needed by tracking, simulation and export).
    let template_tess = match run.cache.get("template", template_key) {
        Lookup::Hit(bytes) => match decode_template(&bytes) {
            Ok(t) => t,
            Err(_) => return Err(missing(Stage::Cvt, only)),
        },
        _ => return Err(missing(Stage::Cvt, only)),
    };
    run.report.cells = template_tess.len();

    // ---- tracking.
    let t_track = Instant::now();
    let mut track_corrupt = 0;
    let track_cached = match run.cache.get("track", track_key) {
        Lookup::Hit(bytes) => match tessera_io::read_tracks_from_bytes(&bytes, "track cache") {
            Ok(r) => Some(r),
            Err(_) => {
                track_corrupt = 1;
                None
            }
        },
        Lookup::Corrupt(_) => {
            track_corrupt = 1;
            None
        }
        Lookup::Miss => None,
    };
    let record = match track_cached {
        Some(r) => {
            run.finish(StageReport {
                stage: Stage::Track,
                status: StageStatus::Cached,
                computed: 0,
                cached: frames.len(),
                corrupt: 0,
                seconds: t_track.elapsed().as_secs_f64(),
                detail: format!(
                    "{} frames, {} patches",
                    frames.len(),
                    scene.tracking.template.patches
                ),
            });
            r
        }
        None => {
            if !may_compute(Stage::Track) {
                return Err(missing(Stage::Track, only));
            }
            // The template needs its frame's cloud (its surface points).
            if opened.is_none() {
                opened = Some(source_input()?);
            }
            let source = opened.as_ref().expect("opened just above");
            let cloud = frame_cloud(source, &capture, template_frame)?;
            let template = build_template(&template_tess, &cloud, &scene.template_settings())?;
            // Resume from the state after the frames fitted last time, if a valid one is
            // cached; a damaged or unfitting one is ignored (and overwritten).
            let track_settings = scene.track_settings();
            let fresh = || Tracker::new(&template, &stamps, template_index, &track_settings);
            let mut tracker = match run.cache.get(TRACK_PROGRESS, track_key) {
                Lookup::Hit(bytes) => match decode_state(&bytes).ok().and_then(|state| {
                    Tracker::resume(&template, &stamps, template_index, &track_settings, state).ok()
                }) {
                    Some(t) => t,
                    None => {
                        track_corrupt += 1;
                        fresh()?
                    }
                },
                Lookup::Corrupt(_) => {
                    track_corrupt += 1;
                    fresh()?
                }
                Lookup::Miss => fresh()?,
            };
            // Frames fitted in an earlier run (the template counts as one of them).
            let resumed = match tracker.progress().0 {
                1 => 0,
                c => c,
            };
            let total = stamps.len() as u64;
            let mut fitted = tracker.progress().0 as u64;
            while let Some(i) = tracker.next_frame() {
                let f = stamps[i].number;
                let obs = match run.cache.get("cvt", cvt_key(f)) {
                    Lookup::Hit(bytes) => {
                        decode_observations(&bytes).map_err(|_| missing(Stage::Cvt, only))?
                    }
                    _ => return Err(missing(Stage::Cvt, only)),
                };
                let report = tracker.fit_frame(i, &obs)?;
                run.cache.put(TRACK_PROGRESS, track_key, &encode_state(&tracker.state()))?;
                if report.status == FrameStatus::Skipped {
                    run.report.warnings.push(format!(
                        "frame {f}: {} observations, skipped (poses interpolated)",
                        obs.len()
                    ));
                }
                fitted += 1;
                let msg = format!(
                    "frame {f}: fit {:.2} s, surface {:.1} mm",
                    report.seconds,
                    report.surface_rms * 1e3
                );
                if run.emit(Stage::Track, fitted, total, msg).is_break() {
                    return Err(PipelineError::Cancelled { stage: "track", done: fitted, total });
                }
            }
            let result = tracker.finish();
            let record = record_of(&result, scene);
            let bytes = tessera_io::tracks_to_bytes(&record)?;
            run.cache.put("track", track_key, &bytes)?;
            // The finished tracks supersede the progress entry.
            let _ = std::fs::remove_file(run.cache.path(TRACK_PROGRESS, track_key));
            let computed = frames.len().saturating_sub(resumed);
            run.finish(StageReport {
                stage: Stage::Track,
                status: StageStatus::of(computed, resumed),
                computed,
                cached: resumed,
                corrupt: track_corrupt,
                seconds: t_track.elapsed().as_secs_f64(),
                detail: format!(
                    "{} frames, {} patches, {} skipped{}",
                    frames.len(),
                    template.patch_count(),
                    result.skipped().len(),
                    if resumed > 0 {
                        format!(", resumed after {resumed} frames")
                    } else {
                        String::new()
                    }
                ),
            });
            record
        }
    };
    if until_track {
        for s in [Stage::Simulate, Stage::Export] {
            run.finish(skipped(s, "stopped after tracking"));
        }
        run.report.seconds = started.elapsed().as_secs_f64();
        return Ok((run.report, Some((template_tess, record))));
    }
    let tracks = &record.tracks;

    // ---- simulation with effects.
    let t_sim = Instant::now();
    let recording = match run.cache.get("simulate", sim_key) {
        Lookup::Hit(bytes) if tessera_sim::decode(&bytes).is_ok() => {
            let rec = tessera_sim::decode(&bytes)?;
            run.finish(StageReport {
                stage: Stage::Simulate,
                status: StageStatus::Cached,
                computed: 0,
                cached: rec.frame_count(),
                corrupt: 0,
                seconds: t_sim.elapsed().as_secs_f64(),
                detail: format!("{} bodies, {} frames", rec.body_count(), rec.frame_count()),
            });
            rec
        }
        lookup => {
            if !may_compute(Stage::Simulate) {
                return Err(missing(Stage::Simulate, only));
            }
            let corrupt = usize::from(!matches!(lookup, Lookup::Miss));
            let effects = scene.effect_settings().map_err(|(i, k, m)| PipelineError::Scene {
                file: "(scene)".into(),
                line: 1,
                key: format!("effects[{i}].{k}"),
                message: m,
            })?;
            let mut stack = tessera_effects::EffectStack::from_settings(&effects, None)?;
            let props = scene.props(&template_tess, tracks);
            let settings = scene.sim_settings();
            let mut last = 0u64;
            let mut stop = false;
            let out = {
                let progress = &mut run.progress;
                tessera_effects::run_shot(
                    &template_tess,
                    tracks,
                    &settings,
                    &props,
                    &mut stack,
                    &scene.run_settings(),
                    |step, total| {
                        if step == total || step >= last + (total / 100).max(1) {
                            last = step;
                            let p = Progress {
                                stage: Stage::Simulate,
                                done: step,
                                total,
                                message: format!("step {step}"),
                                finished: None,
                            };
                            stop |= progress(&p).is_break();
                        }
                    },
                )?
            };
            if stop {
                return Err(PipelineError::Cancelled {
                    stage: "simulate",
                    done: last,
                    total: last,
                });
            }
            let rec = out.sim.recording;
            for w in &out.sim.warnings {
                run.report.warnings.push(format!("simulation: {w}"));
            }
            run.cache.put("simulate", sim_key, &tessera_sim::encode(&rec)?)?;
            let ms = out.timings.physics.median;
            run.finish(StageReport {
                stage: Stage::Simulate,
                status: StageStatus::Computed,
                computed: rec.frame_count(),
                cached: 0,
                corrupt,
                seconds: t_sim.elapsed().as_secs_f64(),
                detail: format!(
                    "{} bodies, {} frames, {} steps, physics {ms:.1} ms per step (median), {} released",
                    rec.body_count(),
                    rec.frame_count(),
                    out.timings.steps,
                    out.releases.released_count()
                ),
            });
            rec
        }
    };
    run.report.sim_key = Some(sim_key);
    run.report.bodies = recording.body_count();
    run.report.recorded_frames = recording.frame_count();
    run.report.released = released_at_end(&recording);
    if only == Some(Stage::Simulate) {
        run.finish(skipped(Stage::Export, "--only simulate"));
        run.report.seconds = started.elapsed().as_secs_f64();
        return Ok((run.report, None));
    }

    // ---- export.
    let t_export = Instant::now();
    if let Lookup::Hit(bytes) = run.cache.get("export", export_key)
        && let Some(files) = manifest_holds(&bytes)
        && !options.skip_existing
    {
        run.report.outputs = files;
        run.finish(StageReport {
            stage: Stage::Export,
            status: StageStatus::Cached,
            computed: 0,
            cached: run.report.outputs.len(),
            corrupt: 0,
            seconds: t_export.elapsed().as_secs_f64(),
            detail: format!(
                "{} files in {} unchanged",
                run.report.outputs.len(),
                out_dir.display()
            ),
        });
    } else {
        let range = match (&options.frames, export_chunk) {
            (Some(list), true) if !list.is_empty() => {
                let (lo, hi) = (list.iter().min(), list.iter().max());
                FrameRange { first: lo.copied(), last: hi.copied() }
            }
            _ => FrameRange::ALL,
        };
        let whole_files = range == FrameRange::ALL;
        let files = export_all(
            &mut run,
            &template_tess,
            &record,
            &recording,
            &out_dir,
            range,
            whole_files,
            options.skip_existing,
        )?;
        let manifest = manifest_of(&files)?;
        run.cache.put("export", export_key, manifest.as_bytes())?;
        let n = files.len();
        run.report.outputs = files;
        run.finish(StageReport {
            stage: Stage::Export,
            status: StageStatus::Computed,
            computed: n,
            cached: 0,
            corrupt: 0,
            seconds: t_export.elapsed().as_secs_f64(),
            detail: format!("{n} files in {}", out_dir.display()),
        });
    }
    run.report.seconds = started.elapsed().as_secs_f64();
    Ok((run.report, None))
}

enum InputKind {
    Source(String),
    Pattern(FramePattern),
}

/// The capture settings without the frame list (a longer shot reuses the same frames).
/// The cache stage of the tracker's state after the frames fitted so far.
const TRACK_PROGRESS: &str = "track-progress";

fn capture_sans_frames(c: &tessera_capture::CaptureSettings) -> tessera_capture::CaptureSettings {
    tessera_capture::CaptureSettings { frames: Vec::new(), ..c.clone() }
}

fn missing(stage: Stage, only: Option<Stage>) -> PipelineError {
    match only {
        Some(o) => PipelineError::Options(format!(
            "--only {o}: the {stage} stage's result for this scene is not in the cache; run the \
             earlier stages first (without --only, or --only {stage})"
        )),
        None => PipelineError::Options(format!(
            "the {stage} stage's cached result disappeared during the run; run again"
        )),
    }
}

struct FrameWork {
    payload: Vec<u8>,
    cells: usize,
    capture_seconds: f64,
    warning: Option<String>,
}

fn frame_cloud(
    input: &Input,
    capture: &tessera_capture::CaptureSettings,
    frame: i64,
) -> Result<PointCloud, PipelineError> {
    match input {
        Input::Source(source) => Ok(capture_frame(source.as_ref(), frame, capture)
            .map_err(|e| PipelineError::Capture { frame, source: e })?
            .cloud),
        Input::Pattern(p) => {
            let path = p.path(frame);
            let cloud = tessera_io::read_point_cloud(&path)?;
            if cloud.normals.is_none() {
                return Err(PipelineError::Options(format!(
                    "{}: the cloud has no normals (the CVT needs oriented points)",
                    path.display()
                )));
            }
            Ok(cloud)
        }
    }
}

fn frame_tessellation(
    cloud: &PointCloud,
    settings: &CvtSettings,
) -> Result<Tessellation, tessera_cvt::CvtError> {
    check_cells_for_cloud(cloud, settings.cells)?;
    let (shape, _) = Shape::from_cloud(cloud, &CloudShapeSettings::default())?;
    Ok(tessellate(&shape, settings)?.tessellation)
}

/// Captures frame `f`, tessellates it and encodes what tracking needs.
fn frame_work(
    scene: &Scene,
    input: &Input,
    capture: &tessera_capture::CaptureSettings,
    f: i64,
    template: bool,
    observe_settings: &tessera_track::ObserveSettings,
) -> Result<FrameWork, PipelineError> {
    let t0 = Instant::now();
    let cloud = frame_cloud(input, capture, f)?;
    let capture_seconds = t0.elapsed().as_secs_f64();
    let settings = scene.cvt_settings(f, template);
    if template {
        let tess = frame_tessellation(&cloud, &settings)
            .map_err(|e| PipelineError::Cvt { frame: f, source: e })?;
        let ply =
            tessera_io::tessellation::tessellation_to_ply(&tess, PlyFormat::BinaryLittleEndian)?;
        let payload = tessera_io::ply::ply_to_bytes(&ply, "template")?;
        return Ok(FrameWork { payload, cells: tess.len(), capture_seconds, warning: None });
    }
    let (cells, warning) = match frame_tessellation(&cloud, &settings) {
        Ok(t) => (Some(t), None),
        // A frame whose surface cannot be rebuilt keeps its surface points, as `tessera track`.
        Err(e) => (
            None,
            Some(format!("frame {f}: no tessellation ({e}); fitting its surface points only")),
        ),
    };
    let obs = observe(cells.as_ref(), &cloud, f, observe_settings)?;
    Ok(FrameWork {
        payload: encode_observations(&obs),
        cells: cells.as_ref().map_or(0, Tessellation::len),
        capture_seconds,
        warning,
    })
}

fn decode_entry(template: bool, bytes: &[u8]) -> Result<(), ()> {
    if template {
        decode_template(bytes).map(|_| ())
    } else {
        decode_observations(bytes).map(|_| ())
    }
}

fn decode_template(bytes: &[u8]) -> Result<Tessellation, ()> {
    tessera_io::read_tessellation_from_bytes(bytes, "template cache").map_err(|_| ())
}

/// Reads little-endian numbers off the front of a byte slice.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], ()> {
        if self.0.len() < N {
            return Err(());
        }
        let (head, rest) = self.0.split_at(N);
        self.0 = rest;
        head.try_into().map_err(|_| ())
    }
    fn u8(&mut self) -> Result<u8, ()> {
        Ok(self.take::<1>()?[0])
    }
    fn u64(&mut self) -> Result<u64, ()> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    fn usize(&mut self) -> Result<usize, ()> {
        usize::try_from(self.u64()?).map_err(|_| ())
    }
    fn i64(&mut self) -> Result<i64, ()> {
        Ok(i64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64, ()> {
        Ok(f64::from_le_bytes(self.take()?))
    }
    fn f32(&mut self) -> Result<f32, ()> {
        Ok(f32::from_le_bytes(self.take()?))
    }
}

const STATE_MAGIC: &[u8; 8] = b"TSRTRK01";

/// The tracker's state after the frames fitted so far (the `track-progress` entry). Layout,
/// little endian: magic, u64 frames n, patches k, cells c, cursor; per frame a u8 flag and,
/// when set, k poses of 7 f64; per frame its report (u64 index, i64 number, f64 time, u8
/// status code, u64 iterations, surface and inner observations, 11 f64 in field order); u64
/// window length and its frame indices; k mean poses; c error sums; c error weights.
fn encode_state(s: &TrackerState) -> Vec<u8> {
    let k = s.mean.len();
    let mut b = Vec::new();
    let u = |b: &mut Vec<u8>, x: usize| b.extend_from_slice(&(x as u64).to_le_bytes());
    let f = |b: &mut Vec<u8>, x: f64| b.extend_from_slice(&x.to_le_bytes());
    b.extend_from_slice(STATE_MAGIC);
    for x in [s.poses.len(), k, s.cell_error_sum.len(), s.cursor] {
        u(&mut b, x);
    }
    for p in &s.poses {
        b.push(u8::from(p.is_some()));
        for a in p.iter().flatten() {
            a.iter().for_each(|&x| f(&mut b, x));
        }
    }
    for r in &s.reports {
        u(&mut b, r.index);
        b.extend_from_slice(&r.stamp.number.to_le_bytes());
        f(&mut b, r.stamp.time);
        b.push(r.status.code());
        for x in [r.iterations, r.surface_observations, r.inner_observations] {
            u(&mut b, x);
        }
        for x in [
            r.surface_rms,
            r.inner_rms,
            r.outlier_fraction,
            r.rigidity_rms,
            r.surface_sigma,
            r.inner_sigma,
            r.last_update,
            r.seconds,
            r.association_seconds,
            r.assembly_seconds,
            r.solve_seconds,
        ] {
            f(&mut b, x);
        }
    }
    u(&mut b, s.history.len());
    for &h in &s.history {
        u(&mut b, h);
    }
    for a in &s.mean {
        a.iter().for_each(|&x| f(&mut b, x));
    }
    for &x in s.cell_error_sum.iter().chain(&s.cell_error_weight) {
        f(&mut b, x);
    }
    b
}

/// Decodes [`encode_state`]; whether the state fits the tracking is checked by
/// [`Tracker::resume`].
fn decode_state(b: &[u8]) -> Result<TrackerState, ()> {
    let mut r = Reader(b);
    if &r.take::<8>()? != STATE_MAGIC {
        return Err(());
    }
    let (n, k, cells, cursor) = (r.usize()?, r.usize()?, r.usize()?, r.usize()?);
    // Counts a damaged entry could inflate are bounded by what the bytes can hold.
    if n > b.len() / 100 || k > b.len() / 56 || cells > b.len() / 16 {
        return Err(());
    }
    let pose = |r: &mut Reader<'_>| -> Result<[f64; 7], ()> {
        let mut a = [0.0; 7];
        for x in &mut a {
            *x = r.f64()?;
        }
        Ok(a)
    };
    let mut poses = Vec::with_capacity(n);
    for _ in 0..n {
        poses.push(match r.u8()? {
            0 => None,
            1 => Some((0..k).map(|_| pose(&mut r)).collect::<Result<Vec<_>, ()>>()?),
            _ => return Err(()),
        });
    }
    let mut reports = Vec::with_capacity(n);
    for _ in 0..n {
        let index = r.usize()?;
        let stamp = FrameStamp { number: r.i64()?, time: r.f64()? };
        let status = FrameStatus::from_code(r.u8()?).ok_or(())?;
        let (iterations, surface_observations, inner_observations) =
            (r.usize()?, r.usize()?, r.usize()?);
        let mut x = [0.0; 11];
        for v in &mut x {
            *v = r.f64()?;
        }
        reports.push(tessera_track::FrameReport {
            index,
            stamp,
            status,
            iterations,
            surface_observations,
            inner_observations,
            surface_rms: x[0],
            inner_rms: x[1],
            outlier_fraction: x[2],
            rigidity_rms: x[3],
            surface_sigma: x[4],
            inner_sigma: x[5],
            last_update: x[6],
            seconds: x[7],
            association_seconds: x[8],
            assembly_seconds: x[9],
            solve_seconds: x[10],
        });
    }
    let h = r.usize()?;
    if h > n {
        return Err(());
    }
    let history = (0..h).map(|_| r.usize()).collect::<Result<Vec<_>, ()>>()?;
    let mean = (0..k).map(|_| pose(&mut r)).collect::<Result<Vec<_>, ()>>()?;
    let cell_error_sum = (0..cells).map(|_| r.f64()).collect::<Result<Vec<_>, ()>>()?;
    let cell_error_weight = (0..cells).map(|_| r.f64()).collect::<Result<Vec<_>, ()>>()?;
    if !r.0.is_empty() {
        return Err(());
    }
    Ok(TrackerState { cursor, poses, reports, history, mean, cell_error_sum, cell_error_weight })
}

const OBS_MAGIC: &[u8; 8] = b"TSROBS01";

fn encode_observations(o: &Observations) -> Vec<u8> {
    let mut b =
        Vec::with_capacity(24 + o.inner_positions.len() * 32 + o.surface_positions.len() * 24);
    b.extend_from_slice(OBS_MAGIC);
    b.extend_from_slice(&(o.inner_positions.len() as u64).to_le_bytes());
    for p in &o.inner_positions {
        for x in p.to_array() {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for d in &o.inner_depths {
        b.extend_from_slice(&d.to_le_bytes());
    }
    b.extend_from_slice(&(o.surface_positions.len() as u64).to_le_bytes());
    for v in o.surface_positions.iter().chain(&o.surface_normals) {
        for x in v.to_array() {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    b
}

fn decode_observations(b: &[u8]) -> Result<Observations, ()> {
    let mut r = Reader(b);
    if &r.take::<8>()? != OBS_MAGIC {
        return Err(());
    }
    let n = r.u64()? as usize;
    if n > b.len() / 32 {
        return Err(());
    }
    let inner_positions = (0..n)
        .map(|_| Ok(DVec3::new(r.f64()?, r.f64()?, r.f64()?)))
        .collect::<Result<Vec<_>, ()>>()?;
    let inner_depths = (0..n).map(|_| r.f64()).collect::<Result<Vec<_>, ()>>()?;
    let m = r.u64()? as usize;
    if m > b.len() / 24 {
        return Err(());
    }
    let mut v3 = || Ok(Vec3::new(r.f32()?, r.f32()?, r.f32()?));
    let surface_positions = (0..m).map(|_| v3()).collect::<Result<Vec<_>, ()>>()?;
    let surface_normals = (0..m).map(|_| v3()).collect::<Result<Vec<_>, ()>>()?;
    if !r.0.is_empty() {
        return Err(());
    }
    Ok(Observations { inner_positions, inner_depths, surface_positions, surface_normals })
}

fn record_of(result: &TrackResult, scene: &Scene) -> TrackRecord {
    let info = serde_json::json!({
        "format": "tessera-tracks",
        "writer": PIPELINE_VERSION,
        "tracking": scene.tracking,
        "cvt": scene.cvt,
    })
    .to_string();
    track_record(result, info)
}

/// The track file's record of a tracking result (what `tessera track` and the pipeline
/// write): the cell poses, the template index, the cell patches and per-cell errors, and the
/// per-frame reports, with `info` as the free-form text of the file (JSON by convention).
pub fn track_record(result: &TrackResult, info: String) -> TrackRecord {
    let f32s = |f: fn(&tessera_track::FrameReport) -> f64| -> Vec<f32> {
        result.reports.iter().map(|r| f(r) as f32).collect()
    };
    TrackRecord {
        tracks: result.tracks.clone(),
        template_index: result.template_index,
        cell_patch: result.cell_patch.clone(),
        cell_error: result.cell_error.iter().map(|&e| e as f32).collect(),
        frame_status: result.reports.iter().map(|r| r.status.code()).collect(),
        frame_surface_rms: f32s(|r| r.surface_rms),
        frame_inner_rms: f32s(|r| r.inner_rms),
        frame_outlier_fraction: f32s(|r| r.outlier_fraction),
        info,
    }
}

fn released_at_end(rec: &SimRecording) -> usize {
    let Some(last) = rec.frame_count().checked_sub(1) else { return 0 };
    rec.frame_states(last)
        .map_or(0, |s| s.iter().filter(|st| !st.contains(CellState::ATTACHED)).count())
}

/// Writes every output the scene asks for; returns the files.
#[allow(clippy::too_many_arguments)] // one call site; the pieces of the shot it writes.
fn export_all(
    run: &mut Run<'_, '_>,
    tess: &Tessellation,
    tracks: &TrackRecord,
    rec: &SimRecording,
    out: &Path,
    range: FrameRange,
    whole_files: bool,
    skip_existing: bool,
) -> Result<Vec<PathBuf>, PipelineError> {
    let o = &run.scene.outputs;
    let input = ExportInput::new(tess, rec);
    std::fs::create_dir_all(out).map_err(|e| PipelineError::io(out, e))?;
    let mut jobs: Vec<&str> = Vec::new();
    if whole_files {
        if o.gltf {
            jobs.push("gltf");
        }
        if o.usd {
            jobs.push("usd");
        }
        if o.vat {
            jobs.push("vat");
        }
    }
    if o.meshes != MeshesOutput::None {
        jobs.push("meshes");
    }
    if o.points {
        jobs.push("points");
    }
    let total = jobs.len() as u64;
    let name = o.name.clone();
    let meshes = o.meshes;
    let mut files = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        let summary = match *job {
            "gltf" => export::export_gltf(
                &input,
                &export::GltfSettings { frames: range, ..Default::default() },
                &out.join(format!("{name}.glb")),
                None,
            )?,
            "usd" => export::export_usd(
                &input,
                &export::UsdSettings { frames: range, ..Default::default() },
                &out.join(format!("{name}.usda")),
                None,
            )?,
            "vat" => export::export_vat(
                &input,
                &export::VatSettings { frames: range, name: name.clone(), ..Default::default() },
                &out.join("vat"),
                None,
            )?,
            "meshes" => export::export_mesh_sequence(
                &input,
                &export::MeshSequenceSettings {
                    frames: range,
                    pattern: format!("{name}.####"),
                    format: if meshes == MeshesOutput::Obj {
                        export::MeshFormat::Obj
                    } else {
                        export::MeshFormat::Ply
                    },
                    skip_existing,
                    ..Default::default()
                },
                &out.join("meshes"),
                None,
            )?,
            _ => export::export_points(
                &input,
                &export::PointsSettings {
                    frames: range,
                    pattern: format!("{name}.####"),
                    skip_existing,
                },
                &out.join("points"),
                None,
            )?,
        };
        files.extend(summary.files);
        files.extend(summary.skipped);
        if run.emit(Stage::Export, i as u64 + 1, total, format!("{job} written")).is_break() {
            return Err(PipelineError::Cancelled { stage: "export", done: i as u64 + 1, total });
        }
    }
    if whole_files {
        // The tracked performance and its template beside the shot, as `tessera track` writes
        // them, so that `tessera view OUTPUT_DIR` and other tools can open the kinematics.
        let tracks_path = out.join(format!("{name}.tracks"));
        crate::cache::write_atomic(&tracks_path, &tessera_io::tracks_to_bytes(tracks)?)?;
        let template_path = out.join(format!("{name}.template.ply"));
        let ply =
            tessera_io::tessellation::tessellation_to_ply(tess, PlyFormat::BinaryLittleEndian)?;
        let bytes = tessera_io::ply::ply_to_bytes(&ply, &template_path.display().to_string())?;
        crate::cache::write_atomic(&template_path, &bytes)?;
        files.push(tracks_path);
        files.push(template_path);
    }
    Ok(files)
}

/// The export manifest: one line per file, `SIZE CHECKSUM PATH`.
fn manifest_of(files: &[PathBuf]) -> Result<String, PipelineError> {
    let mut text = String::new();
    for f in files {
        let bytes = std::fs::read(f).map_err(|e| PipelineError::io(f, e))?;
        text.push_str(&format!("{} {:016x} {}\n", bytes.len(), fnv1a64(&bytes), f.display()));
    }
    Ok(text)
}

/// The files of a manifest when every one of them is still there with the same bytes.
fn manifest_holds(bytes: &[u8]) -> Option<Vec<PathBuf>> {
    let text = std::str::from_utf8(bytes).ok()?;
    let mut files = Vec::new();
    for line in text.lines() {
        let mut parts = line.splitn(3, ' ');
        let size: u64 = parts.next()?.parse().ok()?;
        let sum = u64::from_str_radix(parts.next()?, 16).ok()?;
        let path = PathBuf::from(parts.next()?);
        let meta = std::fs::metadata(&path).ok()?;
        if meta.len() != size {
            return None;
        }
        let content = std::fs::read(&path).ok()?;
        if fnv1a64(&content) != sum {
            return None;
        }
        files.push(path);
    }
    Some(files)
}

/// Writes `text` to `path` atomically (used by callers that save scenes next to outputs).
pub fn write_text_atomic(path: &Path, text: &str) -> Result<(), PipelineError> {
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn observations_round_trip_and_truncation_is_refused() {
        let o = Observations {
            inner_positions: vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-1.0, 0.5, 1e-9)],
            inner_depths: vec![0.1, 0.2],
            surface_positions: vec![Vec3::new(0.5, 0.25, 1.0)],
            surface_normals: vec![Vec3::Y],
        };
        let b = encode_observations(&o);
        let back = decode_observations(&b).unwrap();
        assert_eq!(back.inner_positions, o.inner_positions);
        assert_eq!(back.inner_depths, o.inner_depths);
        assert_eq!(back.surface_positions, o.surface_positions);
        assert_eq!(back.surface_normals, o.surface_normals);
        assert!(decode_observations(&b[..b.len() - 1]).is_err());
        assert!(decode_observations(&b[1..]).is_err());
    }

    #[test]
    fn tracker_states_round_trip_and_damage_is_refused() {
        let stamp = |i: usize| FrameStamp { number: i as i64 + 1, time: i as f64 * 0.02 };
        let report = |i: usize, status| tessera_track::FrameReport {
            index: i,
            stamp: stamp(i),
            status,
            iterations: 3 * i,
            surface_observations: 100 + i,
            inner_observations: 7,
            surface_rms: 0.1 / (i as f64 + 1.0),
            inner_rms: 1.5,
            outlier_fraction: 0.25,
            rigidity_rms: f64::NAN,
            surface_sigma: 2.0,
            inner_sigma: 3.0,
            last_update: 1e-9,
            seconds: 0.5,
            association_seconds: 0.1,
            assembly_seconds: 0.2,
            solve_seconds: 0.3,
        };
        let pose = |x: f64| [x, -x, 0.5, 0.0, 0.6, 0.0, 0.8];
        let state = TrackerState {
            cursor: 2,
            poses: vec![Some(vec![pose(0.0), pose(1.0)]), Some(vec![pose(2.0), pose(3.0)]), None],
            reports: vec![
                report(0, FrameStatus::Template),
                report(1, FrameStatus::Fitted),
                report(2, FrameStatus::Pending),
            ],
            history: vec![0, 1],
            mean: vec![pose(0.1), pose(0.2)],
            cell_error_sum: vec![1.0, 2.0, 3.0],
            cell_error_weight: vec![0.5, 0.0, 4.0],
        };
        let bytes = encode_state(&state);
        let back = decode_state(&bytes).unwrap();
        // NaN != NaN: compare the encodings.
        assert_eq!(encode_state(&back), bytes);
        assert_eq!(back.poses, state.poses);
        assert_eq!(back.reports[1].surface_rms, state.reports[1].surface_rms);
        assert!(decode_state(&bytes[..bytes.len() - 1]).is_err());
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(decode_state(&extra).is_err());
        let mut bad_flag = bytes.clone();
        bad_flag[40] = 7;
        assert!(decode_state(&bad_flag).is_err());
    }

    #[test]
    fn stage_names_round_trip() {
        for s in Stage::ALL {
            assert_eq!(Stage::parse(s.name()), Some(s));
        }
        assert_eq!(Stage::parse("tracking"), Some(Stage::Track));
        assert_eq!(Stage::parse("paint"), None);
    }
}
