//! The error of every exporter.

use std::path::PathBuf;

/// What went wrong while exporting a recording.
///
/// Input errors (the recording does not fit the tessellation, a pose is not finite, ...) name
/// the element at fault; file errors name the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// Reading or writing a file failed. Check that the folder exists, is writable and the
    /// disk is not full.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The EXR encoder failed on a texture.
    #[error("cannot write the EXR texture {path}: {source}")]
    Exr {
        /// The texture file.
        path: PathBuf,
        /// What the encoder said.
        source: exr::error::Error,
    },
    /// A JSON document could not be serialised (this points at a bug: report it).
    #[error("cannot serialise the JSON of {what}: {source}")]
    Json {
        /// Which document ("glTF", "VAT data").
        what: &'static str,
        /// What serde_json said.
        source: serde_json::Error,
    },
    /// There is nothing to export: the recording has no body or no frame.
    #[error("the recording has {bodies} bodies and {frames} frames: nothing to export")]
    EmptyRecording {
        /// Number of bodies.
        bodies: usize,
        /// Number of frames.
        frames: usize,
    },
    /// A frame-major array of the recording does not have one entry per body and frame.
    /// The recording is corrupt: record it again.
    #[error(
        "the recording's {what} hold {found} entries, but {bodies} bodies x {frames} frames \
         need {expected}"
    )]
    RecordingLength {
        /// Which array ("poses", "states").
        what: &'static str,
        /// Number of bodies.
        bodies: usize,
        /// Number of frames.
        frames: usize,
        /// Entries expected.
        expected: usize,
        /// Entries found.
        found: usize,
    },
    /// A body refers to a template cell the tessellation does not have. The recording was
    /// made with another tessellation: export it with the one it was simulated on.
    #[error("body {body} uses cell {cell}, but the tessellation has {cell_count} cells")]
    CellOutOfRange {
        /// The body.
        body: usize,
        /// The cell it names.
        cell: u32,
        /// Cells in the tessellation.
        cell_count: usize,
    },
    /// The tessellation's own arrays disagree (corrupt polyhedra rows, a centroid missing,
    /// a face corner past the cell's vertices, a non-finite vertex).
    #[error("cell {cell} of the tessellation is malformed: {reason}")]
    BadCell {
        /// The cell.
        cell: usize,
        /// What is wrong.
        reason: String,
    },
    /// A morph's shape cannot be built (a cell of either performance spans no volume).
    #[error("morph entry {entry} cannot be shaped: {reason}")]
    BadMorph {
        /// The entry of the morph's schedule.
        entry: usize,
        /// What is wrong.
        reason: String,
    },
    /// A recorded pose is NaN or infinite. The simulation blew up at that frame: fix the
    /// simulation settings or export a frame range before it.
    #[error("body {body} has a non-finite pose at frame {frame} ({value})")]
    NonFinitePose {
        /// The body.
        body: usize,
        /// The frame number (as the stamps name it).
        frame: i64,
        /// The pose, printed.
        value: String,
    },
    /// Frame times must increase strictly (animation formats key on them).
    #[error("frame {frame} is at {time} s, not after the previous frame at {previous} s")]
    TimeNotIncreasing {
        /// The frame number.
        frame: i64,
        /// Its time, seconds.
        time: f64,
        /// The previous frame's time, seconds.
        previous: f64,
    },
    /// A frame time is NaN, infinite or (for glTF, whose keys start at 0) negative.
    #[error("frame {frame} has the time {time} s, which {format} cannot key")]
    BadTime {
        /// The frame number.
        frame: i64,
        /// Its time, seconds.
        time: f64,
        /// The format that refuses it.
        format: &'static str,
    },
    /// The frame rate is not a positive finite number.
    #[error("the recording's frame rate {fps} is not a positive number of frames per second")]
    BadFps {
        /// The rate found.
        fps: f64,
    },
    /// The frame range selects no recorded frame.
    #[error(
        "the frame range {first:?}-{last:?} selects none of the recorded frames \
         ({recorded_first}-{recorded_last})"
    )]
    NoFramesSelected {
        /// First frame asked for.
        first: Option<i64>,
        /// Last frame asked for.
        last: Option<i64>,
        /// First recorded frame number.
        recorded_first: i64,
        /// Last recorded frame number.
        recorded_last: i64,
    },
    /// The per-body attributes do not have one entry per body.
    #[error("the per-body {what} hold {found} entries but the recording has {bodies} bodies")]
    AttributeLength {
        /// Which attribute ("colors").
        what: &'static str,
        /// Entries found.
        found: usize,
        /// Bodies in the recording.
        bodies: usize,
    },
    /// A setting is out of range.
    #[error("setting {name} = {value} is invalid: {reason}")]
    BadSetting {
        /// The setting's field name.
        name: &'static str,
        /// Its value, printed.
        value: String,
        /// Why it is refused and what is allowed.
        reason: &'static str,
    },
    /// The output would exceed a limit of the format (a GLB is at most 4 GiB, a texture at
    /// most the configured width times the height).
    #[error("{what} would be {size}, past the limit of {limit} of the format")]
    TooLarge {
        /// What is too large.
        what: &'static str,
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
}

impl ExportError {
    /// Wraps an I/O error with the file it concerns.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> ExportError {
        ExportError::Io { path: path.into(), source }
    }
}
