//! The per-frame CVT stage (with the capture it needs): each frame's clipped CVT, cached as
//! the frame's observations (CVT sites with depth, surface points), and the template frame's
//! tessellation. Frames run in parallel, a batch of one frame per thread at a time; each
//! frame is stored as it finishes, so that a stopped run resumes after the last one.

use std::time::Instant;

use rayon::prelude::*;
use tessera_capture::CaptureSettings;
use tessera_core::Tessellation;
use tessera_cvt::{
    CloudShapeSettings, CvtSettings, CvtSites, FrameSurface, sites_of_surface, tessellate_surface,
};
use tessera_io::PlyFormat;
use tessera_track::{Observations, ObserveSettings, observe_points};

use super::capture::{Input, frame_cloud};
use super::{Found, Run, cancelled};
use crate::PipelineError;
use crate::report::{Stage, StageReport, StageStatus};
use crate::scene::Scene;

/// Runs the capture and CVT stages over the frames this run needs (its chunk, or every frame
/// when a later stage needs them all) and reports both.
///
/// # Errors
/// A frame to compute under `--only` a later stage, a failing capture or CVT, a cache that
/// cannot be written, or a stop asked by the progress callback.
pub(crate) fn run(run: &mut Run<'_, '_>) -> Result<(), PipelineError> {
    // A run of the simulation or the export only (a farm task) whose tracks are cached needs
    // no frame, so none is read: each of the hundreds of export chunks of a long take would
    // read every frame's observations again.
    if run.options.only.is_some_and(|o| o > Stage::Track)
        && run.cache.exists("track", run.keys.track)
    {
        run.skip(&[Stage::Capture, Stage::Cvt], "not needed: the tracks are cached");
        return Ok(());
    }
    let t = Instant::now();
    let frames = frames_needed(run);
    let template_frame = run.shot.template_frame;
    let (mut todo, mut corrupt) = (Vec::new(), 0);
    for &f in &frames {
        let entry = run.keys.frame(f, template_frame);
        match run.find(entry, |b| decode_entry(f == template_frame, b)) {
            Found::Hit(()) => {}
            Found::Corrupt => {
                corrupt += 1;
                todo.push(f);
            }
            Found::Miss => todo.push(f),
        }
    }
    let cached = frames.len() - todo.len();
    if !todo.is_empty() {
        run.require(Stage::Cvt)?;
    }
    let capture_seconds = compute_frames(run, &todo, cached, frames.len())?;
    let computed = todo.len();
    let not_captured = frames.len() - computed;
    run.finish(StageReport {
        stage: Stage::Capture,
        status: StageStatus::of(computed, not_captured),
        computed,
        cached: not_captured,
        corrupt: 0,
        seconds: capture_seconds,
        detail: format!(
            "{computed} frames captured, {not_captured} not needed (their CVT is cached)"
        ),
    });
    run.finish(StageReport {
        stage: Stage::Cvt,
        status: StageStatus::of(computed, cached),
        computed,
        cached,
        corrupt,
        seconds: (t.elapsed().as_secs_f64() - capture_seconds).max(0.0),
        detail: format!(
            "{} cells per frame, {computed} frames computed, {cached} cached",
            run.scene.cvt.cells
        ),
    });
    Ok(())
}

/// The frames whose CVT this run looks up: the chunk when the CVT stage runs, every frame
/// when only later stages run and need them all, none otherwise.
fn frames_needed(run: &Run<'_, '_>) -> Vec<i64> {
    let shot = &run.shot;
    let cvt_wanted = run.options.only.is_none_or(|o| o <= Stage::Cvt);
    if cvt_wanted {
        shot.chunk.clone()
    } else if shot.whole {
        shot.frames.clone()
    } else {
        Vec::new()
    }
}

/// Captures and tessellates the frames of `todo`, storing each; returns the seconds spent
/// capturing.
fn compute_frames(
    run: &mut Run<'_, '_>,
    todo: &[i64],
    cached: usize,
    total: usize,
) -> Result<f64, PipelineError> {
    let (scene, template_frame) = (run.scene, run.shot.template_frame);
    let observe_settings = scene.observe_settings();
    let total = total as u64;
    let mut done = cached as u64;
    let mut capture_seconds = 0.0;
    let mut noted = false;
    let threads = rayon::current_num_threads().max(1);
    for batch in todo.chunks(threads) {
        let source = run.capture.input()?;
        let capture = &run.capture.settings;
        let results: Vec<Result<FrameWork, PipelineError>> = batch
            .par_iter()
            .map(|&f| frame_work(scene, source, capture, f, f == template_frame, &observe_settings))
            .collect();
        for (&f, result) in batch.iter().zip(results) {
            let work = result?;
            capture_seconds += work.capture_seconds;
            run.store(run.keys.frame(f, template_frame), &work.payload)?;
            if let Some(w) = work.warning {
                run.report.warnings.push(w);
            }
            // What reading the frame's file had to make up, said for the first such frame.
            if let Some(note) = work.note
                && !noted
            {
                noted = true;
                run.report.warnings.push(format!("{note} (said once for all frames)"));
            }
            done += 1;
            let msg = format!("frame {f}: {} cells", work.cells);
            // Both events go out before a stop is honoured.
            if run.emit(Stage::Capture, done, total, format!("frame {f}")).is_break()
                | run.emit(Stage::Cvt, done, total, msg).is_break()
            {
                return Err(cancelled(Stage::Cvt, done, total));
            }
        }
    }
    Ok(capture_seconds)
}

