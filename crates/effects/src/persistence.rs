//! Time persistence (paper section 7.2): copies of the shape, spawned at regular intervals,
//! that slow down and erode over their lifetime: ghosts trailing the performer.
//!
//! A ghost is a copy of every selected cell that is attached when it is spawned, at the cell's
//! current pose and velocity. Its cells follow the captured motion on a clock of their own
//! that slows down: a ghost born at `t0` plays the motion at time
//! `t0 + (1 - e^(-d (t - t0))) / d` (deceleration `d`, 1/s), so it starts at the performer's
//! speed and comes to a halt `1 / d` seconds of motion later. From `erosion_start` of its
//! lifetime on it erodes outside-in (each cell at a delay proportional to its depth), its
//! cells vanishing or falling; at the end of its lifetime every cell left is removed (hidden).
//!
//! At most `max_copies` ghosts live at once; a new ghost takes the place (and the bodies) of
//! the oldest when none is free, so the world holds at most `max_copies` copies of each cell
//! however long the shot. Ghost cells collide with the ground, props and each other's fallen
//! cells, never with the performer ([`tessera_sim::CollisionSettings::copies_vs_cells`]).

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, choice_of, count_of, optional_f64, table};
use tessera_sim::{CopySpec, SimWorld};

use crate::error::{check, check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// What happens to a ghost's cells as it erodes (serde: `"vanish"`, `"fall"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GhostErosion {
    /// They vanish (default).
    #[default]
    Vanish,
    /// They are released and fall (slowed by the deceleration as a velocity damping), and
    /// are removed at the end of the lifetime.
    Fall,
}

/// Settings of [`TimePersistence`]. The serde form is the scene file's `kind = "persistence"`
/// table; missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PersistenceSettings {
    /// When the first ghost is spawned, seconds (default 0).
    pub start_time: f64,
    /// Time between two ghosts, seconds, `> 0` (default 0.25).
    pub interval: f64,
    /// No ghost is spawned after this, seconds (default `None`, `"off"`: until the end).
    #[serde(with = "tessera_core::settings::off_or")]
    pub end_time: Option<f64>,
    /// How long a ghost lives, seconds, `> 0` (default 1).
    pub lifetime: f64,
    /// How fast a ghost's motion slows down, 1/s, `>= 0` (default 2: it plays half a second
    /// of motion in all; 0 keeps the performer's speed).
    pub deceleration: f64,
    /// Fraction of the lifetime after which the ghost starts to erode, in \[0, 1\],
    /// dimensionless (default 0.3).
    pub erosion_start: f64,
    /// What eroded cells do (default vanish).
    pub erosion: GhostErosion,
    /// Most ghosts alive at once, 1 to 64 (default 4).
    pub max_copies: usize,
    /// The cells copied (default all, in the rest frame).
    pub cells: Selection,
}

impl Default for PersistenceSettings {
    fn default() -> Self {
        PersistenceSettings {
            start_time: 0.0,
            interval: 0.25,
            end_time: None,
            lifetime: 1.0,
            deceleration: 2.0,
            erosion_start: 0.3,
            erosion: GhostErosion::Vanish,
            max_copies: 4,
            cells: Selection::default(),
        }
    }
}

impl PersistenceSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        let e = "persistence";
        check_time(e, "start_time", self.start_time)?;
        check_nonneg(e, "interval", self.interval, true)?;
        if let Some(t) = self.end_time {
            check_time(e, "end_time", t)?;
        }
        check_nonneg(e, "lifetime", self.lifetime, true)?;
        check_nonneg(e, "deceleration", self.deceleration, false)?;
        check(
            (0.0..=1.0).contains(&self.erosion_start),
            e,
            "erosion_start",
            self.erosion_start,
            "a fraction in [0, 1]",
        )?;
        check((1..=64).contains(&self.max_copies), e, "max_copies", self.max_copies, "1 to 64")?;
        self.cells.validate_in(e, "cells")
    }

    /// The motion time a ghost born at `born` plays at time `t`.
    pub fn ghost_clock(&self, born: f64, t: f64) -> f64 {
        let age = (t - born).max(0.0);
        if self.deceleration > 0.0 {
            born + (1.0 - (-self.deceleration * age).exp()) / self.deceleration
        } else {
            t
        }
    }
}

