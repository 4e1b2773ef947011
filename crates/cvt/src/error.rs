//! The one error type of this crate.

use tessera_core::GeometryError;

/// What went wrong while building a shape or a tessellation.
///
/// Every variant names the element at fault and says how to fix the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CvtError {
    /// The input geometry is malformed (non-finite coordinates, indices out of range,
    /// mismatched attribute lengths). Repair the element named in the inner error.
    #[error("invalid input geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// There is nothing to work on: an empty mesh or cloud.
    #[error("{what} is empty: a shape needs at least one closed surface")]
    Empty {
        /// What was empty ("mesh", "point cloud").
        what: &'static str,
    },
    /// The mesh has holes: an edge is used by one triangle only. Close the holes (or merge
    /// duplicated vertices, e.g. with `TriMesh::merge_by_position`, when the file splits
    /// vertices along UV seams).
    #[error(
        "the mesh is open: {count} boundary edge(s), for example the edge between vertices {} and {}; close the holes or merge duplicated vertices",
        edge[0], edge[1]
    )]
    OpenMesh {
        /// How many edges are used by one triangle only.
        count: usize,
        /// One such edge (vertex indices).
        edge: [u32; 2],
    },
    /// An edge is shared by three or more triangles, so the surface does not bound a volume
    /// unambiguously. Split the non-manifold edge or remove the extra triangles.
    #[error(
        "the mesh is not manifold: {count} edge(s) are shared by three or more triangles, for example the edge between vertices {} and {}",
        edge[0], edge[1]
    )]
    NonManifoldMesh {
        /// How many edges are used by three or more triangles.
        count: usize,
        /// One such edge (vertex indices).
        edge: [u32; 2],
    },
    /// The triangles of a connected piece cannot be wound consistently (a one-sided surface,
    /// or one that touches itself). Repair the piece holding this triangle.
    #[error(
        "the mesh is not orientable: triangle {triangle} cannot be wound consistently with its neighbours"
    )]
    NonOrientable {
        /// A triangle where the conflict was found.
        triangle: usize,
    },
    /// The surface encloses no volume (all triangles in a plane, or every triangle degenerate).
    #[error(
        "the surface encloses no volume (|volume| = {volume:e} m^3 for a bounding box of {box_volume:e} m^3)"
    )]
    ZeroVolume {
        /// The enclosed volume found, cubic metres.
        volume: f64,
        /// The volume of the bounding box, cubic metres.
        box_volume: f64,
    },
    /// The point cloud has too few points to fit a surface.
    #[error("the point cloud has {points} point(s); at least {needed} are needed to fit a surface")]
    TooFewPoints {
        /// How many points the cloud has.
        points: usize,
        /// How many are needed.
        needed: usize,
    },
    /// The number of cells asked for cannot be placed: zero cells, more cells than the input
    /// resolves (points of a cloud) or than the limit of the settings.
    #[error("cannot place {requested} cells: {reason} (at most {max})")]
    TooManyCells {
        /// The number of cells asked for.
        requested: usize,
        /// The most that can be placed.
        max: usize,
        /// Why.
        reason: &'static str,
    },
    /// Random sites could not be placed inside the shape: the shape fills too little of its
    /// bounding box (or its inside test finds nothing inside). Check that the surface is closed
    /// and not inside out around a thin sheet.
    #[error(
        "only {placed} of {requested} sites could be placed inside the shape after {tries} tries"
    )]
    SitePlacement {
        /// Sites placed before giving up.
        placed: usize,
        /// Sites asked for.
        requested: usize,
        /// Random points tried.
        tries: u64,
    },
    /// A site given by the caller is not a finite point.
    #[error("site {index} is not finite ({value})")]
    NonFiniteSite {
        /// Its index.
        index: usize,
        /// The value, printed for the user.
        value: String,
    },
    /// A setting is out of its valid range. Change that setting.
    #[error("setting `{name}` = {value} is invalid: {reason}")]
    InvalidSetting {
        /// The field, by its key in the serde form of [`crate::CvtSettings`] (`cells`,
        /// `optimizer.iterations`, `gpu.neighbors`), or of the shape settings.
        name: &'static str,
        /// Its value, printed.
        value: String,
        /// The valid range.
        reason: &'static str,
    },
    /// Building the surface of a point cloud failed (see the inner message).
    #[error("surface reconstruction failed: {0}")]
    Surface(String),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(String),
    /// The GPU device was asked for but cannot run here: no adapter was found, or the crate
    /// was built without its `gpu` feature. Install a GPU driver or a Vulkan one (Mesa's
    /// lavapipe, `mesa-vulkan-drivers`), build with the feature, or use the CPU device.
    #[error("no GPU for the CVT: {reason}; use the CPU device (--device cpu) instead")]
    GpuUnavailable {
        /// Why, with the adapters that were seen.
        reason: String,
    },
    /// The GPU failed while evaluating: the device would not open or was lost, memory ran
    /// out, or the problem exceeds the device's limits (see the reason). Use fewer cells or
    /// the CPU device.
    #[error("GPU {stage}: {reason}")]
    Gpu {
        /// What was being done ("opening the device", "reading back", ...).
        stage: &'static str,
        /// What wgpu or the limits said.
        reason: String,
    },
}

impl CvtError {
    /// Whether the error blames the input (a file, a setting), so that retrying will not help.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            CvtError::ThreadPool(_) | CvtError::GpuUnavailable { .. } | CvtError::Gpu { .. }
        )
    }
}
