//! USD text (`.usda`): one `Xform` per body with time-sampled transforms and a `Mesh` child.
//!
//! Why one `Xform` per body rather than a `PointInstancer`: every cell becomes a prim that an
//! artist can select, hide, re-material or override in Solaris, Omniverse or Blender, and
//! every USD importer plays `xformOp` time samples, while `PointInstancer` support varies
//! (Blender imports instancers only since 4.1, and per-instance visibility there is the
//! `invisibleIds` array, rarely honoured on import). The cost is file size: the text holds
//! the same numbers either way, plus a little syntax per prim.
//!
//! Layout:
//!
//! ```text
//! /cells                           Xform, the default prim
//! /cells/cell_00012                Xform: xformOp:translate (double3, the centroid's world
//!                                  position) and xformOp:orient (quatf, written (w, x, y, z))
//!                                  sampled at every exported frame; for bodies hidden at some
//!                                  frame, visibility samples ("invisible" / "inherited") and
//!                                  xformOp:scale samples (0 while hidden, 1 while shown, held
//!                                  up to each change) where it changes; custom attributes
//!                                  tessera:body, tessera:cell, tessera:releasedFrame and
//!                                  tessera:attached (bool samples where it changes)
//! /cells/cell_00012/cell_00012     Mesh, named after the cell too: the cell's polygons (no
//!                                  triangulation), points relative to the rest centroid,
//!                                  subdivisionScheme "none", primvars:displayColor when
//!                                  colours are given, and primvars:tessera:attached (bool[1],
//!                                  constant, samples where it changes); a morphing
//!                                  cell's Mesh has its morph shape's triangles and
//!                                  time-sampled points (where its shape changes)
//! ```
//!
//! Why the names and the extra channels, measured with Blender 5.2's USD importer and its
//! default options: it merges an Xform into its only Mesh child and names the object after
//! the child (a child named `mesh` made every object `mesh`, `mesh.001`, ...); it keeps a
//! custom attribute as one static value but a time-sampled primvar as an animated attribute;
//! and it ignores visibility samples, while it plays scale samples. Other tools (usdview,
//! Houdini Solaris, Omniverse) read the visibility samples and the custom attributes. The
//! primvar costs Blender a Mesh Sequence Cache modifier per cell (the demo's frame changes
//! there take 0.4 s rather than 0.08 s); [`UsdSettings::attached_primvar`] leaves it out.
//!
//! Time codes are the frame numbers of the stamps; `timeCodesPerSecond` and
//! `framesPerSecond` are the recording's fps; `upAxis = "Y"`, `metersPerUnit = 1`. (Blender
//! reads neither rate: its frame is the time code, and its scene frame rate is set by hand.)

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use rayon::prelude::*;
use tessera_core::CellState;
use tessera_core::glam::DVec3;

use super::common::{self, Checked, body_names, push_f32_decimals};
use super::morph::BodyShapes;
use super::{ExportError, ExportInput, ExportSummary, FrameRange, Progress};

/// Settings of [`export_usd`].
#[derive(Debug, Clone, PartialEq)]
pub struct UsdSettings {
    /// Frames to export. Default: all.
    pub frames: FrameRange,
    /// Digits after the decimal point of every number; `None` writes the shortest text that
    /// reads back to the same `f32`. Default: `None`. `Some(5)` (10 µm) makes files about a
    /// third smaller.
    pub decimals: Option<usize>,
    /// Write the custom `tessera:*` attributes (body, cell, released frame, attached samples).
    /// Default: `true`.
    pub state_attributes: bool,
    /// Also write the attached samples as the mesh's primvar `tessera:attached`, which
    /// Blender keeps animated (with a modifier per cell, slower to play). Default: `true`.
    pub attached_primvar: bool,
}

impl Default for UsdSettings {
    fn default() -> Self {
        UsdSettings {
            frames: FrameRange::ALL,
            decimals: None,
            state_attributes: true,
            attached_primvar: true,
        }
    }
}

