//! `tessera track`, `tessera eval-track` and `tessera bench track`: volumetric tracking of a
//! template tessellation through a captured sequence.
//!
//! `tessera track CAPTURE_PATTERN --frames 1-126 --cells 5000 --patches 200 --out run.tracks`
//! reads each frame's oriented cloud, tessellates it (screened Poisson, then a clipped CVT;
//! or reads it from `--tessellations PATTERN` when `tessera cvt` made it already), fits the
//! template (the CVT of `--template-frame`, optimised for `--template-iterations`) and writes
//! the track file (tessera-io `tracks`) and the template tessellation beside it
//! (`run.template.ply`). Frame times come from `capture.json` beside the clouds when there is
//! one (`tessera capture` writes it), otherwise from `--fps`.
//!
//! `tessera eval-track run.tracks` scores a track file against the ground truth that
//! `tessera capture` writes beside the clouds (`truth/frame.####.ply`), or against a
//! fixed-topology mesh sequence (`--truth 'seq/mesh_####.obj'`; by default the tracked files
//! themselves when they were one), whose vertex i is the same surface point in every frame.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, Result};
use serde_json::{Value, json};
use tessera_bench::track::TrackBenchSettings;
use tessera_capture::{
    CaptureFolder, CaptureSettings, MeshSequenceSource, SourceSpec, check_frames, ground_truth,
};
use tessera_core::{AnimatedMesh, FrameStamp, PointCloud};
use tessera_cvt::CvtSettings;
use tessera_io::{
    FramePattern, FrameSpec, PlyFormat, TrackRecord, read_tessellation, read_tracks, scan_sequence,
    write_tessellation, write_tracks,
};
use tessera_pipeline::run::{frame_sites, read_oriented_frame, tessellate_frame};

/// Points sampled on each frame delivered as a mesh, as many as the virtual capture's default.
const MESH_POINTS: usize = 100_000;

/// A frame whose rebuilt volume is more than this many times the template frame's, or less
/// than its inverse, is not the same actor (a body keeps its volume within a few percent as
/// it moves; reconstructions that fill a gap between limbs add a tenth or two).
const SAME_ACTOR_VOLUME_RATIO: f64 = 1.5;
use tessera_track::{
    EvalSettings, FrameReport, FrameStatus, Observations, ObserveSettings, TemplateSettings,
    TrackResult, TrackSettings, TrackingMetrics, build_template, evaluate, observe_points,
};

use super::{Context, bad_input};
use crate::progress::Progress;

/// Arguments of `tessera track`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The captured clouds: a pattern (dir/frame.####.ply), a directory or a list.
    pub capture: String,
    /// Frames to track: 1-126, 1-240x2, 1,5,9 (default: every frame found).
    #[arg(long)]
    pub frames: Option<String>,
    /// Cells of every tessellation.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Patches (rigid parts) of the template.
    #[arg(long, default_value_t = TemplateSettings::default().patches)]
    pub patches: usize,
    /// The template frame (default: the first tracked frame).
    #[arg(long, allow_negative_numbers = true)]
    pub template_frame: Option<i64>,
    /// CVT iterations of the template frame.
    #[arg(long, default_value_t = 50)]
    pub template_iterations: usize,
    /// CVT iterations of every other frame.
    #[arg(long, default_value_t = 10)]
    pub cvt_iterations: usize,
    /// Read each frame's tessellation from this pattern (as `tessera cvt` writes it) instead
    /// of computing it; frames without a file are computed.
    #[arg(long)]
    pub tessellations: Option<String>,
    /// Capture rate when there is no capture.json beside the clouds, frames per second.
    #[arg(long, default_value_t = 50.0)]
    pub fps: f64,
    /// Surface points kept per frame for the fit.
    #[arg(long, default_value_t = ObserveSettings::default().surface_points)]
    pub surface_points: usize,
    /// EM iterations per frame.
    #[arg(long, default_value_t = TrackSettings::default().em_iterations)]
    pub iterations: usize,
    /// Weight of the local rigidity prior.
    #[arg(long, default_value_t = TrackSettings::default().rigidity_weight)]
    pub rigidity: f64,
    /// Frames in the sliding window of the mean pose.
    #[arg(long, default_value_t = TrackSettings::default().window)]
    pub window: usize,
    /// Seed of the tessellations' sites and of the subsamples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The track file to write; the template tessellation goes beside it (NAME.template.ply).
    #[arg(long, default_value = "track.tracks")]
    pub out: PathBuf,
}

