//! The benchmark workload: time per step with every cell attached among props, and with every
//! cell released and piling on the ground.
//!
//! Used by `benches/step.rs` (`cargo bench -p tessera-bench --bench step`) and by
//! `tessera bench sim`. The figures are medians of per-step wall-clock times; they are only
//! meaningful in a release build on an otherwise idle machine.

use std::time::Instant;

use glam::Vec3;
use tessera_core::{CellTracks, Tessellation};

use tessera_sim::{Prop, SimError, SimSettings, SimWorld, StepReport};

use crate::stats::{StepStats, quantile};

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchSettings {
    /// Simulation settings (default: [`SimSettings::default`] with 2 threads).
    pub sim: SimSettings,
    /// Steps run before timing the attached scene (default 30).
    pub warmup_steps: usize,
    /// Steps timed with every cell attached (default 120).
    pub attached_steps: usize,
    /// Steps timed with every cell released, from the release on (default 180: the fall and
    /// the pile forming).
    pub released_steps: usize,
    /// Props in the attached scene (default 20): a pendulum, then alternately blocks beside the
    /// path and projectiles shot at the performer.
    pub props: usize,
    /// A clock of the process's CPU time, seconds (default `None`). The library reads no
    /// system file; a caller that can (the bench binary reads `/proc/self/stat`) passes one,
    /// and the figures then also give CPU milliseconds per step: on a shared machine, wall
    /// times mostly measure the other processes.
    pub cpu_clock: Option<fn() -> f64>,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            sim: SimSettings { threads: 2, ..Default::default() },
            warmup_steps: 30,
            attached_steps: 120,
            released_steps: 180,
            props: 20,
            cpu_clock: crate::clock::cpu_clock(),
        }
    }
}

impl BenchSettings {
    /// A tiny run that only checks the workload still works (for CI).
    pub fn smoke() -> Self {
        BenchSettings {
            warmup_steps: 2,
            attached_steps: 3,
            released_steps: 3,
            ..Default::default()
        }
    }
}

/// What the benchmark measured.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BenchFigures {
    /// Template cells, and how many are simulated (not degenerate).
    pub cells: usize,
    /// Cells in the physics.
    pub simulated: usize,
    /// Props in the attached scene.
    pub props: usize,
    /// Threads of the simulation's pool.
    pub threads: usize,
    /// Cores the machine offers (`std::thread::available_parallelism`).
    pub cores: usize,
    /// Mean cell size, metres (rapier's length unit).
    pub cell_size: f32,
    /// Building the world, milliseconds.
    pub build_ms: f64,
    /// Per-step times with every cell attached, props present.
    pub attached: StepStats,
    /// Median split and contact counts of the attached steps.
    pub attached_split: StepReport,
    /// CPU time of the process per attached step (all threads), milliseconds, if a CPU clock
    /// was given.
    pub attached_cpu_ms: Option<f64>,
    /// Per-step times with every cell released and piling.
    pub released: StepStats,
    /// Median split and contact counts of the released steps.
    pub released_split: StepReport,
    /// CPU time of the process per released step, milliseconds, if a CPU clock was given.
    pub released_cpu_ms: Option<f64>,
    /// Cells above 5 cm from the ground at the end of the released run (still falling or on
    /// the pile's top).
    pub released_airborne: usize,
    /// How deep the colliders of touching cells overlap at the end of the released run,
    /// millimetres: median, 99th percentile and deepest over the touching pairs (the pile's
    /// quality, to weigh against its speed).
    pub released_overlap_mm: [f32; 3],
}

/// Props for the attached scene, placed from the performer's path in the tracks: a pendulum
/// swinging across the middle of the path released at `start` (seconds), then alternately
/// blocks beside the path and balls shot across it.
pub fn scene_props(
    tessellation: &Tessellation,
    tracks: &CellTracks,
    count: usize,
    start: f64,
) -> Vec<Prop> {
    let centre = |f: usize| {
        let n = tracks.cell_count.max(1);
        let sum: Vec3 = (0..tracks.cell_count)
            .map(|c| {
                tracks.poses[f * tracks.cell_count + c]
                    .transform_point(tessellation.centroids[c].as_vec3())
            })
            .sum();
        sum / n as f32
    };
    let frames = tracks.frame_count();
    let (first, last) = (centre(0), centre(frames.saturating_sub(1)));
    let path = last - first;
    let along = if path.length() > 0.1 { path.normalize() } else { Vec3::Z };
    let side = along.cross(Vec3::Y).normalize_or(Vec3::X);
    let mid = first + path * 0.5;
    let mut props = Vec::with_capacity(count);
    if count > 0 {
        // A heavy ball hanging at chest height over the middle of the path, released so that
        // it swings across the path.
        let pivot = Vec3::new(mid.x, 3.0, mid.z);
        let bob = Vec3::new(mid.x, 1.2, mid.z);
        props.push(Prop::pendulum(pivot, bob, 0.2, along, 1.1, start));
    }
    for i in 1..count {
        let k = i as f32;
        if i % 2 == 1 {
            // Blocks and walls beside the path.
            let at = first + path * (k / count as f32) + side * (0.8 + 0.1 * (k % 3.0));
            props.push(Prop::block(Vec3::new(at.x, 0.3, at.z), Vec3::new(0.2, 0.3, 0.4)));
        } else {
            // Balls shot across the path at chest height, one every few steps.
            let at = first + path * (k / count as f32) - side * 2.0;
            let velocity = side * 12.0 + Vec3::Y * 2.0;
            props.push(Prop::projectile(
                Vec3::new(at.x, 1.1, at.z),
                0.08,
                500.0,
                velocity,
                start + 0.05 * k as f64,
            ));
        }
    }
    props
}

