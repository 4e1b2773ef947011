//! Tracking results as one compact, versioned, checksummed binary file, so that later stages
//! never re-track.
//!
//! Layout (little endian throughout; version 1):
//!
//! ```text
//! offset  size             field
//! 0       8                magic "TSRTRACK"
//! 8       4  u32           format version (1)
//! 12      4  u32           flags (0; reserved)
//! 16      8  u64           cell count C
//! 24      8  u64           frame count F
//! 32      8  u64           template frame index
//! 40      8  f64           capture rate, frames per second
//! 48      4  u32           length L of the info text
//! 52      L                info text, UTF-8 (free form: settings, source, template file)
//! ...     F x (i64, f64)   frame number and time of each frame
//! ...     F x u8           frame status (0 template, 1 fitted, 2 skipped, 3 pending)
//! ...     F x 3 x f32      per frame: surface RMS (m), inner RMS (m), outlier fraction
//! ...     C x u32          patch of each cell
//! ...     C x f32          fit error of each cell (m; NaN for a cell never matched)
//! ...     F x C x 7 x f32  poses, frame-major: translation x y z, rotation quaternion x y z w
//! end-4   4  u32           CRC-32 (IEEE) of every byte before it
//! ```
//!
//! A file of 5000 cells and 126 frames takes 17.7 MB. Reading checks the magic, the version,
//! the length implied by the counts (before allocating anything), the checksum, and that every
//! pose is finite.

use std::path::Path;

use glam::{Quat, Vec3};
use tessera_core::{CellTracks, FrameStamp, RigidPose};

use crate::error::{IoError, Location};
use crate::files::{read_file, write_file};

/// The first eight bytes of a track file.
pub const TRACKS_MAGIC: &[u8; 8] = b"TSRTRACK";

/// The format version this crate writes (and the only one it reads).
pub const TRACKS_VERSION: u32 = 1;

/// Bytes before the info text.
const FIXED_HEADER: usize = 52;

/// A tracking result as stored: the cell tracks and the figures that describe the fit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackRecord {
    /// A rigid pose per template cell per frame.
    pub tracks: CellTracks,
    /// Index of the template frame (its poses are the identity).
    pub template_index: usize,
    /// Patch of each cell.
    pub cell_patch: Vec<u32>,
    /// Fit error of each cell, metres (NaN for a cell never matched).
    pub cell_error: Vec<f32>,
    /// Status of each frame: 0 template, 1 fitted, 2 skipped (interpolated), 3 pending.
    pub frame_status: Vec<u8>,
    /// RMS point-to-plane distance of each frame's surface observations, metres.
    pub frame_surface_rms: Vec<f32>,
    /// RMS distance of each frame's inner observations, metres.
    pub frame_inner_rms: Vec<f32>,
    /// Share of each frame's observations taken as outliers.
    pub frame_outlier_fraction: Vec<f32>,
    /// Free text (settings, source, the template's file), UTF-8.
    pub info: String,
}

/// The CRC-32 (IEEE 802.3, reflected, as zlib and PNG compute it) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc = TABLE[((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}

fn inconsistent(path: &Path, message: String) -> IoError {
    IoError::Inconsistent { path: path.to_path_buf(), message }
}

/// The bytes of a track file (see the module documentation).
///
/// # Errors
/// [`IoError::Inconsistent`] when the arrays do not match the cell and frame counts.
pub fn tracks_to_bytes(record: &TrackRecord) -> Result<Vec<u8>, IoError> {
    tracks_bytes(record, Path::new("<tracks>"))
}