/// Arguments of `tessera eval-track`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// The track file (`tessera track --out`).
    pub tracks: PathBuf,
    /// The template tessellation (default: the one the track file names).
    #[arg(long)]
    pub template: Option<PathBuf>,
    /// The capture folder holding capture.json and truth/ (default: the one the track file
    /// names).
    #[arg(long)]
    pub capture: Option<PathBuf>,
    /// The ground truth as a fixed-topology mesh sequence (seq/mesh_####.obj: vertex i the
    /// same surface point in every file), instead of a capture folder's truth. Default: the
    /// tracked meshes themselves when they were such a sequence and no capture.json lies
    /// beside them.
    #[arg(long, conflicts_with = "capture")]
    pub truth: Option<String>,
    /// Surface points compared per frame.
    #[arg(long, default_value_t = EvalSettings::default().points)]
    pub points: usize,
    /// The reference frame whose surface is sampled (default: the first tracked frame).
    #[arg(long, allow_negative_numbers = true)]
    pub reference_frame: Option<i64>,
    /// Print the error of every frame (the drift curve).
    #[arg(long)]
    pub curve: bool,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `tessera bench track`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Frames of the built-in runner to track (126 is RUNNER's length).
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Cells of every tessellation.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Patches of the template.
    #[arg(long, default_value_t = 200)]
    pub patches: usize,
    /// Points per captured frame.
    #[arg(long, default_value_t = 100_000)]
    pub points: usize,
    /// Per-frame CVT iterations.
    #[arg(long, default_value_t = 10)]
    pub cvt_iterations: usize,
    /// The scanner: multiview (the multi-view studio, default) or ideal.
    #[arg(long, default_value = "multiview")]
    pub studio: String,
    /// A tiny run (3 frames, 300 cells, 12 patches, 10 000 points) that only checks the
    /// benchmark works.
    #[arg(long)]
    pub smoke: bool,
}

/// Frame rate and origin of a capture, from its capture.json when there is one.
fn capture_timing(dir: &Path, fps: f64) -> (f64, i64) {
    match CaptureFolder::open_if_any(dir) {
        Ok(Some(folder)) => (folder.info.fps, folder.info.origin_frame),
        _ => (fps, 1),
    }
}

/// Per-frame CVT settings: the frame's own seed, so that frames share no sites.
fn cvt_settings(cells: usize, iterations: usize, seed: u64, frame: i64) -> CvtSettings {
    let mut s = CvtSettings { cells, seed, ..Default::default() }.for_frame(frame);
    s.optimizer.iterations = iterations;
    s
}

/// The record written to disk for a result.
fn record_of(result: &TrackResult, info: String) -> TrackRecord {
    tessera_pipeline::run::track_record(result, info)
}

/// `run.tracks` -> `run.template.ply`.
fn template_path(out: &Path) -> PathBuf {
    let stem =
        out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "track".into());
    out.with_file_name(format!("{stem}.template.ply"))
}

/// The flag of `tessera track` that sets a tracking setting's key, for error messages.
fn track_flag(key: &str) -> &str {
    match key {
        "patches" => "--patches",
        "surface_points" => "--surface-points",
        "em_iterations" => "--iterations",
        "rigidity_weight" => "--rigidity",
        "window" => "--window",
        other => other,
    }
}

