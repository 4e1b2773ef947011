//! Per-frame cell mesh sequences: one PLY or OBJ file per frame (`cells.0001.ply`, ...)
//! holding every visible body's polyhedron posed at that frame.
//!
//! Faces are the cells' polygons (not triangulated), each body with its own vertices. In a
//! morph a body's faces are its morph shape's triangles from the frame its morph begins (the
//! cell changing into its target cell, see tessera-effects' `MorphShape`).
//!
//! - PLY (binary little-endian by default, or ASCII): `element vertex` with `float x, y, z`;
//!   `element face` with `list uchar int vertex_indices` (`list int int` if a face has more
//!   than 255 corners), `int cell` (the template cell) and `int body`, plus `uchar red,
//!   green, blue` when per-body colours are given. Blender, Houdini, MeshLab and Open3D read
//!   face properties (Houdini as primitive attributes of those names).
//! - OBJ: one `o NAME` object per body (names as [`body_names`](super::body_names), so the
//!   cell index is in the name), `v` and `f` lines; OBJ has no place for other attributes.
//!
//! Frames are chosen by [`FrameRange`] so a render farm can split them; with
//! `skip_existing` a file already on disk is left alone. Files are written through a
//! temporary name and renamed when complete, so an interrupted task leaves no truncated file
//! that a rerun would skip.

use std::fmt::Write as _;
use std::path::Path;

use tessera_core::CellState;
use tessera_core::glam::{DVec3, Vec3};

use super::common::{self, Checked, PerFrame, body_names};
use super::morph::BodyShapes;
use super::{ExportError, ExportInput, ExportSummary, FrameRange, Progress};

/// File format of a mesh sequence.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MeshFormat {
    /// Stanford PLY with per-face `cell` and `body` properties.
    #[default]
    Ply,
    /// Wavefront OBJ with one object per body.
    Obj,
}

/// Settings of [`export_mesh_sequence`].
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSequenceSettings {
    /// Frames to write. Default: all.
    pub frames: FrameRange,
    /// File name pattern; its first run of `#` becomes the frame number, zero-padded to the
    /// run's length, and `.ply` or `.obj` is appended. Default: `"cells.####"`.
    pub pattern: String,
    /// File format. Default: [`MeshFormat::Ply`].
    pub format: MeshFormat,
    /// PLY only: write ASCII instead of binary little-endian. Default: `false`.
    pub ascii: bool,
    /// Leave files that already exist alone (for resuming a farm task). Default: `false`.
    pub skip_existing: bool,
}

impl Default for MeshSequenceSettings {
    fn default() -> Self {
        MeshSequenceSettings {
            frames: FrameRange::ALL,
            pattern: "cells.####".into(),
            format: MeshFormat::Ply,
            ascii: false,
            skip_existing: false,
        }
    }
}

/// Writes one mesh file per selected frame into folder `dir` (created when missing).
/// Progress counts frames.
pub fn export_mesh_sequence(
    input: &ExportInput<'_>,
    settings: &MeshSequenceSettings,
    dir: &Path,
    progress: Progress<'_>,
) -> Result<ExportSummary, ExportError> {
    let c = common::check(input, settings.frames)?;
    let names = body_names(c.rec);
    let extension = match settings.format {
        MeshFormat::Ply => ".ply",
        MeshFormat::Obj => ".obj",
    };
    let job = PerFrame {
        dir,
        pattern: &settings.pattern,
        extension,
        skip_existing: settings.skip_existing,
    };
    let shapes = BodyShapes::new(c.tess, input.morph.as_ref(), c.bodies)?;
    common::per_frame(&c, &job, progress, |f, path, out| {
        let mut buf = Vec::with_capacity(1 << 20);
        let counts = match settings.format {
            MeshFormat::Ply => ply_frame(&c, &shapes, f, settings.ascii, &mut buf),
            MeshFormat::Obj => obj_frame(&c, &shapes, f, &names, &mut buf),
        };
        out.write_all(&buf).map_err(|e| ExportError::io(path, e))?;
        Ok(counts)
    })
}

/// One body at one frame: its posed vertices and its faces (its cell's polygons, or its morph
/// shape's triangles once its morph has begun).
struct Geometry<'s> {
    body: usize,
    vertices: Vec<Vec3>,
    faces: Vec<&'s [u32]>,
}

/// The visible bodies' geometry at recorded frame `f`.
fn geometry<'s>(c: &'s Checked<'s>, shapes: &'s BodyShapes, f: usize) -> Vec<Geometry<'s>> {
    let t = c.time(f);
    (0..c.bodies)
        .filter(|&b| !c.state(f, b).contains(CellState::HIDDEN))
        .map(|b| {
            let pose = c.pose(f, b);
            let place = |v: DVec3| pose.transform_point(v.as_vec3());
            match (shapes.vertices_at(b, t), shapes.of(b)) {
                (Some(v), Some(m)) => Geometry {
                    body: b,
                    vertices: v.into_iter().map(place).collect(),
                    faces: m.shape.triangles.iter().map(|t| t.as_slice()).collect(),
                },
                _ => {
                    let poly = c.tess.polyhedra.cell(c.cell(b));
                    Geometry {
                        body: b,
                        vertices: poly.vertices.iter().map(|&v| place(v)).collect(),
                        faces: poly.faces().filter(|f| f.len() >= 3).collect(),
                    }
                }
            }
        })
        .collect()
}

