//! `tessera bench`: fixed workloads that print tables of real figures.
//!
//! - `tessera bench cvt`: the CVT stage (see `bench_cvt`).
//! - `tessera bench sim`: time per simulation step for the built-in runner's cells (a CVT of
//!   the runner at frame 1, moved by its ground-truth kinematics) following the run among 20
//!   props (a pendulum, blocks, projectiles), then all released and piling on the ground.

use std::time::Instant;

use anyhow::{Context as _, Result};
use tessera_bench::sim::BenchSettings;

use super::Context;

/// Arguments of `tessera bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which benchmark to run.
    #[command(subcommand)]
    pub what: What,
}

/// Which benchmark.
#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// Simulation steps: the runner's cells attached among props, then all released.
    Sim(SimArgs),
    /// The CVT stage: time and quality for 5000 and 14455 cells, 0 and 10 iterations.
    Cvt(super::bench_cvt::CvtArgs),
    /// Tracking: per-frame CVT and fit seconds, and accuracy, on the built-in runner.
    Track(super::track::BenchArgs),
    /// The whole demo from nothing, from a warm cache, and with one effect setting changed.
    Pipeline(PipelineArgs),
    /// A take of thousands of frames through the whole pipeline: each stage's time per frame
    /// at the start and the end of the take, and the peak resident memory.
    LongTake(LongTakeArgs),
    /// Effects: heat diffusion per step, two whole shots (erosion with gravity pull, pendulum
    /// with rupture) with each effect's cost beside the physics', and the morph stage.
    Effects(EffectsArgs),
}

/// Arguments of `tessera bench effects`.
#[derive(Debug, clap::Args)]
pub struct EffectsArgs {
    /// Approximate number of cells of the runner.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Simulation threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// A tiny run (200 cells, a few heat steps) that only checks the benchmark works.
    #[arg(long)]
    pub smoke: bool,
}

/// Arguments of `tessera bench pipeline`.
#[derive(Debug, clap::Args)]
pub struct PipelineArgs {
    /// The scene to run (default: the demo's).
    pub scene: Option<std::path::PathBuf>,
    /// Frames of the demo.
    #[arg(long, default_value = "1-126")]
    pub frames: String,
    /// Cells of the demo.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Points per frame of the demo.
    #[arg(long, default_value_t = 100_000)]
    pub points: usize,
    /// Working folder (its `cache` is emptied first).
    #[arg(long, default_value = "out/bench-pipeline")]
    pub work: std::path::PathBuf,
    /// A tiny run (6 frames, 300 cells, 20 000 points) that only checks the benchmark works.
    #[arg(long)]
    pub smoke: bool,
}

/// Arguments of `tessera bench long-take`.
#[derive(Debug, clap::Args)]
pub struct LongTakeArgs {
    /// Frames of the take (the built-in runner runs on for as long as asked).
    #[arg(long, default_value_t = tessera_bench::long_take::LongTakeSettings::default().frames)]
    pub frames: i64,
    /// Cells of every tessellation.
    #[arg(long, default_value_t = tessera_bench::long_take::LongTakeSettings::default().cells)]
    pub cells: usize,
    /// Points per captured frame.
    #[arg(long, default_value_t = tessera_bench::long_take::LongTakeSettings::default().points)]
    pub points: usize,
    /// Working folder (its `cache` and `out` are emptied first).
    #[arg(long, default_value = "out/bench-long-take")]
    pub work: std::path::PathBuf,
    /// A tiny take (30 frames, 100 cells) that only checks the benchmark works.
    #[arg(long)]
    pub smoke: bool,
}

/// Arguments of `tessera bench sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Number of cells of the runner's tessellation.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Simulation threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Steps timed with every cell attached.
    #[arg(long, default_value_t = BenchSettings::default().attached_steps)]
    pub attached_steps: usize,
    /// Steps timed with every cell released.
    #[arg(long, default_value_t = BenchSettings::default().released_steps)]
    pub released_steps: usize,
    /// Most vertices of each cell's collider (0 = the whole polyhedron; fewer is faster).
    #[arg(long, default_value_t = 0)]
    pub collider_vertices: usize,
    /// How far touching cells may move against each other, in cell sizes, before their
    /// contacts are computed again (0 = every step; more is faster on piles).
    #[arg(long, default_value_t = tessera_sim::SimSettings::default().contact_reuse)]
    pub contact_reuse: f32,
    /// A tiny run (200 cells, a few steps) that only checks the benchmark works.
    #[arg(long)]
    pub smoke: bool,
}