/// Runs `tessera track`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    // Every setting is checked before any file is read.
    let template_settings =
        TemplateSettings { patches: args.patches, seed: args.seed, ..Default::default() };
    let settings = TrackSettings {
        em_iterations: args.iterations,
        rigidity_weight: args.rigidity,
        window: args.window,
        ..Default::default()
    };
    let observe_settings = ObserveSettings { surface_points: args.surface_points, seed: args.seed };
    for checked in [template_settings.validate(), settings.validate(), observe_settings.validate()]
    {
        if let Err(e) = checked {
            let flag = match &e {
                tessera_track::TrackError::InvalidSetting { name, .. } => track_flag(name),
                _ => "tracking settings",
            };
            return Err(anyhow::Error::new(e).context(format!("bad {flag}")));
        }
    }
    for (flag, iterations) in [
        ("--template-iterations", args.template_iterations),
        ("--cvt-iterations", args.cvt_iterations),
    ] {
        cvt_settings(args.cells, iterations, args.seed, 0)
            .validate()
            .with_context(|| format!("bad --cells or {flag}"))?;
    }
    let mut found = scan_sequence(&args.capture)
        .with_context(|| format!("reading the capture {}", args.capture))?;
    if let Some(spec) = &args.frames {
        let wanted = FrameSpec::parse(spec).with_context(|| format!("bad --frames `{spec}`"))?;
        found.retain(|(f, _)| wanted.contains(f));
        if found.len() < wanted.len() {
            let missing: Vec<i64> = wanted
                .iter()
                .copied()
                .filter(|f| !found.iter().any(|(g, _)| g == f))
                .take(5)
                .collect();
            return Err(bad_input(format!(
                "frames {missing:?} of --frames are not in {}",
                args.capture
            )));
        }
    }
    found.sort_by_key(|(f, _)| *f);
    if found.is_empty() {
        return Err(bad_input(format!("no frames in {}", args.capture)));
    }
    let dir = found[0].1.parent().map(Path::to_path_buf).unwrap_or_default();
    let (fps, origin) = capture_timing(&dir, args.fps);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(bad_input(format!("--fps {fps}: must be a positive rate")));
    }
    let stamps: Vec<FrameStamp> = found
        .iter()
        .map(|&(f, _)| FrameStamp { number: f, time: (f - origin) as f64 / fps })
        .collect();
    let template_index = match args.template_frame {
        None => 0,
        Some(t) => found.iter().position(|(f, _)| *f == t).ok_or_else(|| {
            bad_input(format!("--template-frame {t} is not among the tracked frames"))
        })?,
    };
    let cells_pattern = args
        .tessellations
        .as_deref()
        .map(FramePattern::parse)
        .transpose()
        .context("bad --tessellations pattern")?;
    // Clouds without normals get them estimated, meshes are sampled (with a warning each):
    // the same reading as a scene's `pattern`.
    let warned = std::cell::Cell::new(false);
    let read_cloud = |i: usize| -> Result<PointCloud> {
        let (f, path) = &found[i];
        let seed = args.seed.wrapping_add(*f as u64);
        let (cloud, note) = read_oriented_frame(path, MESH_POINTS, seed)?;
        if let Some(note) = note
            && !warned.replace(true)
        {
            crate::errln!("warning: {note} (said once for all frames)");
        }
        Ok(cloud)
    };

    let started = Instant::now();
    // The template: the template frame's CVT, optimised longer.
    let template_cloud = read_cloud(template_index)?;
    let template_cells = tessellate_frame(
        &template_cloud,
        &cvt_settings(args.cells, args.template_iterations, args.seed, found[template_index].0),
    )
    .with_context(|| format!("tessellating the template frame {}", found[template_index].0))?;
    let template = build_template(&template_cells, &template_cloud, &template_settings)?;
    let template_volume: f64 = template_cells.volumes.iter().sum();
    let template_seconds = started.elapsed().as_secs_f64();

    let progress = Progress::new(ctx, "track", stamps.len() as u64, "frames");
    progress.inc(1);
    let mut cvt_seconds = Vec::new();
    let mut warnings = Vec::new();
    // The library's tracking loop; this command only says where each frame's observations
    // come from (its cloud, and its tessellation: a file of `--tessellations` or the CVT).
    let mut observations = |i: usize| -> Result<Observations> {
        let frame = found[i].0;
        let cloud = read_cloud(i)?;
        let t0 = Instant::now();
        // The frame's inner points: its CVT sites and their cells' depths, with the cells'
        // total volume (the CVT's cells without their polyhedra, as the pipeline's stage).
        let inner = match cells_pattern.as_ref().map(|p| p.path(frame)).filter(|p| p.exists()) {
            Some(path) => {
                let t = read_tessellation(&path)?;
                t.validate().map_err(|e| {
                    bad_input(format!("{}: not a valid tessellation: {e}", path.display()))
                })?;
                let volume = t.volumes.iter().sum::<f64>();
                Some((t.sites, t.depth, volume))
            }
            None if cloud.is_empty() => None,
            None => {
                let s = cvt_settings(args.cells, args.cvt_iterations, args.seed, frame);
                match frame_sites(&cloud, &s) {
                    Ok(c) => {
                        let volume = c.volumes.iter().sum::<f64>();
                        Some((c.sites, c.depth, volume))
                    }
                    Err(e) => {
                        // A frame whose surface cannot be rebuilt keeps its surface points.
                        warnings.push(format!(
                            "frame {frame}: no tessellation ({e:#}); fitting its surface points only"
                        ));
                        None
                    }
                }
            }
        };
        cvt_seconds.push(t0.elapsed().as_secs_f64());
        if let Some((_, _, volume)) = &inner {
            let ratio = volume / template_volume;
            if !(1.0 / SAME_ACTOR_VOLUME_RATIO..=SAME_ACTOR_VOLUME_RATIO).contains(&ratio) {
                return Err(bad_input(format!(
                    "frame {frame} ({}) does not show the template frame's actor: its volume is \
                     {:.1} L against {:.1} L at frame {} ({ratio:.2} times); a take shows one \
                     actor throughout",
                    found[i].1.display(),
                    volume * 1e3,
                    template_volume * 1e3,
                    found[template_index].0,
                )));
            }
        }
        let inner = inner.as_ref().map(|(sites, depth, _)| (&sites[..], &depth[..]));
        Ok(observe_points(inner, &cloud, frame, &observe_settings)?)
    };
    let mut fitted = |report: &FrameReport| {
        progress.message(format!(
            "frame {}: fit {:.2} s, surface {:.1} mm, outliers {:.1}%",
            report.stamp.number,
            report.seconds,
            report.surface_rms * 1e3,
            report.outlier_fraction * 100.0
        ));
        progress.inc(1);
    };
    let result = tessera_track::track(
        &template,
        &stamps,
        template_index,
        &settings,
        &mut observations,
        &mut fitted,
    )?;
    progress.finish();
    for r in result.reports.iter().filter(|r| r.status == FrameStatus::Skipped) {
        warnings.push(format!(
            "frame {}: {} observations, skipped (poses interpolated)",
            r.stamp.number,
            r.surface_observations + r.inner_observations
        ));
    }

    let template_file = template_path(&args.out);
    if let Some(d) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    write_tessellation(&template_file, &template.tessellation, PlyFormat::BinaryLittleEndian)?;
    let info = json!({
        "format": "tessera-tracks",
        "capture": args.capture,
        "capture_dir": dir,
        "template": template_file.file_name().map(|n| n.to_string_lossy().into_owned()),
        "template_frame": found[template_index].0,
        "cells": template.cell_count(),
        "patches": template.patch_count(),
        "template_iterations": args.template_iterations,
        "cvt_iterations": args.cvt_iterations,
        "surface_points": args.surface_points,
        "em_iterations": settings.em_iterations,
        "rigidity_weight": settings.rigidity_weight,
        "window": settings.window,
        "seed": args.seed,
    });
    write_tracks(&args.out, &record_of(&result, info.to_string()))?;
    if !ctx.quiet {
        for w in &warnings {
            crate::errln!("warning: {w}");
        }
        let fitted: Vec<f64> = result
            .reports
            .iter()
            .filter(|r| r.status == FrameStatus::Fitted)
            .map(|r| r.seconds)
            .collect();
        let mean =
            |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
        crate::outln!(
            "tracked {} frames ({} skipped) of {}: {} cells in {} patches, template frame {}",
            stamps.len(),
            result.skipped().len(),
            args.capture,
            template.cell_count(),
            template.patch_count(),
            found[template_index].0
        );
        crate::outln!(
            "  template {:.1} s; per frame: CVT {:.2} s, fit {:.2} s; total {:.1} s",
            template_seconds,
            mean(&cvt_seconds),
            mean(&fitted),
            started.elapsed().as_secs_f64()
        );
        crate::outln!("  tracks:   {}", args.out.display());
        crate::outln!("  template: {}", template_file.display());
    }
    Ok(())
}

