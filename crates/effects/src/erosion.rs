//! Morphological erosion (paper section 7.1.3): each cell is released after a delay
//! proportional to its depth on the template, so the shape erodes from the outside in (or,
//! reversed, from the core out).

use serde::{Deserialize, Serialize};
use tessera_core::Rng;
use tessera_core::settings::{SettingVisitor, Walk, count_of, table};
use tessera_sim::SimWorld;

use crate::error::{check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// Settings of [`Erosion`]. The serde form is the scene file's `kind = "erosion"` table;
/// missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErosionSettings {
    /// When the erosion front starts, seconds on the tracks' clock (default 0: the first
    /// frame). Cells at depth 0 (or the deepest cells, reversed) go then.
    pub start_time: f64,
    /// Speed of the erosion front, metres of depth per second, `> 0` (default 0.1: a 20 cm
    /// thick torso is eaten to its core, 10 cm deep, in one second).
    pub speed: f64,
    /// Erode from the core out instead (default false): the deepest cells go first.
    pub reverse: bool,
    /// Random spread of each cell's release time, seconds, `>= 0` (default 0: exactly by
    /// depth).
    /// Each cell is delayed by a uniform draw in \[0, jitter).
    pub jitter: f64,
    /// Seed of the jitter, any whole number (default 1).
    pub seed: u64,
    /// The cells that erode (default all, in the rest frame); the others stay attached.
    pub cells: Selection,
}

impl Default for ErosionSettings {
    fn default() -> Self {
        ErosionSettings {
            start_time: 0.0,
            speed: 0.1,
            reverse: false,
            jitter: 0.0,
            seed: 1,
            cells: Selection::default(),
        }
    }
}

impl ErosionSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check_time("erosion", "start_time", self.start_time)?;
        check_nonneg("erosion", "speed", self.speed, true)?;
        check_nonneg("erosion", "jitter", self.jitter, false)?;
        self.cells.validate_in("erosion", "cells")
    }

    /// Each cell's release time, seconds (`None` for cells not selected), from the depths of
    /// the template.
    pub fn release_times(&self, depth: &[f64], selected: &[bool]) -> Vec<Option<f64>> {
        let deepest = depth.iter().copied().fold(0.0f64, f64::max);
        depth
            .iter()
            .zip(selected)
            .enumerate()
            .map(|(c, (&d, &on))| {
                on.then(|| {
                    let d = if self.reverse { deepest - d } else { d };
                    let jitter = if self.jitter > 0.0 {
                        self.jitter * Rng::stream(self.seed, c as u64).f64()
                    } else {
                        0.0
                    };
                    self.start_time + d.max(0.0) / self.speed + jitter
                })
            })
            .collect()
    }
}

impl Walk for ErosionSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("speed", &mut self.speed, 0.0..=1.0, "m/s");
        v.switch("reverse", &mut self.reverse);
        v.number("jitter", &mut self.jitter, 0.0..=2.0, "s");
        count_of(v, "seed", &mut self.seed, 0..=1000);
        table(v, "cells", &mut self.cells);
    }
}

/// Releases each selected cell at `start_time + depth / speed` (see [`ErosionSettings`]).
#[derive(Debug, Clone)]
pub struct Erosion {
    settings: ErosionSettings,
    /// Release time per cell, and whether it has been done.
    times: Vec<Option<f64>>,
    /// Cells in order of release time, and how many have gone.
    order: Vec<u32>,
    next: usize,
}

impl Erosion {
    /// The effect, with its settings checked.
    pub fn new(settings: ErosionSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(Erosion { settings, times: Vec::new(), order: Vec::new(), next: 0 })
    }

    /// The settings.
    pub fn settings(&self) -> &ErosionSettings {
        &self.settings
    }

    /// Each template cell's release time, seconds (`None`: not eroded). Filled by `begin`.
    pub fn release_times(&self) -> &[Option<f64>] {
        &self.times
    }
}

impl Effect for Erosion {
    fn name(&self) -> &str {
        "erosion"
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let tess = ctx.tessellation;
        let mask = self.settings.cells.mask("erosion", tess, Some(world))?;
        self.times = self.settings.release_times(&tess.depth, &mask);
        let mut order: Vec<u32> =
            (0..tess.len() as u32).filter(|&c| self.times[c as usize].is_some()).collect();
        order.sort_by(|&a, &b| {
            let (ta, tb) = (self.times[a as usize], self.times[b as usize]);
            ta.unwrap_or(f64::INFINITY).total_cmp(&tb.unwrap_or(f64::INFINITY)).then(a.cmp(&b))
        });
        self.order = order;
        self.next = 0;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        // A cell goes at the first step that starts at or after its time; a small tolerance
        // keeps a time that falls on a step from slipping to the next through rounding.
        let now = ctx.time + 1e-9 * ctx.dt;
        let controls = world.controls_mut();
        while let Some(&c) = self.order.get(self.next) {
            if self.times[c as usize].is_some_and(|t| t <= now) {
                controls.attached[c as usize] = false;
                self.next += 1;
            } else {
                break;
            }
        }
        Ok(())
    }
}
