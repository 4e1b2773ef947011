//! Morphing (paper section 7.3): the cells of the performance being simulated (the source)
//! move one by one onto the cells of another tracked performance (the target), each changing
//! its polyhedron into its target cell's.
//!
//! # Matching and timing
//!
//! With [`Matching::Depth`] (the paper's, default), source cells are ordered from the outside
//! in (by depth on their template, shallowest first), target cells from the inside out
//! (deepest first), and the `k`-th of one list goes to the `k`-th of the other.
//! [`Matching::Spatial`] matches by place instead (the two templates aligned, then bisected
//! together; see its docs), so the head becomes the head; its entries are ordered by source
//! depth too, so the morph still runs from the outside in. When the counts differ the
//! assignment is balanced over the lists (the depth matching as below; the spatial one shares
//! or copies along its bisection, with the same [`Surplus`] and [`Deficit`] choices):
//!
//! - more source cells than target cells: source cell `k` of `n_s` goes to target cell
//!   `floor(k n_t / n_s)`, so each target cell receives one or two neighbours in the order
//!   ([`Surplus::Share`], default: they end up overlapping, inside one target cell), or only the
//!   first of them does and the others shrink to a point on their way and vanish
//!   ([`Surplus::Vanish`]);
//! - fewer: target cell `j` of `n_t` takes source cell `floor(j n_s / n_t)`; the first target
//!   of each source cell gets the cell itself, the others get copies of it spawned when their
//!   morph starts ([`Deficit::Duplicate`], default), so every target cell is filled; or only one
//!   target cell per source cell, evenly spread through the order, is filled
//!   ([`Deficit::Leave`]).
//!
//! Entry `k` of the `N` in that order starts at `start_time + spread k / (N - 1)` and ends
//! `duration` later. Before its start a cell does what the other effects make it do; from its
//! start it is attached (a released cell is recalled from where it is) and its target goes
//! from its own acquired pose (or, if it was released, the pose it had when the morph started)
//! to its target cell's acquired pose: centroid on a straight line, rotation by slerp, eased
//! ([`Easing`]). After its end it follows the target cell.
//!
//! # Shapes
//!
//! Both cells are convex, so the exact convex interpolation is the Minkowski combination
//! `(1 - s) A + s B`, whose support function is the linear blend of the two. For `0 < s < 1`
//! its faces, edges and vertices do not depend on `s` (its normal fan is the common refinement
//! of the two fans): each vertex is a fixed pair `(a_i, b_j)` at `(1 - s) a_i + s b_j`. A
//! [`MorphShape`] finds those pairs once (the convex hull of the pairwise midpoints). The
//! Minkowski combination's volume can exceed both ends' (a flat cell blended with an upright
//! one passes through a box), so the shape at `s` is that combination scaled about the blend
//! of the two centroids until its volume is the linear blend of the two volumes: convex at
//! every instant, its volume between the two, the same triangles throughout, exact at both
//! ends (three fixed displacement vectors with per-frame weights give it exactly, see
//! [`MorphShape::vertices_at`]). `B` is expressed in the source cell's rest frame (moved by
//! the difference of the two centroids), so the body's recorded pose places the morphed shape
//! where the target cell is.
//!
//! The recording holds poses only: the effect hands over a [`ShapeSchedule`] (which body
//! morphs from which cell into which, when) and [`ShapeSchedule::polyhedron_at`] gives any
//! body's shape at any time, for exports and the viewer. Colliders keep the source cell's
//! shape throughout (the simulation cannot swap them); morphing cells are attached, so they
//! only meet props and released cells.

use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, choice_of};
use tessera_core::{CellTracks, RigidPose, Tessellation};
use tessera_sim::{AcquiredMotion, CopySpec, SimWorld};

use crate::error::{check, check_nonneg, check_time};
pub use crate::shapes::{Easing, MorphShape, ShapeSchedule, morph_shape};
use crate::{Effect, EffectContext, EffectError, EffectOutputs};

/// What to do with source cells beyond the target's count (serde: `"share"`, `"vanish"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surplus {
    /// Several source cells share one target cell (default).
    #[default]
    Share,
    /// Only one source cell per target cell morphs into it; the others shrink to a point in
    /// it and are hidden at their end.
    Vanish,
}

/// What to do with target cells beyond the source's count (serde: `"duplicate"`, `"leave"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Deficit {
    /// Copies of source cells fill them (default).
    #[default]
    Duplicate,
    /// They stay empty.
    Leave,
}