/// Writes the recording as a `.usda` file at `path` (through a temporary file renamed into
/// place). Progress counts bodies.
pub fn export_usd(
    input: &ExportInput<'_>,
    settings: &UsdSettings,
    path: &Path,
    progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    let mut summary = ExportSummary::default();
    let written = common::write_file_atomic(path, |out| {
        summary = write_usd_to(input, settings, out, path, progress)?;
        Ok(())
    })?;
    // The file's bytes, counted once by `add_file`.
    summary.bytes = 0;
    summary.add_file(path, written);
    Ok(summary)
}

/// Writes the recording as `.usda` text to `out`. Progress counts bodies.
pub fn write_usd<W: Write>(
    input: &ExportInput<'_>,
    settings: &UsdSettings,
    mut out: W,
    progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    write_usd_to(input, settings, &mut out, Path::new("<writer>"), progress)
}

fn write_usd_to(
    input: &ExportInput<'_>,
    settings: &UsdSettings,
    out: &mut dyn Write,
    path: &Path,
    mut progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    if settings.decimals.is_some_and(|d| d > 12) {
        return Err(ExportError::BadSetting {
            name: "decimals",
            value: format!("{:?}", settings.decimals),
            reason: "must be at most 12 (f32 holds about 7 significant digits)",
        });
    }
    let c = common::check(input, settings.frames)?;
    let fps = c.rec.fps;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(ExportError::BadFps { fps });
    }
    let names = body_names(c.rec);
    let first = c.number(c.frames[0]);
    let last = c.number(*c.frames.last().unwrap_or(&c.frames[0]));
    let io = common::io_at(path);
    let mut bytes = 0u64;
    let mut put = |out: &mut dyn Write, s: &str| -> Result<(), ExportError> {
        out.write_all(s.as_bytes()).map_err(&io)?;
        bytes += s.len() as u64;
        Ok(())
    };
    let header = format!(
        "#usda 1.0\n(\n    defaultPrim = \"cells\"\n    doc = \"tessera simulation: {} bodies, frames {first}-{last}\"\n    \
         startTimeCode = {first}\n    endTimeCode = {last}\n    timeCodesPerSecond = {fps}\n    \
         framesPerSecond = {fps}\n    upAxis = \"Y\"\n    metersPerUnit = 1\n)\n\ndef Xform \"cells\"\n{{\n",
        c.bodies
    );
    put(out, &header)?;
    let shapes = BodyShapes::new(c.tess, input.morph.as_ref(), c.bodies)?;
    let (mut vertices, mut faces) = (0usize, 0usize);
    const CHUNK: usize = 256;
    for start in (0..c.bodies).step_by(CHUNK) {
        let end = (start + CHUNK).min(c.bodies);
        let blocks: Vec<(String, usize, usize)> = (start..end)
            .into_par_iter()
            .map(|b| body_block(&c, &shapes, settings, &names[b], b))
            .collect();
        for (text, v, f) in blocks {
            put(out, &text)?;
            vertices += v;
            faces += f;
        }
        if let Some(p) = progress.as_mut() {
            p(end, c.bodies);
        }
    }
    put(out, "}\n")?;
    Ok(ExportSummary {
        bytes,
        frames: c.frames.len(),
        bodies: c.bodies,
        vertices,
        faces,
        ..Default::default()
    })
}

/// The exported frames (numbers) at which body `b`'s `flag` changes, the first included,
/// with its value from there on.
fn changes(c: &Checked<'_>, b: usize, flag: CellState) -> Vec<(i64, bool)> {
    let mut out = Vec::new();
    let mut prev: Option<bool> = None;
    for &f in &c.frames {
        let on = c.state(f, b).contains(flag);
        if prev != Some(on) {
            out.push((c.number(f), on));
        }
        prev = Some(on);
    }
    out
}

/// The text of body `b`'s prims, with its vertex and face counts.
/// A mesh's points: static (`None`) or at a time code, relative to the rest centroid.
type PointSamples = Vec<(Option<i64>, Vec<[f32; 3]>)>;

