//! The stage's entry points: random sites, the clipped Voronoi tessellation of given sites,
//! and the whole CVT (sites, optimisation, output).
//!
//! Output polyhedra: an interior cell is its Voronoi cell; a boundary cell is the convex hull
//! of its vertices inside the shape and the points where its faces and edges cross the
//! surface (the clipped surface polygons' corners), as the paper does, so every cell is
//! convex. The [`Tessellation`]'s volumes and centroids are those of these polyhedra: they
//! equal the exact restricted cell's for interior cells and wherever the surface is convex
//! within a cell, and are slightly larger where it is concave (the hull bridges the
//! concavity, staying inside the Voronoi cell, so polyhedra never overlap). Adjacency areas are the
//! exact areas of the restricted facets `F_j ∩ S`. Depth is the distance from each
//! polyhedron's centroid to the surface.

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;
use tessera_core::{Adjacency, NO_NEIGHBOR, Polyhedra, Rng, Tessellation};

use crate::CvtError;
use crate::cell::STORE;
use crate::device::AnyEvaluator;
use crate::evaluate::{
    Context, CpuEvaluator, EvalStats, Evaluation, Evaluator, compute_cell, with_scratch,
};
use crate::geom::Moments;
use crate::hull::{NO_TAG, convex_hull};
use crate::optimize::{IterationReport, optimize};
pub use crate::settings::CvtSettings;
use crate::settings::VoronoiSettings;
use crate::shape::Shape;

/// Counts from building the output polyhedra.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OutputStats {
    /// Boundary cells whose part inside the shape spans no volume (no polyhedron written;
    /// their volume is 0).
    pub degenerate_hulls: usize,
    /// Seconds spent.
    pub seconds: f64,
}

/// The result of [`tessellate`].
#[derive(Debug, Clone)]
pub struct CvtResult {
    /// The cells.
    pub tessellation: Tessellation,
    /// Energy, gradient norm and time per iteration (entry 0: the initial sites).
    pub history: Vec<IterationReport>,
    /// The CVT energy of the restricted cells at the final sites, m^5.
    pub energy: f64,
    /// Counts of the last energy evaluation.
    pub eval_stats: EvalStats,
    /// Counts of the output pass.
    pub output_stats: OutputStats,
    /// Seconds for the whole run (sites, optimisation and output).
    pub seconds: f64,
    /// Where those seconds went.
    pub phases: CvtPhases,
    /// What evaluated the energy and gradient: `cpu`, or `gpu: ` and the adapter.
    pub evaluator: String,
}

/// Where a CVT run's time went, seconds (wall clock).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CvtPhases {
    /// Placing the initial sites.
    pub sites: f64,
    /// Setting the energy evaluator up (on a GPU: the device and its buffers).
    pub evaluator: f64,
    /// The optimisation's iterations (energy and gradient evaluations, line searches).
    pub optimize: f64,
    /// The output pass: every cell's polyhedron, neighbours and mass properties.
    pub output: f64,
}

/// `n` random sites uniformly inside the shape (rejection in the bounding box), seeded.
///
/// # Errors
/// [`CvtError::TooManyCells`] for `n == 0`; [`CvtError::SitePlacement`] when the shape
/// fills too little of its box for rejection to succeed.
pub fn random_sites(shape: &Shape, n: usize, seed: u64) -> Result<Vec<DVec3>, CvtError> {
    if n == 0 {
        return Err(CvtError::TooManyCells {
            requested: 0,
            max: 0,
            reason: "at least one cell is needed",
        });
    }
    let mut rng = Rng::new(seed);
    let mut sites = Vec::with_capacity(n);
    let max_tries = 2000 * n as u64 + 100_000;
    let mut tries = 0u64;
    let (lo, hi) = shape.bounds();
    while sites.len() < n {
        if tries >= max_tries {
            return Err(CvtError::SitePlacement { placed: sites.len(), requested: n, tries });
        }
        tries += 1;
        let p = rng.in_box(lo, hi);
        if shape.contains(p) {
            sites.push(p);
        }
    }
    Ok(sites)
}

/// The whole CVT: random sites, `settings.optimizer.iterations` iterations, output cells.
///
/// # Errors
/// [`CvtError::InvalidSetting`] for bad settings ([`CvtSettings::validate`]: fewer than 10
/// cells, more than `max_cells`, more than 1000 iterations...), site placement failures.
pub fn tessellate(shape: &Shape, settings: &CvtSettings) -> Result<CvtResult, CvtError> {
    tessellate_with(shape, settings, &mut |_| {})
}

