//! The settings of the stage: the whole run ([`CvtSettings`]), the optimiser
//! ([`OptimizeSettings`], [`Method`]), the per-cell computation ([`VoronoiSettings`]) and the
//! device ([`Device`], [`GpuSettings`]).
//!
//! They are the one description of every CVT setting: the serde form of [`CvtSettings`] is
//! the scene file's `[cvt]` table (an empty table is the default, an unknown key an error),
//! [`CvtSettings::validate`] names a bad field by its key (dotted inside the nested tables:
//! `optimizer.iterations`, `gpu.neighbors`), and the [`Walk`] shows every key to a user
//! interface. This module depends on no other module of the crate but the error, so that the
//! device, the GPU path and the entry points all read it without depending on each other.
//!
//! ```
//! let settings: tessera_cvt::CvtSettings =
//!     toml::from_str("cells = 2000\ndevice = \"auto\"\n[optimizer]\niterations = 30\n")?;
//! assert_eq!(settings.optimizer.iterations, 30);
//! settings.validate()?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, choice_of, count_of, table};

use crate::CvtError;

/// Fewest cells a run accepts: fewer cells than this do not make a tessellation worth
/// optimising (and the scene file always refused them).
pub const MIN_CELLS: usize = 10;

/// The largest [`CvtSettings::max_cells`] accepted: the output arrays of 100 million cells
/// take about 100 GB.
pub const MAX_CELLS_LIMIT: usize = 100_000_000;

/// Most optimiser iterations accepted, a guard against a run that never ends (50 are plenty
/// for a template frame).
pub const MAX_ITERATIONS: usize = 1000;

/// Settings of a whole CVT run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CvtSettings {
    /// Number of cells, [`MIN_CELLS`] to [`CvtSettings::max_cells`]. Default 5000 (the
    /// paper's figure).
    pub cells: usize,
    /// Seed of the random initial sites. Default 1.
    pub seed: u64,
    /// How the sites are optimised (`[optimizer]`; default L-BFGS, 10 iterations).
    pub optimizer: OptimizeSettings,
    /// Per-cell computation settings (`[voronoi]`).
    pub voronoi: VoronoiSettings,
    /// Most cells accepted, a guard against typing mistakes and runs that cannot fit in
    /// memory, [`MIN_CELLS`] to [`MAX_CELLS_LIMIT`]. Default 1 000 000: a CVT takes about 7 KB
    /// of memory per cell (measured: 100 000 cells of the runner, 0.69 GB peak), so a million
    /// cells need about 7 GB; raise it on a machine that has the memory.
    pub max_cells: usize,
    /// Where the energy and gradient are evaluated: `cpu`, `gpu` or `auto`. Default
    /// [`Device::Cpu`].
    pub device: Device,
    /// Settings of the GPU path (`[gpu]`: capacities, neighbours), used when it runs (and
    /// validated whatever the device).
    pub gpu: GpuSettings,
}

impl Default for CvtSettings {
    fn default() -> Self {
        CvtSettings {
            cells: 5000,
            seed: 1,
            optimizer: OptimizeSettings::default(),
            voronoi: VoronoiSettings::default(),
            max_cells: 1_000_000,
            device: Device::Cpu,
            gpu: GpuSettings::default(),
        }
    }
}

fn invalid(name: &'static str, value: impl std::fmt::Display, reason: &'static str) -> CvtError {
    CvtError::InvalidSetting { name, value: value.to_string(), reason }
}

fn positive(name: &'static str, x: f64) -> Result<(), CvtError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, x, "must be a positive number"))
    }
}

impl CvtSettings {
    /// These settings for captured frame `frame`: the seed becomes `seed + frame`, so that
    /// frames share no initial sites and each frame's cells depend only on its number.
    pub fn for_frame(&self, frame: i64) -> CvtSettings {
        CvtSettings { seed: self.seed.wrapping_add(frame as u64), ..self.clone() }
    }