/// The points of body `b`'s mesh relative to its rest centroid: one static set for a cell, or
/// for a morphing body `(time code, points)` samples at the exported frames where its shape
/// changes (each constant stretch held by a sample at both its ends), with its shape's
/// triangles as faces.
fn mesh_points<'s>(
    c: &'s Checked<'s>,
    shapes: &'s BodyShapes,
    b: usize,
) -> (PointSamples, Vec<&'s [u32]>) {
    let origin = c.centroid(b);
    let local = |v: &[DVec3]| -> Vec<[f32; 3]> {
        v.iter().map(|&p| (p - origin).as_vec3().to_array()).collect()
    };
    let Some(m) = shapes.of(b) else {
        let poly = c.tess.polyhedra.cell(c.cell(b));
        let faces = poly.faces().filter(|f| f.len() >= 3).collect();
        return (vec![(None, local(poly.vertices))], faces);
    };
    let blends: Vec<f64> =
        c.frames.iter().map(|&f| shapes.blend(b, c.time(f)).unwrap_or(0.0)).collect();
    let mut samples = Vec::new();
    for (i, &f) in c.frames.iter().enumerate() {
        let prev = i.checked_sub(1).map(|j| blends[j]);
        let next = blends.get(i + 1).copied();
        if prev != Some(blends[i]) || next != Some(blends[i]) {
            samples.push((Some(c.number(f)), local(&m.shape.vertices_at(blends[i]))));
        }
    }
    (samples, m.shape.triangles.iter().map(|t| t.as_slice()).collect())
}

