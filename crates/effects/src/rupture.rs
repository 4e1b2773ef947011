//! Rupture under collisions (paper section 7.1.1): a cell knocked off its acquired trajectory
//! (its recall force rises) is released, so the rupture looks like the consequence of the hit.
//! Optionally the contact force triggers it too, and glue lets a torn-off cell drag its
//! neighbours along.
//!
//! Forces are compared per unit mass (newtons per kilogram, that is metres per second
//! squared), so one threshold fits cells of any size. With the default recall (10 Hz,
//! critically damped, 60 Hz steps) the recall force per unit mass is about 10 m/s^2 (1 g) per
//! centimetre a cell is held off its target plus about 50 m/s^2 per metre per second it moves
//! off it: a cell carrying the weight of `k` released cells feels about `k` g, one knocked at
//! 1 m/s about 5 g. The default threshold, 40 m/s^2, breaks cells that are hit, not cells
//! that merely carry a little debris.
//!
//! # Glue
//!
//! With glue, a cell torn off by a hit drags its neighbours (cells sharing a facet). The bond
//! between a released cell `i` and an attached neighbour `j` is loaded by how fast they move
//! apart, `|v_i - v_j|` (the rate at which the bond stretches: a stiff bond's force). When
//! that passes `tear_speed` within `window` seconds of `i`'s release, `j` is torn off too and
//! carried along: it is given `carry` of the velocity difference, so chunks leave together.
//! A tear spreads while the carried speed stays above the tear speed (with `carry` 0.5, a
//! cell hit at 4 m/s tears its neighbours off at 2 m/s, which tear theirs off at 1 m/s) and
//! at most `generations` steps from the cell that was hit. Falling under gravity alone never
//! tears a bond within the window (it gives 1 m/s in 0.1 s), so a hole does not unzip the
//! whole shape.

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, count_of, number_f32, optional_f32, table};
use tessera_sim::SimWorld;

use crate::error::{check, check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// Glue between neighbouring cells (see the module docs): the rupture's `glue` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GlueSettings {
    /// Whether torn-off cells drag their neighbours (default false).
    pub enabled: bool,
    /// Speed at which two bonded cells moving apart tear their bond, m/s, `>= 0` (default
    /// 1.5).
    pub tear_speed: f32,
    /// Fraction of the velocity difference a torn-off neighbour is given, in \[0, 1\],
    /// dimensionless (default 0.5).
    pub carry: f32,
    /// How long after its release a cell still drags its neighbours, seconds, `>= 0` (default
    /// 0.1).
    pub window: f64,
    /// How many steps a tear travels from the cell that was hit, 0 to 1000 (default 3).
    pub generations: u32,
}

impl Walk for GlueSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.switch("enabled", &mut self.enabled);
        number_f32(v, "tear_speed", &mut self.tear_speed, 0.0..=10.0, "m/s");
        number_f32(v, "carry", &mut self.carry, 0.0..=1.0, "");
        v.number("window", &mut self.window, 0.0..=1.0, "s");
        count_of(v, "generations", &mut self.generations, 0..=10);
    }
}

impl Default for GlueSettings {
    fn default() -> Self {
        GlueSettings { enabled: false, tear_speed: 1.5, carry: 0.5, window: 0.1, generations: 3 }
    }
}

/// Settings of [`Rupture`]. The serde form is the scene file's `kind = "rupture"` table;
/// missing keys keep their defaults, and an optional threshold is turned off with `"off"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuptureSettings {
    /// A cell is released when its recall force per unit mass passes this, m/s^2, `>= 0`
    /// (default 40, about 4 g). `None` (`"off"` in a file): the recall force never releases.
    #[serde(with = "tessera_core::settings::off_or")]
    pub recall_threshold: Option<f32>,
    /// A cell is released when the contact forces on it per unit mass pass this, m/s^2,
    /// `>= 0` (default `None`, `"off"`). Attached cells only touch props and released cells.
    #[serde(with = "tessera_core::settings::off_or")]
    pub contact_threshold: Option<f32>,
    /// Rupture is armed from this time on, seconds (default 0).
    pub start_time: f64,
    /// Glue between neighbours, the `glue` table (default off).
    pub glue: GlueSettings,
    /// The cells that may rupture (default all, in the rest frame).
    pub cells: Selection,
}

impl Default for RuptureSettings {
    fn default() -> Self {
        RuptureSettings {
            recall_threshold: Some(40.0),
            contact_threshold: None,
            start_time: 0.0,
            glue: GlueSettings::default(),
            cells: Selection::default(),
        }
    }
}

impl RuptureSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        for (name, v) in [
            ("recall_threshold", self.recall_threshold),
            ("contact_threshold", self.contact_threshold),
        ] {
            if let Some(v) = v {
                check_nonneg("rupture", name, f64::from(v), false)?;
            }
        }
        check_time("rupture", "start_time", self.start_time)?;
        let g = &self.glue;
        check_nonneg("rupture", "glue.tear_speed", f64::from(g.tear_speed), false)?;
        check(
            (0.0..=1.0).contains(&g.carry),
            "rupture",
            "glue.carry",
            g.carry,
            "a fraction in [0, 1]",
        )?;
        check_nonneg("rupture", "glue.window", g.window, false)?;
        check(g.generations <= 1000, "rupture", "glue.generations", g.generations, "0 to 1000")?;
        self.cells.validate_in("rupture", "cells")
    }
}