fn tracks_bytes(r: &TrackRecord, path: &Path) -> Result<Vec<u8>, IoError> {
    let t = &r.tracks;
    let (c, f) = (t.cell_count, t.frame_count());
    let checks = [
        ("poses", t.poses.len(), c.saturating_mul(f)),
        ("cell patches", r.cell_patch.len(), c),
        ("cell errors", r.cell_error.len(), c),
        ("frame statuses", r.frame_status.len(), f),
        ("frame surface residuals", r.frame_surface_rms.len(), f),
        ("frame inner residuals", r.frame_inner_rms.len(), f),
        ("frame outlier fractions", r.frame_outlier_fraction.len(), f),
    ];
    for (what, found, expected) in checks {
        if found != expected {
            return Err(inconsistent(
                path,
                format!("{found} {what} for {c} cells and {f} frames (expected {expected})"),
            ));
        }
    }
    if r.template_index >= f.max(1) {
        return Err(inconsistent(
            path,
            format!("template index {} of {f} frames", r.template_index),
        ));
    }
    if r.info.len() > u32::MAX as usize {
        return Err(inconsistent(path, "the info text is longer than 4 GiB".into()));
    }
    let mut out = Vec::with_capacity(expected_len(c, f, r.info.len()).unwrap_or(0));
    out.extend_from_slice(TRACKS_MAGIC);
    out.extend_from_slice(&TRACKS_VERSION.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(c as u64).to_le_bytes());
    out.extend_from_slice(&(f as u64).to_le_bytes());
    out.extend_from_slice(&(r.template_index as u64).to_le_bytes());
    out.extend_from_slice(&t.fps.to_le_bytes());
    out.extend_from_slice(&(r.info.len() as u32).to_le_bytes());
    out.extend_from_slice(r.info.as_bytes());
    for s in &t.stamps {
        out.extend_from_slice(&s.number.to_le_bytes());
        out.extend_from_slice(&s.time.to_le_bytes());
    }
    out.extend_from_slice(&r.frame_status);
    for i in 0..f {
        for v in [r.frame_surface_rms[i], r.frame_inner_rms[i], r.frame_outlier_fraction[i]] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for &p in &r.cell_patch {
        out.extend_from_slice(&p.to_le_bytes());
    }
    for &e in &r.cell_error {
        out.extend_from_slice(&e.to_le_bytes());
    }
    for p in &t.poses {
        let (tr, q) = (p.translation, p.rotation);
        for v in [tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// The file length implied by the counts, or `None` when it overflows.
fn expected_len(cells: usize, frames: usize, info: usize) -> Option<usize> {
    let per_frame = 16 + 1 + 12;
    let per_cell = 4 + 4;
    let poses = cells.checked_mul(frames)?.checked_mul(28)?;
    FIXED_HEADER
        .checked_add(info)?
        .checked_add(frames.checked_mul(per_frame)?)?
        .checked_add(cells.checked_mul(per_cell)?)?
        .checked_add(poses)?
        .checked_add(4)
}

/// Writes a track file.
///
/// # Errors
/// Inconsistent arrays, or the file cannot be written.
pub fn write_tracks(path: &Path, record: &TrackRecord) -> Result<(), IoError> {
    let bytes = tracks_bytes(record, path)?;
    write_file(path, &bytes)
}

/// Reads a track file.
///
/// # Errors
/// The file cannot be read, is not a track file, has another version, is truncated or
/// corrupt (checksum), or holds non-finite poses.
pub fn read_tracks(path: &Path) -> Result<TrackRecord, IoError> {
    let bytes = read_file(path)?;
    parse(&bytes, path)
}

/// Reads a track file from its bytes; `name` stands for the file in errors.
///
/// # Errors
/// As [`read_tracks`].
pub fn read_tracks_from_bytes(bytes: &[u8], name: &str) -> Result<TrackRecord, IoError> {
    parse(bytes, Path::new(name))
}

/// Whether `bytes` start like a track file.
pub fn is_tracks_file(bytes: &[u8]) -> bool {
    bytes.starts_with(TRACKS_MAGIC)
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> &'a [u8] {
        // Lengths were checked against the file size before reading.
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        s
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take(4).try_into().expect("4 bytes"))
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take(8).try_into().expect("8 bytes"))
    }
    fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take(8).try_into().expect("8 bytes"))
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take(8).try_into().expect("8 bytes"))
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take(4).try_into().expect("4 bytes"))
    }
}