/// The true surfaces of `frames` from a capture folder (capture.json names their pattern).
fn read_truth(dir: &Path, frames: &[FrameStamp]) -> Result<AnimatedMesh> {
    let folder = CaptureFolder::open(dir)
        .map_err(|e| bad_input(format!("{e:#} (eval-track needs the capture's capture.json)")))?;
    Ok(folder.truth(frames)?)
}

/// The ground truth of `frames` from a fixed-topology mesh sequence: its files at those
/// frames (their numbers the frames'), checked to share one topology.
fn sequence_truth(pattern: &str, frames: &[FrameStamp], fps: f64) -> Result<AnimatedMesh> {
    let Some(first) = frames.first() else {
        return Err(bad_input("the track file has no frame"));
    };
    // The frame at time 0, from the first tracked frame's number and time.
    let origin_frame = (first.number as f64 - first.time * fps).round() as i64;
    let settings = CaptureSettings {
        frames: frames.iter().map(|s| s.number).collect(),
        fps,
        origin_frame,
        ..Default::default()
    };
    let source = MeshSequenceSource::open(pattern, &settings)
        .with_context(|| format!("reading the ground truth {pattern}"))?;
    check_frames(&source, &settings)?;
    ground_truth(&source, &settings).with_context(|| format!("reading the ground truth {pattern}"))
}