struct Timed {
    wall: Vec<f64>,
    splits: Vec<StepReport>,
    cpu_ms: Option<f64>,
}

fn timed_steps(
    world: &mut SimWorld,
    steps: usize,
    cpu_clock: Option<fn() -> f64>,
) -> Result<Timed, SimError> {
    let mut wall = Vec::with_capacity(steps);
    let mut splits = Vec::with_capacity(steps);
    let cpu_start = cpu_clock.map(|f| f());
    for _ in 0..steps {
        let t = Instant::now();
        world.step()?;
        wall.push(t.elapsed().as_secs_f64() * 1e3);
        splits.push(world.last_step());
    }
    let cpu_ms = match (cpu_clock, cpu_start) {
        (Some(f), Some(start)) if steps > 0 => Some((f() - start) * 1e3 / steps as f64),
        _ => None,
    };
    Ok(Timed { wall, splits, cpu_ms })
}

/// Runs both scenes on the given cells and motion.
pub fn run(
    tessellation: &Tessellation,
    tracks: &CellTracks,
    settings: &BenchSettings,
) -> Result<BenchFigures, SimError> {
    let build = Instant::now();
    let mut world = SimWorld::new(tessellation, tracks, &settings.sim)?;
    let build_ms = build.elapsed().as_secs_f64() * 1e3;
    let start = world.time() + settings.warmup_steps as f64 * world.dt();
    let props = scene_props(tessellation, tracks, settings.props, start);
    for p in &props {
        world.add_prop(p)?;
    }
    for _ in 0..settings.warmup_steps {
        world.step()?;
    }
    let attached = timed_steps(&mut world, settings.attached_steps, settings.cpu_clock)?;
    let simulated = world.bodies().simulated.iter().filter(|&&s| s).count();
    let threads = world.threads();
    let cell_size = world.length_unit();

    let mut world = SimWorld::new(tessellation, tracks, &settings.sim)?;
    world.controls_mut().attached.fill(false);
    let released = timed_steps(&mut world, settings.released_steps, settings.cpu_clock)?;
    let mut overlaps: Vec<f64> = world.cell_overlaps().into_iter().map(f64::from).collect();
    overlaps.sort_by(f64::total_cmp);
    let mm = |q: f64| (quantile(&overlaps, q) * 1e3) as f32;
    let released_overlap_mm = [mm(0.5), mm(0.99), mm(1.0)];
    let ground = settings.sim.ground_height;
    let airborne = world
        .bodies()
        .pose
        .iter()
        .zip(&tessellation.centroids)
        .filter(|(p, c)| p.transform_point(c.as_vec3()).y > ground + 0.05);

    Ok(BenchFigures {
        cells: tessellation.len(),
        simulated,
        props: props.len(),
        threads,
        cores: crate::clock::cores(),
        cell_size,
        build_ms,
        attached: StepStats::of(&attached.wall),
        attached_split: StepReport::median_of(&attached.splits),
        attached_cpu_ms: attached.cpu_ms,
        released: StepStats::of(&released.wall),
        released_split: StepReport::median_of(&released.splits),
        released_cpu_ms: released.cpu_ms,
        released_airborne: airborne.count(),
        released_overlap_mm,
    })
}

impl std::fmt::Display for BenchFigures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "cells {} (simulated {}), cell size {:.1} mm, props {}, threads {}, cores {}, build {:.0} ms",
            self.cells,
            self.simulated,
            self.cell_size * 1e3,
            self.props,
            self.threads,
            self.cores,
            self.build_ms
        )?;
        writeln!(
            f,
            "scene      median ms  p90 ms  max ms  cpu ms/step  (recall / rapier / read-back ms; pairs / touching, medians)"
        )?;
        for (name, s, split, cpu) in [
            ("attached", self.attached, self.attached_split, self.attached_cpu_ms),
            ("released", self.released, self.released_split, self.released_cpu_ms),
        ] {
            let cpu = cpu.map_or("-".to_string(), |c| format!("{c:.2}"));
            writeln!(
                f,
                "{name:<10} {:>9.2} {:>7.2} {:>7.2}  {cpu:>11}  ({:.2} / {:.2} / {:.2}; {} / {})",
                s.median,
                s.p90,
                s.max,
                split.recall_ms,
                split.physics_ms,
                split.readback_ms,
                split.pairs,
                split.touching
            )?;
        }
        writeln!(
            f,
            "rapier by phase, medians ms: broad phase / narrow phase / islands / solver / integrate / ccd"
        )?;
        for (name, split) in [("attached", self.attached_split), ("released", self.released_split)]
        {
            let r = split.rapier;
            writeln!(
                f,
                "{name:<10} {:.2} / {:.2} / {:.2} / {:.2} / {:.2} / {:.2}",
                r.broad_phase_ms,
                r.narrow_phase_ms,
                r.islands_ms,
                r.solver_ms,
                r.integrate_ms,
                r.ccd_ms
            )?;
        }
        let [median, p99, max] = self.released_overlap_mm;
        write!(
            f,
            "released cells still above 5 cm at the end: {}; touching colliders overlap by \
             {median:.2} mm median, {p99:.2} mm p99, {max:.2} mm at most",
            self.released_airborne
        )
    }
}
