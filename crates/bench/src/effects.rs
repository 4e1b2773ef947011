//! The benchmark workload of the effects: heat diffusion per step, and whole shots of the
//! built-in runner with erosion plus gravity pull and with a pendulum plus rupture, each
//! effect's cost per step beside the physics', and checks that the shots stay stable; then the
//! morph stage (the runner morphing into a second runner: matching, the effect per step, every
//! cell's shape), in seconds per second of animation.
//!
//! Used by `benches/effects.rs` (`cargo bench -p tessera-bench --bench effects`) and
//! by `tessera bench effects`. The runner is the simulation benchmark's: the sim crate's
//! synthetic running figure ([`tessera_sim::synthetic::runner`]), 2.5 s of motion at 50 fps
//! (the length of the RUNNER capture), stepped at the simulation's rate. Figures are medians
//! of per-step wall-clock times: only meaningful in a release build on an otherwise idle
//! machine.
//!
//! ```
//! use tessera_bench::effects::{self, BenchSettings};
//!
//! let table = effects::run(&BenchSettings::smoke())?;
//! assert!(table.shots.iter().all(|s| s.stable));
//! assert!(table.heat.median_ms >= 0.0);
//! println!("{table}");
//! # Ok::<(), tessera_effects::EffectError>(())
//! ```

use std::time::Instant;

use tessera_core::{CellTracks, Tessellation};
use tessera_sim::synthetic::{self, RunnerSettings};
use tessera_sim::{Prop, SimSettings, SimWorld};

use tessera_effects::{
    Deficit, Effect, EffectError, EffectStack, Erosion, ErosionSettings, GravityPull,
    GravityPullSettings, HeatKernel, HeatSettings, Matching, Morph, MorphSettings, MorphShape,
    Rupture, RuptureSettings, Surplus, match_cells,
};

use crate::stats::StepStats;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchSettings {
    /// Approximate number of cells of the runner (default 5000).
    pub cells: usize,
    /// Seconds of motion (default 2.5: the RUNNER capture's 126 frames at 50 fps).
    pub duration: f64,
    /// Simulation settings (default [`SimSettings::default`] with 2 threads).
    pub sim: SimSettings,
    /// Heat diffusion steps timed (default 100).
    pub heat_steps: usize,
    /// Whether to run the two whole shots and the morph (default true).
    pub shots: bool,
    /// A clock of the process's CPU time, seconds (default `None`). The library reads no
    /// system file; a caller that can (the bench binary reads `/proc/self/stat`) passes one,
    /// and the figures then also give CPU milliseconds per step: on a shared machine, wall
    /// times mostly measure the other processes.
    pub cpu_clock: Option<fn() -> f64>,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            cells: 5000,
            duration: 2.5,
            sim: SimSettings { threads: 2, ..Default::default() },
            heat_steps: 200,
            shots: true,
            cpu_clock: crate::clock::cpu_clock(),
        }
    }
}

impl BenchSettings {
    /// A tiny run that only checks the workload still works (CI, tests): 200 cells, the
    /// whole sequence (so that the pendulum meets the runner), 5 heat steps.
    pub fn smoke() -> Self {
        BenchSettings { cells: 200, heat_steps: 5, ..Default::default() }
    }
}

/// Heat diffusion on the runner's cell graph: one simulation step of the default settings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HeatFigures {
    /// Cells of the graph.
    pub cells: usize,
    /// Edges of the graph (each counted once).
    pub edges: usize,
    /// Degree of the Chebyshev polynomial for one step (sparse products per step).
    pub degree: usize,
    /// Graph time of one step.
    pub tau: f64,
    /// Milliseconds per step ([`HeatKernel::apply`] on the temperatures).
    pub per_step: StepStats,
    /// Median milliseconds per step (the figure the issue's 5 ms goal is about).
    pub median_ms: f64,
    /// CPU milliseconds per step (mean), if a CPU clock was given.
    pub cpu_ms: Option<f64>,
}

/// One effect's cost in a shot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EffectCost {
    /// The effect's name.
    pub name: String,
    /// Milliseconds per step.
    pub per_step: StepStats,
}

