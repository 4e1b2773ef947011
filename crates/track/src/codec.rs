//! Binary encodings of the tracker's types, for callers that store them between processes
//! (the pipeline caches every frame's [`Observations`] and the [`TrackerState`] after each
//! fitted frame).
//!
//! Both encodings are little endian, start with an 8-byte magic and end exactly where their
//! counts say; decoding checks every count against the bytes there are, so that damaged bytes
//! give a [`CodecError`], never a panic or a huge allocation.
//!
//! [`Observations`] (`TSROBS01`):
//!
//! ```text
//! magic "TSROBS01"
//! u64 n                        inner points
//! n × 3 f64                    inner positions (x, y, z)
//! n × f64                      inner depths
//! u64 m                        surface points
//! m × 3 f32                    surface positions
//! m × 3 f32                    surface normals
//! ```
//!
//! [`TrackerState`] (`TSRTRK01`):
//!
//! ```text
//! magic "TSRTRK01"
//! u64 frames n, u64 patches k, u64 cells c, u64 cursor
//! per frame: u8 flag (0 none, 1 posed) and, when 1, k poses of 7 f64
//! per frame: its report: u64 index, i64 number, f64 time, u8 status code, u64 iterations,
//!            u64 surface and u64 inner observations, 11 f64 (surface_rms, inner_rms,
//!            outlier_fraction, rigidity_rms, surface_sigma, inner_sigma, last_update,
//!            seconds, association_seconds, assembly_seconds, solve_seconds)
//! u64 window length h, h × u64 frame indices
//! k mean poses of 7 f64
//! c × f64 error sums, c × f64 error weights
//! ```
//!
//! Whether a decoded state fits a tracking (its template, frames and settings) is checked by
//! [`Tracker::resume`](crate::Tracker::resume), not here.
//!
//! ```
//! use tessera_track::Observations;
//! use tessera_track::codec::CodecError;
//!
//! let obs = Observations {
//!     inner_positions: vec![Default::default()],
//!     inner_depths: vec![0.25],
//!     ..Default::default()
//! };
//! let bytes = obs.to_bytes();
//! assert_eq!(Observations::from_bytes(&bytes)?, obs);
//! assert!(matches!(
//!     Observations::from_bytes(&bytes[..bytes.len() - 1]),
//!     Err(CodecError::Truncated { .. })
//! ));
//! # Ok::<(), CodecError>(())
//! ```

use tessera_core::FrameStamp;
use tessera_core::glam::{DVec3, Vec3};

use crate::{FrameReport, FrameStatus, Observations, TrackerState};

/// The magic of an [`Observations`] encoding.
pub const OBSERVATIONS_MAGIC: &[u8; 8] = b"TSROBS01";
/// The magic of a [`TrackerState`] encoding.
pub const STATE_MAGIC: &[u8; 8] = b"TSRTRK01";

/// Why bytes do not decode.
///
/// This crate's [`TrackError`](crate::TrackError) is about tracking; a damaged encoding is a
/// storage problem the caller handles on its own (the pipeline recomputes the entry), so it
/// has its own small type. Every variant names the encoding (`observations`,
/// `tracker state`) and the byte offset where decoding stopped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CodecError {
    /// The bytes do not start with the encoding's magic: they are something else, or another
    /// version of the encoding.
    #[error("not a {what} encoding (bad magic)")]
    BadMagic {
        /// The encoding.
        what: &'static str,
    },
    /// The bytes end before the counts say they should (a cut-off file).
    #[error("{what}: truncated at byte {offset}")]
    Truncated {
        /// The encoding.
        what: &'static str,
        /// Where a value was missing.
        offset: usize,
    },
    /// A count or a code is impossible: more items than the bytes could hold, a flag other
    /// than 0 or 1, an unknown frame status, a window longer than the frame list.
    #[error("{what}: invalid {field} {value} at byte {offset}")]
    Invalid {
        /// The encoding.
        what: &'static str,
        /// The count or code (`frame count`, `pose flag`, `status`, ...).
        field: &'static str,
        /// Its value.
        value: u64,
        /// Where it was read.
        offset: usize,
    },
    /// Bytes are left after the last value (two entries run together, or damaged counts).
    #[error("{what}: {extra} bytes after the end")]
    Trailing {
        /// The encoding.
        what: &'static str,
        /// Bytes left over.
        extra: usize,
    },
}

const OBSERVATIONS: &str = "observations";
const STATE: &str = "tracker state";