/// [`tessellate`] with a callback after every iteration.
///
/// # Errors
/// As [`tessellate`].
pub fn tessellate_with(
    shape: &Shape,
    settings: &CvtSettings,
    callback: &mut dyn FnMut(&IterationReport),
) -> Result<CvtResult, CvtError> {
    let run = optimized_sites(shape, settings, callback)?;
    let optimized = Instant::now();
    let (tessellation, energy, eval_stats, output_stats) =
        build_tessellation(shape, &run.sites, &settings.voronoi, run.evaluator.hints())?;
    let done = Instant::now();
    let phases = CvtPhases { output: (done - optimized).as_secs_f64(), ..run.phases };
    Ok(CvtResult {
        tessellation,
        history: run.history,
        energy,
        eval_stats,
        output_stats,
        seconds: (done - run.start).as_secs_f64(),
        phases,
        evaluator: run.evaluator.describe(),
    })
}

/// The optimised sites of a CVT and their restricted cells' mass properties, without the
/// cells' polyhedra (see [`cvt_sites_with`]).
#[derive(Debug, Clone, Default)]
pub struct CvtSites {
    /// The sites, metres.
    pub sites: Vec<DVec3>,
    /// Volume of each restricted cell, cubic metres (0 for an empty cell).
    pub volumes: Vec<f64>,
    /// Centroid of each restricted cell (the site itself for an empty cell).
    pub centroids: Vec<DVec3>,
    /// Whether each cell meets the surface.
    pub boundary: Vec<bool>,
    /// Distance from each centroid to the surface, metres.
    pub depth: Vec<f64>,
    /// Energy, gradient norm and time per iteration (entry 0: the initial sites).
    pub history: Vec<IterationReport>,
    /// The CVT energy of the restricted cells at the sites, m^5.
    pub energy: f64,
    /// Counts of the evaluation at the sites.
    pub eval_stats: EvalStats,
    /// Seconds for the whole run.
    pub seconds: f64,
    /// Where those seconds went (`output`: the depths, and the evaluation at the sites when
    /// there was no iteration).
    pub phases: CvtPhases,
    /// What evaluated the energy and gradient.
    pub evaluator: String,
}

impl CvtSites {
    /// Number of sites.
    pub fn len(&self) -> usize {
        self.sites.len()
    }

    /// Whether there is no site.
    pub fn is_empty(&self) -> bool {
        self.sites.is_empty()
    }
}

/// The CVT's sites with their cells' volumes, centroids and depths, read from the
/// optimisation's last evaluation: what a per-frame observation needs, without the output
/// pass that builds every cell's polyhedron and adjacency (about a third of the iterations'
/// time). The sites are those [`tessellate_with`] gives for the same settings, bit for bit;
/// the centroids and depths agree with its [`Tessellation`]'s for interior cells up to
/// rounding, and for boundary cells are the exact restricted cell's (the tessellation's are its
/// polyhedron's, which bridges concavities of the surface).
///
/// # Errors
/// As [`tessellate`].
pub fn cvt_sites_with(
    shape: &Shape,
    settings: &CvtSettings,
    callback: &mut dyn FnMut(&IterationReport),
) -> Result<CvtSites, CvtError> {
    let mut run = optimized_sites(shape, settings, callback)?;
    let optimized = Instant::now();
    if run.current.centroids.len() != run.sites.len() {
        // No iteration ran: evaluate the initial sites once.
        run.evaluator.evaluate(&run.sites, &mut run.current)?;
    }
    let current = run.current;
    let depth = current.centroids.par_iter().with_min_len(64).map(|&c| shape.distance(c)).collect();
    let done = Instant::now();
    Ok(CvtSites {
        sites: run.sites,
        volumes: current.volumes,
        centroids: current.centroids,
        boundary: current.boundary,
        depth,
        history: run.history,
        energy: current.energy,
        eval_stats: current.stats,
        seconds: (done - run.start).as_secs_f64(),
        phases: CvtPhases { output: (done - optimized).as_secs_f64(), ..run.phases },
        evaluator: run.evaluator.describe(),
    })
}

/// A CVT's sites after the optimisation, with the evaluation at them (empty when no
/// iteration ran) and the evaluator (which holds the box hints for a later pass).
struct OptimizedSites<'a> {
    start: Instant,
    sites: Vec<DVec3>,
    current: Evaluation,
    evaluator: AnyEvaluator<'a>,
    history: Vec<IterationReport>,
    /// `sites`, `evaluator` and `optimize` filled.
    phases: CvtPhases,
}