/// Prints the figures of an evaluation.
fn print_metrics(what: &str, m: &TrackingMetrics, curve: bool) {
    let pct = |x: f64| 100.0 * m.fraction(x);
    crate::outln!(
        "{what}: {} points x {} frames, bounding-box diagonal {:.3} m",
        m.points,
        m.frames,
        m.diagonal
    );
    crate::outln!("  {:<10} {:>10} {:>12}", "error", "mm", "% diagonal");
    let figures =
        [("mean", m.mean), ("rms", m.rms), ("p95", m.p95), ("p99", m.p99), ("max", m.max)];
    for (name, x) in figures {
        crate::outln!("  {name:<10} {:>10.2} {:>12.3}", x * 1e3, pct(x));
    }
    crate::outln!(
        "  drift: mean over the last frames {:.2} mm / over frames 2-11 {:.2} mm = {:.3}",
        m.late_mean * 1e3,
        m.early_mean * 1e3,
        m.drift_ratio
    );
    crate::outln!(
        "  shape fit (posed template <-> true surface, both ways): mean {:.2} mm ({:.3}%), worst frame {:.2} mm ({:.3}%)",
        m.shape_fit_mean * 1e3,
        pct(m.shape_fit_mean),
        m.shape_fit_max * 1e3,
        pct(m.shape_fit_max)
    );
    crate::outln!(
        "  patch-border stretch ({} cell pairs): mean {:.2} mm, p95 {:.2} mm, max {:.2} mm (cell size {:.1} mm)",
        m.border_pairs,
        m.stretch_mean * 1e3,
        m.stretch_p95 * 1e3,
        m.stretch_max * 1e3,
        m.cell_size * 1e3
    );
    if curve {
        crate::outln!(
            "  {:>6} {:>10} {:>10} {:>10} {:>12}   {}",
            "frame",
            "mean mm",
            "rms mm",
            "max mm",
            "shape fit mm",
            "worst point at (x y z, m)"
        );
        for i in 0..m.frame_numbers.len() {
            let at = m.frame_worst_at.get(i).copied().unwrap_or_default();
            crate::outln!(
                "  {:>6} {:>10.2} {:>10.2} {:>10.2} {:>12.2}   {:.3} {:.3} {:.3}",
                m.frame_numbers[i],
                m.frame_mean[i] * 1e3,
                m.frame_rms[i] * 1e3,
                m.frame_max[i] * 1e3,
                m.frame_shape_fit.get(i).copied().unwrap_or(0.0) * 1e3,
                at.x,
                at.y,
                at.z
            );
        }
    }
}

fn metrics_json(m: &TrackingMetrics) -> Value {
    json!({
        "points": m.points,
        "frames": m.frames,
        "diagonal": m.diagonal,
        "mean": m.mean, "rms": m.rms, "p95": m.p95, "p99": m.p99, "max": m.max,
        "mean_fraction": m.fraction(m.mean), "rms_fraction": m.fraction(m.rms),
        "p95_fraction": m.fraction(m.p95), "p99_fraction": m.fraction(m.p99),
        "max_fraction": m.fraction(m.max),
        "early_mean": m.early_mean, "late_mean": m.late_mean, "drift_ratio": m.drift_ratio,
        "stretch_mean": m.stretch_mean, "stretch_p95": m.stretch_p95, "stretch_max": m.stretch_max,
        "cell_size": m.cell_size,
        "shape_fit_mean": m.shape_fit_mean, "shape_fit_max": m.shape_fit_max,
        "shape_fit_mean_fraction": m.fraction(m.shape_fit_mean),
        "shape_fit_max_fraction": m.fraction(m.shape_fit_max),
        "frame_numbers": m.frame_numbers,
        "frame_mean": m.frame_mean,
        "frame_rms": m.frame_rms,
        "frame_max": m.frame_max,
        "frame_worst_at": m.frame_worst_at.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        "frame_shape_fit": m.frame_shape_fit,
    })
}