/// How source cells are matched to target cells (serde: `"depth"`, `"spatial"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Matching {
    /// The paper's: source cells from the outside in against target cells from the inside out
    /// (default). The surface of one performance becomes the core of the other.
    #[default]
    Depth,
    /// Spatial correspondence: both performances' template cells are aligned (each set of
    /// centroids centred on its volume-weighted mean and scaled to unit spread along each
    /// axis), then matched by recursive bisection (both sets halved along the widest axis of
    /// what is left, in proportion to their counts, down to single cells), so that the head
    /// becomes the head. Cells still start in depth order, from the outside in.
    Spatial,
}

/// Settings of [`Morph`]. The serde form is the scene file's `kind = "morph"` table; missing
/// keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MorphSettings {
    /// When the first cell starts to morph, seconds (default 0.5).
    pub start_time: f64,
    /// Time from the first cell's start to the last one's, seconds, `>= 0` (default 1).
    pub spread: f64,
    /// How long each cell takes, seconds, `>= 0` (default 0.5).
    pub duration: f64,
    /// The target performance is sampled at the shot's time plus this, seconds, finite
    /// (default 0).
    pub target_time_offset: f64,
    /// The target performance is moved by this, metres, finite (default zero).
    pub target_offset: Vec3,
    /// Source cells beyond the target's count (default share).
    pub surplus: Surplus,
    /// Target cells beyond the source's count (default duplicate).
    pub deficit: Deficit,
    /// The time curve of each cell (default smooth).
    pub easing: Easing,
    /// Which source cell goes to which target cell (default depth, the paper's).
    pub matching: Matching,
}

impl Default for MorphSettings {
    fn default() -> Self {
        MorphSettings {
            start_time: 0.5,
            spread: 1.0,
            duration: 0.5,
            target_time_offset: 0.0,
            target_offset: Vec3::ZERO,
            surplus: Surplus::Share,
            deficit: Deficit::Duplicate,
            easing: Easing::Smooth,
            matching: Matching::Depth,
        }
    }
}

impl MorphSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check_time("morph", "start_time", self.start_time)?;
        check_nonneg("morph", "spread", self.spread, false)?;
        check_nonneg("morph", "duration", self.duration, false)?;
        check_time("morph", "target_time_offset", self.target_time_offset)?;
        check(
            self.target_offset.is_finite(),
            "morph",
            "target_offset",
            self.target_offset,
            "finite",
        )
    }
}

impl Walk for MorphSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("spread", &mut self.spread, 0.0..=5.0, "s");
        v.number("duration", &mut self.duration, 0.0..=3.0, "s");
        v.number("target_time_offset", &mut self.target_time_offset, -3.0..=3.0, "s");
        v.vector("target_offset", &mut self.target_offset, -3.0..=3.0);
        let surplus = [("share", Surplus::Share), ("vanish", Surplus::Vanish)];
        choice_of(v, "surplus", &mut self.surplus, &surplus);
        let deficit = [("duplicate", Deficit::Duplicate), ("leave", Deficit::Leave)];
        choice_of(v, "deficit", &mut self.deficit, &deficit);
        let easing = [("linear", Easing::Linear), ("smooth", Easing::Smooth)];
        choice_of(v, "easing", &mut self.easing, &easing);
        let matching = [("depth", Matching::Depth), ("spatial", Matching::Spatial)];
        choice_of(v, "matching", &mut self.matching, &matching);
    }
}

/// One source cell (or a copy of it) going to one target cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MatchPair {
    /// The source cell.
    pub source: u32,
    /// The target cell.
    pub target: u32,
    /// Whether a copy of the source cell makes this morph (the cell itself makes another).
    pub copy: bool,
    /// Whether the cell shrinks to nothing in its target and is hidden at its end.
    pub vanish: bool,
}

/// Cells in the order of a list sorted by depth: ascending (outside-in) or descending.
fn by_depth(tess: &Tessellation, deepest_first: bool) -> Vec<u32> {
    let mut order: Vec<u32> = (0..tess.len() as u32).collect();
    order.sort_by(|&a, &b| {
        let (da, db) = (tess.depth[a as usize], tess.depth[b as usize]);
        let o = if deepest_first { db.total_cmp(&da) } else { da.total_cmp(&db) };
        o.then(a.cmp(&b))
    });
    order
}

