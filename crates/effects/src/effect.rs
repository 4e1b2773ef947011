//! The effect interface and the stack that runs several effects on one shot.
//!
//! # How effects combine
//!
//! An [`Effect`] is called before every simulation step with the tessellation, the clock and
//! the release log ([`EffectContext`]) and the world, whose per-body controls it sets
//! ([`SimWorld::controls_mut`]) and whose state it reads ([`SimWorld::bodies`],
//! [`SimWorld::acquired_pose`]). The [`EffectStack`] runs its effects in order and enforces
//! these rules:
//!
//! - **Releases are sticky.** The stack keeps each body's attachment. When an effect clears
//!   `attached`, the release is recorded with its time and the effect that caused it
//!   ([`ReleaseLog`]). When an effect sets a released body's `attached` again, the stack undoes
//!   it unless the effect may reattach ([`Effect::may_reattach`]: reassembly, morphing, and
//!   time persistence for its own ghosts). So two effects that release cells (erosion and
//!   heat, say) release each cell at the first of their two times, and the log names the one
//!   that did.
//! - **Per-step controls compose.** Before the first effect of each step, the stack resets
//!   `target` to `None` (follow the acquired pose), `recall_scale` to 1, `force` to zero and
//!   `damping` to 0. Effects then compose onto what the effects before them left: scales
//!   multiply (`*=`), forces add, damping adds, and a target is transformed from the current
//!   one (`target.unwrap_or(acquired)`), so a distortion after a morph distorts the morph.
//!   The order of the stack is the order of composition.
//! - `collides` and `hidden` are left as the effects set them (hiding a faded ghost is for
//!   good).
//! - Effects act on template cells (bodies below [`SimWorld::cell_count`]) unless they made
//!   the bodies themselves (ghost copies).
//!
//! The stack times every effect's calls, so the cost of the effects is reported beside the
//! physics' ([`EffectTiming`]).

use std::time::Instant;

use tessera_core::Tessellation;
use tessera_sim::SimWorld;
use tessera_sim::StepStats;

use crate::EffectError;
use crate::shapes::ShapeSchedule;

/// What an effect sees besides the world: the template, the clock and the releases so far.
#[derive(Debug, Clone, Copy)]
pub struct EffectContext<'a> {
    /// The template tessellation being simulated (cell `c` is body `c`).
    pub tessellation: &'a Tessellation,
    /// The world's time at the start of the coming step, seconds ([`SimWorld::time`]).
    pub time: f64,
    /// The time at the end of the coming step, when targets apply ([`SimWorld::next_time`]).
    pub next_time: f64,
    /// Step length, seconds.
    pub dt: f64,
    /// Steps taken so far.
    pub step: u64,
    /// Mean cell size of the template, metres (the length scale of settings given in cells).
    pub cell_size: f64,
    /// Releases so far, per body.
    pub releases: &'a ReleaseLog,
}

/// One effect: it decides, cell by cell and over time, what the recall does.
///
/// Effects set per-body controls and targets; they never step the world (the caller does).
/// See the module docs for how the [`EffectStack`] combines several of them.
pub trait Effect: std::any::Any + Send {
    /// A short name for reports ("rupture", "heat", ...).
    fn name(&self) -> &str;

    /// Whether this effect may attach a body that another effect (or itself) released
    /// (default false: releases are sticky).
    fn may_reattach(&self) -> bool {
        false
    }

    /// Called once, after the world is built and props added, before the first step.
    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let _ = (ctx, world);
        Ok(())
    }

    /// Called before every step, after the stack reset the per-step controls.
    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError>;

    /// Called after every step (the world's read-outs are those of the step just taken;
    /// `ctx.time` is the world's new time). Default: nothing.
    fn after_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let _ = (ctx, world);
        Ok(())
    }

    /// Called once at the end of the shot: hands over what the effect produced besides the
    /// recording (the morph's shape schedule). Default: nothing.
    fn finish(&mut self, outputs: &mut EffectOutputs) {
        let _ = outputs;
    }
}

/// What effects produce besides the recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EffectOutputs {
    /// One shape schedule per morphing effect, in stack order: which bodies change shape,
    /// into which target cell, when.
    pub morphs: Vec<ShapeSchedule>,
}

/// One change of attachment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseEvent {
    /// The body.
    pub body: u32,
    /// When, seconds: the start of the step from which the change applies.
    pub time: f64,
    /// Index of the effect in the stack that made it.
    pub effect: u16,
    /// False for a release, true for a reattachment.
    pub reattach: bool,
}