/// Runs `tessera bench`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    match args.what {
        What::Sim(a) => sim(ctx, &a),
        What::Cvt(a) => super::bench_cvt::run(&a),
        What::Track(a) => super::track::bench(ctx, &a),
        What::Pipeline(a) => pipeline(ctx, &a),
        What::Effects(a) => effects(ctx, &a),
        What::LongTake(a) => long_take(ctx, &a),
    }
}

fn long_take(ctx: &Context, args: &LongTakeArgs) -> Result<()> {
    use tessera_bench::long_take::{self, LongTakeSettings};
    let settings = if args.smoke {
        LongTakeSettings::smoke()
    } else {
        LongTakeSettings { frames: args.frames, cells: args.cells, points: args.points }
    };
    if settings.frames < 1 {
        return Err(super::bad_input(format!("--frames {}: at least 1", settings.frames)));
    }
    let mut bars = crate::progress::StageBars::new(ctx);
    let mut show = |p: &tessera_pipeline::Progress| {
        bars.show(p);
        std::ops::ControlFlow::Continue(())
    };
    let figures = long_take::run(&settings, &args.work, &mut show)?;
    if !ctx.quiet {
        crate::outln!("bench long-take{}", if args.smoke { " (smoke)" } else { "" });
        crate::outln!("  {}", tessera_bench::clock::machine_line());
        crate::outln!("{figures}");
    }
    Ok(())
}

fn effects(ctx: &Context, args: &EffectsArgs) -> Result<()> {
    let mut settings = if args.smoke {
        tessera_bench::effects::BenchSettings::smoke()
    } else {
        tessera_bench::effects::BenchSettings { cells: args.cells, ..Default::default() }
    };
    settings.sim.threads = args.threads;
    let table = tessera_bench::effects::run(&settings).context("running the effects benchmark")?;
    if !ctx.quiet {
        crate::outln!("{table}");
    }
    Ok(())
}

fn sim(ctx: &Context, args: &SimArgs) -> Result<()> {
    let mut settings = if args.smoke { BenchSettings::smoke() } else { BenchSettings::default() };
    if !args.smoke {
        settings.attached_steps = args.attached_steps;
        settings.released_steps = args.released_steps;
    }
    settings.sim.threads = args.threads;
    settings.sim.collider_vertices = args.collider_vertices;
    settings.sim.contact_reuse = args.contact_reuse;
    let (cells, resolution) = if args.smoke { (200, 0.04) } else { (args.cells, 0.02) };

    let prepare = Instant::now();
    let (tess, tracks) =
        tessera_bench::runner::runner_cells(cells, resolution).context("preparing the runner")?;
    let prepare_s = prepare.elapsed().as_secs_f64();
    let figures =
        tessera_bench::sim::run(&tess, &tracks, &settings).context("running the benchmark")?;
    if !ctx.quiet {
        crate::outln!(
            "bench sim: built-in runner, {} cells ({} frames at {} fps), prepared in {prepare_s:.1} s{}",
            tess.len(),
            tracks.frame_count(),
            tracks.fps,
            if args.smoke { ", smoke" } else { "" }
        );
        crate::outln!("{figures}");
        crate::outln!(
            "(nproc {}; wall times include waiting for other processes on a shared machine)",
            figures.cores
        );
    }
    Ok(())
}

fn pipeline(ctx: &Context, args: &PipelineArgs) -> Result<()> {
    let scene = match &args.scene {
        Some(path) => tessera_pipeline::Scene::read(path)?,
        None if args.smoke => tessera_pipeline::Scene::demo("1-6", 300, 20_000),
        None => tessera_pipeline::Scene::demo(&args.frames, args.cells, args.points),
    };
    let mut bars = crate::progress::StageBars::new(ctx);
    let mut show = |p: &tessera_pipeline::Progress| {
        bars.show(p);
        std::ops::ControlFlow::Continue(())
    };
    let b = tessera_bench::pipeline::bench_pipeline(&scene, &args.work, &mut show)?;
    if !ctx.quiet {
        let input = scene.input.as_ref().map(|i| i.frames.clone()).unwrap_or_default();
        crate::outln!(
            "bench pipeline: frames {input}, {} cells, {} points per frame{}",
            scene.cvt.cells,
            scene.capture.points,
            if args.smoke { ", smoke" } else { "" }
        );
        crate::outln!("  {}", tessera_bench::clock::machine_line());
        crate::outln!("{b}");
    }
    Ok(())
}