/// One whole shot and what was checked on it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShotFigures {
    /// What ran ("erosion + gravity_pull", "pendulum + rupture").
    pub name: String,
    /// Template cells.
    pub cells: usize,
    /// Steps taken (the whole sequence).
    pub steps: u64,
    /// Cells released by the end.
    pub released: usize,
    /// The physics per step ([`SimWorld::step`]).
    pub physics: StepStats,
    /// Each effect per step, in stack order.
    pub effects: Vec<EffectCost>,
    /// The stack's own bookkeeping per step.
    pub stack: StepStats,
    /// CPU milliseconds per step (mean, all threads) of the physics and of the effects with
    /// the stack, if a CPU clock was given.
    pub cpu_ms: Option<(f64, f64)>,
    /// Whether every pose and velocity stayed finite.
    pub finite: bool,
    /// Largest speed of any cell at any step, m/s.
    pub max_speed: f32,
    /// Largest distance of any cell's centroid from its acquired position at any step, metres.
    pub farthest: f32,
    /// Kinetic energy of the cells at the start and the largest at any step, joules.
    pub start_kinetic: f64,
    /// See [`ShotFigures::start_kinetic`].
    pub max_kinetic: f64,
    /// Whether the shot counts as stable: finite, no cell farther than
    /// [`STABLE_DISTANCE`] from its acquired position, no speed above [`STABLE_SPEED`], kinetic
    /// energy never above [`STABLE_ENERGY_FACTOR`] times its start (or 1 J).
    pub stable: bool,
}

/// A cell farther than this from its acquired position flew off, metres (the runner covers
/// 7.5 m; a released cell falls and rolls a few metres at most).
pub const STABLE_DISTANCE: f32 = 10.0;
/// A cell faster than this was thrown, m/s (a sprint's feet reach 7 m/s, a fall from head
/// height 6 m/s).
pub const STABLE_SPEED: f32 = 20.0;
/// Kinetic energy never grows beyond this multiple of the running figure's own.
pub const STABLE_ENERGY_FACTOR: f64 = 4.0;

/// Everything the benchmark measured.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BenchTable {
    /// Template cells of the runner.
    pub cells: usize,
    /// Threads of the simulation's pool.
    pub threads: usize,
    /// Cores the machine offers (`std::thread::available_parallelism`, what `nproc` says).
    pub cores: usize,
    /// Heat diffusion per step.
    pub heat: HeatFigures,
    /// The whole shots (empty when [`BenchSettings::shots`] is off).
    pub shots: Vec<ShotFigures>,
    /// The morph stage (`None` when [`BenchSettings::shots`] is off).
    pub morph: Option<MorphFigures>,
}

/// The morph stage: the runner morphing into another performance (a second synthetic runner,
/// slower, with other strides and cells), every cell within the shot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MorphFigures {
    /// Source and target cells.
    pub cells: (usize, usize),
    /// Seconds of animation.
    pub seconds: f64,
    /// Milliseconds of each matching (depth, spatial) of the two templates.
    pub matching_ms: (f64, f64),
    /// The morph effect per simulation step (its targets for every started cell).
    pub per_step: StepStats,
    /// Steps of the shot.
    pub steps: u64,
    /// Milliseconds to build every morphing body's shape ([`MorphShape`], once per body, as
    /// the exports do), on the rayon pool.
    pub shapes_ms: f64,
    /// Milliseconds to evaluate every body's shape at one instant mid-morph.
    pub evaluate_ms: f64,
    /// The stage's seconds per second of animation: the depth matching, the effect's steps and
    /// the shapes (the physics, which any shot pays, not counted).
    pub per_animation_second: f64,
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Times the heat kernel of one step of [`HeatSettings::default`] on `tess`'s graph.
pub fn heat(
    tess: &Tessellation,
    step_hz: f64,
    steps: usize,
    cpu_clock: Option<fn() -> f64>,
) -> Result<HeatFigures, EffectError> {
    let s = HeatSettings::default();
    let size = tess.mean_cell_size().max(1e-9);
    let tau = s.diffusivity / step_hz / (size * size);
    let mut kernel = HeatKernel::new(&tess.adjacency, s.weighting, tau, s.tolerance)?;
    let mask = s.source.mask("heat", tess, None)?;
    let mut f: Vec<f64> = mask.iter().map(|&m| if m { 1.0 } else { 0.0 }).collect();
    let mut times = Vec::with_capacity(steps);
    let cpu_start = cpu_clock.map(|c| c());
    for _ in 0..steps {
        let t = Instant::now();
        kernel.apply(&mut f);
        times.push(ms_since(t));
    }
    let cpu_ms = match (cpu_clock, cpu_start) {
        (Some(c), Some(start)) if steps > 0 => Some((c() - start) * 1e3 / steps as f64),
        _ => None,
    };
    let per_step = StepStats::of(&times);
    Ok(HeatFigures {
        cells: tess.len(),
        edges: tess.adjacency.neighbors.len() / 2,
        degree: kernel.degree(),
        tau,
        per_step,
        median_ms: per_step.median,
        cpu_ms,
    })
}