    /// Checks every field with a limit, so that bad settings are an error rather than a run
    /// that never ends or runs out of memory. [`crate::tessellate`] calls it first.
    ///
    /// # Errors
    /// [`CvtError::InvalidSetting`] naming the first bad field by its key in the serde form
    /// (`cells`, `optimizer.iterations`, `gpu.neighbors`).
    pub fn validate(&self) -> Result<(), CvtError> {
        if !(MIN_CELLS..=MAX_CELLS_LIMIT).contains(&self.max_cells) {
            return Err(invalid("max_cells", self.max_cells, "must be between 10 and 100 000 000"));
        }
        if !(MIN_CELLS..=self.max_cells).contains(&self.cells) {
            return Err(invalid(
                "cells",
                self.cells,
                "must be between 10 and max_cells (default 1 000 000; a CVT needs about 7 KB of \
                 memory per cell)",
            ));
        }
        self.optimizer.validate()?;
        self.voronoi.validate()?;
        self.gpu.validate()
    }
}

impl Walk for CvtSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        count_of(v, "cells", &mut self.cells, 10..=200_000);
        count_of(v, "seed", &mut self.seed, 0..=1000);
        table(v, "optimizer", &mut self.optimizer);
        table(v, "voronoi", &mut self.voronoi);
        count_of(v, "max_cells", &mut self.max_cells, 10..=MAX_CELLS_LIMIT as u64);
        choice_of(
            v,
            "device",
            &mut self.device,
            &[("cpu", Device::Cpu), ("gpu", Device::Gpu), ("auto", Device::Auto)],
        );
        table(v, "gpu", &mut self.gpu);
    }
}

/// How the sites are moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// L-BFGS on the CVT energy (the paper's choice, fast convergence), written `lbfgs`.
    #[default]
    Lbfgs,
    /// Lloyd's relaxation: every site moves to its cell's centroid, written `lloyd`.
    Lloyd,
}

/// Optimiser settings (the `[optimizer]` table of [`CvtSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimizeSettings {
    /// L-BFGS or Lloyd. Default L-BFGS.
    pub method: Method,
    /// Number of iterations (accepted steps), 0 to [`MAX_ITERATIONS`]. Default 10.
    pub iterations: usize,
    /// L-BFGS history length (pairs kept), 0 to 100 (0 keeps one pair, as 1). Default 7.
    pub history: usize,
    /// Stop early when the gradient norm falls below this fraction of its first value,
    /// dimensionless, at least 0. Default 0 (never stop early).
    pub relative_tolerance: f64,
    /// Stop once converged: when the energy fell by less than this fraction of itself over
    /// the last [`STALL_WINDOW`] iterations, dimensionless, 0 to 0.01. Default 1e-7: a run
    /// far longer than needed stops where more iterations would not change the energy's
    /// first six digits (on the runner, 5000 cells still gain 1e-5 per 10 iterations at
    /// iteration 400, so 10 or 50 iterations never stop early); 0 never stops.
    pub stall_tolerance: f64,
}

/// The iterations over which [`OptimizeSettings::stall_tolerance`] measures progress.
pub const STALL_WINDOW: usize = 10;

impl Default for OptimizeSettings {
    fn default() -> Self {
        OptimizeSettings {
            method: Method::Lbfgs,
            iterations: 10,
            history: 7,
            relative_tolerance: 0.0,
            stall_tolerance: 1e-7,
        }
    }
}