fn optimized_sites<'a>(
    shape: &'a Shape,
    settings: &CvtSettings,
    callback: &mut dyn FnMut(&IterationReport),
) -> Result<OptimizedSites<'a>, CvtError> {
    let start = Instant::now();
    settings.validate()?;
    let mut sites = random_sites(shape, settings.cells, settings.seed)?;
    let placed = Instant::now();
    let mut evaluator = AnyEvaluator::new(shape, settings)?;
    let ready = Instant::now();
    let mut current = Evaluation::default();
    let history = if settings.optimizer.iterations > 0 {
        optimize(&mut evaluator, &mut sites, &mut current, &settings.optimizer, callback)?
    } else {
        Vec::new()
    };
    let optimized = Instant::now();
    let phases = CvtPhases {
        sites: (placed - start).as_secs_f64(),
        evaluator: (ready - placed).as_secs_f64(),
        optimize: (optimized - ready).as_secs_f64(),
        output: 0.0,
    };
    Ok(OptimizedSites { start, sites, current, evaluator, history, phases })
}

/// The clipped Voronoi tessellation of given sites (no optimisation).
///
/// # Errors
/// [`CvtError::NonFiniteSite`] for a NaN or infinite site, [`CvtError::TooManyCells`] for no
/// sites.
pub fn clipped_voronoi(
    shape: &Shape,
    sites: &[DVec3],
    settings: &VoronoiSettings,
) -> Result<Tessellation, CvtError> {
    if sites.is_empty() {
        return Err(CvtError::TooManyCells {
            requested: 0,
            max: 0,
            reason: "at least one site is needed",
        });
    }
    Ok(build_tessellation(shape, sites, settings, &[])?.0)
}

/// One cell's output.
#[derive(Debug, Default)]
struct CellPoly {
    vertices: Vec<DVec3>,
    faces: Vec<Vec<u32>>,
    neighbors: Vec<u32>,
    pairs: Vec<(u32, f64)>,
    moments: Moments,
    volume: f64,
    centroid: DVec3,
    boundary: bool,
    degenerate_hull: bool,
    stats: EvalStats,
}

fn build_tessellation(
    shape: &Shape,
    sites: &[DVec3],
    settings: &VoronoiSettings,
    hints: &[f64],
) -> Result<(Tessellation, f64, EvalStats, OutputStats), CvtError> {
    let start = Instant::now();
    let n = sites.len();
    let mut hint_buf = hints.to_vec();
    let ctx = Context::new(shape, sites, settings, &mut hint_buf)?;
    let in_order: Vec<CellPoly> = ctx
        .order()
        .par_iter()
        .with_min_len(32)
        .map(|&i| with_scratch(|s| cell_output(&ctx, i as usize, s)))
        .collect();
    let mut cells: Vec<CellPoly> = (0..n).map(|_| CellPoly::default()).collect();
    for (k, c) in in_order.into_iter().enumerate() {
        cells[ctx.order()[k] as usize] = c;
    }
    let mut t = Tessellation {
        sites: sites.to_vec(),
        volumes: Vec::with_capacity(n),
        centroids: Vec::with_capacity(n),
        boundary: Vec::with_capacity(n),
        depth: Vec::with_capacity(n),
        polyhedra: Polyhedra::default(),
        adjacency: Adjacency::default(),
    };
    let mut pairs = Vec::new();
    let mut energy = 0.0;
    let mut eval = EvalStats { cells: n, ..Default::default() };
    let mut out = OutputStats::default();
    for (i, c) in cells.iter().enumerate() {
        t.polyhedra.push(&c.vertices, &c.faces, &c.neighbors);
        t.volumes.push(c.volume);
        t.centroids.push(c.centroid);
        t.boundary.push(c.boundary);
        energy += c.moments.second;
        for &(j, a) in &c.pairs {
            pairs.push((i as u32, j, a));
        }
        eval.boundary_cells += c.stats.boundary_cells;
        eval.empty_cells += c.stats.empty_cells;
        eval.restarts += c.stats.restarts;
        eval.degenerate_cells += c.stats.degenerate_cells;
        eval.degenerate_clips += c.stats.degenerate_clips;
        eval.overflow_cells += c.stats.overflow_cells;
        out.degenerate_hulls += c.degenerate_hull as usize;
    }
    t.depth = t.centroids.par_iter().with_min_len(64).map(|&c| shape.distance(c)).collect();
    t.adjacency = Adjacency::from_pairs(n, &pairs);
    out.seconds = start.elapsed().as_secs_f64();
    eval.seconds = out.seconds;
    Ok((t, energy, eval, out))
}