fn kinetic(world: &SimWorld) -> f64 {
    let b = world.bodies();
    b.mass
        .iter()
        .zip(&b.linvel)
        .map(|(&m, v)| 0.5 * f64::from(m) * f64::from(v.length_squared()))
        .sum()
}

/// Runs one whole shot by hand (the loop of [`tessera_effects::run_shot`], without recording), checking
/// every cell at every step.
pub fn shot(
    name: &str,
    tess: &Tessellation,
    tracks: &CellTracks,
    sim: &SimSettings,
    props: &[Prop],
    effects: Vec<Box<dyn Effect>>,
    cpu_clock: Option<fn() -> f64>,
) -> Result<ShotFigures, EffectError> {
    let mut world = SimWorld::new(tess, tracks, sim)?;
    for p in props {
        world.add_prop(p)?;
    }
    let mut stack = EffectStack::new(effects);
    stack.begin(tess, &mut world)?;
    let total = world.steps_to_end();
    let mut physics = Vec::with_capacity(total as usize);
    let mut fig = ShotFigures {
        name: name.to_string(),
        cells: tess.len(),
        steps: total,
        finite: true,
        start_kinetic: kinetic(&world),
        ..Default::default()
    };
    fig.max_kinetic = fig.start_kinetic;
    // CPU time of the physics and of the effects, summed over the steps (a coarse clock read
    // around each part: the sums are right on average).
    let cpu = || cpu_clock.map_or(0.0, |c| c());
    let (mut cpu_physics, mut cpu_effects) = (0.0, 0.0);
    for _ in 0..total {
        let c0 = cpu();
        stack.before_step(tess, &mut world)?;
        let c1 = cpu();
        let t = Instant::now();
        world.step()?;
        physics.push(ms_since(t));
        let c2 = cpu();
        stack.after_step(tess, &mut world)?;
        let c3 = cpu();
        cpu_physics += c2 - c1;
        cpu_effects += (c1 - c0) + (c3 - c2);
        let time = world.time();
        let b = world.bodies();
        for c in 0..tess.len() {
            let (p, v) = (b.pose[c], b.linvel[c]);
            if !(p.is_finite() && v.is_finite() && b.angvel[c].is_finite()) {
                fig.finite = false;
                continue;
            }
            let centroid = tess.centroids[c].as_vec3();
            let acquired = world.acquired_pose(c, time)?.transform_point(centroid);
            fig.farthest = fig.farthest.max((p.transform_point(centroid) - acquired).length());
            fig.max_speed = fig.max_speed.max(v.length());
        }
        fig.max_kinetic = fig.max_kinetic.max(kinetic(&world));
    }
    fig.released = stack.releases().released_count();
    fig.physics = StepStats::of(&physics);
    fig.effects = stack
        .timings()
        .into_iter()
        .map(|e| EffectCost { name: e.name, per_step: e.per_step })
        .collect();
    fig.stack = stack.stack_timing();
    if cpu_clock.is_some() && total > 0 {
        let per = |s: f64| s * 1e3 / total as f64;
        fig.cpu_ms = Some((per(cpu_physics), per(cpu_effects)));
    }
    fig.stable = fig.finite
        && fig.farthest < STABLE_DISTANCE
        && fig.max_speed < STABLE_SPEED
        && fig.max_kinetic <= STABLE_ENERGY_FACTOR * fig.start_kinetic.max(1.0);
    Ok(fig)
}