impl OptimizeSettings {
    /// Checks every field; [`crate::optimize()`] calls it first.
    ///
    /// # Errors
    /// [`CvtError::InvalidSetting`] naming the field by its key in [`CvtSettings`]' form
    /// (`optimizer.iterations`).
    pub fn validate(&self) -> Result<(), CvtError> {
        if self.iterations > MAX_ITERATIONS {
            return Err(invalid("optimizer.iterations", self.iterations, "must be at most 1000"));
        }
        if self.history > 100 {
            return Err(invalid("optimizer.history", self.history, "must be at most 100"));
        }
        let t = self.relative_tolerance;
        if !(t.is_finite() && t >= 0.0) {
            return Err(invalid("optimizer.relative_tolerance", t, "must be a number >= 0"));
        }
        let t = self.stall_tolerance;
        if !(0.0..=0.01).contains(&t) {
            return Err(invalid("optimizer.stall_tolerance", t, "must be between 0 and 0.01"));
        }
        Ok(())
    }
}

impl Walk for OptimizeSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        choice_of(
            v,
            "method",
            &mut self.method,
            &[("lbfgs", Method::Lbfgs), ("lloyd", Method::Lloyd)],
        );
        count_of(v, "iterations", &mut self.iterations, 0..=200);
        count_of(v, "history", &mut self.history, 1..=20);
        v.number("relative_tolerance", &mut self.relative_tolerance, 0.0..=0.1, "");
        v.number("stall_tolerance", &mut self.stall_tolerance, 0.0..=0.01, "");
    }
}

/// Settings of the per-cell computation (the `[voronoi]` table of [`CvtSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoronoiSettings {
    /// Mean number of sites per bucket of the neighbour grid, above 0. Default 8.0: neighbours
    /// are gathered row by row along x, so fewer, fuller buckets cost less than a snug fit.
    pub sites_per_bucket: f64,
    /// Half-size of a cell's first local box, in mean site spacings `(V / n)^(1/3)`, above 0.
    /// Default 1.6. Later evaluations use 1.25 times each cell's previous radius.
    pub initial_box: f64,
}

impl Default for VoronoiSettings {
    fn default() -> Self {
        VoronoiSettings { sites_per_bucket: 8.0, initial_box: 1.6 }
    }
}

impl VoronoiSettings {
    /// Checks both fields (the evaluators check them too).
    ///
    /// # Errors
    /// [`CvtError::InvalidSetting`] naming the field by its key in [`CvtSettings`]' form
    /// (`voronoi.initial_box`).
    pub fn validate(&self) -> Result<(), CvtError> {
        positive("voronoi.sites_per_bucket", self.sites_per_bucket)?;
        positive("voronoi.initial_box", self.initial_box)
    }
}

impl Walk for VoronoiSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("sites_per_bucket", &mut self.sites_per_bucket, 1.0..=32.0, "");
        v.number("initial_box", &mut self.initial_box, 0.5..=4.0, "site spacings");
    }
}

/// Where the energy and gradient are evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Device {
    /// The CPU path (`cpu`): rayon over cells, the same result bit for bit on every machine
    /// and with any thread count. The default.
    #[default]
    Cpu,
    /// The GPU path (`gpu`), on a hardware adapter when there is one, else on a software one
    /// (Mesa lavapipe). An error when there is no adapter at all, or when the crate was built
    /// without its `gpu` feature.
    Gpu,
    /// The GPU path on a hardware adapter (discrete, integrated or virtual) when there is
    /// one, else the CPU path (`auto`). A software adapter is never taken: it runs on the same
    /// cores as the CPU path, which is faster there.
    Auto,
}

impl Device {
    /// Parses `cpu`, `gpu` or `auto` (as the command line and the scene file write them).
    pub fn from_name(name: &str) -> Option<Device> {
        match name {
            "cpu" => Some(Device::Cpu),
            "gpu" => Some(Device::Gpu),
            "auto" => Some(Device::Auto),
            _ => None,
        }
    }

    /// `cpu`, `gpu` or `auto`.
    pub fn name(self) -> &'static str {
        match self {
            Device::Cpu => "cpu",
            Device::Gpu => "gpu",
            Device::Auto => "auto",
        }
    }
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Most neighbours the GPU kernel gathers per site (its array capacity).
pub const GPU_MAX_NEIGHBORS: usize = 64;
/// Most planes a GPU cell holds, the six box planes included (its array capacity).
pub const GPU_MAX_PLANES: usize = 72;
/// Most vertices a GPU cell holds (its array capacity).
pub const GPU_MAX_VERTICES: usize = 144;

