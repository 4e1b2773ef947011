//! The one error type of every reader and writer in this crate.

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Where in a file something went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Location {
    /// A line of a text file (1-based).
    Line(usize),
    /// A byte offset into a binary file (0-based, from the start of the file).
    Byte(u64),
    /// The place is not known (for example an error found after parsing).
    Unknown,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(l) => write!(f, "line {l}"),
            Location::Byte(b) => write!(f, "byte {b}"),
            Location::Unknown => write!(f, "unknown position"),
        }
    }
}

/// Everything that can go wrong reading or writing a file.
///
/// Every variant names the file (`path`, which is the name given to a `*_from_bytes` or
/// `from_slice` function when there is no file) and, where it applies, the line (text files),
/// byte offset (binary files) or element index. [`IoError::is_bad_input`] tells the input's
/// fault (a wrong path, a broken file) from the system's (a full disk).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file could not be opened or read. Check that the path exists and is readable.
    #[error("cannot read {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be created or written. Check free space and permissions.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The path is not a regular file (a directory, a FIFO, a device such as `/dev/zero`, a
    /// socket): readers only read regular files, whose end they can know. Give the path of a
    /// file.
    #[error("{}: not a regular file ({kind}); give the path of a file", path.display())]
    NotAFile {
        /// The path.
        path: PathBuf,
        /// What it is instead ("a directory", "a FIFO", "a character device", ...).
        kind: &'static str,
    },
    /// The file's extension names no format this crate reads or writes. Rename the file or
    /// convert it to PLY, OBJ, OFF, glTF or GLB.
    #[error(
        "{}: unsupported file type {} (expected {expected})",
        path.display(),
        excerpt(extension)
    )]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// Its extension (empty when it has none).
        extension: String,
        /// The extensions that would work here.
        expected: &'static str,
    },
    /// The header (PLY, OFF) is not well formed. The message says what was expected.
    #[error("{}: malformed header at {location}: {message}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// The header line.
        location: Location,
        /// What is wrong.
        message: String,
    },
    /// A PLY property has a type that is not one of char, uchar, short, ushort, int, uint,
    /// float, double (or int8 ... float64). Convert the file with a tool that writes standard
    /// PLY.
    #[error(
        "{}: unknown PLY property type {} at {location}",
        path.display(),
        excerpt(type_name)
    )]
    UnknownPropertyType {
        /// The file.
        path: PathBuf,
        /// The header line.
        location: Location,
        /// The type as written in the header.
        type_name: String,
    },
    /// The file ends before the data the header announces; it was probably cut short while
    /// copying or writing. Re-export it.
    #[error(
        "{}: file ends early at {location}: element '{element}' has {found} of the {expected} \
         entries the header announces",
        path.display()
    )]
    ElementCount {
        /// The file.
        path: PathBuf,
        /// The element (PLY element name, or "vertex" / "face" for OFF).
        element: String,
        /// How many the header announces.
        expected: usize,
        /// How many complete entries the file holds.
        found: usize,
        /// Where the data ran out.
        location: Location,
    },
    /// There is data after the last element the header announces: the counts in the header
    /// are too small, or two files were concatenated.
    #[error("{}: unexpected data after the last element at {location}: {message}", path.display())]
    TrailingData {
        /// The file.
        path: PathBuf,
        /// Where the extra data starts.
        location: Location,
        /// What was found.
        message: String,
    },
    /// A value could not be parsed (not a number, out of the property type's range, a list
    /// count that is negative, ...).
    #[error(
        "{}: {location}: element '{element}' {index}, property '{property}': {message}",
        path.display()
    )]
    BadValue {
        /// The file.
        path: PathBuf,
        /// Where the value is.
        location: Location,
        /// The element.
        element: String,
        /// The entry of that element.
        index: usize,
        /// The property (or "count" for a list's length).
        property: String,
        /// What is wrong.
        message: String,
    },
    /// A coordinate is NaN or infinite. Repair or remove that point in the tool that made the
    /// file.
    #[error(
        "{}: {location}: {element} {index} has a non-finite coordinate ({value})",
        path.display()
    )]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Where the value is (best known place).
        location: Location,
        /// What kind of element ("vertex", "normal", ...).
        element: String,
        /// Its index (0-based).
        index: usize,
        /// The offending value, printed.
        value: String,
    },
    /// A face refers to a vertex that does not exist.
    #[error(
        "{}: {location}: face {face} refers to vertex {vertex} but there are only \
         {vertex_count} vertices",
        path.display()
    )]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Where the face is (best known place).
        location: Location,
        /// The face (0-based, as in the file).
        face: usize,
        /// The vertex index it holds.
        vertex: i64,
        /// How many vertices there are.
        vertex_count: usize,
    },
    /// A face has fewer than three corners.
    #[error("{}: {location}: face {face} has {corners} corners (at least 3 needed)", path.display())]
    DegenerateFace {
        /// The file.
        path: PathBuf,
        /// Where the face is (best known place).
        location: Location,
        /// The face (0-based).
        face: usize,
        /// Its number of corners.
        corners: usize,
    },
    /// A required element or property is missing (a PLY without `vertex`, a mesh without
    /// faces, vertices without `x`).
    #[error("{}: missing {what}", path.display())]
    Missing {
        /// The file.
        path: PathBuf,
        /// What was looked for.
        what: String,
    },
    /// The data is well formed but inconsistent (for example a tessellation whose cells do not
    /// cover their vertices, or a PLY to write whose columns disagree with the element count).
    #[error("{}: {message}", path.display())]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The OBJ reader rejected the file.
    #[error("{}: bad OBJ file: {message}", path.display())]
    Obj {
        /// The file.
        path: PathBuf,
        /// What tobj said.
        message: String,
    },
    /// The glTF reader rejected the file, or the asset uses something this crate does not
    /// support (the message says what).
    #[error("{}: bad glTF: {message}", path.display())]
    Gltf {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// No animation clip has this name or index. The message lists the clips there are.
    #[error(
        "{}: no animation clip {}; the clips are: {available}",
        path.display(),
        excerpt(requested)
    )]
    UnknownClip {
        /// The file.
        path: PathBuf,
        /// The name or index asked for.
        requested: String,
        /// The clips, as `index 'name' (duration s)`, or "none".
        available: String,
    },
    /// A frame pattern could not be understood. Use `name.####.ply`, `name.%04d.ply`,
    /// `name.$F4.ply`, a comma-separated list of files, or a directory.
    #[error("bad frame pattern {}: {message}", excerpt(pattern))]
    FramePattern {
        /// The pattern as given.
        pattern: String,
        /// What is wrong.
        message: String,
    },
    /// A frame specification could not be understood. Use `1-240`, `1-240x2`, `1,5,9`, or a
    /// mix such as `1-10,20`.
    #[error("bad frame specification {}: {message}", excerpt(spec))]
    FrameSpec {
        /// The specification as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// A frame specification or a sequence holds no frame.
    #[error("no frames in {}: {message}", excerpt(what))]
    EmptyFrames {
        /// The specification, pattern or directory.
        what: String,
        /// Why it is empty.
        message: String,
    },
}