/// Every body's attachment as the stack enforces it, and the history of changes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReleaseLog {
    /// Names of the stack's effects, indexed by [`ReleaseEvent::effect`].
    pub effect_names: Vec<String>,
    /// Whether each body is attached now.
    pub attached: Vec<bool>,
    /// When each body was first released, seconds (`None`: never).
    pub first_release: Vec<Option<f64>>,
    /// The effect that first released each body.
    pub first_cause: Vec<Option<u16>>,
    /// Every release and reattachment in order.
    pub events: Vec<ReleaseEvent>,
}

impl ReleaseLog {
    /// Number of bodies released at least once.
    pub fn released_count(&self) -> usize {
        self.first_release.iter().filter(|r| r.is_some()).count()
    }

    /// The name of the effect that first released `body`, if any.
    pub fn cause_name(&self, body: usize) -> Option<&str> {
        let e = (*self.first_cause.get(body)?)?;
        self.effect_names.get(e as usize).map(String::as_str)
    }

    /// Grows the per-body arrays to `n` bodies, new bodies taking their attachment from
    /// `attached` (a copy spawned released is not a release event).
    fn grow(&mut self, attached: &[bool]) {
        for &a in &attached[self.attached.len().min(attached.len())..] {
            self.attached.push(a);
            self.first_release.push(None);
            self.first_cause.push(None);
        }
    }
}

/// Time spent by one effect, per step, milliseconds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EffectTiming {
    /// The effect's name.
    pub name: String,
    /// `begin`, milliseconds.
    pub begin_ms: f64,
    /// `before_step` plus `after_step` per step.
    pub per_step: StepStats,
    /// Sum over the shot, milliseconds.
    pub total_ms: f64,
}

/// A list of effects run in order on one world, with the combination rules of the module docs.
pub struct EffectStack {
    effects: Vec<Box<dyn Effect>>,
    log: ReleaseLog,
    begin_ms: Vec<f64>,
    step_ms: Vec<Vec<f64>>,
    /// Milliseconds per step of the stack's own work (resets, attachment bookkeeping).
    stack_ms: Vec<f64>,
    begun: bool,
}

impl std::fmt::Debug for EffectStack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.effects.iter().map(|e| e.name()).collect();
        f.debug_struct("EffectStack").field("effects", &names).finish_non_exhaustive()
    }
}

impl Default for EffectStack {
    fn default() -> Self {
        EffectStack::new(Vec::new())
    }
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn context<'a>(tess: &'a Tessellation, world: &SimWorld, log: &'a ReleaseLog) -> EffectContext<'a> {
    EffectContext {
        tessellation: tess,
        time: world.time(),
        next_time: world.next_time(),
        dt: world.dt(),
        step: world.step_index(),
        cell_size: tess.mean_cell_size(),
        releases: log,
    }
}

impl EffectStack {
    /// A stack running `effects` in this order.
    pub fn new(effects: Vec<Box<dyn Effect>>) -> Self {
        let n = effects.len();
        EffectStack {
            log: ReleaseLog {
                effect_names: effects.iter().map(|e| e.name().to_string()).collect(),
                ..Default::default()
            },
            effects,
            begin_ms: vec![0.0; n],
            step_ms: vec![Vec::new(); n],
            stack_ms: Vec::new(),
            begun: false,
        }
    }

    /// Adds an effect at the end (before [`EffectStack::begin`]).
    pub fn push(&mut self, effect: Box<dyn Effect>) {
        self.log.effect_names.push(effect.name().to_string());
        self.effects.push(effect);
        self.begin_ms.push(0.0);
        self.step_ms.push(Vec::new());
    }

    /// Number of effects.
    pub fn len(&self) -> usize {
        self.effects.len()
    }

    /// Whether the stack has no effect.
    pub fn is_empty(&self) -> bool {
        self.effects.is_empty()
    }

    /// The effects, in order (to read an effect's state, such as the temperatures).
    pub fn effects(&self) -> &[Box<dyn Effect>] {
        &self.effects
    }

    /// The first effect of type `T` in the stack, to read its state (the temperatures of a
    /// [`crate::HeatDiffusion`], the ghosts of a [`crate::TimePersistence`]).
    pub fn find<T: Effect>(&self) -> Option<&T> {
        self.effects.iter().find_map(|e| {
            let any: &dyn std::any::Any = e.as_ref();
            any.downcast_ref::<T>()
        })
    }