/// Writes frame `f` as PLY into `out`; returns (vertices, faces).
fn ply_frame(
    c: &Checked<'_>,
    shapes: &BodyShapes,
    f: usize,
    ascii: bool,
    out: &mut Vec<u8>,
) -> (usize, usize) {
    let bodies = geometry(c, shapes, f);
    let (mut nv, mut nf, mut max_corners) = (0usize, 0usize, 0usize);
    for g in &bodies {
        nv += g.vertices.len();
        nf += g.faces.len();
        max_corners = g.faces.iter().fold(max_corners, |m, f| m.max(f.len()));
    }
    let wide = max_corners > 255;
    let mut h = String::new();
    h.push_str("ply\n");
    h.push_str(if ascii { "format ascii 1.0\n" } else { "format binary_little_endian 1.0\n" });
    h.push_str(&format!("comment tessera cells, frame {} time {}\n", c.number(f), c.time(f)));
    h.push_str(&format!(
        "element vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
    ));
    h.push_str(&format!("element face {nf}\n"));
    h.push_str(if wide {
        "property list int int vertex_indices\n"
    } else {
        "property list uchar int vertex_indices\n"
    });
    h.push_str("property int cell\nproperty int body\n");
    if c.colors.is_some() {
        h.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    h.push_str("end_header\n");
    out.extend_from_slice(h.as_bytes());
    let mut line = String::new();
    for g in &bodies {
        for p in &g.vertices {
            if ascii {
                line.clear();
                common::push_f32(&mut line, p.x);
                line.push(' ');
                common::push_f32(&mut line, p.y);
                line.push(' ');
                common::push_f32(&mut line, p.z);
                line.push('\n');
                out.extend_from_slice(line.as_bytes());
            } else {
                for x in p.to_array() {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
    }
    let mut base = 0u32;
    for g in &bodies {
        let b = g.body;
        let cell = c.cell(b);
        let rgb = c.colors.map(|cols| cols[b].map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8));
        for face in &g.faces {
            if ascii {
                line.clear();
                let _ = write!(line, "{}", face.len());
                for &k in *face {
                    line.push(' ');
                    let _ = write!(line, "{}", base + k);
                }
                let _ = write!(line, " {cell} {b}");
                if let Some([r, g, bl]) = rgb {
                    let _ = write!(line, " {r} {g} {bl}");
                }
                line.push('\n');
                out.extend_from_slice(line.as_bytes());
            } else {
                if wide {
                    out.extend_from_slice(&(face.len() as i32).to_le_bytes());
                } else {
                    out.push(face.len() as u8);
                }
                for &k in *face {
                    out.extend_from_slice(&((base + k) as i32).to_le_bytes());
                }
                out.extend_from_slice(&(cell as i32).to_le_bytes());
                out.extend_from_slice(&(b as i32).to_le_bytes());
                if let Some(rgb) = rgb {
                    out.extend_from_slice(&rgb);
                }
            }
        }
        base += g.vertices.len() as u32;
    }
    (nv, nf)
}

/// Writes frame `f` as OBJ into `out`; returns (vertices, faces).
fn obj_frame(
    c: &Checked<'_>,
    shapes: &BodyShapes,
    f: usize,
    names: &[String],
    out: &mut Vec<u8>,
) -> (usize, usize) {
    let mut t = String::with_capacity(1 << 16);
    let _ = writeln!(t, "# tessera cells, frame {} time {}", c.number(f), c.time(f));
    let (mut nv, mut nf) = (0usize, 0usize);
    let mut base = 1usize;
    for g in geometry(c, shapes, f) {
        t.push_str("o ");
        t.push_str(&names[g.body]);
        t.push('\n');
        for p in &g.vertices {
            t.push_str("v ");
            common::push_f32(&mut t, p.x);
            t.push(' ');
            common::push_f32(&mut t, p.y);
            t.push(' ');
            common::push_f32(&mut t, p.z);
            t.push('\n');
        }
        for face in &g.faces {
            t.push('f');
            for &k in *face {
                t.push(' ');
                let _ = write!(t, "{}", base + k as usize);
            }
            t.push('\n');
            nf += 1;
        }
        nv += g.vertices.len();
        base += g.vertices.len();
        if t.len() > 1 << 20 {
            out.extend_from_slice(t.as_bytes());
            t.clear();
        }
    }
    out.extend_from_slice(t.as_bytes());
    (nv, nf)
}
