//! Gravity pull: the recall weakens progressively, so the shape sags under its own weight while
//! it keeps moving.
//!
//! An attached cell under a recall of strength `s` (a multiple of the stiffness `k`) sags
//! below its acquired pose until the spring holds its weight; the simulation fades its gravity
//! compensation out with `s`, and its implicit spring holds a steady load with the stiffness
//! `s k / (1 + h c + gamma h^2 s k)` (step `h`, damping `c = 2 zeta sqrt(s k)`, `gamma` from
//! the substeps), so the sag is `(1 - s) g (1 + h c + gamma h^2 s k) / (s k)`: 7 cm at
//! `s = 0.05` with the default 10 Hz recall at 60 Hz. The effect lowers `s` from 1 to
//! `final_scale` so that `1 / s`, and so (nearly) the sag, grows linearly in time:
//! `s(p) = f / (f + p (1 - f))` at progress `p` in \[0, 1\].
//!
//! Attached cells do not touch the ground unless the simulation's
//! [`CollisionSettings::attached_vs_ground`](tessera_sim::CollisionSettings::attached_vs_ground)
//! is set: without it, sagging feet sink into the floor; with it, the shape settles onto them.

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, number_f32, table};
use tessera_sim::SimWorld;

use crate::error::{check, check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// Settings of [`GravityPull`]. The serde form is the scene file's `kind = "gravity_pull"`
/// table; missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GravityPullSettings {
    /// When the recall starts to weaken, seconds (default 0).
    pub start_time: f64,
    /// How long it takes to reach `final_scale`, seconds, `>= 0` (default 2; 0 = at once).
    pub duration: f64,
    /// Recall strength at the end, a multiple of the stiffness in (0, 1], dimensionless
    /// (default 0.05: with
    /// the default 10 Hz recall at 60 Hz a cell then hangs about 7 cm low; 0.01 gives about
    /// 30 cm, a slump).
    pub final_scale: f32,
    /// The cells that sag (default all, in the rest frame).
    pub cells: Selection,
}

impl Default for GravityPullSettings {
    fn default() -> Self {
        GravityPullSettings {
            start_time: 0.0,
            duration: 2.0,
            final_scale: 0.05,
            cells: Selection::default(),
        }
    }
}

impl GravityPullSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check_time("gravity_pull", "start_time", self.start_time)?;
        check_nonneg("gravity_pull", "duration", self.duration, false)?;
        check(
            self.final_scale.is_finite() && self.final_scale > 0.0 && self.final_scale <= 1.0,
            "gravity_pull",
            "final_scale",
            self.final_scale,
            "in (0, 1]",
        )?;
        self.cells.validate_in("gravity_pull", "cells")
    }

    /// The recall scale at time `t`, seconds.
    pub fn scale_at(&self, t: f64) -> f32 {
        let p = if self.duration > 0.0 {
            ((t - self.start_time) / self.duration).clamp(0.0, 1.0)
        } else if t >= self.start_time {
            1.0
        } else {
            0.0
        } as f32;
        let f = self.final_scale;
        f / (f + p * (1.0 - f))
    }
}

impl Walk for GravityPullSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("duration", &mut self.duration, 0.0..=10.0, "s");
        number_f32(v, "final_scale", &mut self.final_scale, 0.001..=1.0, "");
        table(v, "cells", &mut self.cells);
    }
}

/// Weakens the recall of the selected cells over time; see [`GravityPullSettings`].
#[derive(Debug, Clone)]
pub struct GravityPull {
    settings: GravityPullSettings,
    cells: Vec<u32>,
}

impl GravityPull {
    /// The effect, with its settings checked.
    pub fn new(settings: GravityPullSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(GravityPull { settings, cells: Vec::new() })
    }

    /// The settings.
    pub fn settings(&self) -> &GravityPullSettings {
        &self.settings
    }
}

impl Effect for GravityPull {
    fn name(&self) -> &str {
        "gravity_pull"
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let mask = self.settings.cells.mask("gravity_pull", ctx.tessellation, Some(world))?;
        self.cells = (0..mask.len() as u32).filter(|&c| mask[c as usize]).collect();
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let scale = self.settings.scale_at(ctx.next_time);
        if scale >= 1.0 {
            return Ok(());
        }
        let controls = world.controls_mut();
        for &c in &self.cells {
            controls.recall_scale[c as usize] *= scale;
        }
        Ok(())
    }
}