    /// The releases so far.
    pub fn releases(&self) -> &ReleaseLog {
        &self.log
    }

    /// Compares the world's attachment with the log after effect `e` ran: records releases,
    /// undoes reattachments the effect may not make, and takes in bodies added meanwhile.
    fn reconcile(&mut self, e: usize, world: &mut SimWorld) {
        let may_reattach = self.effects[e].may_reattach();
        let time = world.time();
        self.log.grow(&world.controls().attached);
        let controls = world.controls_mut();
        for (b, attached) in controls.attached.iter_mut().enumerate() {
            let was = self.log.attached[b];
            if *attached == was {
                continue;
            }
            if !*attached {
                self.log.attached[b] = false;
                if self.log.first_release[b].is_none() {
                    self.log.first_release[b] = Some(time);
                    self.log.first_cause[b] = Some(e as u16);
                }
                self.log.events.push(ReleaseEvent {
                    body: b as u32,
                    time,
                    effect: e as u16,
                    reattach: false,
                });
            } else if may_reattach {
                self.log.attached[b] = true;
                self.log.events.push(ReleaseEvent {
                    body: b as u32,
                    time,
                    effect: e as u16,
                    reattach: true,
                });
            } else {
                *attached = false;
            }
        }
    }

    /// Calls every effect's `begin`. Bodies the world has at that point start with the
    /// attachment they have.
    pub fn begin(&mut self, tess: &Tessellation, world: &mut SimWorld) -> Result<(), EffectError> {
        self.log.attached.clear();
        self.log.first_release.clear();
        self.log.first_cause.clear();
        self.log.events.clear();
        self.log.grow(&world.controls().attached);
        for e in 0..self.effects.len() {
            let start = Instant::now();
            let ctx = context(tess, world, &self.log);
            self.effects[e].begin(&ctx, world)?;
            self.reconcile(e, world);
            self.begin_ms[e] = ms_since(start);
        }
        self.begun = true;
        Ok(())
    }

    /// Resets the per-step controls and calls every effect's `before_step`.
    pub fn before_step(
        &mut self,
        tess: &Tessellation,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        if !self.begun {
            self.begin(tess, world)?;
        }
        let start = Instant::now();
        {
            let c = world.controls_mut();
            c.target.fill(None);
            c.recall_scale.fill(1.0);
            c.force.fill(glam::Vec3::ZERO);
            c.damping.fill(0.0);
        }
        let mut own = ms_since(start);
        for e in 0..self.effects.len() {
            let start = Instant::now();
            let ctx = context(tess, world, &self.log);
            self.effects[e].before_step(&ctx, world)?;
            let spent = ms_since(start);
            let start = Instant::now();
            self.reconcile(e, world);
            own += ms_since(start);
            self.step_ms[e].push(spent);
        }
        self.stack_ms.push(own);
        Ok(())
    }

    /// Calls every effect's `after_step` (after the world stepped).
    pub fn after_step(
        &mut self,
        tess: &Tessellation,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        for e in 0..self.effects.len() {
            let start = Instant::now();
            let ctx = context(tess, world, &self.log);
            self.effects[e].after_step(&ctx, world)?;
            self.reconcile(e, world);
            let spent = ms_since(start);
            if let Some(last) = self.step_ms[e].last_mut() {
                *last += spent;
            }
        }
        Ok(())
    }

    /// Ends the shot: collects what the effects produced.
    pub fn finish(&mut self) -> EffectOutputs {
        let mut out = EffectOutputs::default();
        for e in &mut self.effects {
            e.finish(&mut out);
        }
        out
    }

    /// Time spent per effect so far.
    pub fn timings(&self) -> Vec<EffectTiming> {
        self.effects
            .iter()
            .enumerate()
            .map(|(e, effect)| EffectTiming {
                name: effect.name().to_string(),
                begin_ms: self.begin_ms[e],
                per_step: StepStats::of(&self.step_ms[e]),
                total_ms: self.step_ms[e].iter().sum::<f64>() + self.begin_ms[e],
            })
            .collect()
    }

    /// Time spent per step by the stack itself (resets and attachment bookkeeping).
    pub fn stack_timing(&self) -> StepStats {
        StepStats::of(&self.stack_ms)
    }
}
