//! `tessera render [SCENE | builtin] --frames 1-10 --out frame.####.png`: simulates a scene
//! with its effects and renders frames to PNG headlessly, through the viewer's renderer
//! (on a CPU adapter, Mesa lavapipe, when there is one, so images match across machines).
//!
//! A pipeline scene file (`tessera run`'s, with `[input]`) renders its tracked performance:
//! capture, CVT and tracking are run, or read from the scene's cache when they are there,
//! then simulated with the scene's `[simulation]`, props and `[[effects]]`.
//!
//! Frame numbers count the timeline from 1 (frame 1 is the tracks' first instant; the
//! timeline has one frame per `record_every` simulation steps).

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use tessera_io::{FramePattern, FrameSpec};
use tessera_viewer::headless::{RenderJob, render_shot};
use tessera_viewer::live::{BuiltinSettings, frame_count};
use tessera_viewer::renderer::{ColorMode, save_png};
use tessera_viewer::scene::{Scene, SceneSource};

use super::{Context, bad_input};

/// Arguments of `tessera render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// `builtin` (the built-in runner), a pipeline scene file (.toml with `[input]`), a
    /// viewer scene file (.toml), a track file or a folder holding one.
    #[arg(default_value = "builtin")]
    pub scene: String,
    /// Timeline frames to render, counted from 1: `1-10`, `1-76x5`, `12`.
    #[arg(long, default_value = "1-10")]
    pub frames: String,
    /// Output pattern, one PNG per frame (`#` runs are the frame number).
    #[arg(long, default_value = "frame.####.png")]
    pub out: String,
    /// Image width, pixels.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Colour mode: uniform, patch, state, temperature, depth, tracking-error.
    #[arg(long, default_value = "patch")]
    pub color: String,
    /// Cells of the built-in runner.
    #[arg(long, default_value_t = BuiltinSettings::default().cells)]
    pub cells: usize,
    /// Switch an effect on (repeatable): rupture, heat, erosion, persistence, morph,
    /// gravity_pull, distortion, reassembly.
    #[arg(long = "effect")]
    pub effects: Vec<String>,
}

/// Runs `tessera render`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    let mut scene = if args.scene == "builtin" {
        Scene {
            source: SceneSource::Builtin(BuiltinSettings {
                cells: args.cells,
                ..BuiltinSettings::default()
            }),
            ..Scene::default()
        }
    } else {
        Scene::open(std::path::Path::new(&args.scene))?
    };
    for name in &args.effects {
        let slot = scene
            .settings
            .effect_mut(name)
            .ok_or_else(|| bad_input(format!("--effect {name}: no such effect")))?;
        slot.enabled = true;
    }
    let color_mode = ColorMode::ALL
        .into_iter()
        .find(|m| m.name().replace(' ', "-") == args.color)
        .ok_or_else(|| bad_input(format!("--color {}: no such colour mode", args.color)))?;
    let pattern = FramePattern::parse(&args.out)?;
    let numbers = FrameSpec::parse(&args.frames)?;
    // A pipeline scene's capture, CVT and tracking: a progress bar per stage, as `tessera run`;
    // in a log (stderr not a terminal, where bars do not draw) a line as each stage ends.
    let mut bars = crate::progress::StageBars::new(ctx);
    let log = !ctx.quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let shot = scene.load_shot_with(&mut |p| {
        bars.show(p);
        if let (true, Some(r)) = (log, &p.finished) {
            crate::errln!(
                "  {:<9} {} in {:.1} s ({})",
                r.stage.name(),
                r.status.name(),
                r.seconds,
                r.detail
            );
        }
        std::ops::ControlFlow::Continue(())
    })?;
    drop(bars);
    let total = frame_count(&shot, &scene.settings);
    if let Some(&bad) = numbers.iter().find(|&&n| n < 1 || n as usize > total) {
        return Err(bad_input(format!(
            "--frames: frame {bad} is outside the timeline (1 to {total})"
        )));
    }
    let job = RenderJob {
        frames: numbers.iter().map(|&n| (n - 1) as usize).collect(),
        width: args.width,
        height: args.height,
        color_mode,
        ..RenderJob::default()
    };
    if let Some(dir) = pattern.path(numbers[0]).parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut written: Vec<PathBuf> = Vec::new();
    let summary = render_shot(
        &shot,
        &scene.settings,
        &job,
        |_, _, _| {},
        |index, image| {
            let path = pattern.path(index as i64 + 1);
            save_png(image, &path)?;
            written.push(path);
            Ok(())
        },
    )?;
    if !ctx.quiet {
        crate::outln!("render: {}", shot.name);
        crate::outln!("  adapter   {}", summary.adapter);
        crate::outln!("  simulated {total} frames in {:.2} s", summary.simulate_s);
        crate::outln!("  rendered  {} frames in {:.2} s", summary.frames, summary.render_s);
        if let (Some(first), Some(last)) = (written.first(), written.last()) {
            crate::outln!("  wrote     {} .. {}", first.display(), last.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pixels whose channels spread by more than 60: the patch colours of the cells, not the
    /// greys of the ground or the blue-grey background.
    fn actor_fraction(img: &tessera_viewer::image::RgbaImage) -> f64 {
        let coloured = img
            .pixels()
            .filter(|p| {
                let [r, g, b, _] = p.0;
                r.max(g).max(b) - r.min(g).min(b) > 60
            })
            .count();
        coloured as f64 / (img.width() * img.height()) as f64
    }

    #[test]
    fn render_writes_one_png_per_frame_showing_the_actor() {
        if tessera_viewer::renderer::gpu::no_gpu_allowed()
            && tessera_viewer::renderer::GpuContext::new(&Default::default()).is_err()
        {
            crate::errln!("SKIPPED: no GPU adapter and TESSERA_ALLOW_NO_GPU=1");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("shots/frame.####.png");
        let args = Args {
            scene: "builtin".into(),
            frames: "1-3".into(),
            out: out.to_string_lossy().into_owned(),
            width: 200,
            height: 150,
            color: "patch".into(),
            cells: 400,
            effects: vec!["erosion".into()],
        };
        run(&Context { quiet: true }, args).unwrap();
        for n in 1..=3 {
            let path = dir.path().join(format!("shots/frame.{n:04}.png"));
            let img = tessera_viewer::image::open(&path).unwrap().to_rgba8();
            assert_eq!((img.width(), img.height()), (200, 150));
            let fraction = actor_fraction(&img);
            assert!(
                fraction > 0.01,
                "{}: only {fraction:.4} of the pixels show the actor",
                path.display()
            );
        }
        assert!(!dir.path().join("shots/frame.0004.png").exists());
        let bad = Args {
            scene: "builtin".into(),
            frames: "1-100000".into(),
            out: out.to_string_lossy().into_owned(),
            width: 64,
            height: 48,
            color: "patch".into(),
            cells: 100,
            effects: vec![],
        };
        let err = run(&Context { quiet: true }, bad).unwrap_err();
        assert_eq!(crate::commands::exit_code(&err), crate::commands::exit::BAD_INPUT);
    }
}
