//! `tessera view [SCENE.toml | OUTPUT_DIR | RUN.tracks]`: opens the interactive viewer on a
//! scene, simulating it live; with no argument, on the built-in runner.
//!
//! A pipeline scene file (`tessera run`'s, with `[input]`) opens at once and runs its capture,
//! CVT and tracking in the background (cached: the second time it only reads them back),
//! with the pipeline's progress in the scene panel; then its simulation and effect settings
//! play live.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use tessera_viewer::live::BuiltinSettings;
use tessera_viewer::scene::{Scene, SceneSource};
use tessera_viewer::{ViewerOptions, run_live_viewer};

use super::{Context, bad_input};

/// Arguments of `tessera view`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A pipeline scene file (.toml with `[input]`, as `tessera run` takes), a viewer scene
    /// file (.toml), a track file (its `NAME.template.ply` beside it), or a folder holding a
    /// track file (a pipeline's output folder). Default: the built-in runner.
    pub scene: Option<PathBuf>,
    /// Cells of the built-in runner (when no scene is given).
    #[arg(long, default_value_t = BuiltinSettings::default().cells)]
    pub cells: usize,
    /// Save the view to this PNG after `--frames-before-screenshot` frames and close.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Frames drawn before `--screenshot` is taken.
    #[arg(long, default_value_t = 30)]
    pub frames_before_screenshot: u32,
    /// Measure the window's frame times for this many seconds once the scene plays, print
    /// them (frames per second; the frame interval, the app's own work and what is outside
    /// it) and close. Under a virtual display: `xvfb-run -s "-screen 0 1920x1080x24" tessera
    /// view --measure 10`.
    #[arg(long)]
    pub measure: Option<f64>,
    /// Where `--measure` writes its report (it is also printed).
    #[arg(long, default_value = "window-times.txt")]
    pub measure_out: PathBuf,
}

/// Runs `tessera view`.
pub fn run(_ctx: &Context, args: Args) -> Result<()> {
    let scene = match &args.scene {
        Some(path) => Scene::open(path)?,
        None => Scene {
            source: SceneSource::Builtin(BuiltinSettings {
                cells: args.cells,
                ..BuiltinSettings::default()
            }),
            ..Scene::default()
        },
    };
    if let Some(s) = args.measure
        && !(s.is_finite() && s > 0.0 && s <= 3600.0)
    {
        return Err(bad_input(format!("--measure: {s}: give seconds above 0, at most 3600")));
    }
    let options = ViewerOptions {
        screenshot_and_exit: args.screenshot.map(|p| (args.frames_before_screenshot, p)),
        measure: args.measure.map(|s| (s, args.measure_out.clone())),
        ..ViewerOptions::default()
    };
    run_live_viewer(scene, options)?;
    if args.measure.is_some() {
        let report = std::fs::read_to_string(&args.measure_out).with_context(|| {
            format!("the window closed before its measurement ({})", args.measure_out.display())
        })?;
        crate::outln!("{}", report.trim_end());
    }
    Ok(())
}
