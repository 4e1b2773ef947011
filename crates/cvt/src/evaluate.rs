//! The CVT energy and its gradient for a set of sites: every cell computed on its own
//! (rayon over cells), results collected per cell and summed in index order.
//!
//! [`Evaluator`] is the one interface the optimiser drives, so that the GPU evaluator
//! (`gpu` feature) stands in for [`CpuEvaluator`]. For site `x_i` with restricted cell `Ω_i = C_i ∩ S` of volume `m_i`:
//! `E = Σ_i ∫_{Ω_i} |x - x_i|^2` and `∂E/∂x_i = 2 (m_i x_i - ∫_{Ω_i} x)`, exact for the
//! restricted diagram.
//!
//! A cell starts from a local box of half-size `L` around its site (intersected with the
//! global box) and is clipped by its neighbours in distance order until the next neighbour
//! is farther than twice the cell's radius or than `2 L`. Its restriction to the shape is
//! then exact if it touches no face of the local box and no point of it is farther from the
//! site than half the distance of the first neighbour not clipped (the security radius
//! applied to the restricted part only, so boundary cells need not reach out to the bounding
//! box); otherwise the cell is recomputed with a larger box. `L` is remembered per site
//! between evaluations.

use std::cell::RefCell;
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use crate::CvtError;
use crate::cell::{Clip, ConvexCell, ID_GLOBAL_BOX, ID_LOCAL_BOX};
use crate::geom::Moments;
use crate::restrict::{RestrictScratch, restrict};
pub use crate::settings::VoronoiSettings;
use crate::shape::Shape;
use crate::sitegrid::SiteGrid;

/// Counts from one evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvalStats {
    /// Cells computed.
    pub cells: usize,
    /// Cells meeting the surface.
    pub boundary_cells: usize,
    /// Cells with no volume inside the shape.
    pub empty_cells: usize,
    /// Cells recomputed with a larger local box.
    pub restarts: usize,
    /// Cells whose restriction needed the fallback path (rounding in a degenerate
    /// configuration).
    pub degenerate_cells: usize,
    /// Clips that needed a nudge of the plane, or were skipped.
    pub degenerate_clips: usize,
    /// Cells that hit the fixed capacity of the kernel.
    pub overflow_cells: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// The energy, its gradient and the cells' mass properties at a set of sites.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Evaluation {
    /// CVT energy `Σ ∫ |x - x_i|^2`, m^5.
    pub energy: f64,
    /// Gradient of the energy with respect to each site.
    pub gradient: Vec<DVec3>,
    /// Volume of each restricted cell, cubic metres.
    pub volumes: Vec<f64>,
    /// Centroid of each restricted cell (the site itself for an empty cell).
    pub centroids: Vec<DVec3>,
    /// Whether each cell meets the surface.
    pub boundary: Vec<bool>,
    /// What the evaluation counted.
    pub stats: EvalStats,
}

/// Anything that evaluates the CVT energy and gradient for a set of sites: the CPU path
/// here, the GPU path in `gpu::GpuEvaluator` (`gpu` feature).
pub trait Evaluator {
    /// Fills `out` for `sites` (resizing its arrays to one entry per site).
    ///
    /// # Errors
    /// When a site is not finite, or the evaluator fails.
    fn evaluate(&mut self, sites: &[DVec3], out: &mut Evaluation) -> Result<(), CvtError>;
}

/// The CPU evaluator: rayon over cells, deterministic whatever the thread count.
#[derive(Debug, Clone)]
pub struct CpuEvaluator<'a> {
    shape: &'a Shape,
    settings: VoronoiSettings,
    /// Local box half-size per site, from the previous evaluation.
    pub(crate) hints: Vec<f64>,
}

impl<'a> CpuEvaluator<'a> {
    /// An evaluator for `shape`.
    pub fn new(shape: &'a Shape, settings: &VoronoiSettings) -> Self {
        CpuEvaluator { shape, settings: settings.clone(), hints: Vec::new() }
    }
}

