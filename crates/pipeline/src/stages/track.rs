//! The tracking stage: the template (the template frame's tessellation and surface points,
//! its patches) fitted through every frame's cached observations, cached as a track file
//! (tessera-io `tracks` format).
//!
//! Tracking is sequential: every few seconds (and before a stop) the tracker's state is
//! stored in the `track-progress` entry of the track key (overwritten each time, removed when
//! the tracks are cached), and a resumed run continues from it with [`Tracker::resume`].

use std::time::Instant;

use tessera_capture::{CaptureSettings, SourceSpec, ground_truth, open_source};
use tessera_core::{AnimatedMesh, FrameStamp, Tessellation};
use tessera_io::TrackRecord;
use tessera_track::{
    FrameStatus, Observations, Template, TrackResult, TrackSettings, Tracker, TrackerState,
    build_template,
};

use super::capture::frame_cloud;
use super::cvt::decode_template;
use super::keys::PIPELINE_VERSION;
use super::{Computed, Entry, Found, Run, cancelled};
use crate::PipelineError;
use crate::report::Stage;
use crate::scene::Scene;

/// The cache folder of the tracker's state after the frames fitted so far.
const TRACK_PROGRESS: &str = "track-progress";

/// Seconds of tracking between two stores of the tracker's state: what a killed run loses
/// at most.
const CHECKPOINT_SECONDS: f64 = 5.0;

/// The template frame's tessellation, which the CVT stage cached (tracking, simulation and
/// export need it).
///
/// # Errors
/// When it is not in the cache.
pub(crate) fn template(run: &mut Run<'_, '_>) -> Result<Tessellation, PipelineError> {
    let entry = Entry { folder: "template", key: run.keys.template };
    let tess = run.need(Stage::Cvt, entry, decode_template)?;
    run.report.cells = tess.len();
    Ok(tess)
}

/// Runs (or takes from the cache) the tracking stage.
///
/// # Errors
/// Observations missing from the cache, a failing fit, a cache that cannot be written, or a
/// stop asked by the progress callback.
pub(crate) fn run(
    run: &mut Run<'_, '_>,
    template_tess: &Tessellation,
) -> Result<TrackRecord, PipelineError> {
    let entry = Entry { folder: "track", key: run.keys.track };
    let (frames, patches) = (run.shot.frames.len(), run.scene.tracking.template.patches);
    let record = run.cached(
        Stage::Track,
        entry,
        |lookup| Found::of(lookup, |b| tessera_io::read_tracks_from_bytes(b, "track cache").ok()),
        |_| (frames, format!("{frames} frames, {patches} patches")),
        |run| track(run, template_tess),
    )?;
    // The finished tracks supersede the progress entry.
    let _ = std::fs::remove_file(run.cache.path(TRACK_PROGRESS, run.keys.track));
    Ok(record)
}

/// Builds the template and fits the frames not fitted yet.
fn track(
    run: &mut Run<'_, '_>,
    template_tess: &Tessellation,
) -> Result<Computed<TrackRecord>, PipelineError> {
    let scene = run.scene;
    let stamps = run.capture.settings.stamps();
    // The template needs its frame's cloud (its surface points).
    let (cloud, _) =
        frame_cloud(run.capture.input()?, &run.capture.settings, run.shot.template_frame)?;
    let template = build_template(template_tess, &cloud, &scene.template_settings())?;
    let settings = scene.track_settings();
    let (mut tracker, corrupt) = resume_or_start(run, &template, &stamps, &settings)?;
    // Frames fitted in an earlier run (the template counts as one of them).
    let resumed = match tracker.progress().0 {
        1 => 0,
        c => c,
    };
    fit_frames(run, &mut tracker, &stamps)?;
    let result = tracker.finish();
    let record = record_of(&result, scene);
    let frames = run.shot.frames.len();
    let detail = format!(
        "{frames} frames, {} patches, {} skipped{}",
        template.patch_count(),
        result.skipped().len(),
        if resumed > 0 { format!(", resumed after {resumed} frames") } else { String::new() }
    );
    Ok(Computed {
        payload: tessera_io::tracks_to_bytes(&record)?,
        value: record,
        computed: frames.saturating_sub(resumed),
        resumed,
        corrupt,
        detail,
    })
}