impl Walk for PersistenceSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("interval", &mut self.interval, 0.02..=2.0, "s");
        optional_f64(v, "end_time", &mut self.end_time, 2.0, 0.0..=10.0, "s");
        v.number("lifetime", &mut self.lifetime, 0.05..=5.0, "s");
        v.number("deceleration", &mut self.deceleration, 0.0..=10.0, "1/s");
        v.number("erosion_start", &mut self.erosion_start, 0.0..=1.0, "");
        choice_of(
            v,
            "erosion",
            &mut self.erosion,
            &[("vanish", GhostErosion::Vanish), ("fall", GhostErosion::Fall)],
        );
        count_of(v, "max_copies", &mut self.max_copies, 1..=16);
        table(v, "cells", &mut self.cells);
    }
}

/// One spawned ghost, for reports and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct GhostRecord {
    /// When it was spawned, seconds.
    pub born: f64,
    /// When it was removed, seconds: the end of the step during which it is first hidden
    /// (`None`: alive at the end of the shot).
    pub removed: Option<f64>,
    /// Its bodies, one per copied cell.
    pub bodies: Vec<u32>,
    /// The template cell of each body.
    pub cells: Vec<u32>,
}

#[derive(Debug, Clone)]
struct Slot {
    /// Bodies, one per cell of the effect's selection.
    bodies: Vec<u32>,
    born: f64,
    alive: bool,
    /// Whether each cell is out of the ghost (eroded, or not attached when it was spawned).
    gone: Vec<bool>,
    /// Whether each cell fell (erosion `Fall`) and is still shown.
    fallen: Vec<bool>,
    record: usize,
}

/// Spawns ghosts at regular intervals; see [`PersistenceSettings`].
#[derive(Debug, Clone)]
pub struct TimePersistence {
    settings: PersistenceSettings,
    /// Selected simulated cells.
    cells: Vec<u32>,
    /// Each cell's erosion delay as a fraction of the lifetime.
    erode_at: Vec<f64>,
    slots: Vec<Slot>,
    next_spawn: f64,
    history: Vec<GhostRecord>,
}