/// Settings of the GPU path (used only when it runs; the `[gpu]` table of [`CvtSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpuSettings {
    /// Nearest neighbours gathered per site, 1 to [`GPU_MAX_NEIGHBORS`]. A cell whose
    /// security radius is not reached within them is recomputed on the CPU. Default 64:
    /// with 40, a fifth of the cells of random sites run out (their cells are larger and
    /// more irregular than optimised ones, which need about 17).
    pub neighbors: usize,
    /// Most planes a cell may hold on the GPU, 6 to [`GPU_MAX_PLANES`]; cells needing more
    /// are recomputed on the CPU. Default [`GPU_MAX_PLANES`].
    pub max_planes: usize,
    /// Most vertices a cell may hold on the GPU, 8 to [`GPU_MAX_VERTICES`]; cells needing
    /// more are recomputed on the CPU. Default [`GPU_MAX_VERTICES`].
    pub max_vertices: usize,
    /// Most rings of buckets searched around a site's own bucket for its neighbours, at most
    /// 64. Default 4.
    pub max_rings: usize,
    /// Mean number of sites per bucket of the GPU's neighbour grid, above 0. Default 1.0.
    pub sites_per_bucket: f64,
    /// Most sites per dispatch (the sites are dispatched in chunks of this many), or 0 for as
    /// many as the device's buffer and workgroup limits allow. A lower figure keeps each
    /// dispatch short on a GPU that also drives a display (drivers reset long ones).
    /// Default 0.
    pub chunk_sites: usize,
}

impl Default for GpuSettings {
    fn default() -> Self {
        GpuSettings {
            neighbors: GPU_MAX_NEIGHBORS,
            max_planes: GPU_MAX_PLANES,
            max_vertices: GPU_MAX_VERTICES,
            max_rings: 4,
            sites_per_bucket: 1.0,
            chunk_sites: 0,
        }
    }
}

impl GpuSettings {
    /// Checks every capacity against the kernel's (the GPU evaluator checks them too).
    ///
    /// # Errors
    /// [`CvtError::InvalidSetting`] naming the field by its key in [`CvtSettings`]' form
    /// (`gpu.neighbors`).
    pub fn validate(&self) -> Result<(), CvtError> {
        if !(1..=GPU_MAX_NEIGHBORS).contains(&self.neighbors) {
            return Err(invalid("gpu.neighbors", self.neighbors, "must be in 1..=64"));
        }
        if !(6..=GPU_MAX_PLANES).contains(&self.max_planes) {
            return Err(invalid("gpu.max_planes", self.max_planes, "must be in 6..=72"));
        }
        if !(8..=GPU_MAX_VERTICES).contains(&self.max_vertices) {
            return Err(invalid("gpu.max_vertices", self.max_vertices, "must be in 8..=144"));
        }
        if self.max_rings > 64 {
            return Err(invalid("gpu.max_rings", self.max_rings, "must be at most 64"));
        }
        positive("gpu.sites_per_bucket", self.sites_per_bucket)
    }
}

impl Walk for GpuSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        count_of(v, "neighbors", &mut self.neighbors, 1..=GPU_MAX_NEIGHBORS as u64);
        count_of(v, "max_planes", &mut self.max_planes, 6..=GPU_MAX_PLANES as u64);
        count_of(v, "max_vertices", &mut self.max_vertices, 8..=GPU_MAX_VERTICES as u64);
        count_of(v, "max_rings", &mut self.max_rings, 0..=64);
        v.number("sites_per_bucket", &mut self.sites_per_bucket, 0.25..=8.0, "");
        count_of(v, "chunk_sites", &mut self.chunk_sites, 0..=1_000_000);
    }
}