impl IoError {
    /// Whether the input is at fault (a wrong path, a broken or unsupported file, a bad
    /// pattern) rather than the system (a failing disk, a full disk, an interrupted read).
    /// Command lines use this to choose their exit code.
    pub fn is_bad_input(&self) -> bool {
        use std::io::ErrorKind;
        match self {
            IoError::Read { source, .. } => matches!(
                source.kind(),
                ErrorKind::NotFound
                    | ErrorKind::PermissionDenied
                    | ErrorKind::InvalidInput
                    | ErrorKind::InvalidData
                    | ErrorKind::IsADirectory
                    | ErrorKind::NotADirectory
                    | ErrorKind::UnexpectedEof
                    | ErrorKind::InvalidFilename
            ),
            IoError::Write { .. } => false,
            _ => true,
        }
    }

    /// The file the error is about, when there is one.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            IoError::Read { path, .. }
            | IoError::Write { path, .. }
            | IoError::NotAFile { path, .. }
            | IoError::UnsupportedFormat { path, .. }
            | IoError::Header { path, .. }
            | IoError::UnknownPropertyType { path, .. }
            | IoError::ElementCount { path, .. }
            | IoError::TrailingData { path, .. }
            | IoError::BadValue { path, .. }
            | IoError::NonFinite { path, .. }
            | IoError::IndexOutOfRange { path, .. }
            | IoError::DegenerateFace { path, .. }
            | IoError::Missing { path, .. }
            | IoError::Inconsistent { path, .. }
            | IoError::Obj { path, .. }
            | IoError::Gltf { path, .. }
            | IoError::UnknownClip { path, .. } => Some(path),
            IoError::FramePattern { .. }
            | IoError::FrameSpec { .. }
            | IoError::EmptyFrames { .. } => None,
        }
    }
}

