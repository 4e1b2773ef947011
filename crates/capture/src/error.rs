//! The error type of the capture studio.

use tessera_core::GeometryError;

/// What went wrong while building a source or capturing it.
///
/// Every variant names the setting, source, frame or element at fault and says how to fix it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// A setting has a value the studio cannot work with. Change that setting.
    #[error("setting `{name}` = {value} is invalid: {reason}")]
    InvalidSetting {
        /// The setting's field name (`points`, `noise`, `fps`, `actor.resolution`, ...).
        name: &'static str,
        /// The value given, printed for the user.
        value: String,
        /// What the value must be.
        reason: &'static str,
    },
    /// No frame to capture: the frame list is empty. Give at least one frame (e.g. `1-126`).
    #[error("the frame list is empty: give at least one frame to capture (e.g. 1-126)")]
    EmptyFrameList,
    /// A `builtin:NAME` source names no built-in motion. Use one of those listed.
    #[error("unknown built-in source `builtin:{name}` (known: {known})")]
    UnknownBuiltin {
        /// The name after `builtin:`.
        name: String,
        /// The built-in names, comma separated.
        known: String,
    },
    /// A source specification cannot be understood. Use `builtin:NAME`, `FILE.glb`,
    /// `FILE.glb#clip` or `FILE.glb#index`.
    #[error("cannot use `{spec}` as a source: {reason}")]
    BadSourceSpec {
        /// The specification as given.
        spec: String,
        /// Why it was refused.
        reason: String,
    },
    /// The source's surface has nothing to sample (no triangle, or zero area) at a frame.
    #[error("source `{source_name}` has no surface to sample at frame {frame} (t = {time} s)")]
    EmptySurface {
        /// The source's name.
        source_name: String,
        /// The frame number.
        frame: i64,
        /// The frame's time, seconds.
        time: f64,
    },
    /// The holes asked for cover (almost) the whole surface, so no point can be drawn. Use
    /// fewer or smaller holes.
    #[error(
        "frame {frame}: {holes} holes of radius {radius} m cover the surface; use fewer or smaller holes"
    )]
    HolesCoverSurface {
        /// The frame number.
        frame: i64,
        /// Number of holes.
        holes: usize,
        /// Their radius, metres.
        radius: f32,
    },
    /// The posed geometry of a source is not valid (non-finite coordinates, bad indices).
    #[error("source `{source_name}` gives invalid geometry at t = {time} s")]
    Geometry {
        /// The source's name.
        source_name: String,
        /// The time asked for, seconds.
        time: f32,
        /// What is wrong, naming the element.
        #[source]
        cause: GeometryError,
    },
    /// A source returned a number of vertices or transforms that does not match its fixed
    /// topology. This is a bug of that source.
    #[error("source `{source_name}` returned {found} {what} at t = {time} s, expected {expected}")]
    VertexCountChanged {
        /// The source's name.
        source_name: String,
        /// What was counted ("positions", "transforms").
        what: &'static str,
        /// The time asked for, seconds.
        time: f32,
        /// The fixed vertex count.
        expected: usize,
        /// What was returned.
        found: usize,
    },
    /// Extracting the procedural actor's surface gave something unusable (for example, a
    /// resolution too coarse for the limbs). Use a finer `actor.resolution`.
    #[error("procedural actor extraction failed at resolution {resolution} m: {reason}")]
    ActorExtraction {
        /// The grid spacing used, metres.
        resolution: f32,
        /// What went wrong.
        reason: String,
    },
    /// A query point (for ground-truth mapping or cell kinematics) is not finite.
    #[error("{what} {index} is not finite ({value})")]
    NonFinitePoint {
        /// What the point is ("query point", "cell point").
        what: &'static str,
        /// Its index in the input.
        index: usize,
        /// Its value, printed for the user.
        value: String,
    },
    /// A frame index is past the end of a ground-truth sequence.
    #[error("frame index {index} is out of range: the sequence has {count} frames")]
    FrameOutOfRange {
        /// The index asked for.
        index: usize,
        /// How many frames there are.
        count: usize,
    },
    /// Reading a source file failed (missing file, broken glTF, unknown clip, ...).
    #[error("cannot read source `{spec}`")]
    Io {
        /// The source specification (file and clip) as given.
        spec: String,
        /// What went wrong while reading it, naming the file (boxed: it is large).
        #[source]
        cause: Box<tessera_io::IoError>,
    },
    /// Frames asked for lie outside the times the source is defined at (a capture longer than
    /// its mesh sequence). Capture only the frames the source holds.
    #[error(
        "source `{source_name}` holds frames {first} to {last}, but frames {frames} are asked for; capture only those it holds"
    )]
    FramesOutsideSource {
        /// The source's name.
        source_name: String,
        /// The frames outside (the first few), printed for the user.
        frames: String,
        /// The first frame the source holds.
        first: i64,
        /// The last frame the source holds.
        last: i64,
    },
    /// A file of a fixed-topology mesh sequence cannot be used: unreadable, or its vertices or
    /// triangles differ from the first file's. Fix or remove that file.
    #[error("mesh sequence `{sequence}`, frame {frame} ({}): {reason}", file.display())]
    SequenceFrame {
        /// The sequence's pattern.
        sequence: String,
        /// The file at fault.
        file: std::path::PathBuf,
        /// Its frame number.
        frame: i64,
        /// What is wrong with it.
        reason: String,
    },
    /// The thread pool for parallel work could not be built.
    #[error("cannot build a thread pool: {0}")]
    ThreadPool(String),
}

impl CaptureError {
    /// Whether the error says the input (a setting, a source, a file) is at fault, so that
    /// retrying without changing it cannot help. The CLI maps this to its "bad input" exit
    /// code.
    pub fn is_bad_input(&self) -> bool {
        match self {
            CaptureError::Io { cause, .. } => cause.is_bad_input(),
            CaptureError::ThreadPool(_) | CaptureError::VertexCountChanged { .. } => false,
            _ => true,
        }
    }
}

/// Checks that `value` is finite and at least `min` (or strictly above it when `strict`).
pub(crate) fn check_number(
    name: &'static str,
    value: f64,
    min: f64,
    strict: bool,
    reason: &'static str,
) -> Result<(), CaptureError> {
    let ok = value.is_finite() && if strict { value > min } else { value >= min };
    if ok {
        Ok(())
    } else {
        Err(CaptureError::InvalidSetting { name, value: format!("{value}"), reason })
    }
}