impl Walk for RuptureSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        let t = &mut self.recall_threshold;
        optional_f32(v, "recall_threshold", t, 40.0, 1.0..=400.0, "m/s²");
        let t = &mut self.contact_threshold;
        optional_f32(v, "contact_threshold", t, 100.0, 1.0..=2000.0, "m/s²");
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        table(v, "glue", &mut self.glue);
        table(v, "cells", &mut self.cells);
    }
}

/// A cell this effect released: when, and how many tears from a direct hit.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Torn {
    cell: u32,
    time: f64,
    generation: u32,
}

/// Releases cells whose recall (or contact) force passes a threshold; see [`RuptureSettings`].
#[derive(Debug, Clone)]
pub struct Rupture {
    settings: RuptureSettings,
    selected: Vec<bool>,
    /// Per cell: the generation it was released at by this effect (0 = hit directly).
    generation: Vec<Option<u32>>,
    /// Cells still dragging their neighbours.
    dragging: Vec<Torn>,
    hits: usize,
    dragged: usize,
}

impl Rupture {
    /// The effect, with its settings checked.
    pub fn new(settings: RuptureSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(Rupture {
            settings,
            selected: Vec::new(),
            generation: Vec::new(),
            dragging: Vec::new(),
            hits: 0,
            dragged: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &RuptureSettings {
        &self.settings
    }

    /// Per template cell: `Some(0)` if this effect released it as hit, `Some(g)` if dragged
    /// by glue `g` tears from a hit cell, `None` if it did not release it.
    pub fn generations(&self) -> &[Option<u32>] {
        &self.generation
    }

    /// Cells released because their own force passed a threshold.
    pub fn hit_count(&self) -> usize {
        self.hits
    }

    /// Cells released by glue.
    pub fn dragged_count(&self) -> usize {
        self.dragged
    }
}

impl Effect for Rupture {
    fn name(&self) -> &str {
        "rupture"
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let n = ctx.tessellation.len();
        self.selected = self.settings.cells.mask("rupture", ctx.tessellation, Some(world))?;
        self.generation = vec![None; n];
        self.dragging.clear();
        self.hits = 0;
        self.dragged = 0;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        if ctx.time + 1e-9 * ctx.dt < self.settings.start_time {
            return Ok(());
        }
        let n = ctx.tessellation.len();
        let s = &self.settings;
        // Direct hits, from the forces of the step just taken.
        let mut torn = Vec::new();
        {
            let b = world.bodies();
            let attached = &world.controls().attached;
            #[allow(clippy::needless_range_loop)] // `c` indexes several parallel arrays.
            for c in 0..n {
                if !self.selected[c] || !attached[c] || !b.simulated[c] || b.mass[c] <= 0.0 {
                    continue;
                }
                let m = b.mass[c];
                let recall = s.recall_threshold.is_some_and(|t| b.recall_force[c] / m > t);
                let contact = s.contact_threshold.is_some_and(|t| b.contact_force[c] / m > t);
                if recall || contact {
                    torn.push(c as u32);
                }
            }
        }
        for &c in &torn {
            self.generation[c as usize] = Some(0);
            self.hits += 1;
            if s.glue.enabled && s.glue.generations > 0 {
                self.dragging.push(Torn { cell: c, time: ctx.time, generation: 0 });
            }
        }
        let controls = world.controls_mut();
        for &c in &torn {
            controls.attached[c as usize] = false;
        }
        if s.glue.enabled {
            self.drag(ctx, world)?;
        }
        Ok(())
    }
}

impl Rupture {
    /// Glue: torn-off cells tear off attached neighbours moving apart from them too fast.
    fn drag(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let g = &self.settings.glue;
        let window = g.window;
        self.dragging.retain(|t| ctx.time - t.time <= window + 1e-9 * ctx.dt);
        if self.dragging.is_empty() {
            return Ok(());
        }
        let tess = ctx.tessellation;
        let mut new = Vec::new();
        let mut kicks = Vec::new();
        {
            let b = world.bodies();
            let attached = &world.controls().attached;
            for t in &self.dragging {
                if t.generation >= g.generations {
                    continue;
                }
                let i = t.cell as usize;
                for &j in tess.adjacency.of(i).0 {
                    let j = j as usize;
                    if !attached[j] || !self.selected[j] || self.generation[j].is_some() {
                        continue;
                    }
                    let apart = b.linvel[i] - b.linvel[j];
                    if apart.length() > g.tear_speed {
                        self.generation[j] = Some(t.generation + 1);
                        new.push(Torn {
                            cell: j as u32,
                            time: ctx.time,
                            generation: t.generation + 1,
                        });
                        kicks.push((j, b.pose[j], b.linvel[j] + apart * g.carry, b.angvel[j]));
                    }
                }
            }
        }
        for (j, pose, linvel, angvel) in kicks {
            world.teleport(j, pose, linvel, angvel)?;
            world.controls_mut().attached[j] = false;
        }
        self.dragged += new.len();
        self.dragging.extend(new);
        Ok(())
    }
}
