//! The wgpu compute path of the CVT energy and gradient (`gpu` cargo feature).
//!
//! What runs where:
//! - **CPU**: checking and bucketing the sites (a uniform grid built by a counting sort and
//!   uploaded), predicting which cells meet the surface (from the shape's voxel labels within
//!   each site's expected radius), computing those cells with the CPU kernel (clipping and
//!   exact restriction to the shape) while the GPU runs, recomputing every cell the GPU
//!   flags, and summing in site order.
//! - **GPU** (`cells.wgsl`, one invocation per site): the `k` nearest neighbours from the
//!   grid, then the cell clipped from a cube by their bisector planes in order of distance
//!   until the security radius, and its volume, first and second moments about the site.
//!
//! Capacities are fixed arrays per invocation: [`crate::GPU_MAX_NEIGHBORS`] neighbours,
//! [`crate::GPU_MAX_PLANES`] planes and [`crate::GPU_MAX_VERTICES`] vertices (lower runtime
//! capacities come from [`crate::GpuSettings`]). A cell that overflows them, that does not
//! reach its security radius within its neighbours, whose cut becomes inconsistent in f32,
//! or whose bounds meet voxels not inside the shape is recomputed on the CPU
//! ([`GpuStats`] counts each kind), so the result never silently depends on the GPU's
//! limits. Buffers are sized from the device's limits; sites beyond one buffer's worth of
//! neighbour lists are dispatched in chunks.
//!
//! Adapters: [`GpuContext::shared`] opens one per process. `Device::Gpu` takes a hardware
//! adapter when there is one, else a software one (Mesa lavapipe); `Device::Auto` takes only
//! hardware adapters and otherwise uses the CPU path.
//!
//! ```no_run
//! use tessera_cvt::gpu::{AdapterChoice, GpuContext, GpuEvaluator};
//! use tessera_cvt::{Evaluation, Evaluator, GpuSettings, Shape, ShapeSettings, VoronoiSettings};
//! use tessera_cvt::{primitives, random_sites};
//!
//! let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default())?;
//! let sites = random_sites(&shape, 2000, 1)?;
//! let context = GpuContext::shared(AdapterChoice::PreferHardware)?;
//! let mut gpu =
//!     GpuEvaluator::new(context, &shape, &VoronoiSettings::default(), &GpuSettings::default())?;
//! let mut eval = Evaluation::default();
//! gpu.evaluate(&sites, &mut eval)?;
//! assert!((eval.volumes.iter().sum::<f64>() - 1.0).abs() < 1e-5);
//! println!("{} of 2000 cells on the GPU", gpu.stats.gpu_cells);
//! # Ok::<(), tessera_cvt::CvtError>(())
//! ```

mod context;
mod evaluator;

pub use context::{ALLOW_NO_GPU_ENV, AdapterChoice, GpuContext, no_gpu_allowed};
pub use evaluator::{CellStatus, GpuEvaluator, GpuStats};

// Plane and vertex indices are packed in bytes on the GPU.
const _: () = assert!(
    crate::settings::GPU_MAX_PLANES <= 255 && crate::settings::GPU_MAX_VERTICES <= 255,
    "plane and vertex indices must fit a byte"
);

#[cfg(test)]
mod tests {
    use crate::settings::{GPU_MAX_NEIGHBORS, GPU_MAX_PLANES, GPU_MAX_VERTICES};

    /// The host's capacities are the shader's array sizes.
    #[test]
    fn capacities_match_the_shader() {
        let source = super::context::SHADER;
        for (name, value) in
            [("K_MAX", GPU_MAX_NEIGHBORS), ("P_MAX", GPU_MAX_PLANES), ("V_MAX", GPU_MAX_VERTICES)]
        {
            let line = format!("const {name}: u32 = {value}u;");
            assert!(source.contains(&line), "cells.wgsl lacks `{line}`");
        }
    }
}
