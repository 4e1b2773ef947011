//! What the exporters share: input checks, names, cell meshes, finite differences and safe
//! file writing.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use tessera_core::glam::{DVec3, Quat, Vec3};
use tessera_core::{CellState, RigidPose, SimRecording, Tessellation};

use super::{ExportError, ExportInput, ExportSummary, FrameRange};
use crate::hash::StableHasher;

/// The name of every body, shared by all formats: `cell_0000c` for the first body of cell
/// `c`, `cell_0000c_k` for its `k`-th copy (in body order).
pub fn body_names(recording: &SimRecording) -> Vec<String> {
    let mut seen: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    recording
        .body_cell
        .iter()
        .map(|&c| {
            let k = seen.entry(c).or_insert(0);
            let name = if *k == 0 { format!("cell_{c:05}") } else { format!("cell_{c:05}_{k}") };
            *k += 1;
            name
        })
        .collect()
}

/// A checked input: every index used later is known to be in range.
pub(crate) struct Checked<'a> {
    pub tess: &'a Tessellation,
    pub rec: &'a SimRecording,
    /// Per-body colours, `None` when absent.
    pub colors: Option<&'a [[f32; 3]]>,
    /// Indices (into the recording's stamps) of the selected frames, ascending.
    pub frames: Vec<usize>,
    pub bodies: usize,
}

impl<'a> Checked<'a> {
    /// Pose of body `b` at recorded frame `f`.
    pub fn pose(&self, f: usize, b: usize) -> RigidPose {
        self.rec.poses[f * self.bodies + b]
    }

    /// State of body `b` at recorded frame `f`.
    pub fn state(&self, f: usize, b: usize) -> CellState {
        self.rec.states[f * self.bodies + b]
    }

    /// Template cell of body `b`.
    pub fn cell(&self, b: usize) -> usize {
        self.rec.body_cell[b] as usize
    }

    /// Rest centroid of body `b`'s cell.
    pub fn centroid(&self, b: usize) -> DVec3 {
        self.tess.centroids[self.cell(b)]
    }

    /// Frame number of recorded frame `f`.
    pub fn number(&self, f: usize) -> i64 {
        self.rec.stamps[f].number
    }

    /// Time of recorded frame `f`, seconds.
    pub fn time(&self, f: usize) -> f64 {
        self.rec.stamps[f].time
    }

    /// World position of body `b`'s centroid and its rotation at frame `f`: the transform of
    /// a mesh given relative to the rest centroid.
    pub fn centred_pose(&self, f: usize, b: usize) -> (Vec3, Quat) {
        let p = self.pose(f, b);
        let c = self.centroid(b).as_vec3();
        (p.transform_point(c), p.rotation.normalize())
    }

    /// Checks that frame `f` has finite poses for every body.
    pub fn check_frame_finite(&self, f: usize) -> Result<(), ExportError> {
        let row = &self.rec.poses[f * self.bodies..(f + 1) * self.bodies];
        if let Some(b) = row.iter().position(|p| !p.is_finite()) {
            return Err(ExportError::NonFinitePose {
                body: b,
                frame: self.number(f),
                value: format!("{:?}", row[b]),
            });
        }
        Ok(())
    }
}

