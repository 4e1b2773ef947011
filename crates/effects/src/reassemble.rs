//! Reassembly: released cells are recalled back to their acquired poses, one after another,
//! their recall growing from weak to full so that they fly home instead of snapping back.
//!
//! At `start_time` the effect takes the cells released at that moment (by any effect), orders
//! them, and reattaches them at times spread evenly over `spread` seconds. A reattached cell's
//! recall strength rises from `initial_scale` to 1 over `ramp` seconds; with `pass_through`
//! it does not collide until it is back (within a quarter of a cell of its target) or the
//! ramp is over, so it does not jam in the pile it leaves. Cells released after `start_time`
//! stay released (stack a second reassembly with a later start to bring them back too).

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, choice_of, number_f32, table};
use tessera_sim::SimWorld;

use crate::error::{check, check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// In which order released cells come back (serde: `"inside_out"`, `"outside_in"`,
/// `"last_released_first"`, `"first_released_first"`, `"nearest"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReassemblyOrder {
    /// Deepest cells first, the surface last: the shape rebuilds from its core (default).
    #[default]
    InsideOut,
    /// Surface cells first.
    OutsideIn,
    /// The last cell released comes back first: the release played backwards.
    LastReleasedFirst,
    /// The first cell released comes back first.
    FirstReleasedFirst,
    /// The cells nearest to their targets first.
    Nearest,
}

/// Settings of [`Reassembly`]. The serde form is the scene file's `kind = "reassembly"` table;
/// missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReassemblySettings {
    /// When the cells start to come back, seconds (default 1).
    pub start_time: f64,
    /// The reattachment times are spread evenly over this, seconds, `>= 0` (default 1; 0 =
    /// all at once).
    pub spread: f64,
    /// A reattached cell's recall grows to full strength over this, seconds, `>= 0` (default
    /// 0.5).
    pub ramp: f64,
    /// Recall strength when a cell is reattached, a multiple of the stiffness in (0, 1],
    /// dimensionless (default 0.05).
    pub initial_scale: f32,
    /// Whether returning cells pass through the others until they are back (default true).
    pub pass_through: bool,
    /// Order of return (default inside-out).
    pub order: ReassemblyOrder,
    /// The cells that come back (default all, in the rest frame).
    pub cells: Selection,
}

impl Default for ReassemblySettings {
    fn default() -> Self {
        ReassemblySettings {
            start_time: 1.0,
            spread: 1.0,
            ramp: 0.5,
            initial_scale: 0.05,
            pass_through: true,
            order: ReassemblyOrder::InsideOut,
            cells: Selection::default(),
        }
    }
}

impl ReassemblySettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check_time("reassembly", "start_time", self.start_time)?;
        check_nonneg("reassembly", "spread", self.spread, false)?;
        check_nonneg("reassembly", "ramp", self.ramp, false)?;
        check(
            self.initial_scale.is_finite() && self.initial_scale > 0.0 && self.initial_scale <= 1.0,
            "reassembly",
            "initial_scale",
            self.initial_scale,
            "in (0, 1]",
        )?;
        self.cells.validate_in("reassembly", "cells")
    }
}

impl Walk for ReassemblySettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("spread", &mut self.spread, 0.0..=5.0, "s");
        v.number("ramp", &mut self.ramp, 0.0..=5.0, "s");
        number_f32(v, "initial_scale", &mut self.initial_scale, 0.001..=1.0, "");
        v.switch("pass_through", &mut self.pass_through);
        choice_of(
            v,
            "order",
            &mut self.order,
            &[
                ("inside_out", ReassemblyOrder::InsideOut),
                ("outside_in", ReassemblyOrder::OutsideIn),
                ("last_released_first", ReassemblyOrder::LastReleasedFirst),
                ("first_released_first", ReassemblyOrder::FirstReleasedFirst),
                ("nearest", ReassemblyOrder::Nearest),
            ],
        );
        table(v, "cells", &mut self.cells);
    }
}

/// One cell coming back.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Return {
    cell: u32,
    time: f64,
    reattached: bool,
    arrived: bool,
}

/// Recalls released cells progressively; see [`ReassemblySettings`].
#[derive(Debug, Clone)]
pub struct Reassembly {
    settings: ReassemblySettings,
    selected: Vec<bool>,
    returns: Vec<Return>,
    planned: bool,
}

