//! `tessera capture`: turns an animated source into per-frame point clouds with ground truth.
//!
//! Writes, for every frame `F`, the scan `OUT` (a pattern such as `dir/frame.####.ply`, binary
//! PLY with normals) and the posed reference mesh of that frame under `dir/truth/` (same file
//! names, fixed topology), plus `dir/capture.json` describing the source, the frames and every
//! setting. Frames are captured in parallel; each frame's points depend only on the seed and
//! the frame number, so the files are the same whatever the thread count or frame range.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};
use rayon::prelude::*;
use tessera_capture::folder::{relative_to, truth_beside};
use tessera_capture::{
    ActorSettings, CaptureFolder, CaptureInfo, CaptureSettings, SourceSpec, StudioSettings,
    capture_frame, check_frames, open_source, source_frames,
};
use tessera_io::{FramePattern, FrameSpec, PlyFormat, write_ply_cloud, write_ply_mesh};

use super::{Context, bad_input};
use crate::progress::Progress;

/// Arguments of `tessera capture`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to capture: builtin:runner, builtin:jumper, builtin:rest, builtin:dancer (in a
    /// skirt, twisting), builtin:trotter (a four-legged animal on thin legs), FILE.glb, FILE.glb#clip, FILE.glb#index, or a fixed-topology mesh
    /// sequence (seq/mesh_####.obj: one mesh per frame, the same vertices and triangles in
    /// every file, its file numbers the frames).
    #[arg(long, default_value = "builtin:runner")]
    pub source: String,
    /// Frames to capture: 1-126, 1-240x2, 1,5,9 (default: 1-126, or every frame of a mesh
    /// sequence).
    #[arg(long)]
    pub frames: Option<String>,
    /// Output pattern for the point clouds, with a frame token (####, %04d or $F4); the
    /// ground truth goes to a `truth` folder beside them.
    #[arg(long, default_value = "out/capture/frame.####.ply")]
    pub out: String,
    /// Capture rate, frames per second.
    #[arg(long, default_value_t = CaptureSettings::default().fps)]
    pub fps: f64,
    /// The frame number at time 0.
    #[arg(long, default_value_t = CaptureSettings::default().origin_frame, allow_negative_numbers = true)]
    pub origin_frame: i64,
    /// Points per frame (outliers included).
    #[arg(long, default_value_t = CaptureSettings::default().points)]
    pub points: usize,
    /// Gaussian positional noise, standard deviation per axis, metres.
    #[arg(long, default_value_t = CaptureSettings::default().noise, allow_negative_numbers = true)]
    pub noise: f32,
    /// Noise on the normals' directions, radians.
    #[arg(long, default_value_t = CaptureSettings::default().normal_noise)]
    pub normal_noise: f32,
    /// Fraction of the points that are outliers (0 to 1).
    #[arg(long, default_value_t = CaptureSettings::default().outliers)]
    pub outliers: f32,
    /// Holes (surface patches with no point) per frame.
    #[arg(long, default_value_t = CaptureSettings::default().holes)]
    pub holes: usize,
    /// Radius of each hole, metres.
    #[arg(long, default_value_t = CaptureSettings::default().hole_radius)]
    pub hole_radius: f32,
    /// Keep the holes at the same place on the body in every frame.
    #[arg(long)]
    pub holes_follow_surface: bool,
    /// Seed of every random draw.
    #[arg(long, default_value_t = CaptureSettings::default().seed)]
    pub seed: u64,
    /// The scanner: ideal (points evenly over the whole surface, exact normals) or multiview
    /// (8 cameras on a ring and one above: points where a camera sees the body, noise along
    /// the rays, estimated normals, the floor, clusters of strays; a scene's
    /// `[capture.studio]` sets every camera setting).
    #[arg(long, default_value = "ideal")]
    pub studio: String,
    /// Built-in actor: grid spacing of its surface extraction, metres.
    #[arg(long, default_value_t = ActorSettings::default().resolution)]
    pub actor_resolution: f32,
    /// Built-in runner: forward speed, metres per second (0: on a treadmill).
    #[arg(long, default_value_t = ActorSettings::default().speed, allow_negative_numbers = true)]
    pub speed: f32,
    /// glTF clips: hold the last pose past the clip's end instead of looping.
    #[arg(long)]
    pub no_loop: bool,
    /// Write ASCII PLY instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// Do not write the ground-truth meshes.
    #[arg(long)]
    pub no_truth: bool,
    /// Skip frames whose files already exist (for render-farm retries).
    #[arg(long)]
    pub skip_existing: bool,
}

/// What a capture wrote.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The source's name.
    pub source: String,
    /// Frames captured (or skipped because they existed).
    pub frames: Vec<i64>,
    /// Frames skipped because their files existed.
    pub skipped: usize,
    /// Points per frame.
    pub points: usize,
    /// The clouds' pattern.
    pub clouds: String,
    /// The ground truth's pattern, if written.
    pub truth: Option<String>,
    /// The metadata file.
    pub metadata: PathBuf,
    /// Vertices and triangles of the reference surface.
    pub surface: (usize, usize),
}

/// Runs `tessera capture`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    let summary = capture(ctx, &args)?;
    if !ctx.quiet {
        print_summary(&summary);
    }
    Ok(())
}