impl Evaluator for CpuEvaluator<'_> {
    fn evaluate(&mut self, sites: &[DVec3], out: &mut Evaluation) -> Result<(), CvtError> {
        let start = Instant::now();
        let ctx = Context::new(self.shape, sites, &self.settings, &mut self.hints)?;
        // Cells in bucket order, so that consecutive cells touch the same triangles and
        // neighbours in memory; results go back to site order before any sum.
        let in_order: Vec<CellOut> = ctx
            .order()
            .par_iter()
            .with_min_len(64)
            .map(|&i| with_scratch(|s| compute_cell(&ctx, i as usize, s, false)))
            .collect();
        let n = sites.len();
        let mut cells = vec![CellOut::default(); n];
        for (k, c) in in_order.into_iter().enumerate() {
            cells[ctx.order()[k] as usize] = c;
        }
        out.stats = gather(&cells, sites, &ctx, &mut self.hints, out);
        out.stats.seconds = start.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Writes the cells' results (in site order) into `out` and sums the energy in site order,
/// so that the result does not depend on how the cells were computed (CPU threads or GPU);
/// updates the box hints. Returns the counts (`seconds` left at 0 for the caller).
pub(crate) fn gather(
    cells: &[CellOut],
    sites: &[DVec3],
    ctx: &Context<'_>,
    hints: &mut [f64],
    out: &mut Evaluation,
) -> EvalStats {
    let n = sites.len();
    out.gradient.resize(n, DVec3::ZERO);
    out.volumes.resize(n, 0.0);
    out.centroids.resize(n, DVec3::ZERO);
    out.boundary.resize(n, false);
    let mut stats = EvalStats { cells: n, ..Default::default() };
    let mut energy = 0.0;
    for (i, c) in cells.iter().enumerate() {
        energy += c.m.second;
        out.gradient[i] = -2.0 * c.m.first;
        out.volumes[i] = c.m.volume;
        out.centroids[i] =
            if c.m.volume > 0.0 { sites[i] + c.m.first / c.m.volume } else { sites[i] };
        out.boundary[i] = c.boundary;
        stats.boundary_cells += c.boundary as usize;
        stats.empty_cells += (c.m.volume <= 0.0) as usize;
        stats.restarts += c.restarts as usize;
        stats.degenerate_cells += c.degenerate as usize;
        stats.degenerate_clips += c.degenerate_clips as usize;
        stats.overflow_cells += c.overflow as usize;
        hints[i] = ctx.next_hint(c.radius2);
    }
    out.energy = energy;
    stats
}

/// What one cell computation produced.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct CellOut {
    pub m: Moments,
    pub radius2: f64,
    pub boundary: bool,
    pub degenerate: bool,
    pub overflow: bool,
    pub restarts: u8,
    pub degenerate_clips: u16,
}

/// Everything a cell computation reads.
pub(crate) struct Context<'a> {
    pub shape: &'a Shape,
    pub sites: &'a [DVec3],
    grid: SiteGrid,
    glo: DVec3,
    ghi: DVec3,
    pub inside: Vec<bool>,
    pub(crate) hints: Vec<f64>,
    spacing: f64,
    l_max: f64,
    /// Radius of the first neighbour shell, in local box half-sizes.
    settings_first_shell: f64,
}