/// Checks the input against itself and selects the frames of `range`.
///
/// The checks are what the exporters rely on to index without panicking: array lengths, cell
/// indices, polyhedron rows of the cells used, finite geometry, finite and increasing frame
/// times, finite poses in the selected frames.
pub(crate) fn check<'a>(
    input: &ExportInput<'a>,
    range: FrameRange,
) -> Result<Checked<'a>, ExportError> {
    let rec = input.recording;
    let tess = input.tessellation;
    let bodies = rec.body_count();
    let frames = rec.frame_count();
    if bodies == 0 || frames == 0 {
        return Err(ExportError::EmptyRecording { bodies, frames });
    }
    let expected = bodies.checked_mul(frames).ok_or(ExportError::TooLarge {
        what: "the recording",
        size: u64::MAX,
        limit: usize::MAX as u64,
    })?;
    for (what, found) in [("poses", rec.poses.len()), ("states", rec.states.len())] {
        if found != expected {
            return Err(ExportError::RecordingLength { what, bodies, frames, expected, found });
        }
    }
    let cell_count = tess.polyhedra.len();
    let mut used = vec![false; cell_count];
    for (body, &cell) in rec.body_cell.iter().enumerate() {
        if cell as usize >= cell_count {
            return Err(ExportError::CellOutOfRange { body, cell, cell_count });
        }
        used[cell as usize] = true;
    }
    for (cell, _) in used.iter().enumerate().filter(|u| *u.1) {
        check_cell(tess, cell)?;
    }
    let colors = match input.attributes {
        Some(a) if !a.colors.is_empty() => {
            if a.colors.len() != bodies {
                return Err(ExportError::AttributeLength {
                    what: "colors",
                    found: a.colors.len(),
                    bodies,
                });
            }
            Some(a.colors.as_slice())
        }
        _ => None,
    };
    let mut previous: Option<f64> = None;
    for s in &rec.stamps {
        if !s.time.is_finite() {
            return Err(ExportError::BadTime {
                frame: s.number,
                time: s.time,
                format: "any format",
            });
        }
        if let Some(p) = previous
            && s.time <= p
        {
            return Err(ExportError::TimeNotIncreasing {
                frame: s.number,
                time: s.time,
                previous: p,
            });
        }
        previous = Some(s.time);
    }
    let selected: Vec<usize> =
        (0..frames).filter(|&f| range.contains(rec.stamps[f].number)).collect();
    if selected.is_empty() {
        return Err(ExportError::NoFramesSelected {
            first: range.first,
            last: range.last,
            recorded_first: rec.stamps[0].number,
            recorded_last: rec.stamps[frames - 1].number,
        });
    }
    let checked = Checked { tess, rec, colors, frames: selected, bodies };
    for &f in &checked.frames {
        checked.check_frame_finite(f)?;
    }
    Ok(checked)
}

/// Checks that cell `c`'s rows are consistent, so that `Polyhedra::cell(c)` and its faces
/// cannot panic, and that its vertices and centroid are finite.
fn check_cell(tess: &Tessellation, c: usize) -> Result<(), ExportError> {
    let bad = |reason: String| ExportError::BadCell { cell: c, reason };
    let p = &tess.polyhedra;
    let (Some(&v0), Some(&v1)) = (p.vertex_start.get(c), p.vertex_start.get(c + 1)) else {
        return Err(bad("vertex rows are missing".into()));
    };
    let (Some(&f0), Some(&f1)) = (p.face_start.get(c), p.face_start.get(c + 1)) else {
        return Err(bad("face rows are missing".into()));
    };
    let (v0, v1, f0, f1) = (v0 as usize, v1 as usize, f0 as usize, f1 as usize);
    if v0 > v1 || v1 > p.vertices.len() {
        return Err(bad(format!("vertex rows {v0}..{v1} past {} vertices", p.vertices.len())));
    }
    if f0 > f1 || f1 > p.face_neighbor.len() || f1 >= p.corner_start.len() {
        return Err(bad(format!("face rows {f0}..{f1} past the face arrays")));
    }
    let nv = v1 - v0;
    for f in f0..f1 {
        let (a, b) = (p.corner_start[f] as usize, p.corner_start[f + 1] as usize);
        if a > b || b > p.corners.len() {
            return Err(bad(format!("face {} has corner rows {a}..{b}", f - f0)));
        }
        if let Some(&k) = p.corners[a..b].iter().find(|&&k| k as usize >= nv) {
            return Err(bad(format!("face {} names vertex {k} of {nv}", f - f0)));
        }
    }
    if let Some(i) = p.vertices[v0..v1].iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("vertex {i} is not finite ({:?})", p.vertices[v0 + i])));
    }
    match tess.centroids.get(c) {
        None => Err(bad(format!("no centroid (the tessellation has {})", tess.centroids.len()))),
        Some(x) if !x.is_finite() => Err(bad(format!("centroid {x:?} is not finite"))),
        Some(_) => Ok(()),
    }
}

/// A cell as a flat-shaded triangle mesh: every face has its own vertices, with the face's
/// normal, so the facets of a convex cell stay sharp.
#[derive(Debug, Clone, Default)]
pub(crate) struct FlatMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// Planar projection of each face on the plane of its dominant normal axis, 1 unit per
    /// metre of the rest frame (a texture coordinate for tiling materials).
    pub uvs: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
}

