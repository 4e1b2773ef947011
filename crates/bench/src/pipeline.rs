//! The pipeline benchmark: a scene from nothing, again from the warm cache, and from the warm
//! cache with one effect setting changed (only the simulation and the export run again).

use std::ops::ControlFlow;
use std::path::Path;

use tessera_effects::EffectSettings;
use tessera_pipeline::{PipelineError, Progress, RunOptions, RunReport, Scene, Stage, run_scene};

/// The three runs of [`bench_pipeline`].
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineBench {
    /// From an empty cache.
    pub cold: RunReport,
    /// The same scene again: every stage cached.
    pub warm: RunReport,
    /// The last effect's timing changed (or an erosion added when there is none).
    pub effect_changed: RunReport,
}

/// The per-stage table: seconds and status of each stage in the three runs, then the totals
/// and the shot's size.
impl std::fmt::Display for PipelineBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{:<10} {:>22} {:>22} {:>22}",
            "stage", "from nothing (s)", "warm cache (s)", "effect changed (s)"
        )?;
        for stage in Stage::ALL {
            let cell = |r: &RunReport| {
                r.stage(stage)
                    .map(|s| format!("{:.2} {}", s.seconds, s.status.name()))
                    .unwrap_or_default()
            };
            writeln!(
                f,
                "{:<10} {:>22} {:>22} {:>22}",
                stage.name(),
                cell(&self.cold),
                cell(&self.warm),
                cell(&self.effect_changed)
            )?;
        }
        writeln!(
            f,
            "{:<10} {:>22.2} {:>22.2} {:>22.2}",
            "total", self.cold.seconds, self.warm.seconds, self.effect_changed.seconds
        )?;
        write!(
            f,
            "cells {}, bodies {}, recorded frames {}, released {}",
            self.cold.cells, self.cold.bodies, self.cold.recorded_frames, self.cold.released
        )
    }
}

/// Changes one effect setting of `scene`: the last effect's start time moves by 0.1 s (an
/// erosion is added when the scene has no effect).
pub fn change_one_effect(scene: &mut Scene) {
    match scene.effects.last_mut() {
        Some(EffectSettings::Erosion(e)) => e.start_time += 0.1,
        Some(EffectSettings::Rupture(e)) => e.start_time += 0.1,
        Some(EffectSettings::Heat(e)) => e.start_time += 0.1,
        Some(EffectSettings::GravityPull(e)) => e.start_time += 0.1,
        Some(EffectSettings::Persistence(e)) => e.start_time += 0.1,
        Some(EffectSettings::Distortion(e)) => e.start_time += 0.1,
        Some(EffectSettings::Reassembly(e)) => e.start_time += 0.1,
        Some(EffectSettings::Morph(_)) | None => {
            scene.effects.push(EffectSettings::Erosion(Default::default()));
        }
    }
}

/// Runs `scene` three times with the cache in `work/cache` (emptied first) and the outputs in
/// `work/out`: cold, warm, and warm with [`change_one_effect`]. `progress` sees every event.
pub fn bench_pipeline(
    scene: &Scene,
    work: &Path,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<PipelineBench, PipelineError> {
    let cache = work.join("cache");
    if cache.exists() {
        std::fs::remove_dir_all(&cache)
            .map_err(|e| PipelineError::Io { path: cache.clone(), source: e })?;
    }
    let options = RunOptions {
        cache_dir: Some(cache),
        out_dir: Some(work.join("out")),
        ..RunOptions::default()
    };
    let cold = run_scene(scene, &options, progress)?;
    let warm = run_scene(scene, &options, progress)?;
    let mut changed = scene.clone();
    change_one_effect(&mut changed);
    let effect_changed = run_scene(&changed, &options, progress)?;
    Ok(PipelineBench { cold, warm, effect_changed })
}