impl<'a> Context<'a> {
    pub fn new(
        shape: &'a Shape,
        sites: &'a [DVec3],
        settings: &VoronoiSettings,
        hints: &mut Vec<f64>,
    ) -> Result<Self, CvtError> {
        if let Some(index) = sites.iter().position(|p| !p.is_finite()) {
            return Err(CvtError::NonFiniteSite { index, value: format!("{:?}", sites[index]) });
        }
        settings.validate()?;
        let (mut lo, mut hi) = shape.bounds();
        for &p in sites {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let ext = hi - lo;
        let margin = 0.02 * ext.max_element().max(1e-300);
        let (glo, ghi) = (lo - DVec3::splat(margin), hi + DVec3::splat(margin));
        let n = sites.len().max(1);
        let spacing = (shape.volume() / n as f64).cbrt();
        let grid = SiteGrid::build(sites, glo, ghi, shape.volume(), settings.sites_per_bucket);
        let inside: Vec<bool> =
            sites.par_iter().with_min_len(256).map(|&p| shape.contains(p)).collect();
        if hints.len() != sites.len() {
            hints.clear();
            hints.resize(sites.len(), settings.initial_box * spacing);
        }
        let l_max = (ghi - glo).max_element();
        Ok(Context {
            shape,
            sites,
            grid,
            glo,
            ghi,
            inside,
            hints: hints.clone(),
            spacing,
            l_max,
            settings_first_shell: 1.6,
        })
    }

    /// Site indices in bucket order (spatially coherent).
    pub fn order(&self) -> &[u32] {
        &self.grid.ids
    }

    /// The local box half-size to try first next time, from this time's radius.
    pub fn next_hint(&self, radius2: f64) -> f64 {
        (1.25 * radius2.sqrt()).clamp(0.5 * self.spacing, self.l_max)
    }
}

/// Per-thread buffers.
pub(crate) struct Scratch {
    pub cell: ConvexCell,
    pub rs: RestrictScratch,
    /// Candidate neighbours as sort keys: the squared distance rounded down to f32 (its bits
    /// order like the numbers, as it is never negative) above the site index.
    pending: Vec<u64>,
    ready: Vec<u64>,
}

thread_local! {
    static SCRATCH: RefCell<Option<Box<Scratch>>> = const { RefCell::new(None) };
}

/// Runs `f` with this thread's scratch buffers.
pub(crate) fn with_scratch<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let scratch = s.get_or_insert_with(|| {
            Box::new(Scratch {
                cell: ConvexCell::new(),
                rs: RestrictScratch::default(),
                pending: Vec::with_capacity(256),
                ready: Vec::with_capacity(256),
            })
        });
        f(scratch)
    })
}

/// Computes cell `i`: clipping, then restriction. Leaves the cell and its restriction in
/// `s` for the output pass.
pub(crate) fn compute_cell(
    ctx: &Context<'_>,
    i: usize,
    s: &mut Scratch,
    want_areas: bool,
) -> CellOut {
    let x = ctx.sites[i];
    let mut l = ctx.hints[i].min(ctx.l_max);
    let mut out = CellOut::default();
    loop {
        let (verified2, empty, dclips, overflow) = clip_cell(ctx, i, x, l, s);
        out.degenerate_clips = out.degenerate_clips.saturating_add(dclips);
        out.overflow |= overflow;
        if empty {
            s.cell.vertex_count = 0;
        }
        let r = restrict(&s.cell, x, ctx.inside[i], ctx.shape, &mut s.rs, want_areas);
        let ok = !r.truncated && 4.0 * r.radius2 <= verified2;
        if ok || l >= ctx.l_max || out.restarts >= 12 {
            out.m = r.moments;
            out.radius2 = r.radius2;
            out.boundary = r.boundary;
            out.degenerate = r.degenerate;
            return out;
        }
        out.restarts += 1;
        l = (2.0 * l).max(1.1 * r.radius2.sqrt()).min(ctx.l_max);
    }
}

/// The sort key of a candidate at squared distance `d2` (not negative) with index `j`: the
/// upper 32 bits of `d2` (sign, exponent and 20 bits of mantissa, truncated, so rounded
/// down; the bits of a non-negative float order like the numbers) above the index.
#[inline(always)]
fn candidate_key(d2: f64, j: u32) -> u64 {
    (d2.to_bits() & 0xffff_ffff_0000_0000) | j as u64
}

/// A lower bound of the squared distance of a candidate key.
#[inline(always)]
fn key_distance(key: u64) -> f64 {
    f64::from_bits(key & 0xffff_ffff_0000_0000)
}