/// The morph stage on the runner (see [`MorphFigures`]): every cell starts between 0.3 s and
/// 1.3 s and takes 0.5 s.
pub fn morph(
    tess: &Tessellation,
    tracks: &CellTracks,
    settings: &BenchSettings,
) -> Result<MorphFigures, EffectError> {
    use rayon::prelude::*;
    let (target, target_tracks) = synthetic::runner(&RunnerSettings {
        cells: settings.cells,
        duration: settings.duration,
        speed: 0.5,
        stride_period: 0.6,
        seed: 7,
        ..Default::default()
    });
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        ms_since(t)
    };
    let mut pairs = Vec::new();
    let depth_ms = time(&mut || {
        pairs = match_cells(tess, &target, Matching::Depth, Surplus::Share, Deficit::Duplicate);
    });
    let spatial_ms = time(&mut || {
        match_cells(tess, &target, Matching::Spatial, Surplus::Share, Deficit::Duplicate);
    });
    let morph_settings = MorphSettings {
        start_time: 0.3,
        spread: (settings.duration - 1.0).max(0.0),
        duration: 0.5,
        target_offset: tessera_core::glam::Vec3::new(0.0, 0.0, 1.5),
        ..MorphSettings::default()
    };
    let effect = Morph::new(morph_settings, &target, &target_tracks)?;
    let fig = shot("morph", tess, tracks, &settings.sim, &[], vec![Box::new(effect)], None)?;
    let per_step = fig.effects.first().map(|e| e.per_step).unwrap_or_default();
    let mut shapes: Vec<Option<MorphShape>> = Vec::new();
    let shapes_ms = time(&mut || {
        shapes = pairs
            .par_iter()
            .map(|p| {
                tessera_effects::morph_shape(
                    tess,
                    p.source as usize,
                    &target,
                    p.target as usize,
                    p.vanish,
                )
                .ok()
            })
            .collect();
    });
    if shapes.iter().any(Option::is_none) {
        return Err(EffectError::Hull { which: "source", cell: 0, reason: "a morph shape failed" });
    }
    let evaluate_ms = time(&mut || {
        let _: usize = shapes.par_iter().flatten().map(|m| m.vertices_at(0.5).len()).sum();
    });
    let seconds = settings.duration;
    let stage_ms = depth_ms + per_step.mean * fig.steps as f64 + shapes_ms;
    Ok(MorphFigures {
        cells: (tess.len(), target.len()),
        seconds,
        matching_ms: (depth_ms, spatial_ms),
        per_step,
        steps: fig.steps,
        shapes_ms,
        evaluate_ms,
        per_animation_second: if seconds > 0.0 { stage_ms / 1e3 / seconds } else { 0.0 },
    })
}