/// One frame's cache payload and what the report says of it.
struct FrameWork {
    payload: Vec<u8>,
    cells: usize,
    capture_seconds: f64,
    warning: Option<String>,
    /// What reading the frame's file made up (normals, samples of a mesh), if anything.
    note: Option<String>,
}

/// Captures frame `f`, tessellates it and encodes what tracking needs.
fn frame_work(
    scene: &Scene,
    input: &Input,
    capture: &CaptureSettings,
    f: i64,
    template: bool,
    observe_settings: &ObserveSettings,
) -> Result<FrameWork, PipelineError> {
    let t0 = Instant::now();
    let (cloud, note) = frame_cloud(input, capture, f)?;
    let capture_seconds = t0.elapsed().as_secs_f64();
    let settings = scene.cvt_settings(f, template);
    if template {
        let tess = tessellate_frame(&cloud, &settings)
            .map_err(|e| PipelineError::Cvt { frame: f, source: e })?;
        let ply =
            tessera_io::tessellation::tessellation_to_ply(&tess, PlyFormat::BinaryLittleEndian)?;
        let payload = tessera_io::ply::ply_to_bytes(&ply, "template")?;
        return Ok(FrameWork { payload, cells: tess.len(), capture_seconds, warning: None, note });
    }
    let (cells, warning) = match frame_sites(&cloud, &settings) {
        Ok(t) => (Some(t), None),
        // A frame whose surface cannot be rebuilt keeps its surface points, as `tessera track`.
        Err(e) => (
            None,
            Some(format!("frame {f}: no tessellation ({e}); fitting its surface points only")),
        ),
    };
    let inner = cells.as_ref().map(|c| (&c.sites[..], &c.depth[..]));
    let obs = observe_points(inner, &cloud, f, observe_settings)?;
    Ok(FrameWork {
        payload: obs.to_bytes(),
        cells: cells.as_ref().map_or(0, CvtSites::len),
        capture_seconds,
        warning,
        note,
    })
}

/// The tessellation of one captured frame's cloud, as the stages make it: the screened
/// Poisson surface of the cloud, then the CVT of its inside ([`tessellate_surface`] with the
/// default reconstruction).
///
/// # Errors
/// Too few points for the cells asked, a surface that cannot be rebuilt, or the CVT's own
/// errors.
pub fn tessellate_frame(
    cloud: &tessera_core::PointCloud,
    settings: &CvtSettings,
) -> Result<Tessellation, tessera_cvt::CvtError> {
    let surface = FrameSurface::Cloud(cloud);
    let cells = tessellate_surface(surface, &CloudShapeSettings::default(), settings, &mut |_| {})?;
    Ok(cells.result.tessellation)
}

/// The CVT sites of one captured frame with their cells' depths, as the stages observe a
/// frame other than the template's: [`tessellate_frame`] without the cells' polyhedra
/// ([`sites_of_surface`]); the same sites.
///
/// # Errors
/// As [`tessellate_frame`].
pub fn frame_sites(
    cloud: &tessera_core::PointCloud,
    settings: &CvtSettings,
) -> Result<CvtSites, tessera_cvt::CvtError> {
    let surface = FrameSurface::Cloud(cloud);
    let sites = sites_of_surface(surface, &CloudShapeSettings::default(), settings, &mut |_| {})?;
    Ok(sites.result)
}

/// Whether a cached frame decodes (its payload is not kept: tracking reads it again).
fn decode_entry(template: bool, bytes: &[u8]) -> Option<()> {
    if template {
        decode_template(bytes).map(|_| ())
    } else {
        Observations::from_bytes(bytes).ok().map(|_| ())
    }
}

/// The template frame's tessellation from its cache payload.
pub(crate) fn decode_template(bytes: &[u8]) -> Option<Tessellation> {
    tessera_io::read_tessellation_from_bytes(bytes, "template cache").ok()
}
