//! `tessera demo`: the whole job on the built-in runner, eroding under gravity while a
//! pendulum knocks chunks off. Captures the runner, tessellates every frame, tracks the
//! template, simulates with the pendulum and the effects, and writes every output format
//! (glTF, USD, VAT, PLY mesh sequence, Houdini points) into `out/demo/`, then prints where.
//! The scene is `tessera_pipeline::Scene::demo`, the same as `assets/demo.toml`; a second run
//! reuses the cache in `out/demo/cache`.

use std::path::PathBuf;

use anyhow::Result;
use tessera_pipeline::{RunOptions, Scene};

use super::Context;
use super::run::{execute, print_report};

/// Arguments of `tessera demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder for everything the demo writes.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Frames of the runner (fewer is faster): 1-126 (its whole run), 1-20, ...
    #[arg(long, default_value = "1-126")]
    pub frames: String,
    /// Cells of every tessellation.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Points per captured frame.
    #[arg(long, default_value_t = 100_000)]
    pub points: usize,
    /// Write the scene file the demo runs (TOML) here and stop.
    #[arg(long)]
    pub write_scene: Option<PathBuf>,
}

/// The demo's scene for these arguments.
pub fn scene_of(args: &Args) -> Scene {
    let mut scene = Scene::demo(&args.frames, args.cells, args.points);
    scene.outputs.dir = args.out.to_string_lossy().into_owned();
    scene
}

/// Runs `tessera demo`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    let scene = scene_of(&args);
    if let Some(path) = &args.write_scene {
        let text = toml::to_string(&scene)?;
        std::fs::write(path, text)?;
        return Ok(());
    }
    // Check it as a file would be checked (frames, cells in range) with the options' names.
    let text = toml::to_string(&scene)?;
    Scene::parse(&text, "tessera demo")?;
    let report = execute(ctx, &scene, &RunOptions::default())?;
    if !ctx.quiet {
        crate::outln!(
            "demo: the built-in runner eroding under gravity while a pendulum knocks chunks off"
        );
        print_report(&report);
    }
    Ok(())
}