/// Cell `c`'s polyhedron as a [`FlatMesh`] with positions relative to `origin`. Faces with
/// fewer than three corners or zero area are left out (they cannot be drawn and have no
/// normal). The cell must have passed [`check`].
pub(crate) fn flat_mesh(tess: &Tessellation, c: usize, origin: DVec3) -> FlatMesh {
    let poly = tess.polyhedra.cell(c);
    let mut m = FlatMesh::default();
    for face in poly.faces() {
        if face.len() < 3 {
            continue;
        }
        let Some(n) = face_normal(poly.vertices, face) else { continue };
        let axis = dominant_axis(n);
        let base = m.positions.len() as u32;
        for &k in face {
            let v = poly.vertices[k as usize];
            let local = v - origin;
            m.positions.push(local.as_vec3().to_array());
            m.normals.push(n.as_vec3().to_array());
            let uv = match axis {
                0 => [v.z, v.y],
                1 => [v.x, v.z],
                _ => [v.x, v.y],
            };
            m.uvs.push([uv[0] as f32, uv[1] as f32]);
        }
        for k in 1..face.len() as u32 - 1 {
            m.indices.extend_from_slice(&[base, base + k, base + k + 1]);
        }
    }
    m
}

/// Unit normal of a polygon (Newell's method, robust for nearly flat polygons), `None` when
/// the polygon has no area.
pub(crate) fn face_normal(vertices: &[DVec3], face: &[u32]) -> Option<DVec3> {
    let mut n = DVec3::ZERO;
    for (i, &a) in face.iter().enumerate() {
        let p = vertices[a as usize];
        let q = vertices[face[(i + 1) % face.len()] as usize];
        n += DVec3::new(
            (p.y - q.y) * (p.z + q.z),
            (p.z - q.z) * (p.x + q.x),
            (p.x - q.x) * (p.y + q.y),
        );
    }
    let len = n.length();
    // An f32 normal must still normalise to unit length within the glTF validator's
    // tolerance, so refuse normals whose length underflows in f32 arithmetic.
    (len.is_finite() && len > 1e-30).then(|| n / len)
}

fn dominant_axis(n: DVec3) -> usize {
    let a = n.abs();
    if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    }
}

/// Frames at which each flag is set, as inclusive runs of frame numbers over the selected
/// frames.
pub(crate) fn flag_runs(c: &Checked<'_>, b: usize, flag: CellState) -> Vec<[i64; 2]> {
    let mut runs: Vec<[i64; 2]> = Vec::new();
    let mut open = false;
    for &f in &c.frames {
        let on = c.state(f, b).contains(flag);
        let n = c.number(f);
        if on {
            match runs.last_mut() {
                Some(run) if open => run[1] = n,
                _ => runs.push([n, n]),
            }
        }
        open = on;
    }
    runs
}

/// The first selected frame (number and time) at which body `b` is not attached, `None` when
/// it stays attached throughout.
pub(crate) fn release(c: &Checked<'_>, b: usize) -> Option<(i64, f64)> {
    c.frames
        .iter()
        .find(|&&f| !c.state(f, b).contains(CellState::ATTACHED))
        .map(|&f| (c.number(f), c.time(f)))
}

/// Linear velocity of the centroid (m/s) and angular velocity (rad/s, world frame) of body
/// `b` at recorded frame `f`, by central differences of the recorded poses (one-sided at the
/// ends, zero for a single frame). Uses the neighbouring recorded frames whether or not they
/// are selected, so that a frame range gives the same values as the whole sequence.
pub(crate) fn velocities(c: &Checked<'_>, f: usize, b: usize) -> (Vec3, Vec3) {
    let n = c.rec.frame_count();
    let (a, z) = (f.saturating_sub(1), (f + 1).min(n - 1));
    if a == z {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    let dt = (c.time(z) - c.time(a)) as f32;
    let (pa, qa) = c.centred_pose(a, b);
    let (pz, qz) = c.centred_pose(z, b);
    let v = (pz - pa) / dt;
    let mut dq = (qz * qa.conjugate()).normalize();
    if dq.w < 0.0 {
        dq = -dq;
    }
    let xyz = Vec3::new(dq.x, dq.y, dq.z);
    let s = xyz.length();
    let w = if s > 0.0 { xyz / s * (2.0 * s.atan2(dq.w) / dt) } else { Vec3::ZERO };
    (v, w)
}

/// The file name of frame `number` from a pattern whose first run of `#` is replaced by the
/// number, zero-padded to the run's length (`cells.####.ply` gives `cells.0007.ply`).
pub(crate) fn frame_file(pattern: &str, number: i64) -> Option<String> {
    let start = pattern.find('#')?;
    let len = pattern[start..].chars().take_while(|&ch| ch == '#').count();
    Some(format!("{}{:0len$}{}", &pattern[..start], number, &pattern[start + len..]))
}

/// What [`write_file_atomic`] wrote: the size and the checksum the export manifest records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Written {
    pub bytes: u64,
    /// FNV-1a (64 bits) of the file's bytes.
    pub checksum: u64,
}