/// Reads little-endian numbers off the front of a byte slice.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    what: &'static str,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8], what: &'static str, magic: &[u8; 8]) -> Result<Self, CodecError> {
        let mut r = Reader { bytes, at: 0, what };
        match r.take::<8>() {
            Ok(m) if &m == magic => Ok(r),
            _ => Err(CodecError::BadMagic { what }),
        }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let truncated = CodecError::Truncated { what: self.what, offset: self.at };
        let head = self.bytes.get(self.at..self.at + N).and_then(|h| <[u8; N]>::try_from(h).ok());
        let head = head.ok_or(truncated)?;
        self.at += N;
        Ok(head)
    }

    fn u8(&mut self) -> Result<u8, CodecError> {
        Ok(self.take::<1>()?[0])
    }

    fn u64(&mut self) -> Result<u64, CodecError> {
        Ok(u64::from_le_bytes(self.take()?))
    }

    fn usize(&mut self) -> Result<usize, CodecError> {
        let at = self.at;
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| self.invalid("count", v, at))
    }

    fn i64(&mut self) -> Result<i64, CodecError> {
        Ok(i64::from_le_bytes(self.take()?))
    }

    fn f64(&mut self) -> Result<f64, CodecError> {
        Ok(f64::from_le_bytes(self.take()?))
    }

    fn f32(&mut self) -> Result<f32, CodecError> {
        Ok(f32::from_le_bytes(self.take()?))
    }

    fn pose(&mut self) -> Result<[f64; 7], CodecError> {
        let mut a = [0.0; 7];
        for x in &mut a {
            *x = self.f64()?;
        }
        Ok(a)
    }

    /// A count of items that must be at most `limit` (what the bytes can hold).
    fn count(&mut self, field: &'static str, limit: usize) -> Result<usize, CodecError> {
        let at = self.at;
        let n = self.usize()?;
        if n > limit {
            return Err(self.invalid(field, n as u64, at));
        }
        Ok(n)
    }

    fn invalid(&self, field: &'static str, value: u64, offset: usize) -> CodecError {
        CodecError::Invalid { what: self.what, field, value, offset }
    }

    fn end(self) -> Result<(), CodecError> {
        match self.bytes.len() - self.at {
            0 => Ok(()),
            extra => Err(CodecError::Trailing { what: self.what, extra }),
        }
    }
}

fn put_u64(b: &mut Vec<u8>, x: usize) {
    b.extend_from_slice(&(x as u64).to_le_bytes());
}

fn put_f64(b: &mut Vec<u8>, x: f64) {
    b.extend_from_slice(&x.to_le_bytes());
}

impl Observations {
    /// The encoding of the observations (see the [module docs](self) for the layout).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(
            24 + self.inner_positions.len() * 32 + self.surface_positions.len() * 24,
        );
        b.extend_from_slice(OBSERVATIONS_MAGIC);
        put_u64(&mut b, self.inner_positions.len());
        for p in &self.inner_positions {
            p.to_array().iter().for_each(|&x| put_f64(&mut b, x));
        }
        for &d in &self.inner_depths {
            put_f64(&mut b, d);
        }
        put_u64(&mut b, self.surface_positions.len());
        for v in self.surface_positions.iter().chain(&self.surface_normals) {
            for x in v.to_array() {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }

    /// Decodes [`Observations::to_bytes`]. The inner and the surface arrays each come out
    /// with one length (the encoding holds one count for each pair).
    ///
    /// # Errors
    /// A [`CodecError`] for bytes that are not such an encoding, cut off, or with bytes left
    /// over.
    pub fn from_bytes(bytes: &[u8]) -> Result<Observations, CodecError> {
        let mut r = Reader::new(bytes, OBSERVATIONS, OBSERVATIONS_MAGIC)?;
        let n = r.count("inner point count", bytes.len() / 32)?;
        let inner_positions = (0..n)
            .map(|_| Ok(DVec3::new(r.f64()?, r.f64()?, r.f64()?)))
            .collect::<Result<Vec<_>, CodecError>>()?;
        let inner_depths = (0..n).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
        let m = r.count("surface point count", bytes.len() / 24)?;
        let mut v3 = || Ok(Vec3::new(r.f32()?, r.f32()?, r.f32()?));
        let surface_positions = (0..m).map(|_| v3()).collect::<Result<Vec<_>, CodecError>>()?;
        let surface_normals = (0..m).map(|_| v3()).collect::<Result<Vec<_>, CodecError>>()?;
        r.end()?;
        Ok(Observations { inner_positions, inner_depths, surface_positions, surface_normals })
    }
}