/// The matching `matching` of `source`'s cells to `target`'s (see [`Matching`] and the module
/// docs), balanced when the counts differ. Entries are in morph order: source cells from the
/// outside in.
pub fn match_cells(
    source: &Tessellation,
    target: &Tessellation,
    matching: Matching,
    surplus: Surplus,
    deficit: Deficit,
) -> Vec<MatchPair> {
    match matching {
        Matching::Depth => match_by_depth(source, target, surplus, deficit),
        Matching::Spatial => match_spatially(source, target, surplus, deficit),
    }
}

/// Centroids centred on their volume-weighted mean and divided by their spread (standard
/// deviation) along each axis: two performances of different sizes and places line up.
fn normalised_centroids(tess: &Tessellation) -> Vec<DVec3> {
    let total: f64 = tess.volumes.iter().sum();
    let weight =
        |i: usize| if total > 0.0 { tess.volumes[i] / total } else { 1.0 / tess.len() as f64 };
    let mean: DVec3 = (0..tess.len()).map(|i| tess.centroids[i] * weight(i)).sum();
    let var: DVec3 =
        (0..tess.len()).map(|i| (tess.centroids[i] - mean).powf(2.0) * weight(i)).sum();
    let spread = DVec3::new(var.x.sqrt(), var.y.sqrt(), var.z.sqrt());
    let inv = DVec3::select(spread.cmpgt(DVec3::splat(1e-12)), spread.recip(), DVec3::ONE);
    tess.centroids.iter().map(|&c| (c - mean) * inv).collect()
}

/// Recursive bisection of `s` (indices into `ps`) against `t` (into `pt`): both halved along
/// the widest axis of their common box, `s` in proportion to `t`'s halves, down to one cell
/// on one side. Pushes `(source, target)` pairs. Equal counts give a one-to-one matching;
/// otherwise the larger side's cells share the smaller side's one each, never many-to-many
/// (the split keeps `|s| >= |t|` in both halves when it held for the whole, and the reverse).
fn bisect(ps: &[DVec3], pt: &[DVec3], s: &mut [u32], t: &mut [u32], out: &mut Vec<(u32, u32)>) {
    if s.is_empty() || t.is_empty() {
        return;
    }
    if t.len() == 1 {
        out.extend(s.iter().map(|&a| (a, t[0])));
        return;
    }
    if s.len() == 1 {
        out.extend(t.iter().map(|&b| (s[0], b)));
        return;
    }
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in s.iter().map(|&i| ps[i as usize]).chain(t.iter().map(|&i| pt[i as usize])) {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let ext = hi - lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let key = |p: DVec3, i: u32| (p[axis], i);
    let nt = t.len() / 2;
    let ns = ((s.len() * nt + t.len() / 2) / t.len()).clamp(1, s.len() - 1);
    let cmp = |pa: (f64, u32), pb: (f64, u32)| pa.0.total_cmp(&pb.0).then(pa.1.cmp(&pb.1));
    s.select_nth_unstable_by(ns, |&a, &b| cmp(key(ps[a as usize], a), key(ps[b as usize], b)));
    t.select_nth_unstable_by(nt, |&a, &b| cmp(key(pt[a as usize], a), key(pt[b as usize], b)));
    let (s0, s1) = s.split_at_mut(ns);
    let (t0, t1) = t.split_at_mut(nt);
    bisect(ps, pt, s0, t0, out);
    bisect(ps, pt, s1, t1, out);
}

/// [`Matching::Spatial`]: pairs by [`bisect`] on normalised centroids, in morph order (source
/// depth ascending; a source cell's several targets, or a target's several sources, in the
/// target's depth order, deepest first), then flagged as copies or vanishing as the settings
/// say.
fn match_spatially(
    source: &Tessellation,
    target: &Tessellation,
    surplus: Surplus,
    deficit: Deficit,
) -> Vec<MatchPair> {
    let (ns, nt) = (source.len(), target.len());
    if ns == 0 || nt == 0 {
        return Vec::new();
    }
    let (ps, pt) = (normalised_centroids(source), normalised_centroids(target));
    let mut s: Vec<u32> = (0..ns as u32).collect();
    let mut t: Vec<u32> = (0..nt as u32).collect();
    let mut pairs = Vec::with_capacity(ns.max(nt));
    bisect(&ps, &pt, &mut s, &mut t, &mut pairs);
    let depth_s = |i: u32| source.depth[i as usize];
    let depth_t = |i: u32| target.depth[i as usize];
    pairs.sort_by(|&(a, b), &(c, d)| {
        depth_s(a)
            .total_cmp(&depth_s(c))
            .then(a.cmp(&c))
            .then(depth_t(d).total_cmp(&depth_t(b)))
            .then(b.cmp(&d))
    });
    let mut seen_source = vec![false; ns];
    let mut seen_target = vec![false; nt];
    let mut out = Vec::with_capacity(pairs.len());
    for (a, b) in pairs {
        let first_source = !std::mem::replace(&mut seen_source[a as usize], true);
        let first_target = !std::mem::replace(&mut seen_target[b as usize], true);
        if !first_source && deficit == Deficit::Leave {
            continue;
        }
        out.push(MatchPair {
            source: a,
            target: b,
            copy: !first_source,
            vanish: !first_target && surplus == Surplus::Vanish,
        });
    }
    out
}

/// The paper's matching (module docs): source outside-in against target inside-out, balanced
/// when the counts differ. Entries are in morph order.
fn match_by_depth(
    source: &Tessellation,
    target: &Tessellation,
    surplus: Surplus,
    deficit: Deficit,
) -> Vec<MatchPair> {
    let s = by_depth(source, false);
    let t = by_depth(target, true);
    let (ns, nt) = (s.len(), t.len());
    if ns == 0 || nt == 0 {
        return Vec::new();
    }
    if ns >= nt {
        let mut last_target = usize::MAX;
        (0..ns)
            .map(|k| {
                let j = k * nt / ns;
                let first = j != last_target;
                last_target = j;
                MatchPair {
                    source: s[k],
                    target: t[j],
                    copy: false,
                    vanish: !first && surplus == Surplus::Vanish,
                }
            })
            .collect()
    } else if deficit == Deficit::Duplicate {
        let mut last_source = usize::MAX;
        (0..nt)
            .map(|j| {
                let k = j * ns / nt;
                let first = k != last_source;
                last_source = k;
                MatchPair { source: s[k], target: t[j], copy: !first, vanish: false }
            })
            .collect()
    } else {
        (0..ns)
            .map(|k| MatchPair { source: s[k], target: t[k * nt / ns], copy: false, vanish: false })
            .collect()
    }
}

/// Where an entry's morph starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum From {
    /// The body's own acquired motion.
    Follow,
    /// A fixed pose (the body was released when the morph started).
    Fixed(RigidPose),
}