/// Prints what a capture wrote.
pub fn print_summary(s: &Summary) {
    let (first, last) =
        (s.frames.first().copied().unwrap_or(0), s.frames.last().copied().unwrap_or(0));
    crate::outln!(
        "captured {} frames ({first}..{last}) of {}, {} points each",
        s.frames.len(),
        s.source,
        s.points
    );
    if s.skipped > 0 {
        crate::outln!("  {} frames already existed and were skipped", s.skipped);
    }
    crate::outln!("  point clouds:  {}", s.clouds);
    if let Some(truth) = &s.truth {
        crate::outln!(
            "  ground truth:  {} ({} vertices, {} triangles)",
            truth,
            s.surface.0,
            s.surface.1
        );
    }
    crate::outln!("  metadata:      {}", s.metadata.display());
}

/// The settings the arguments describe (frames sorted, each once; without `--frames`,
/// 1-126).
pub fn settings_of(args: &Args) -> Result<CaptureSettings> {
    let spec = args.frames.as_deref().unwrap_or("1-126");
    let mut frames = FrameSpec::parse(spec).with_context(|| format!("bad --frames `{spec}`"))?;
    frames.sort_unstable();
    frames.dedup();
    let defaults = CaptureSettings::default();
    let studio = match args.studio.as_str() {
        "ideal" => StudioSettings::default(),
        "multiview" => StudioSettings::multiview(),
        other => return Err(bad_input(format!("--studio {other}: use ideal or multiview"))),
    };
    let settings = CaptureSettings {
        studio,
        frames,
        fps: args.fps,
        origin_frame: args.origin_frame,
        points: args.points,
        noise: args.noise,
        normal_noise: args.normal_noise,
        outliers: args.outliers,
        holes: args.holes,
        hole_radius: args.hole_radius,
        holes_follow_surface: args.holes_follow_surface,
        seed: args.seed,
        loop_clips: !args.no_loop,
        actor: ActorSettings {
            resolution: args.actor_resolution,
            speed: args.speed,
            ..defaults.actor.clone()
        },
        ..defaults
    };
    settings.validate().context("bad capture settings")?;
    Ok(settings)
}

/// Captures as `args` say and writes the files; shows a progress bar per frame.
pub fn capture(ctx: &Context, args: &Args) -> Result<Summary> {
    let pattern =
        FramePattern::parse(&args.out).with_context(|| format!("bad --out `{}`", args.out))?;
    if !pattern.suffix.to_ascii_lowercase().ends_with(".ply") {
        return Err(bad_input(format!(
            "--out `{}` must name .ply files (e.g. dir/frame.####.ply)",
            args.out
        )));
    }
    let truth = if args.no_truth {
        None
    } else {
        let t = truth_beside(&args.out).ok_or_else(|| {
            bad_input(format!(
                "--out `{}` has no file name (expected e.g. dir/frame.####.ply)",
                args.out
            ))
        })?;
        Some(FramePattern::parse(&t).with_context(|| format!("bad truth pattern `{t}`"))?)
    };
    let mut settings = settings_of(args)?;
    let spec = SourceSpec::parse(&args.source).context("bad --source")?;
    // The source's errors name it (and the file) already.
    let source = open_source(&spec, &settings)?;
    if args.frames.is_none()
        && let Some((first, last)) = source_frames(source.as_ref(), &settings)
    {
        settings.frames = (first..=last).collect();
    }
    check_frames(source.as_ref(), &settings)?;
    let format = if args.ascii { PlyFormat::Ascii } else { PlyFormat::BinaryLittleEndian };

    let dir = Path::new(&args.out).parent().map(Path::to_path_buf).unwrap_or_default();
    let mut dirs = vec![pattern.path(0).parent().map(Path::to_path_buf).unwrap_or_default()];
    if let Some(t) = &truth {
        dirs.push(t.path(0).parent().map(Path::to_path_buf).unwrap_or_default());
    }
    for d in dirs.iter().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }

    let progress = Progress::new(ctx, "capture", settings.frames.len() as u64, "frames");
    let skipped = std::sync::atomic::AtomicUsize::new(0);
    settings.frames.par_iter().try_for_each(|&frame| -> Result<()> {
        let cloud_path = pattern.path(frame);
        let truth_path = truth.as_ref().map(|t| t.path(frame));
        if args.skip_existing
            && cloud_path.exists()
            && truth_path.as_ref().is_none_or(|p| p.exists())
        {
            skipped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            progress.inc(1);
            return Ok(());
        }
        let captured = capture_frame(source.as_ref(), frame, &settings)
            .with_context(|| format!("cannot capture frame {frame} of {}", source.name()))?;
        write_ply_cloud(&cloud_path, &captured.cloud, format)?;
        if let Some(path) = &truth_path {
            write_ply_mesh(path, &captured.surface, format)?;
        }
        progress.message(format!("frame {frame}"));
        progress.inc(1);
        Ok(())
    })?;
    progress.finish();

    let truth_string = truth.as_ref().map(FramePattern::to_pattern_string);
    let folder = CaptureFolder {
        dir: dir.clone(),
        info: CaptureInfo::new(
            &args.source,
            source.as_ref(),
            &settings,
            relative_to(&pattern.to_pattern_string(), &dir),
            truth_string.as_deref().map(|t| relative_to(t, &dir)),
            format.header_name(),
        ),
    };
    folder.write()?;
    let metadata = CaptureFolder::info_path(&dir);
    Ok(Summary {
        source: source.name().to_string(),
        frames: settings.frames.clone(),
        skipped: skipped.into_inner(),
        points: settings.points,
        clouds: pattern.to_pattern_string(),
        truth: truth_string,
        metadata,
        surface: (source.rest_mesh().positions.len(), source.triangles().len()),
    })
}