/// Opens a file for reading, naming it in the error, and refuses what is not a regular file:
/// a directory, a FIFO (opening one waits for a writer), a device such as `/dev/zero` (read
/// until memory runs out) or a socket. Every reader of this crate opens files through here.
pub(crate) fn open_regular(path: &Path) -> Result<(File, u64), IoError> {
    let read_err = |source| IoError::Read { path: path.to_path_buf(), source };
    // Checked before opening, so that a FIFO is refused rather than waited on, and again on
    // the open file, in case the path changed in between.
    let check = |meta: &std::fs::Metadata| match file_kind(meta) {
        None => Ok(meta.len()),
        Some(kind) => Err(IoError::NotAFile { path: path.to_path_buf(), kind }),
    };
    check(&std::fs::metadata(path).map_err(read_err)?)?;
    let file = File::open(path).map_err(read_err)?;
    let len = check(&file.metadata().map_err(read_err)?)?;
    Ok((file, len))
}

/// What a path is when it is not a regular file, `None` for a regular file.
fn file_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    let ty = meta.file_type();
    if ty.is_file() {
        return None;
    }
    if ty.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if ty.is_fifo() {
            return Some("a FIFO");
        }
        if ty.is_char_device() {
            return Some("a character device");
        }
        if ty.is_block_device() {
            return Some("a block device");
        }
        if ty.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a file")
}

/// Most characters of the input an error message quotes (after escaping).
pub(crate) const EXCERPT_CHARS: usize = 40;

/// Text from the input as an error message quotes it: see [`excerpt_bytes`].
pub(crate) fn excerpt(text: &str) -> String {
    excerpt_bytes(text.as_bytes())
}

/// Bytes from the input as an error message quotes them: in single quotes, control and other
/// unprintable characters escaped (`\n`, `\u{0}`), bytes that are not UTF-8 as `\xNN` (and
/// the replacement character of a lossy decoding as `\u{fffd}`), and
/// cut after [`EXCERPT_CHARS`] characters with the number of bytes left out, so that garbage
/// or a megabyte-long value gives a short, readable message.
pub(crate) fn excerpt_bytes(bytes: &[u8]) -> String {
    let mut out = String::from("'");
    let (mut shown, mut consumed) = (0, 0);
    for chunk in bytes.utf8_chunks() {
        // U+FFFD is what a lossy decoding put for bytes that were not UTF-8: escaped too.
        let escape = |c: char| match c {
            '\u{fffd}' => c.escape_unicode().to_string(),
            _ => c.escape_debug().to_string(),
        };
        let valid = chunk.valid().chars().map(|c| (c.len_utf8(), escape(c)));
        let invalid = chunk.invalid().iter().map(|b| (1, format!("\\x{b:02x}")));
        for (len, piece) in valid.chain(invalid) {
            let n = piece.chars().count();
            if shown + n > EXCERPT_CHARS {
                return format!("{out}'... ({} more bytes)", bytes.len() - consumed);
            }
            out.push_str(&piece);
            shown += n;
            consumed += len;
        }
    }
    out.push('\'');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excerpts_are_short_escaped_and_say_what_is_left_out() {
        assert_eq!(excerpt("OFX"), "'OFX'");
        assert_eq!(excerpt("a\nb\0"), "'a\\nb\\0'");
        assert_eq!(excerpt_bytes(b"\xff\xfeOFF"), "'\\xff\\xfeOFF'");
        let long = "x".repeat(1 << 20);
        let e = excerpt(&long);
        assert_eq!(
            e,
            format!("'{}'... ({} more bytes)", "x".repeat(EXCERPT_CHARS), (1 << 20) - 40)
        );
        let garbage: Vec<u8> = (0..100u8).map(|i| i.wrapping_mul(37) | 0x80).collect();
        let e = excerpt_bytes(&garbage);
        assert!(e.chars().count() < 70 && !e.chars().any(char::is_control), "{e}");
        assert!(e.ends_with("more bytes)"), "{e}");
    }
}
