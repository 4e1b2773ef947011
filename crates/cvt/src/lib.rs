//! Clipped centroidal Voronoi tessellation (CVT) of a volume given by a closed mesh or an
//! oriented point cloud: the volumetric decomposition stage of tessera (Allain et al. 2016,
//! section 4).
//!
//! A [`Shape`] is a closed surface with fast inside tests and distances. [`tessellate()`]
//! places random sites inside it, moves them by L-BFGS (or Lloyd) on the CVT energy
//! `E = Σ_i ∫_{Ω_i} |x - x_i|^2` over the cells `Ω_i` of the Voronoi diagram restricted to
//! the shape, and writes every cell as a convex polyhedron with its volume, centroid,
//! neighbours (with the shared facet's area), boundary flag and depth. Where only the sites
//! and their cells' centroids and depths are wanted (a captured frame's observations for
//! tracking), [`cvt_sites_with`] reads them from the optimisation's last evaluation and
//! skips the output pass.
//!
//! Each cell is computed on its own from its nearest neighbours (Ray et al., "Meshless
//! Voronoi on the GPU", 2018), with no global Delaunay and no tetrahedral mesh; boundary
//! cells are restricted to the shape exactly by clipping the surface triangles near them and
//! integrating over the boundary of the restricted cell (divergence theorem), so energy and
//! gradient are exact for the restricted diagram. The per-cell kernel ([`cell`]) uses fixed
//! arrays only, and the optimiser drives any [`Evaluator`].
//!
//! With the `gpu` cargo feature, [`CvtSettings::device`] ([`Device`]) can move the energy and
//! gradient to a wgpu compute pass (module `gpu`): interior cells are clipped on the GPU in f32
//! (matching the CPU to about 1e-6 relative), cells meeting the surface and cells the kernel
//! flags (capacity, security radius) are computed by the CPU kernel, and the output
//! tessellation is built from the final sites by the CPU code whatever the device.
//! `Device::Auto` falls back to the CPU without a hardware adapter; `Device::Gpu` without any
//! adapter is [`CvtError::GpuUnavailable`].
//!
//! ```
//! use tessera_cvt::{CvtSettings, Shape, ShapeSettings, primitives, tessellate};
//!
//! let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default())?;
//! let mut settings = CvtSettings { cells: 200, ..Default::default() };
//! settings.optimizer.iterations = 5;
//! let result = tessellate(&shape, &settings)?;
//! let t = &result.tessellation;
//! assert_eq!(t.len(), 200);
//! assert!((t.total_volume() - 1.0).abs() < 1e-9);
//! assert!(t.adjacency.is_symmetric());
//! // The energy went down at every iteration.
//! assert!(result.history.windows(2).all(|w| w[1].energy <= w[0].energy));
//! # Ok::<(), tessera_cvt::CvtError>(())
//! ```
#![warn(missing_docs)]

pub mod baseline;
pub mod bvh;
pub mod cell;
pub mod cloud;
pub mod device;
pub mod error;
pub mod evaluate;
pub mod frame;
pub mod geom;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod hull;
pub mod metrics;
pub mod optimize;
pub mod primitives;
mod restrict;
pub mod settings;
pub mod shape;
mod sitegrid;
pub mod tessellate;

pub use cloud::{CloudReport, CloudShapeSettings, check_cells_for_cloud};
pub use error::CvtError;
pub use evaluate::{CpuEvaluator, EvalStats, Evaluation, Evaluator};
pub use frame::{
    FrameCells, FrameProfile, FrameSites, FrameSurface, sites_of_surface, tessellate_surface,
};
pub use optimize::{IterationReport, optimize};
pub use settings::{
    CvtSettings, Device, GPU_MAX_NEIGHBORS, GPU_MAX_PLANES, GPU_MAX_VERTICES, GpuSettings, Method,
    OptimizeSettings, STALL_WINDOW, VoronoiSettings,
};
pub use shape::{Shape, ShapeReport, ShapeSettings};
pub use tessellate::{
    CvtPhases, CvtResult, CvtSites, OutputStats, clipped_voronoi, cvt_sites_with, random_sites,
    tessellate, tessellate_with,
};