fn cell_output(ctx: &Context<'_>, i: usize, s: &mut crate::evaluate::Scratch) -> CellPoly {
    let c = compute_cell(ctx, i, s, true);
    let site = ctx.sites[i];
    let n = ctx.sites.len() as u32;
    let cell = &s.cell;
    let rs = &s.rs;
    let mut p = CellPoly {
        moments: c.m,
        boundary: c.boundary,
        stats: EvalStats {
            cells: 1,
            boundary_cells: c.boundary as usize,
            empty_cells: (c.m.volume <= 0.0) as usize,
            restarts: c.restarts as usize,
            degenerate_cells: c.degenerate as usize,
            degenerate_clips: c.degenerate_clips as usize,
            overflow_cells: c.overflow as usize,
            seconds: 0.0,
        },
        centroid: if c.m.volume > 0.0 { site + c.m.first / c.m.volume } else { site },
        ..Default::default()
    };
    if c.m.volume <= 0.0 || cell.vertex_count == 0 {
        return p;
    }
    let neighbor_of = |f: usize| -> u32 {
        let id = cell.plane_id[f];
        if id < n { id } else { NO_NEIGHBOR }
    };
    // Exact restricted facet areas, for the adjacency.
    let scale2 = cell.radius2.max(1e-300);
    for f in 0..cell.plane_count.min(rs.face_area.len()) {
        let j = cell.plane_id[f];
        if j >= n {
            continue;
        }
        let nrm = cell.plane_n[f].normalize();
        let area = 0.5 * rs.face_area[f].dot(nrm);
        if area > 1e-12 * scale2 {
            p.pairs.push((j, area));
        }
    }
    if !c.boundary {
        // The Voronoi cell itself: walk each face.
        let mut start = [u8::MAX; STORE];
        cell.face_starts(&mut start);
        p.vertices = (0..cell.vertex_count).map(|v| site + cell.vertex(v)).collect();
        for (f, &v0) in start.iter().enumerate().take(cell.plane_count) {
            if v0 == u8::MAX {
                continue;
            }
            let mut face = Vec::with_capacity(6);
            let mut v = v0 as usize;
            loop {
                face.push(v as u32);
                v = cell.next_on_face(v, f as u8);
                if v == v0 as usize || face.len() > cell.vertex_count {
                    break;
                }
            }
            p.faces.push(face);
            p.neighbors.push(neighbor_of(f));
        }
    } else {
        // Hull of the vertices inside and the surface crossings.
        let mut pts = Vec::with_capacity(cell.vertex_count + rs.poly_pos.len());
        let mut tags = Vec::with_capacity(pts.capacity());
        for v in 0..cell.vertex_count {
            if rs.vflag.get(v) == Some(&1) {
                pts.push(cell.vertex(v));
                tags.push(cell.vplanes[v]);
            }
        }
        for (k, &q) in rs.poly_pos.iter().enumerate() {
            pts.push(q);
            let t = rs.poly_tag[k];
            tags.push([t[0], t[1], NO_TAG]);
        }
        match convex_hull(&pts, &tags, 1e-11) {
            Some(h) => {
                p.vertices = h.points.iter().map(|&q| site + q).collect();
                for f in h.faces {
                    p.neighbors.push(if f.tag == NO_TAG {
                        NO_NEIGHBOR
                    } else {
                        neighbor_of(f.tag as usize)
                    });
                    p.faces.push(f.corners);
                }
            }
            None => {
                p.degenerate_hull = true;
                p.volume = 0.0;
                return p;
            }
        }
    }
    // Volume and centroid of the polyhedron written.
    let o = p.vertices[0];
    let mut m = Moments::default();
    for f in &p.faces {
        let a = p.vertices[f[0] as usize] - o;
        for k in 1..f.len().saturating_sub(1) {
            m.add_tet(a, p.vertices[f[k] as usize] - o, p.vertices[f[k + 1] as usize] - o);
        }
    }
    p.volume = m.volume;
    p.centroid = if m.volume > 0.0 { o + m.first / m.volume } else { p.centroid };
    p
}

impl CpuEvaluator<'_> {
    /// The per-site local box sizes learnt so far (for the output pass).
    pub(crate) fn hints(&self) -> &[f64] {
        &self.hints
    }
}