/// A tracker resumed from the cached state after the frames fitted last time, if a valid
/// one is cached; a damaged or unfitting one is counted as corrupt (and overwritten by the
/// next frame's state), and the tracking starts from the template.
fn resume_or_start<'t>(
    run: &Run<'_, '_>,
    template: &'t Template,
    stamps: &[FrameStamp],
    settings: &TrackSettings,
) -> Result<(Tracker<'t>, usize), PipelineError> {
    let index = run.shot.template_index;
    let entry = Entry { folder: TRACK_PROGRESS, key: run.keys.track };
    let found = run.find(entry, |bytes| {
        let state = TrackerState::from_bytes(bytes).ok()?;
        Tracker::resume(template, stamps, index, settings, state).ok()
    });
    let corrupt = found.corrupt();
    let tracker = match found {
        Found::Hit(tracker) => tracker,
        Found::Corrupt | Found::Miss => Tracker::new(template, stamps, index, settings)?,
    };
    Ok((tracker, corrupt))
}

/// Fits the remaining frames in the tracker's order, storing its state after each.
fn fit_frames(
    run: &mut Run<'_, '_>,
    tracker: &mut Tracker<'_>,
    stamps: &[FrameStamp],
) -> Result<(), PipelineError> {
    let progress = Entry { folder: TRACK_PROGRESS, key: run.keys.track };
    let total = stamps.len() as u64;
    let mut fitted = tracker.progress().0 as u64;
    let mut stored = Instant::now();
    while let Some(i) = tracker.next_frame() {
        let f = stamps[i].number;
        let entry = Entry { folder: "cvt", key: run.keys.cvt(f) };
        let obs = run.need(Stage::Cvt, entry, |b| Observations::from_bytes(b).ok())?;
        let report = tracker.fit_frame(i, &obs)?;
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
        let stop = run.emit(Stage::Track, fitted, total, msg).is_break();
        // The state holds every pose fitted so far (56 bytes a patch a frame), so storing it
        // after every frame would cost more per frame as the take goes on (at 200 patches,
        // 31 MB written a frame at the end of a 2800-frame take): it is stored every
        // CHECKPOINT_SECONDS, and before a stop.
        if stop || stored.elapsed().as_secs_f64() >= CHECKPOINT_SECONDS {
            run.store(progress, &tracker.state().to_bytes())?;
            stored = Instant::now();
        }
        if stop {
            return Err(cancelled(Stage::Track, fitted, total));
        }
    }
    Ok(())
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

/// The ground truth of a track file that a shot wrote (`OUTPUT_DIR/NAME.tracks`), rebuilt from
/// the input and capture settings its info records: the source's posed reference surfaces at
/// the tracked frames. `None` when the file records no `source` (a capture read from a
/// pattern: its ground truth, if any, lies in the capture's folder, which the info names as
/// `capture_dir`).
///
/// # Errors
/// [`PipelineError::Options`] when the recorded settings cannot be read back;
/// [`PipelineError::Capture`] when the source cannot be opened or posed (a glTF file that
/// moved).
pub fn recorded_truth(record: &TrackRecord) -> Result<Option<AnimatedMesh>, PipelineError> {
    let Ok(info) = serde_json::from_str::<serde_json::Value>(&record.info) else {
        return Ok(None);
    };
    let input = &info["input"];
    let Some(source) = input["source"].as_str() else { return Ok(None) };
    let spec =
        SourceSpec::parse(source).map_err(|source| PipelineError::Capture { frame: 0, source })?;
    let mut settings: CaptureSettings = serde_json::from_value(info["capture"].clone())
        .map_err(|e| PipelineError::Options(format!("the track file's capture settings: {e}")))?;
    settings.frames = record.tracks.stamps.iter().map(|s| s.number).collect();
    settings.fps = input["fps"].as_f64().unwrap_or(record.tracks.fps);
    settings.origin_frame = input["origin_frame"].as_i64().unwrap_or(1);
    let source = open_source(&spec, &settings)
        .map_err(|source| PipelineError::Capture { frame: 0, source })?;
    let truth = ground_truth(source.as_ref(), &settings)
        .map_err(|source| PipelineError::Capture { frame: 0, source })?;
    Ok(Some(truth))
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