#[derive(Debug, Clone)]
struct Entry {
    pair: MatchPair,
    start: f64,
    end: f64,
    /// The body, once known (copies are spawned at their start).
    body: Option<u32>,
    from: Option<From>,
    done: bool,
}

/// Morphs the simulated performance into another tracked performance; see the module docs.
#[derive(Debug, Clone)]
pub struct Morph {
    settings: MorphSettings,
    target_centroids: Vec<Vec3>,
    target_motion: AcquiredMotion,
    target: Tessellation,
    entries: Vec<Entry>,
    /// Entries in order of start time (they are in morph order already).
    next: usize,
    skipped: usize,
}

impl Morph {
    /// The effect, morphing into `target` (its tessellation and tracks), with its settings
    /// checked. The target tessellation is kept (for the shape schedule's users, through
    /// [`Morph::target`]).
    pub fn new(
        settings: MorphSettings,
        target: &Tessellation,
        target_tracks: &CellTracks,
    ) -> Result<Self, EffectError> {
        settings.validate()?;
        target.validate()?;
        let target_motion = AcquiredMotion::new(target_tracks, target.len())?;
        Ok(Morph {
            settings,
            target_centroids: target.centroids.iter().map(|c| c.as_vec3()).collect(),
            target_motion,
            target: target.clone(),
            entries: Vec::new(),
            next: 0,
            skipped: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MorphSettings {
        &self.settings
    }

    /// The target tessellation.
    pub fn target(&self) -> &Tessellation {
        &self.target
    }

    /// Target cells left empty because the source cell to copy was skipped by the simulation.
    pub fn skipped_count(&self) -> usize {
        self.skipped
    }

    /// The pose that puts source cell `sc`'s rest frame where target cell `tc` is at time `t`
    /// (see the module docs: the target's acquired pose, moved by the offset, composed with the
    /// shift between the two centroids).
    pub fn target_pose(&self, source: &Tessellation, sc: usize, tc: usize, t: f64) -> RigidPose {
        target_pose(
            &self.target_motion,
            &self.settings,
            self.target_centroids[tc],
            source.centroids[sc].as_vec3(),
            tc,
            t,
        )
    }

    /// The schedule so far (entries whose body exists).
    pub fn schedule(&self) -> ShapeSchedule {
        let mut s = ShapeSchedule { easing: self.settings.easing, ..Default::default() };
        for e in &self.entries {
            let Some(body) = e.body else { continue };
            s.body.push(body);
            s.source_cell.push(e.pair.source);
            s.target_cell.push(e.pair.target);
            s.start.push(e.start);
            s.end.push(e.end);
            s.vanish.push(e.pair.vanish);
        }
        s
    }
}

/// Target cell `tc`'s acquired pose at `t` (offset in time and space), composed with the shift
/// from a source centroid `cs` to its centroid `ct`.
fn target_pose(
    motion: &AcquiredMotion,
    settings: &MorphSettings,
    ct: Vec3,
    cs: Vec3,
    tc: usize,
    t: f64,
) -> RigidPose {
    let q = motion.pose_at(tc, t + settings.target_time_offset);
    let q = RigidPose::new(q.translation + settings.target_offset, q.rotation);
    q.compose(&RigidPose::from_translation(ct - cs))
}

/// The pose between `from` and `to` at blend `s` for a body whose rest centroid is `c`: the
/// centroid on the straight line, the rotation by slerp.
fn blend(from: &RigidPose, to: &RigidPose, c: Vec3, s: f32) -> RigidPose {
    let p = from.transform_point(c).lerp(to.transform_point(c), s);
    let q = from.rotation.slerp(to.rotation, s).normalize();
    RigidPose::new(p - q * c, q)
}

impl Effect for Morph {
    fn name(&self) -> &str {
        "morph"
    }

    /// Cells released before their morph starts are recalled to morph.
    fn may_reattach(&self) -> bool {
        true
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, _world: &mut SimWorld) -> Result<(), EffectError> {
        let pairs = match_cells(
            ctx.tessellation,
            &self.target,
            self.settings.matching,
            self.settings.surplus,
            self.settings.deficit,
        );
        let n = pairs.len();
        let s = &self.settings;
        self.entries = pairs
            .into_iter()
            .enumerate()
            .map(|(k, pair)| {
                let frac = if n > 1 { k as f64 / (n - 1) as f64 } else { 0.0 };
                let start = s.start_time + s.spread * frac;
                Entry {
                    pair,
                    start,
                    end: start + s.duration,
                    body: (!pair.copy).then_some(pair.source),
                    from: None,
                    done: false,
                }
            })
            .collect();
        self.next = 0;
        self.skipped = 0;
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let now = ctx.time + 1e-9 * ctx.dt;
        let t = ctx.next_time;
        let tess = ctx.tessellation;
        // Entries starting now: spawn copies, note where each starts from, attach.
        while let Some(e) = self.entries.get(self.next) {
            if e.start > now {
                break;
            }
            let k = self.next;
            self.next += 1;
            let src = self.entries[k].pair.source as usize;
            let body = match self.entries[k].body {
                Some(b) => b as usize,
                None => {
                    if !world.bodies().simulated[src] {
                        self.skipped += 1;
                        self.entries[k].done = true;
                        continue;
                    }
                    let b = world.bodies();
                    let spec = CopySpec {
                        cell: src,
                        pose: b.pose[src],
                        linvel: b.linvel[src],
                        angvel: b.angvel[src],
                        attached: true,
                    };
                    let body = world.spawn_copy(&spec)?;
                    self.entries[k].body = Some(body as u32);
                    body
                }
            };
            let attached = world.controls().attached[body] && !world.controls().hidden[body];
            let from = if attached || self.entries[k].pair.copy {
                From::Follow
            } else {
                From::Fixed(world.bodies().pose[body])
            };
            self.entries[k].from = Some(from);
            let controls = world.controls_mut();
            controls.attached[body] = true;
            controls.hidden[body] = false;
        }
        // Every started entry: its target for the end of the coming step.
        let mut targets = Vec::new();
        for e in &mut self.entries[..self.next] {
            let (Some(body), Some(from)) = (e.body, e.from) else { continue };
            if e.done {
                continue;
            }
            let (sc, tc) = (e.pair.source as usize, e.pair.target as usize);
            let span = e.end - e.start;
            let p = if span > 0.0 { (t - e.start) / span } else { 1.0 };
            let s = self.settings.easing.apply(p) as f32;
            let to = target_pose(
                &self.target_motion,
                &self.settings,
                self.target_centroids[tc],
                tess.centroids[sc].as_vec3(),
                tc,
                t,
            );
            let pose = if s >= 1.0 {
                to
            } else {
                let from = match from {
                    From::Follow => world.acquired_pose(sc, t)?,
                    From::Fixed(p) => p,
                };
                blend(&from, &to, tess.centroids[sc].as_vec3(), s)
            };
            let vanished = e.pair.vanish && p >= 1.0;
            if vanished {
                e.done = true;
            }
            targets.push((body as usize, pose, vanished));
        }
        let controls = world.controls_mut();
        for (body, pose, vanished) in targets {
            controls.target[body] = Some(pose);
            if vanished {
                controls.hidden[body] = true;
            }
        }
        Ok(())
    }

    fn finish(&mut self, outputs: &mut EffectOutputs) {
        outputs.morphs.push(self.schedule());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hull::convex_hull;
    use glam::DVec3;
    use tessera_core::Rng;

    fn random_convex(seed: u64, centre: DVec3, scale: DVec3) -> Vec<DVec3> {
        let mut rng = Rng::new(seed);
        let pts: Vec<DVec3> = (0..40)
            .map(|_| centre + rng.unit_vec3().as_dvec3() * scale * rng.range(0.6, 1.0))
            .collect();
        let hull = convex_hull(&pts).unwrap();
        let mut used: Vec<u32> = hull.triangles.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        used.iter().map(|&i| pts[i as usize]).collect()
    }

    fn hull_volume(points: &[DVec3]) -> f64 {
        let hull = convex_hull(points).unwrap();
        let o = points[0];
        hull.triangles
            .iter()
            .map(|t| {
                let (a, b, c) =
                    (points[t[0] as usize], points[t[1] as usize], points[t[2] as usize]);
                (a - o).dot((b - o).cross(c - o)) / 6.0
            })
            .sum()
    }

    #[test]
    fn minkowski_blend_is_exact_at_every_s() {
        let a = random_convex(1, DVec3::ZERO, DVec3::new(1.0, 0.5, 0.7));
        let b = random_convex(2, DVec3::new(0.3, -0.2, 0.1), DVec3::new(0.4, 1.2, 0.6));
        let m = MorphShape::new(&a, &b).unwrap();
        assert!((m.volume_at(0.0) - hull_volume(&a)).abs() < 1e-12);
        assert!((m.volume_at(1.0) - hull_volume(&b)).abs() < 1e-12);
        for s in [0.1, 0.25, 0.5, 0.8, 0.97] {
            // The brute-force Minkowski combination: the hull of every pairwise blend.
            let all: Vec<DVec3> =
                a.iter().flat_map(|&p| b.iter().map(move |&q| p * (1.0 - s) + q * s)).collect();
            let exact = hull_volume(&all);
            let raw = m.minkowski_at(s);
            let got = hull_volume(&raw);
            assert!((got - exact).abs() < 1e-10 * exact, "s {s}: {got} vs {exact}");
            assert_eq!(hull_vertex_count(&raw), raw.len(), "every vertex is a hull vertex");
            assert_convex(&m, s);
        }
        // Shrinking to a point: the shape stays itself, scaled about its centroid, its volume
        // going linearly to nothing.
        let to_point = MorphShape::new(&a, &[DVec3::ZERO]).unwrap();
        let v0 = to_point.volume_at(0.0);
        assert!((to_point.volume_at(0.5) - v0 / 2.0).abs() < 1e-12);
        assert!(to_point.volume_at(1.0).abs() < 1e-15);
    }

    fn hull_vertex_count(points: &[DVec3]) -> usize {
        let hull = convex_hull(points).unwrap();
        let mut used: Vec<u32> = hull.triangles.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        used.len()
    }

    /// Every vertex of the shape at `s` lies on the boundary of the shape's convex hull (so the
    /// shape is that hull: convex; at the ends vertices coincide), and every triangle faces
    /// outward.
    fn assert_convex(m: &MorphShape, s: f64) {
        let v = m.vertices_at(s);
        if s > 0.0 && s < 1.0 {
            assert_eq!(hull_vertex_count(&v), v.len(), "s {s}: a vertex is inside the hull");
        }
        let volume = m.volume_at(s);
        assert!((volume - hull_volume(&v)).abs() < 1e-9 * volume.abs().max(1e-12), "s {s}");
        let c = v.iter().sum::<DVec3>() / v.len() as f64;
        for t in &m.triangles {
            let (p, q, r) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
            assert!((p - c).dot((q - c).cross(r - c)) > -1e-12, "s {s}: a triangle faces in");
        }
    }

    #[test]
    fn intermediate_shapes_are_convex_with_volumes_between_the_ends() {
        // A flat plate into an upright one: their Minkowski blend passes through a box of
        // about four times either volume.
        let flat = random_convex(3, DVec3::ZERO, DVec3::new(0.5, 0.02, 0.5));
        let upright = random_convex(4, DVec3::new(0.1, 0.0, 0.0), DVec3::new(0.02, 0.5, 0.5));
        for (a, b) in [(&flat, &upright), (&upright, &flat)] {
            let m = MorphShape::new(a, b).unwrap();
            let (va, vb) = (hull_volume(a), hull_volume(b));
            let raw = hull_volume(&m.minkowski_at(0.5));
            assert!(raw > 2.0 * va.max(vb), "the raw blend is bigger: {raw} vs {va} {vb}");
            let mut last = m.vertices_at(0.0);
            for k in 0..=40 {
                let s = k as f64 / 40.0;
                let v = m.volume_at(s);
                let (lo, hi) = (va.min(vb), va.max(vb));
                assert!(v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9), "s {s}: {v}");
                assert_convex(&m, s);
                // No jump between neighbouring blends (a frame to the next).
                let now = m.vertices_at(s);
                let step =
                    now.iter().zip(&last).map(|(p, q)| (*p - *q).length()).fold(0.0, f64::max);
                assert!(step < 0.1, "s {s}: a vertex jumps {step}");
                last = now;
            }
            assert!(m.vertices_at(1.0).iter().zip(&m.to).all(|(p, q)| (*p - *q).length() < 1e-12));
        }
    }

    fn block(seed: u64, lo: DVec3, hi: DVec3, size: f64) -> Tessellation {
        tessera_sim::synthetic::block(lo, hi, size, 0.1, seed)
    }

    #[test]
    fn spatial_matching_is_one_to_one_and_keeps_places() {
        // The same block, moved and scaled: the spatial matching finds each cell's own place.
        let a = block(5, DVec3::ZERO, DVec3::new(0.4, 0.2, 0.3), 0.05);
        let mut b = a.clone();
        for c in &mut b.centroids {
            *c = *c * 1.7 + DVec3::new(3.0, -1.0, 0.5);
        }
        let m = match_cells(&a, &b, Matching::Spatial, Surplus::Share, Deficit::Duplicate);
        assert_eq!(m.len(), a.len());
        let mut t: Vec<u32> = m.iter().map(|p| p.target).collect();
        t.sort_unstable();
        assert_eq!(t, (0..a.len() as u32).collect::<Vec<_>>(), "one-to-one");
        let same = m.iter().filter(|p| p.source == p.target).count();
        assert!(same * 10 >= a.len() * 9, "{same} of {} cells keep their place", a.len());
        assert!(m.iter().all(|p| !p.copy && !p.vanish));
        // Another tessellation of the same box: matched cells lie close in normalised
        // coordinates, much closer than under the depth matching.
        let c = block(6, DVec3::ZERO, DVec3::new(0.4, 0.2, 0.3), 0.05);
        let (pa, pc) = (normalised_centroids(&a), normalised_centroids(&c));
        let mean = |m: &[MatchPair]| {
            m.iter().map(|p| (pa[p.source as usize] - pc[p.target as usize]).length()).sum::<f64>()
                / m.len() as f64
        };
        let spatial = match_cells(&a, &c, Matching::Spatial, Surplus::Share, Deficit::Duplicate);
        let depth = match_cells(&a, &c, Matching::Depth, Surplus::Share, Deficit::Duplicate);
        let (ms, md) = (mean(&spatial), mean(&depth));
        assert!(ms < 0.25 * md, "spatial {ms}, depth {md}");
        // Both start in depth order, from the outside in.
        for m in [&spatial, &depth] {
            assert!(
                m.windows(2)
                    .all(|w| a.depth[w[0].source as usize] <= a.depth[w[1].source as usize])
            );
        }
    }

    #[test]
    fn spatial_matching_balances_different_counts() {
        let small = block(7, DVec3::ZERO, DVec3::splat(0.2), 0.05);
        let big = block(8, DVec3::ZERO, DVec3::new(0.3, 0.2, 0.25), 0.05);
        let (ns, nb) = (small.len(), big.len());
        assert!(ns < nb);
        // More targets: every target cell filled once, each source cell by itself once.
        let m = match_cells(&small, &big, Matching::Spatial, Surplus::Share, Deficit::Duplicate);
        let mut t: Vec<u32> = m.iter().map(|p| p.target).collect();
        t.sort_unstable();
        assert_eq!(t, (0..nb as u32).collect::<Vec<_>>());
        let mut own: Vec<u32> = m.iter().filter(|p| !p.copy).map(|p| p.source).collect();
        own.sort_unstable();
        assert_eq!(own, (0..ns as u32).collect::<Vec<_>>());
        let m = match_cells(&small, &big, Matching::Spatial, Surplus::Share, Deficit::Leave);
        assert_eq!(m.len(), ns);
        assert!(m.iter().all(|p| !p.copy));
        // More sources: each source once, each target at least once and solid once.
        for surplus in [Surplus::Share, Surplus::Vanish] {
            let m = match_cells(&big, &small, Matching::Spatial, surplus, Deficit::Duplicate);
            let mut s: Vec<u32> = m.iter().map(|p| p.source).collect();
            s.sort_unstable();
            assert_eq!(s, (0..nb as u32).collect::<Vec<_>>());
            let mut solid: Vec<u32> = m.iter().filter(|p| !p.vanish).map(|p| p.target).collect();
            solid.sort_unstable();
            solid.dedup();
            assert_eq!(solid.len(), ns);
            let vanish = m.iter().filter(|p| p.vanish).count();
            assert_eq!(vanish, if surplus == Surplus::Vanish { nb - ns } else { 0 });
        }
    }

    #[test]
    fn matching_is_balanced_and_ordered() {
        let small = tessera_sim::synthetic::block(DVec3::ZERO, DVec3::splat(0.2), 0.05, 0.1, 1);
        let big =
            tessera_sim::synthetic::block(DVec3::ZERO, DVec3::new(0.3, 0.2, 0.25), 0.05, 0.1, 2);
        let (ns, nb) = (small.len(), big.len());
        assert!(ns < nb);
        // More target cells: copies fill every target cell once.
        let m = match_cells(&small, &big, Matching::Depth, Surplus::Share, Deficit::Duplicate);
        assert_eq!(m.len(), nb);
        let mut targets: Vec<u32> = m.iter().map(|p| p.target).collect();
        targets.sort_unstable();
        assert_eq!(targets, (0..nb as u32).collect::<Vec<_>>());
        assert_eq!(m.iter().filter(|p| !p.copy).count(), ns);
        // Target depths descend along the order (inside-out), source depths ascend.
        assert!(
            m.windows(2)
                .all(|w| big.depth[w[0].target as usize] >= big.depth[w[1].target as usize])
        );
        assert!(
            m.windows(2)
                .all(|w| small.depth[w[0].source as usize] <= small.depth[w[1].source as usize])
        );
        // Leaving the deficit: one entry per source cell, distinct targets.
        let m = match_cells(&small, &big, Matching::Depth, Surplus::Share, Deficit::Leave);
        assert_eq!(m.len(), ns);
        let mut t: Vec<u32> = m.iter().map(|p| p.target).collect();
        t.dedup();
        assert_eq!(t.len(), ns);
        // More source cells: shared, at most ceil(nb / ns) per target; or vanishing extras.
        let m = match_cells(&big, &small, Matching::Depth, Surplus::Share, Deficit::Duplicate);
        assert_eq!(m.len(), nb);
        let mut count = vec![0; ns];
        for p in &m {
            count[p.target as usize] += 1;
        }
        assert!(count.iter().all(|&k| k >= 1 && k <= nb.div_ceil(ns)));
        let m = match_cells(&big, &small, Matching::Depth, Surplus::Vanish, Deficit::Duplicate);
        assert_eq!(m.iter().filter(|p| !p.vanish).count(), ns);
    }
}