/// Runs the whole benchmark: heat per step, then (if asked) the erosion + gravity pull shot
/// and the pendulum + rupture shot on the runner, and the morph stage.
pub fn run(settings: &BenchSettings) -> Result<BenchTable, EffectError> {
    let (tess, tracks) = synthetic::runner(&RunnerSettings {
        cells: settings.cells,
        duration: settings.duration,
        ..Default::default()
    });
    let heat = heat(&tess, settings.sim.step_hz, settings.heat_steps, settings.cpu_clock)?;
    let mut shots = Vec::new();
    let cores = crate::clock::cores();
    if settings.shots {
        // Erosion from 0.3 s at 8 cm of depth per second takes most of the figure apart by the
        // end, while the rest sags.
        let erosion = ErosionSettings { start_time: 0.3, speed: 0.08, ..Default::default() };
        shots.push(shot(
            "erosion + gravity_pull",
            &tess,
            &tracks,
            &settings.sim,
            &[],
            vec![
                Box::new(Erosion::new(erosion)?),
                Box::new(GravityPull::new(GravityPullSettings::default())?),
            ],
            settings.cpu_clock,
        )?);
        // A heavy pendulum swinging across the middle of the path at chest height, released at
        // 0.5 s so that it meets the runner mid-path (the simulation benchmark's first prop).
        let props = crate::sim::scene_props(&tess, &tracks, 1, 0.5);
        shots.push(shot(
            "pendulum + rupture",
            &tess,
            &tracks,
            &settings.sim,
            &props,
            vec![Box::new(Rupture::new(RuptureSettings::default())?)],
            settings.cpu_clock,
        )?);
    }
    let morph = if settings.shots { Some(morph(&tess, &tracks, settings)?) } else { None };
    Ok(BenchTable {
        morph,
        cells: tess.len(),
        // The world's pool has one thread per core when the setting is 0.
        threads: if settings.sim.threads == 0 { cores } else { settings.sim.threads },
        cores,
        heat,
        shots,
    })
}

impl std::fmt::Display for BenchTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = &self.heat;
        writeln!(
            f,
            "cells {}, threads {}, cores (nproc) {}",
            self.cells, self.threads, self.cores
        )?;
        let cpu = |c: Option<f64>| c.map_or("-".to_string(), |c| format!("{c:.3}"));
        writeln!(
            f,
            "heat diffusion: {} cells, {} edges, tau {:.3}, degree {}: median {:.3} ms/step \
             (p90 {:.3}, max {:.3}, cpu {} ms/step; goal < 5 ms)",
            h.cells,
            h.edges,
            h.tau,
            h.degree,
            h.per_step.median,
            h.per_step.p90,
            h.per_step.max,
            cpu(h.cpu_ms)
        )?;
        for s in &self.shots {
            writeln!(
                f,
                "{}: {} steps, {} of {} cells released, {}",
                s.name,
                s.steps,
                s.released,
                s.cells,
                if s.stable { "stable" } else { "UNSTABLE" }
            )?;
            writeln!(
                f,
                "  max speed {:.2} m/s, farthest from acquired {:.2} m, kinetic energy start {:.1} J \
                 max {:.1} J, finite {}",
                s.max_speed, s.farthest, s.start_kinetic, s.max_kinetic, s.finite
            )?;
            writeln!(f, "  part          median ms  p90 ms  max ms  mean ms")?;
            let row = |f: &mut std::fmt::Formatter<'_>, name: &str, t: &StepStats| {
                writeln!(
                    f,
                    "  {name:<13} {:>9.3} {:>7.3} {:>7.3} {:>8.3}",
                    t.median, t.p90, t.max, t.mean
                )
            };
            row(f, "physics", &s.physics)?;
            for e in &s.effects {
                row(f, &e.name, &e.per_step)?;
            }
            row(f, "stack", &s.stack)?;
            if let Some((physics, effects)) = s.cpu_ms {
                writeln!(
                    f,
                    "  cpu ms/step (all threads; a 10 ms clock, so parts well under a \
                     millisecond read about 0): physics {physics:.3}, effects and stack \
                     {effects:.3}"
                )?;
            }
        }
        if let Some(m) = &self.morph {
            writeln!(
                f,
                "morph: {} cells into {} over {:.2} s of animation ({} steps): matching depth \
                 {:.1} ms, spatial {:.1} ms; effect median {:.3} ms/step (mean {:.3}, max {:.3}); \
                 shapes of every cell {:.1} ms, evaluated at one instant {:.1} ms",
                m.cells.0,
                m.cells.1,
                m.seconds,
                m.steps,
                m.matching_ms.0,
                m.matching_ms.1,
                m.per_step.median,
                m.per_step.mean,
                m.per_step.max,
                m.shapes_ms,
                m.evaluate_ms
            )?;
            writeln!(
                f,
                "  morph stage {:.3} s per second of animation (matching, effect steps, shapes; \
                 goal <= 0.5 s)",
                m.per_animation_second
            )?;
        }
        Ok(())
    }
}