fn body_block(
    c: &Checked<'_>,
    shapes: &BodyShapes,
    s: &UsdSettings,
    name: &str,
    b: usize,
) -> (String, usize, usize) {
    let d = s.decimals;
    let mut t = String::with_capacity(128 * c.frames.len() + 4096);
    let num = |t: &mut String, x: f32| push_f32_decimals(t, x, d);
    t.push_str("    def Xform \"");
    t.push_str(name);
    t.push_str("\"\n    {\n");
    if s.state_attributes {
        let _ = writeln!(t, "        custom int tessera:body = {b}");
        let _ = writeln!(t, "        custom int tessera:cell = {}", c.cell(b));
        if let Some((frame, _)) = common::release(c, b) {
            let _ = writeln!(t, "        custom int tessera:releasedFrame = {frame}");
        }
        t.push_str("        custom bool tessera:attached.timeSamples = {\n");
        for (frame, on) in changes(c, b, CellState::ATTACHED) {
            let _ = writeln!(t, "            {frame}: {},", u8::from(on));
        }
        t.push_str("        }\n");
    }
    t.push_str("        double3 xformOp:translate.timeSamples = {\n");
    for &f in &c.frames {
        let (p, _) = c.centred_pose(f, b);
        let _ = write!(t, "            {}: (", c.number(f));
        num(&mut t, p.x);
        t.push_str(", ");
        num(&mut t, p.y);
        t.push_str(", ");
        num(&mut t, p.z);
        t.push_str("),\n");
    }
    t.push_str("        }\n        quatf xformOp:orient.timeSamples = {\n");
    for &f in &c.frames {
        let (_, q) = c.centred_pose(f, b);
        let _ = write!(t, "            {}: (", c.number(f));
        num(&mut t, q.w);
        t.push_str(", ");
        num(&mut t, q.x);
        t.push_str(", ");
        num(&mut t, q.y);
        t.push_str(", ");
        num(&mut t, q.z);
        t.push_str("),\n");
    }
    t.push_str("        }\n");
    let hides = c.frames.iter().any(|&f| c.state(f, b).contains(CellState::HIDDEN));
    if hides {
        t.push_str("        token visibility.timeSamples = {\n");
        for (frame, hidden) in changes(c, b, CellState::HIDDEN) {
            let token = if hidden { "invisible" } else { "inherited" };
            let _ = writeln!(t, "            {frame}: \"{token}\",");
        }
        // The same as a scale, for importers that ignore visibility samples: each change
        // is held from the frame before it, so nothing shrinks gradually.
        t.push_str("        }\n        float3 xformOp:scale.timeSamples = {\n");
        let mut prev: Option<bool> = None;
        let mut written: Option<usize> = None;
        for (i, &f) in c.frames.iter().enumerate() {
            let hidden = c.state(f, b).contains(CellState::HIDDEN);
            let held = i.checked_sub(1).filter(|&h| written != Some(h));
            if let (Some(h), true) = (held, prev.is_some_and(|p| p != hidden)) {
                let s = if hidden { 1 } else { 0 };
                let _ = writeln!(t, "            {}: ({s}, {s}, {s}),", c.number(c.frames[h]));
            }
            if prev != Some(hidden) {
                written = Some(i);
                let s = if hidden { 0 } else { 1 };
                let _ = writeln!(t, "            {}: ({s}, {s}, {s}),", c.number(f));
            }
            prev = Some(hidden);
        }
        t.push_str("        }\n        uniform token[] xformOpOrder = [\"xformOp:translate\", \"xformOp:orient\", \"xformOp:scale\"]\n");
    } else {
        t.push_str(
            "        uniform token[] xformOpOrder = [\"xformOp:translate\", \"xformOp:orient\"]\n",
        );
    }

    // The mesh, relative to the rest centroid.
    let (samples, polys) = mesh_points(c, shapes, b);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in samples.iter().flat_map(|(_, points)| points) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    let vec3 = |t: &mut String, v: [f32; 3]| {
        t.push('(');
        num(t, v[0]);
        t.push_str(", ");
        num(t, v[1]);
        t.push_str(", ");
        num(t, v[2]);
        t.push(')');
    };
    t.push_str("\n        def Mesh \"");
    t.push_str(name);
    t.push_str("\"\n        {\n            float3[] extent = [");
    vec3(&mut t, lo);
    t.push_str(", ");
    vec3(&mut t, hi);
    t.push_str("]\n            int[] faceVertexCounts = [");
    for (i, f) in polys.iter().enumerate() {
        if i > 0 {
            t.push_str(", ");
        }
        let _ = write!(t, "{}", f.len());
    }
    t.push_str("]\n            int[] faceVertexIndices = [");
    let mut firstk = true;
    for f in &polys {
        for &k in *f {
            if !firstk {
                t.push_str(", ");
            }
            firstk = false;
            let _ = write!(t, "{k}");
        }
    }
    let points = |t: &mut String, local: &[[f32; 3]]| {
        for (i, p) in local.iter().enumerate() {
            if i > 0 {
                t.push_str(", ");
            }
            vec3(t, *p);
        }
    };
    let count = samples.first().map_or(0, |(_, p)| p.len());
    match samples.as_slice() {
        [(None, local)] => {
            t.push_str("]\n            point3f[] points = [");
            points(&mut t, local);
        }
        _ => {
            t.push_str("]\n            point3f[] points.timeSamples = {\n");
            for (code, local) in &samples {
                let _ = write!(t, "                {}: [", code.unwrap_or(0));
                points(&mut t, local);
                t.push_str("],\n");
            }
            t.push_str("            }\n            uniform token subdivisionScheme = \"none\"\n");
        }
    }
    if matches!(samples.as_slice(), [(None, _)]) {
        t.push_str("]\n            uniform token subdivisionScheme = \"none\"\n");
    }
    if let Some(colors) = c.colors {
        t.push_str("            color3f[] primvars:displayColor = [");
        vec3(&mut t, colors[b]);
        t.push_str("] (\n                interpolation = \"constant\"\n            )\n");
    }
    if s.state_attributes && s.attached_primvar {
        t.push_str(
            "            bool[] primvars:tessera:attached (\n                interpolation = \"constant\"\n            )\n            bool[] primvars:tessera:attached.timeSamples = {\n",
        );
        for (frame, on) in changes(c, b, CellState::ATTACHED) {
            let _ = writeln!(t, "                {frame}: [{}],", u8::from(on));
        }
        t.push_str("            }\n");
    }
    t.push_str("        }\n    }\n");
    (t, count, polys.len())
}