impl TimePersistence {
    /// The effect, with its settings checked.
    pub fn new(settings: PersistenceSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(TimePersistence {
            next_spawn: settings.start_time,
            settings,
            cells: Vec::new(),
            erode_at: Vec::new(),
            slots: Vec::new(),
            history: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &PersistenceSettings {
        &self.settings
    }

    /// Every ghost spawned so far, in order.
    pub fn history(&self) -> &[GhostRecord] {
        &self.history
    }

    /// Number of ghosts alive now.
    pub fn live_count(&self) -> usize {
        self.slots.iter().filter(|s| s.alive).count()
    }

    fn remove(&mut self, slot: usize, time: f64, world: &mut SimWorld) {
        let s = &mut self.slots[slot];
        let controls = world.controls_mut();
        for &b in &s.bodies {
            controls.hidden[b as usize] = true;
        }
        s.alive = false;
        self.history[s.record].removed = Some(time);
    }

    fn spawn(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let slot = match self.slots.iter().position(|s| !s.alive) {
            Some(free) => free,
            None if self.slots.len() < self.settings.max_copies => {
                let mut bodies = Vec::with_capacity(self.cells.len());
                for &c in &self.cells {
                    let b = world.bodies();
                    let c = c as usize;
                    let spec = CopySpec {
                        cell: c,
                        pose: b.pose[c],
                        linvel: b.linvel[c],
                        angvel: b.angvel[c],
                        attached: true,
                    };
                    bodies.push(world.spawn_copy(&spec)? as u32);
                }
                self.slots.push(Slot {
                    gone: vec![false; bodies.len()],
                    fallen: vec![false; bodies.len()],
                    bodies,
                    born: ctx.time,
                    alive: false,
                    record: 0,
                });
                self.slots.len() - 1
            }
            None => {
                // Every slot is busy: the oldest ghost makes room.
                let oldest = (0..self.slots.len())
                    .min_by(|&a, &b| self.slots[a].born.total_cmp(&self.slots[b].born))
                    .unwrap_or(0);
                self.remove(oldest, ctx.next_time, world);
                oldest
            }
        };
        // Place the slot's bodies on the performer's current cells.
        let record = self.history.len();
        let s = &mut self.slots[slot];
        s.born = ctx.time;
        s.alive = true;
        s.record = record;
        let mut cells = Vec::with_capacity(s.bodies.len());
        for (k, &c) in self.cells.iter().enumerate() {
            let c = c as usize;
            let body = s.bodies[k] as usize;
            let (pose, linvel, angvel, attached) = {
                let b = world.bodies();
                (b.pose[c], b.linvel[c], b.angvel[c], world.controls().attached[c])
            };
            let visible = attached && !world.controls().hidden[c];
            s.gone[k] = !visible;
            s.fallen[k] = false;
            world.teleport(body, pose, linvel, angvel)?;
            let controls = world.controls_mut();
            controls.hidden[body] = !visible;
            controls.attached[body] = visible;
            controls.collides[body] = true;
            cells.push(c as u32);
        }
        self.history.push(GhostRecord {
            born: ctx.time,
            removed: None,
            bodies: s.bodies.clone(),
            cells,
        });
        Ok(())
    }
}

impl Effect for TimePersistence {
    fn name(&self) -> &str {
        "persistence"
    }

    /// Ghost bodies are reattached when a slot is reused for a new ghost.
    fn may_reattach(&self) -> bool {
        true
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let tess = ctx.tessellation;
        let mask = self.settings.cells.mask("persistence", tess, Some(world))?;
        let simulated = &world.bodies().simulated;
        self.cells =
            (0..tess.len() as u32).filter(|&c| mask[c as usize] && simulated[c as usize]).collect();
        let deepest = self.cells.iter().map(|&c| tess.depth[c as usize]).fold(0.0f64, f64::max);
        let s = &self.settings;
        self.erode_at = self
            .cells
            .iter()
            .map(|&c| {
                let d = if deepest > 0.0 { tess.depth[c as usize].max(0.0) / deepest } else { 0.0 };
                s.erosion_start + (1.0 - s.erosion_start) * d
            })
            .collect();
        self.slots.clear();
        self.history.clear();
        self.next_spawn = s.start_time;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let now = ctx.time + 1e-9 * ctx.dt;
        // Spawns the ghosts that are due.
        let end = self.settings.end_time.unwrap_or(f64::INFINITY);
        if self.next_spawn <= now && self.next_spawn <= end + 1e-9 * ctx.dt {
            self.spawn(ctx, world)?;
            // One ghost per step at most, however small the interval.
            while self.next_spawn <= now {
                self.next_spawn += self.settings.interval;
            }
        }
        // Ages out, erodes and moves the live ghosts, for the time the coming step ends.
        let t = ctx.next_time;
        for slot in 0..self.slots.len() {
            if !self.slots[slot].alive {
                continue;
            }
            let born = self.slots[slot].born;
            if t - born >= self.settings.lifetime - 1e-9 * ctx.dt {
                self.remove(slot, ctx.next_time, world);
                continue;
            }
            let clock = self.settings.ghost_clock(born, t);
            let age = (t - born) / self.settings.lifetime;
            for k in 0..self.cells.len() {
                let s = &mut self.slots[slot];
                let body = s.bodies[k] as usize;
                if s.gone[k] {
                    if s.fallen[k] {
                        world.controls_mut().damping[body] += self.settings.deceleration as f32;
                    }
                    continue;
                }
                if age >= self.erode_at[k] {
                    s.gone[k] = true;
                    let controls = world.controls_mut();
                    match self.settings.erosion {
                        GhostErosion::Vanish => controls.hidden[body] = true,
                        GhostErosion::Fall => {
                            controls.attached[body] = false;
                            controls.damping[body] += self.settings.deceleration as f32;
                            s.fallen[k] = true;
                        }
                    }
                    continue;
                }
                let pose = world.acquired_pose(self.cells[k] as usize, clock)?;
                world.controls_mut().target[body] = Some(pose);
            }
        }
        Ok(())
    }
}