impl Reassembly {
    /// The effect, with its settings checked.
    pub fn new(settings: ReassemblySettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(Reassembly { settings, selected: Vec::new(), returns: Vec::new(), planned: false })
    }

    /// The settings.
    pub fn settings(&self) -> &ReassemblySettings {
        &self.settings
    }

    /// The planned returns as `(cell, reattachment time)`, in order (after `start_time`).
    pub fn schedule(&self) -> Vec<(u32, f64)> {
        self.returns.iter().map(|r| (r.cell, r.time)).collect()
    }

    fn plan(&mut self, ctx: &EffectContext<'_>, world: &SimWorld) {
        let tess = ctx.tessellation;
        let b = world.bodies();
        let c = world.controls();
        let log = ctx.releases;
        let mut cells: Vec<u32> = (0..tess.len() as u32)
            .filter(|&i| {
                let i = i as usize;
                self.selected[i] && !c.attached[i] && !c.hidden[i] && b.simulated[i]
            })
            .collect();
        let last_release = |i: usize| {
            log.events
                .iter()
                .rev()
                .find(|e| e.body as usize == i && !e.reattach)
                .map_or(f64::NEG_INFINITY, |e| e.time)
        };
        let key: Vec<f64> = (0..tess.len())
            .map(|i| match self.settings.order {
                ReassemblyOrder::InsideOut => -tess.depth[i],
                ReassemblyOrder::OutsideIn => tess.depth[i],
                ReassemblyOrder::LastReleasedFirst => -last_release(i),
                ReassemblyOrder::FirstReleasedFirst => last_release(i),
                ReassemblyOrder::Nearest => {
                    let x = tess.centroids[i].as_vec3();
                    f64::from(
                        (b.pose[i].transform_point(x) - b.target[i].transform_point(x)).length(),
                    )
                }
            })
            .collect();
        cells.sort_by(|&a, &b| key[a as usize].total_cmp(&key[b as usize]).then(a.cmp(&b)));
        let n = cells.len();
        self.returns = cells
            .into_iter()
            .enumerate()
            .map(|(k, cell)| {
                let frac = if n > 1 { k as f64 / (n - 1) as f64 } else { 0.0 };
                Return {
                    cell,
                    time: ctx.time + frac * self.settings.spread,
                    reattached: false,
                    arrived: false,
                }
            })
            .collect();
    }
}

impl Effect for Reassembly {
    fn name(&self) -> &str {
        "reassembly"
    }

    fn may_reattach(&self) -> bool {
        true
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        self.selected = self.settings.cells.mask("reassembly", ctx.tessellation, Some(world))?;
        self.returns.clear();
        self.planned = false;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let now = ctx.time + 1e-9 * ctx.dt;
        if now < self.settings.start_time {
            return Ok(());
        }
        if !self.planned {
            self.planned = true;
            self.plan(ctx, world);
        }
        let s = &self.settings;
        let close = 0.25 * ctx.cell_size as f32;
        let tess = ctx.tessellation;
        let distance: Vec<f32> = {
            let b = world.bodies();
            self.returns
                .iter()
                .map(|r| {
                    let i = r.cell as usize;
                    let x = tess.centroids[i].as_vec3();
                    (b.pose[i].transform_point(x) - b.target[i].transform_point(x)).length()
                })
                .collect()
        };
        let controls = world.controls_mut();
        for (r, d) in self.returns.iter_mut().zip(distance) {
            if r.time > now {
                break;
            }
            let i = r.cell as usize;
            if !r.reattached {
                r.reattached = true;
                controls.attached[i] = true;
                if s.pass_through {
                    controls.collides[i] = false;
                }
            }
            let p = if s.ramp > 0.0 { ((ctx.time - r.time) / s.ramp).clamp(0.0, 1.0) } else { 1.0 };
            if p < 1.0 {
                controls.recall_scale[i] *= s.initial_scale + (1.0 - s.initial_scale) * p as f32;
            }
            if !r.arrived && (d < close || p >= 1.0) {
                r.arrived = true;
                if s.pass_through {
                    controls.collides[i] = true;
                }
            }
        }
        Ok(())
    }
}