/// Runs `tessera eval-track`.
pub fn eval(ctx: &Context, args: EvalArgs) -> Result<()> {
    let record = read_tracks(&args.tracks)?;
    let info: Value = serde_json::from_str(&record.info).unwrap_or(Value::Null);
    let beside = |name: Option<&str>| {
        name.map(|n| args.tracks.parent().map(|d| d.join(n)).unwrap_or_else(|| PathBuf::from(n)))
    };
    let template_file =
        args.template.clone().or_else(|| beside(info["template"].as_str())).ok_or_else(|| {
            bad_input("the track file names no template tessellation: give --template")
        })?;
    let template = read_tessellation(&template_file)?;
    // The ground truth: a capture folder's (given, or named by the file), else the one a
    // shot's track file records (its source and capture settings).
    let dir = args.capture.clone().or_else(|| info["capture_dir"].as_str().map(PathBuf::from));
    // Tracked meshes of one topology are their own ground truth when no capture folder
    // describes them.
    let tracked_sequence = info["capture"].as_str().filter(|c| {
        matches!(SourceSpec::parse(c), Ok(SourceSpec::MeshSequence { .. }))
            && args.capture.is_none()
            && dir.as_ref().is_none_or(|d| !CaptureFolder::info_path(d).is_file())
    });
    let truth = match (&args.truth, tracked_sequence, dir) {
        (Some(pattern), _, _) => sequence_truth(pattern, &record.tracks.stamps, record.tracks.fps)?,
        (None, Some(pattern), _) => {
            sequence_truth(pattern, &record.tracks.stamps, record.tracks.fps)?
        }
        (None, None, Some(dir)) => read_truth(&dir, &record.tracks.stamps)?,
        (None, None, None) => tessera_pipeline::run::recorded_truth(&record)?.ok_or_else(|| {
            bad_input(
                "the track file names no capture folder and no source: give --capture or --truth",
            )
        })?,
    };
    let reference = match args.reference_frame {
        None => 0,
        Some(f) => record
            .tracks
            .stamps
            .iter()
            .position(|s| s.number == f)
            .ok_or_else(|| bad_input(format!("--reference-frame {f} is not a tracked frame")))?,
    };
    let settings = EvalSettings { points: args.points, reference, ..Default::default() };
    let m = evaluate(&record.tracks, &template, Some(&record.cell_patch), &truth, &settings)?;
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&metrics_json(&m))?);
    } else if !ctx.quiet {
        print_metrics(&args.tracks.display().to_string(), &m, args.curve);
    }
    Ok(())
}

/// Runs `tessera bench track`: the built-in runner captured in memory, each frame
/// tessellated from its cloud (timed apart), then fitted (timed), then scored
/// ([`tessera_bench::track`]).
pub fn bench(ctx: &Context, args: &BenchArgs) -> Result<()> {
    let studio = match args.studio.as_str() {
        "multiview" => tessera_capture::StudioKind::Multiview,
        "ideal" => tessera_capture::StudioKind::Ideal,
        other => return Err(bad_input(format!("--studio {other}: use multiview or ideal"))),
    };
    let settings = if args.smoke {
        TrackBenchSettings { studio, ..TrackBenchSettings::smoke() }
    } else {
        TrackBenchSettings {
            frames: args.frames.max(2),
            cells: args.cells,
            patches: args.patches,
            points: args.points,
            cvt_iterations: args.cvt_iterations,
            studio,
            ..Default::default()
        }
    };
    let progress = Progress::new(ctx, "bench track", settings.frames as u64, "frames");
    progress.inc(1);
    let figures = tessera_bench::track::run(&settings, &mut |report, cvt_s| {
        progress.message(format!(
            "frame {}: CVT {cvt_s:.2} s, fit {:.2} s",
            report.stamp.number, report.seconds
        ));
        progress.inc(1);
    })?;
    progress.finish();
    if !ctx.quiet {
        crate::outln!("bench {figures}{}", if args.smoke { " (smoke)" } else { "" });
        print_metrics("accuracy", &figures.metrics, false);
    }
    Ok(())
}