fn parse(bytes: &[u8], path: &Path) -> Result<TrackRecord, IoError> {
    let header = |location: u64, message: String| IoError::Header {
        path: path.to_path_buf(),
        location: Location::Byte(location),
        message,
    };
    if !bytes.starts_with(TRACKS_MAGIC) {
        return Err(header(
            0,
            "not a tessera track file (the file does not start with TSRTRACK)".into(),
        ));
    }
    if bytes.len() < FIXED_HEADER + 4 {
        return Err(IoError::ElementCount {
            path: path.to_path_buf(),
            element: "header".into(),
            expected: FIXED_HEADER,
            found: bytes.len(),
            location: Location::Byte(bytes.len() as u64),
        });
    }
    let mut r = Reader { bytes, pos: 8 };
    let version = r.u32();
    if version != TRACKS_VERSION {
        return Err(header(
            8,
            format!(
                "format version {version}; this build reads version {TRACKS_VERSION} (re-track, or use a matching tessera)"
            ),
        ));
    }
    let _flags = r.u32();
    let (c64, f64_, tpl) = (r.u64(), r.u64(), r.u64());
    let fps = r.f64();
    let info_len = r.u32() as usize;
    let too_big = || header(16, format!("{c64} cells and {f64_} frames do not fit in memory"));
    let cells = usize::try_from(c64).map_err(|_| too_big())?;
    let frames = usize::try_from(f64_).map_err(|_| too_big())?;
    let expected = expected_len(cells, frames, info_len).ok_or_else(too_big)?;
    if bytes.len() < expected {
        return Err(IoError::ElementCount {
            path: path.to_path_buf(),
            element: "poses".into(),
            expected: expected - 4,
            found: bytes.len().saturating_sub(4),
            location: Location::Byte(bytes.len() as u64),
        });
    }
    if bytes.len() > expected {
        return Err(IoError::TrailingData {
            path: path.to_path_buf(),
            location: Location::Byte(expected as u64),
            message: format!("{} bytes after the checksum", bytes.len() - expected),
        });
    }
    let body = &bytes[..expected - 4];
    let stored = u32::from_le_bytes(bytes[expected - 4..].try_into().expect("4 bytes"));
    let computed = crc32(body);
    if stored != computed {
        return Err(inconsistent(
            path,
            format!(
                "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt; re-track or copy it again"
            ),
        ));
    }
    // No frames: no template frame either (index 0, as the writer stores it).
    if tpl >= (frames as u64).max(1) {
        return Err(header(32, format!("template index {tpl} of {frames} frames")));
    }
    let info = String::from_utf8(r.take(info_len).to_vec())
        .map_err(|e| header(FIXED_HEADER as u64, format!("the info text is not UTF-8: {e}")))?;
    let mut stamps = Vec::with_capacity(frames);
    for _ in 0..frames {
        let number = r.i64();
        let time = r.f64();
        stamps.push(FrameStamp { number, time });
    }
    let frame_status = r.take(frames).to_vec();
    let (mut surf, mut inner, mut out) =
        (Vec::with_capacity(frames), Vec::with_capacity(frames), Vec::with_capacity(frames));
    for _ in 0..frames {
        surf.push(r.f32());
        inner.push(r.f32());
        out.push(r.f32());
    }
    let cell_patch: Vec<u32> = (0..cells).map(|_| r.u32()).collect();
    let cell_error: Vec<f32> = (0..cells).map(|_| r.f32()).collect();
    let pose_start = r.pos;
    let mut poses = Vec::with_capacity(cells * frames);
    for i in 0..cells * frames {
        let v: [f32; 7] = std::array::from_fn(|_| r.f32());
        let pose =
            RigidPose::new(Vec3::new(v[0], v[1], v[2]), Quat::from_xyzw(v[3], v[4], v[5], v[6]));
        if !pose.is_finite() {
            return Err(IoError::NonFinite {
                path: path.to_path_buf(),
                location: Location::Byte((pose_start + 28 * i) as u64),
                element: format!("pose (frame {}, cell {})", i / cells.max(1), i % cells.max(1)),
                index: i,
                value: format!("{v:?}"),
            });
        }
        poses.push(pose);
    }
    Ok(TrackRecord {
        tracks: CellTracks { cell_count: cells, fps, stamps, poses },
        template_index: tpl as usize,
        cell_patch,
        cell_error,
        frame_status,
        frame_surface_rms: surf,
        frame_inner_rms: inner,
        frame_outlier_fraction: out,
        info,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }
}
