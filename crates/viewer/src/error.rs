//! The error type of the viewer and its renderer.

use std::path::PathBuf;

/// What went wrong while finding a GPU, preparing a scene, drawing or saving an image.
///
/// Every variant says what was wrong and where (the element, index or file), and its docs
/// say how to fix it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewerError {
    /// No graphics adapter could be opened. On a machine without a GPU, install Mesa's
    /// software Vulkan driver (`apt-get install mesa-vulkan-drivers libvulkan1`, which gives
    /// the `llvmpipe` / lavapipe adapter) or point `WGPU_BACKEND` at a backend that exists.
    #[error(
        "no graphics adapter found (backends {backends}; adapters seen: {seen:?}); install \
         mesa-vulkan-drivers for a software Vulkan adapter"
    )]
    NoAdapter {
        /// The backends that were searched.
        backends: String,
        /// Adapters that were enumerated but not usable (name and backend), if any.
        seen: Vec<String>,
    },
    /// The adapter refused to open a device (missing features or limits).
    #[error("adapter {adapter} could not open a device: {reason}")]
    RequestDevice {
        /// The adapter's name.
        adapter: String,
        /// What wgpu said.
        reason: String,
    },
    /// A per-body or per-cell array does not have one entry per element. Pass an empty slice
    /// to use the default, or exactly one entry per body (cell).
    #[error("{what} has {found} entries but {expected} were expected")]
    LengthMismatch {
        /// Which array (`"frame.states"`, `"patch ids"`, ...).
        what: &'static str,
        /// How many were expected.
        expected: usize,
        /// How many there are.
        found: usize,
    },
    /// A body refers to a template cell that the renderer does not hold. Upload the matching
    /// tessellation with `Renderer::set_tessellation`, or fix `body_cell`.
    #[error("body {body} uses cell {cell} but the tessellation has {cell_count} cells")]
    CellOutOfRange {
        /// The body index.
        body: usize,
        /// The cell it names.
        cell: u32,
        /// Cells in the uploaded tessellation.
        cell_count: usize,
    },
    /// So many bodies share one template cell that the per-frame slot table (layers times
    /// cells, 48 bytes each) exceeds the device's storage-buffer limit. Draw fewer copies, or
    /// give copies of a few cells a tessellation of their own.
    #[error(
        "{layers} bodies share one cell: {layers} layers of {cells} cells need {bytes} bytes of \
         slots, over the device limit of {limit}"
    )]
    TooManyLayers {
        /// The most bodies that share one cell.
        layers: u32,
        /// Cells in the tessellation.
        cells: usize,
        /// Bytes the slot table would take.
        bytes: u64,
        /// The device's largest storage-buffer binding, bytes.
        limit: u64,
    },
    /// A cell polyhedron cannot be drawn: a face names a vertex the cell does not have, or a
    /// coordinate is not finite. Repair the tessellation (its `validate` method helps).
    #[error("cell {cell}, face {face}: {reason}")]
    BadPolyhedron {
        /// The cell index.
        cell: usize,
        /// The face index within the cell.
        face: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A colour mode needs per-cell or per-body data that was not given. Fill the named field
    /// of `ColorInputs`, or choose another mode.
    #[error("colour mode {mode} needs {what}, which is empty")]
    MissingColorData {
        /// The colour mode.
        mode: &'static str,
        /// The missing input.
        what: &'static str,
    },
    /// The render target has a zero or too large size. Use 1 to `max` pixels per side.
    #[error("render target of {width}x{height} pixels is not allowed (1 to {max} per side)")]
    BadTargetSize {
        /// Requested width, pixels.
        width: u32,
        /// Requested height, pixels.
        height: u32,
        /// The device's largest 2D texture side.
        max: u32,
    },
    /// The target texture's format differs from the one the renderer was built for. Build the
    /// renderer with the target's format (`Renderer::new(device, queue, format)`).
    #[error("target format {found} differs from the renderer's format {expected}")]
    FormatMismatch {
        /// The renderer's colour format.
        expected: String,
        /// The target's format.
        found: String,
    },
    /// The colour format cannot be rendered to or read back. Use an 8-bit RGBA or BGRA
    /// format (`Rgba8UnormSrgb` is the usual one).
    #[error("texture format {format} is not supported here: {reason}")]
    UnsupportedFormat {
        /// The format.
        format: String,
        /// Why not.
        reason: &'static str,
    },
    /// Copying the rendered image back to CPU memory failed (device lost or out of memory).
    #[error("reading the rendered image back failed: {reason}")]
    ReadBack {
        /// What wgpu said.
        reason: String,
    },
    /// Writing or reading an image file failed. Check that the folder exists and is writable.
    #[error("image file {path}: {source}")]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
    /// The window could not be opened (no display, or no adapter that can present to it).
    #[error("the viewer window failed: {reason}")]
    Window {
        /// What eframe said.
        reason: String,
    },
    /// The simulation or an effect refused its settings or failed while stepping. The
    /// message names the setting or body; change that setting (or switch the effect off).
    #[error("the simulation failed: {reason}")]
    Simulation {
        /// What the simulation or the effect said.
        reason: String,
    },
    /// A scene file, tessellation or track file could not be read, or says something the
    /// viewer does not understand. Fix the named file (or the named key of it).
    #[error("scene {path}: {reason}")]
    Scene {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The pipeline refused a pipeline scene file or failed while running it (capture, CVT,
    /// tracking, simulation, export), or was stopped. A bad scene file's message names the
    /// file, the line and the key: fix that key.
    #[error("pipeline: {source}")]
    Pipeline {
        /// What the pipeline said.
        #[from]
        source: tessera_pipeline::PipelineError,
    },
    /// Writing a file failed. Check that the folder exists and is writable.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

impl ViewerError {
    /// Whether the error blames what the viewer was given (a scene, a file, a setting, a
    /// frame) rather than the machine (no adapter, a device or disk failure): retrying with
    /// the same input will not help.
    pub fn is_bad_input(&self) -> bool {
        if let ViewerError::Pipeline { source } = self {
            return source.is_bad_input();
        }
        matches!(
            self,
            ViewerError::LengthMismatch { .. }
                | ViewerError::CellOutOfRange { .. }
                | ViewerError::TooManyLayers { .. }
                | ViewerError::BadPolyhedron { .. }
                | ViewerError::MissingColorData { .. }
                | ViewerError::BadTargetSize { .. }
                | ViewerError::Simulation { .. }
                | ViewerError::Scene { .. }
        )
    }
}