impl TrackerState {
    /// The encoding of the state (see the [module docs](self) for the layout). Every frame
    /// needs a report and every posed frame as many poses as [`TrackerState::mean`], as the
    /// states of [`Tracker::state`](crate::Tracker::state) have: the encoding holds one
    /// frame count and one patch count.
    pub fn to_bytes(&self) -> Vec<u8> {
        let k = self.mean.len();
        let mut b = Vec::new();
        b.extend_from_slice(STATE_MAGIC);
        for x in [self.poses.len(), k, self.cell_error_sum.len(), self.cursor] {
            put_u64(&mut b, x);
        }
        for p in &self.poses {
            b.push(u8::from(p.is_some()));
            for a in p.iter().flatten() {
                a.iter().for_each(|&x| put_f64(&mut b, x));
            }
        }
        for r in &self.reports {
            put_report(&mut b, r);
        }
        put_u64(&mut b, self.history.len());
        for &h in &self.history {
            put_u64(&mut b, h);
        }
        for a in &self.mean {
            a.iter().for_each(|&x| put_f64(&mut b, x));
        }
        for &x in self.cell_error_sum.iter().chain(&self.cell_error_weight) {
            put_f64(&mut b, x);
        }
        b
    }

    /// Decodes [`TrackerState::to_bytes`].
    ///
    /// # Errors
    /// A [`CodecError`] for bytes that are not such an encoding, cut off, with impossible
    /// counts or codes, or with bytes left over.
    pub fn from_bytes(bytes: &[u8]) -> Result<TrackerState, CodecError> {
        let mut r = Reader::new(bytes, STATE, STATE_MAGIC)?;
        // Counts a damaged entry could inflate are bounded by what the bytes can hold.
        let n = r.count("frame count", bytes.len() / 100)?;
        let k = r.count("patch count", bytes.len() / 56)?;
        let cells = r.count("cell count", bytes.len() / 16)?;
        let cursor = r.usize()?;
        let mut poses = Vec::with_capacity(n);
        for _ in 0..n {
            let at = r.at;
            poses.push(match r.u8()? {
                0 => None,
                1 => Some((0..k).map(|_| r.pose()).collect::<Result<Vec<_>, _>>()?),
                flag => return Err(r.invalid("pose flag", u64::from(flag), at)),
            });
        }
        let reports = (0..n).map(|_| read_report(&mut r)).collect::<Result<Vec<_>, _>>()?;
        let h = r.count("window length", n)?;
        let history = (0..h).map(|_| r.usize()).collect::<Result<Vec<_>, _>>()?;
        let mean = (0..k).map(|_| r.pose()).collect::<Result<Vec<_>, _>>()?;
        let cell_error_sum = (0..cells).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
        let cell_error_weight = (0..cells).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
        r.end()?;
        Ok(TrackerState {
            cursor,
            poses,
            reports,
            history,
            mean,
            cell_error_sum,
            cell_error_weight,
        })
    }
}

fn put_report(b: &mut Vec<u8>, r: &FrameReport) {
    put_u64(b, r.index);
    b.extend_from_slice(&r.stamp.number.to_le_bytes());
    put_f64(b, r.stamp.time);
    b.push(r.status.code());
    for x in [r.iterations, r.surface_observations, r.inner_observations] {
        put_u64(b, x);
    }
    for x in [
        r.surface_rms,
        r.inner_rms,
        r.outlier_fraction,
        r.rigidity_rms,
        r.surface_sigma,
        r.inner_sigma,
        r.last_update,
        r.seconds,
        r.association_seconds,
        r.assembly_seconds,
        r.solve_seconds,
    ] {
        put_f64(b, x);
    }
}

fn read_report(r: &mut Reader<'_>) -> Result<FrameReport, CodecError> {
    let index = r.usize()?;
    let stamp = FrameStamp { number: r.i64()?, time: r.f64()? };
    let at = r.at;
    let code = r.u8()?;
    let status =
        FrameStatus::from_code(code).ok_or_else(|| r.invalid("status", u64::from(code), at))?;
    let (iterations, surface_observations, inner_observations) =
        (r.usize()?, r.usize()?, r.usize()?);
    let mut x = [0.0; 11];
    for v in &mut x {
        *v = r.f64()?;
    }
    Ok(FrameReport {
        index,
        stamp,
        status,
        iterations,
        surface_observations,
        inner_observations,
        surface_rms: x[0],
        inner_rms: x[1],
        outlier_fraction: x[2],
        rigidity_rms: x[3],
        surface_sigma: x[4],
        inner_sigma: x[5],
        last_update: x[6],
        seconds: x[7],
        association_seconds: x[8],
        assembly_seconds: x[9],
        solve_seconds: x[10],
    })
}