impl ExportSummary {
    /// Records a file written by [`write_file_atomic`].
    pub(crate) fn add_file(&mut self, path: &Path, written: Written) {
        self.files.push(path.to_path_buf());
        self.checksums.push(written.checksum);
        self.bytes += written.bytes;
    }
}

/// Writes a file through a temporary sibling that is renamed into place once complete, so
/// that an interrupted export never leaves a truncated file that a later `skip_existing` run
/// would trust. Creates the parent folder when missing. Returns the bytes written and their
/// checksum (so the export manifest need not read the file back).
///
/// Once the file is on disk its pages are dropped from the page cache
/// ([`drop_cached_pages`]): an export writes gigabytes that this process never reads again.
pub(crate) fn write_file_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> Result<(), ExportError>,
) -> Result<Written, ExportError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| ExportError::io(dir, e))?;
    }
    let tmp = partial_path(path);
    // Errors name the file asked for, not the temporary one.
    let io = |e: std::io::Error| ExportError::io(path, e);
    let result = (|| {
        let file = File::create(&tmp).map_err(io)?;
        let mut counter = CountingWriter {
            inner: BufWriter::with_capacity(1 << 20, file),
            bytes: 0,
            hash: StableHasher::new(),
        };
        write(&mut counter)?;
        counter.flush().map_err(io)?;
        let written = Written { bytes: counter.bytes, checksum: counter.hash.finish() };
        let file = counter.inner.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        drop_cached_pages(&file);
        std::fs::rename(&tmp, path).map_err(io)?;
        Ok(written)
    })();
    if result.is_err() {
        // Best effort: the temporary file is garbage whatever happened.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Tells the kernel that this process will not read `file` again, so the pages of a file
/// already synced to disk are freed instead of kept in the page cache (Linux; elsewhere
/// nothing). Measured on a 2-core, 24 GiB container writing 3360 files of 1.1 MB (the mesh
/// sequence of a 2800-frame take) with write, fsync and rename: without it the time per
/// file grew by 40 to 80% from the first tenth of the files to the last (the CPU time per
/// file more than doubled) as the written frames filled the memory, with it the time stayed
/// within 10%. Advice only: an error is ignored (the file is written either way).
fn drop_cached_pages(file: &File) {
    #[cfg(target_os = "linux")]
    {
        let _ = rustix::fs::fadvise(file, 0, None, rustix::fs::Advice::DontNeed);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = file;
}

/// The temporary sibling of `path` that [`write_file_atomic`] writes first, named for this
/// process and this write ([`tessera_io::partial_path`]): two runs exporting into one folder
/// never write the same temporary file.
pub(crate) fn partial_path(path: &Path) -> PathBuf {
    tessera_io::partial_path(path)
}

/// Maps an I/O error of a writer to an [`ExportError`] naming `path`.
pub(crate) fn io_at(path: &Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |e| ExportError::io(path, e)
}

/// A writer that counts and checksums the bytes through it.
pub(crate) struct CountingWriter<W> {
    pub inner: W,
    pub bytes: u64,
    pub hash: StableHasher,
}

impl<W: Write> Write for CountingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        self.hash.bytes(&buf[..n]);
        Ok(n)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.inner.write_all(buf)?;
        self.bytes += buf.len() as u64;
        self.hash.bytes(buf);
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Pushes the shortest decimal form of `x` that reads back to the same `f32` (text formats
/// stay exact without printing nine digits for round numbers). Uses serde_json's float
/// printer, about three times faster than `Display` (which gives the same digits, but never
/// an exponent); `x` must be finite (the input checks guarantee it).
pub(crate) fn push_f32(out: &mut String, x: f32) {
    let mut buf = [0u8; 32];
    let mut cursor = std::io::Cursor::new(&mut buf[..]);
    let written = serde_json::to_writer(&mut cursor, &x).is_ok();
    let len = cursor.position() as usize;
    match std::str::from_utf8(&buf[..len]) {
        Ok(text) if written => out.push_str(text),
        _ => {
            use std::fmt::Write as _;
            // Writing to a String cannot fail.
            let _ = write!(out, "{x}");
        }
    }
}

/// Pushes `x` with at most `decimals` digits after the point, trailing zeros removed.
pub(crate) fn push_f32_decimals(out: &mut String, x: f32, decimals: Option<usize>) {
    use std::fmt::Write as _;
    match decimals {
        None => push_f32(out, x),
        Some(d) => {
            let start = out.len();
            let _ = write!(out, "{x:.d$}");
            if out[start..].contains('.') {
                while out.ends_with('0') {
                    out.pop();
                }
                if out.ends_with('.') {
                    out.pop();
                }
            }
            if &out[start..] == "-0" {
                out.truncate(start);
                out.push('0');
            }
        }
    }
}

/// Settings every per-frame exporter shares.
pub(crate) struct PerFrame<'p> {
    pub dir: &'p Path,
    pub pattern: &'p str,
    pub extension: &'p str,
    pub skip_existing: bool,
}

/// A per-frame file and, when written rather than skipped, its bytes, vertices and faces.
type FrameOutcome = (PathBuf, Option<(Written, usize, usize)>);

/// Writes one file per selected frame, in parallel, through [`write_file_atomic`]. `write`
/// gets the recorded frame index and the file's path and returns the vertices and faces it wrote. Progress
/// counts frames; the first error in frame order is returned.
pub(crate) fn per_frame(
    c: &Checked<'_>,
    job: &PerFrame<'_>,
    mut progress: super::Progress<'_>,
    write: impl Fn(usize, &Path, &mut dyn Write) -> Result<(usize, usize), ExportError> + Sync,
) -> Result<super::ExportSummary, ExportError> {
    use rayon::prelude::*;
    if !job.pattern.contains('#') || job.pattern.contains(['/', '\\']) {
        return Err(ExportError::BadSetting {
            name: "pattern",
            value: job.pattern.to_string(),
            reason: "must be a file name with a run of '#' for the frame number, e.g. cells.####",
        });
    }
    let mut summary =
        super::ExportSummary { frames: c.frames.len(), bodies: c.bodies, ..Default::default() };
    let chunk = (rayon::current_num_threads() * 2).max(1);
    let total = c.frames.len();
    for (done, frames) in c.frames.chunks(chunk).enumerate() {
        let results: Vec<Result<FrameOutcome, ExportError>> = frames
            .par_iter()
            .map(|&f| {
                let name = frame_file(job.pattern, c.number(f)).unwrap_or_default();
                let path = job.dir.join(format!("{name}{}", job.extension));
                if job.skip_existing && path.is_file() {
                    return Ok((path, None));
                }
                let mut counts = (0, 0);
                let written = write_file_atomic(&path, |out| {
                    counts = write(f, &path, out)?;
                    Ok(())
                })?;
                Ok((path, Some((written, counts.0, counts.1))))
            })
            .collect();
        for r in results {
            let (path, written) = r?;
            match written {
                Some((written, v, fc)) => {
                    summary.add_file(&path, written);
                    summary.vertices += v;
                    summary.faces += fc;
                }
                None => summary.skipped.push(path),
            }
        }
        if let Some(p) = progress.as_mut() {
            p((done * chunk + frames.len()).min(total), total);
        }
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_files_pad_the_hash_run() {
        assert_eq!(frame_file("cells.####.ply", 7).as_deref(), Some("cells.0007.ply"));
        assert_eq!(frame_file("a_#.obj", 123).as_deref(), Some("a_123.obj"));
        assert_eq!(frame_file("no_hash.ply", 1), None);
    }

    #[test]
    fn decimals_are_trimmed() {
        let mut s = String::new();
        push_f32_decimals(&mut s, 1.5, Some(4));
        s.push(' ');
        push_f32_decimals(&mut s, -0.00001, Some(3));
        s.push(' ');
        push_f32_decimals(&mut s, 2.0, Some(3));
        s.push(' ');
        push_f32_decimals(&mut s, 0.1, None);
        s.push(' ');
        push_f32(&mut s, 1.0e-7);
        s.push(' ');
        push_f32(&mut s, -3.25);
        assert_eq!(s, "1.5 0 2 0.1 1e-7 -3.25");
        for x in [0.1f32, 1.0 / 3.0, 12345.678, -1.0e-30, 3.0e30] {
            let mut t = String::new();
            push_f32(&mut t, x);
            assert_eq!(t.parse::<f32>().unwrap(), x, "{t}");
        }
    }

    #[test]
    fn newell_normal_of_a_square() {
        let v = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let n = face_normal(&v, &[0, 1, 2, 3]).unwrap();
        assert!((n - DVec3::Z).length() < 1e-12);
        assert!(face_normal(&v, &[0, 1, 1]).is_none());
    }
}