/// Clips the local box around site `i` by its neighbours. Returns the squared distance
/// within which every neighbour was clipped, whether the cell is empty (a duplicate site of
/// lower index), the number of degenerate clips and whether the capacity overflowed.
fn clip_cell(
    ctx: &Context<'_>,
    i: usize,
    x: DVec3,
    l: f64,
    s: &mut Scratch,
) -> (f64, bool, u16, bool) {
    let mut lo = DVec3::ZERO;
    let mut hi = DVec3::ZERO;
    let mut ids = [ID_GLOBAL_BOX; 6];
    for a in 0..3 {
        let (gl, gh) = (ctx.glo[a] - x[a], ctx.ghi[a] - x[a]);
        if -l > gl {
            lo[a] = -l;
            ids[2 * a] = ID_LOCAL_BOX;
        } else {
            lo[a] = gl;
        }
        if l < gh {
            hi[a] = l;
            ids[2 * a + 1] = ID_LOCAL_BOX;
        } else {
            hi[a] = gh;
        }
    }
    let cell = &mut s.cell;
    cell.init_box(lo, hi, ids);
    let grid = &ctx.grid;
    let limit2 = 4.0 * l * l;
    let mut stop2 = (4.0 * cell.radius2).min(limit2);
    let mut dclips: u16 = 0;
    let mut overflow = false;
    s.pending.clear();
    // Neighbours are gathered in spherical shells: after the shell of radius `r`, every
    // site closer than `r` has been seen. The first radius is about what an interior cell
    // needs (twice its radius, 1.6 times the box half-size learnt last time); later ones
    // reach the current security radius.
    let mut r_prev = -1.0;
    let mut r = (ctx.settings_first_shell * l).min(stop2.sqrt());
    loop {
        // The query reaches a hair farther than `r`, so rounding in the bucket ranges
        // cannot lose a site within `r`.
        let rq = r * (1.0 + 1e-9);
        let r2 = r * r;
        s.ready.clear();
        // Pending candidates within the new radius are ready; beyond the security radius
        // they can never cut (it only shrinks). Tests use the exact squared distance.
        let mut k = 0;
        while k < s.pending.len() {
            let d2 = (ctx.sites[s.pending[k] as u32 as usize] - x).length_squared();
            if d2 > stop2 {
                s.pending.swap_remove(k);
            } else if d2 <= r2 {
                s.ready.push(s.pending.swap_remove(k));
            } else {
                k += 1;
            }
        }
        let (ready, pending) = (&mut s.ready, &mut s.pending);
        grid.for_ball_shell(x, r_prev, rq, |a, b| {
            for (&j, &p) in grid.ids[a..b].iter().zip(&grid.pos[a..b]) {
                let d2 = (p - x).length_squared();
                if d2 > stop2 || j as usize == i {
                    continue;
                }
                if d2 <= r2 {
                    ready.push(candidate_key(d2, j));
                } else {
                    pending.push(candidate_key(d2, j));
                }
            }
        });
        let all = grid.ball_covers_all(x, r);
        s.ready.sort_unstable();
        for &key in &s.ready {
            // The key's distance is a lower bound of the exact one and keys are sorted, so
            // every candidate from here on is at least this far.
            let lower2 = key_distance(key);
            if lower2 > stop2 {
                return (lower2, false, dclips, overflow);
            }
            let j = key as u32;
            let q = ctx.sites[j as usize] - x;
            let d2 = q.length_squared();
            if d2 == 0.0 {
                // Coincident sites: the lower index keeps the cell.
                if (j as usize) < i {
                    return (f64::INFINITY, true, dclips, overflow);
                }
                continue;
            }
            let d = 0.5 * d2;
            if !cell.may_cut(q, d) {
                continue;
            }
            let (res, nudged) = cell.clip_robust(q, d, j);
            if nudged {
                dclips = dclips.saturating_add(1);
            }
            match res {
                Clip::Clipped => stop2 = (4.0 * cell.radius2).min(limit2),
                Clip::Overflow => overflow = true,
                Clip::Empty => return (f64::INFINITY, true, dclips, overflow),
                Clip::Unchanged | Clip::Degenerate => {}
            }
        }
        if all {
            return (f64::INFINITY, false, dclips, overflow);
        }
        if stop2 <= r2 {
            return (r2, false, dclips, overflow);
        }
        r_prev = rq;
        r = stop2.sqrt().max(r * 1.0625);
    }
}
