//! A [`Tessellation`] as one PLY file that mesh tools still open as a mesh.
//!
//! Layout (binary little endian by default; ASCII also round-trips exactly):
//!
//! ```text
//! element vertex V       property double x, y, z         (each cell's own vertices)
//! element face F         property list uchar|uint uint vertex_indices
//!                        property int cell                (the cell the face bounds)
//!                        property int neighbor            (cell on the other side, -1: surface)
//! element cell N         property double site_x site_y site_z volume
//!                        property double centroid_x centroid_y centroid_z
//!                        property uchar boundary
//!                        property double depth
//!                        property uint first_vertex vertex_count first_face face_count
//!                        property list uint uint neighbors
//!                        property list uint double facet_areas
//! ```
//!
//! Cells do not share vertices: each cell's vertices are written once for that cell, so
//! Blender or MeshLab show every cell as its own closed polyhedron (and ignore `cell`).
//! Reading gives back the identical tessellation, bit for bit.

use std::path::Path;

use glam::DVec3;
use tessera_core::{Adjacency, NO_NEIGHBOR, Polyhedra, Tessellation};

use crate::error::IoError;
use crate::files::read_file;
use crate::ply::{
    PlyColumn, PlyData, PlyElement, PlyFile, PlyFormat, PlyHeader, PlyList, PlyProperty,
    ScalarType, locate,
};

pub use crate::ply::CELL_ELEMENT;

const COMMENT: &str = "tessera tessellation 1";

fn scalar(name: &str, col: PlyColumn) -> PlyProperty {
    PlyProperty { name: name.into(), data: PlyData::Scalar(col) }
}

/// The PLY form of a tessellation (see the module documentation for the layout). Fails when
/// the tessellation is inconsistent (per-cell arrays of different lengths, face corners
/// outside their cell).
pub fn tessellation_to_ply(t: &Tessellation, format: PlyFormat) -> Result<PlyFile, IoError> {
    tess_to_ply(t, format, Path::new("<tessellation>"))
}

fn tess_to_ply(t: &Tessellation, format: PlyFormat, path: &Path) -> Result<PlyFile, IoError> {
    let bad = |message: String| IoError::Inconsistent { path: path.to_path_buf(), message };
    t.validate().map_err(|e| bad(format!("the tessellation is inconsistent: {e}")))?;
    let p = &t.polyhedra;
    let n = t.len();
    let well_formed = p.vertex_start.len() == n + 1
        && p.face_start.len() == n + 1
        && p.corner_start.len() == p.face_neighbor.len() + 1
        && p.vertex_start.last().is_some_and(|&v| v as usize == p.vertices.len())
        && p.face_start.last().is_some_and(|&f| f as usize == p.face_neighbor.len())
        && p.corner_start.last().is_some_and(|&c| c as usize == p.corners.len())
        && p.vertex_start.windows(2).all(|w| w[0] <= w[1])
        && p.face_start.windows(2).all(|w| w[0] <= w[1])
        && p.corner_start.windows(2).all(|w| w[0] <= w[1]);
    if !well_formed {
        return Err(bad("the polyhedra's row offsets do not match their arrays".into()));
    }
    let adj = &t.adjacency;
    if adj.offsets.len() != n + 1
        || adj.neighbors.len() != adj.areas.len()
        || adj.offsets.last().is_some_and(|&o| o as usize != adj.neighbors.len())
        || adj.offsets.windows(2).any(|w| w[0] > w[1])
    {
        return Err(bad("the adjacency's row offsets do not match its arrays".into()));
    }

    // Faces: corners as global vertex indices, owner cell and neighbour.
    let face_count = p.face_neighbor.len();
    let mut owner = Vec::with_capacity(face_count);
    let mut global = Vec::with_capacity(p.corners.len());
    let mut max_corners = 0usize;
    for c in 0..n {
        let (v0, v1) = (p.vertex_start[c], p.vertex_start[c + 1]);
        for f in p.face_start[c] as usize..p.face_start[c + 1] as usize {
            owner.push(c as i32);
            let corners = &p.corners[p.corner_start[f] as usize..p.corner_start[f + 1] as usize];
            max_corners = max_corners.max(corners.len());
            for &k in corners {
                if k >= v1 - v0 {
                    return Err(bad(format!(
                        "face {f} of cell {c} uses vertex {k} but the cell has {}",
                        v1 - v0
                    )));
                }
                global.push(v0 + k);
            }
        }
    }
    let neighbor: Vec<i32> =
        p.face_neighbor.iter().map(|&x| if x == NO_NEIGHBOR { -1 } else { x as i32 }).collect();
    let count_type = if max_corners <= u8::MAX as usize { ScalarType::U8 } else { ScalarType::U32 };
    let face_offsets = p.corner_start.iter().map(|&c| c as usize).collect();

    let axis = |v: &[DVec3], k: usize| PlyColumn::F64(v.iter().map(|x| x[k]).collect());
    let vertex = PlyElement {
        name: "vertex".into(),
        count: p.vertices.len(),
        properties: vec![
            scalar("x", axis(&p.vertices, 0)),
            scalar("y", axis(&p.vertices, 1)),
            scalar("z", axis(&p.vertices, 2)),
        ],
    };
    let face = PlyElement {
        name: "face".into(),
        count: face_count,
        properties: vec![
            PlyProperty {
                name: "vertex_indices".into(),
                data: PlyData::List(PlyList {
                    count_type,
                    offsets: face_offsets,
                    values: PlyColumn::U32(global),
                }),
            },
            scalar("cell", PlyColumn::I32(owner)),
            scalar("neighbor", PlyColumn::I32(neighbor)),
        ],
    };
    let starts = |s: &[u32]| PlyColumn::U32(s[..n].to_vec());
    let counts = |s: &[u32]| PlyColumn::U32(s.windows(2).map(|w| w[1] - w[0]).collect());
    let adj_offsets: Vec<usize> = adj.offsets.iter().map(|&o| o as usize).collect();
    let cell = PlyElement {
        name: CELL_ELEMENT.into(),
        count: n,
        properties: vec![
            scalar("site_x", axis(&t.sites, 0)),
            scalar("site_y", axis(&t.sites, 1)),
            scalar("site_z", axis(&t.sites, 2)),
            scalar("volume", PlyColumn::F64(t.volumes.clone())),
            scalar("centroid_x", axis(&t.centroids, 0)),
            scalar("centroid_y", axis(&t.centroids, 1)),
            scalar("centroid_z", axis(&t.centroids, 2)),
            scalar("boundary", PlyColumn::U8(t.boundary.iter().map(|&b| b as u8).collect())),
            scalar("depth", PlyColumn::F64(t.depth.clone())),
            scalar("first_vertex", starts(&p.vertex_start)),
            scalar("vertex_count", counts(&p.vertex_start)),
            scalar("first_face", starts(&p.face_start)),
            scalar("face_count", counts(&p.face_start)),
            PlyProperty {
                name: "neighbors".into(),
                data: PlyData::List(PlyList {
                    count_type: ScalarType::U32,
                    offsets: adj_offsets.clone(),
                    values: PlyColumn::U32(adj.neighbors.clone()),
                }),
            },
            PlyProperty {
                name: "facet_areas".into(),
                data: PlyData::List(PlyList {
                    count_type: ScalarType::U32,
                    offsets: adj_offsets,
                    values: PlyColumn::F64(adj.areas.clone()),
                }),
            },
        ],
    };
    Ok(PlyFile {
        format,
        comments: vec![COMMENT.into()],
        obj_info: vec![],
        elements: vec![vertex, face, cell],
    })
}

/// Writes a tessellation as one PLY file (see the module documentation).
pub fn write_tessellation(path: &Path, t: &Tessellation, format: PlyFormat) -> Result<(), IoError> {
    let file = tess_to_ply(t, format, path)?;
    crate::ply::write_ply(path, &file)
}

/// Reads a tessellation written by [`write_tessellation`].
pub fn read_tessellation(path: &Path) -> Result<Tessellation, IoError> {
    let bytes = read_file(path)?;
    read_at(&bytes, path)
}

/// [`read_tessellation`] on bytes in memory; `name` stands for the file in errors.
pub fn read_tessellation_from_bytes(bytes: &[u8], name: &str) -> Result<Tessellation, IoError> {
    read_at(bytes, Path::new(name))
}

/// Whether a PLY file holds a tessellation (it has a `cell` element besides `vertex` and
/// `face`). Reads the header only.
pub fn is_tessellation_ply(path: &Path) -> Result<bool, IoError> {
    Ok(crate::ply::read_ply_header(path)?.is_tessellation())
}

fn element<'a>(
    file: &'a PlyFile,
    name: &str,
    path: &Path,
) -> Result<(usize, &'a PlyElement), IoError> {
    file.elements.iter().enumerate().find(|(_, e)| e.name == name).ok_or_else(|| IoError::Missing {
        path: path.to_path_buf(),
        what: format!("the '{name}' element (is this a tessellation PLY?)"),
    })
}

fn column<'a>(e: &'a PlyElement, name: &str, path: &Path) -> Result<&'a PlyColumn, IoError> {
    e.scalar(name).ok_or_else(|| IoError::Missing {
        path: path.to_path_buf(),
        what: format!("the scalar property '{name}' of element '{}'", e.name),
    })
}

fn list<'a>(e: &'a PlyElement, name: &str, path: &Path) -> Result<&'a PlyList, IoError> {
    e.list(name).ok_or_else(|| IoError::Missing {
        path: path.to_path_buf(),
        what: format!("the list property '{name}' of element '{}'", e.name),
    })
}

/// A column as integers, each required to be in `0..=max` (else an error at that entry).
fn ints(
    e: &PlyElement,
    name: &str,
    min: i64,
    max: i64,
    fail: &dyn Fn(usize, String) -> IoError,
    path: &Path,
) -> Result<Vec<i64>, IoError> {
    let c = column(e, name, path)?;
    (0..c.len())
        .map(|i| match c.get_i64(i) {
            Some(v) if (min..=max).contains(&v) => Ok(v),
            v => Err(fail(i, format!("{name} = {v:?} is out of range {min}..={max}"))),
        })
        .collect()
}

// Face and cell indices run over several parallel arrays at once.
#[allow(clippy::needless_range_loop)]
fn read_at(bytes: &[u8], path: &Path) -> Result<Tessellation, IoError> {
    let header: PlyHeader = crate::ply::parse_ply_header_at(bytes, path)?;
    let file = crate::ply::read_body_at(bytes, &header, path)?;
    let (ve, vertex) = element(&file, "vertex", path)?;
    let (fe, face) = element(&file, "face", path)?;
    let (ce, cell) = element(&file, CELL_ELEMENT, path)?;
    let at = |e: usize, i: usize| locate(bytes, &header, e, i);
    let inconsistent = |e: usize, what: &'static str| {
        move |i: usize, message: String| IoError::Inconsistent {
            path: path.to_path_buf(),
            message: format!("{what} {i} ({}): {message}", at(e, i)),
        }
    };
    let n = cell.count;
    let nv = vertex.count;
    let nf = face.count;
    if nv > u32::MAX as usize || nf > u32::MAX as usize || n > u32::MAX as usize - 1 {
        return Err(IoError::Inconsistent {
            path: path.to_path_buf(),
            message: "more than 2^32 vertices, faces or cells".into(),
        });
    }

    let xyz =
        |e: &PlyElement, ei: usize, names: [&str; 3], what: &str| -> Result<Vec<DVec3>, IoError> {
            let cols = names.map(|k| column(e, k, path).map(PlyColumn::to_f64_vec));
            let [x, y, z] = cols;
            let (x, y, z) = (x?, y?, z?);
            let v: Vec<DVec3> = (0..e.count).map(|i| DVec3::new(x[i], y[i], z[i])).collect();
            if let Some(i) = v.iter().position(|p| !p.is_finite()) {
                return Err(IoError::NonFinite {
                    path: path.to_path_buf(),
                    location: at(ei, i),
                    element: what.into(),
                    index: i,
                    value: format!("{:?}", v[i]),
                });
            }
            Ok(v)
        };
    let vertices = xyz(vertex, ve, ["x", "y", "z"], "vertex")?;
    let sites = xyz(cell, ce, ["site_x", "site_y", "site_z"], "cell site")?;
    let centroids = xyz(cell, ce, ["centroid_x", "centroid_y", "centroid_z"], "cell centroid")?;
    let volumes = column(cell, "volume", path)?.to_f64_vec();
    let depth = column(cell, "depth", path)?.to_f64_vec();
    let boundary_col = column(cell, "boundary", path)?;
    let boundary: Vec<bool> =
        (0..n).map(|i| boundary_col.get_f64(i).unwrap_or(0.0) != 0.0).collect();

    let cell_err = inconsistent(ce, "cell");
    let big = u32::MAX as i64;
    let first_vertex = ints(cell, "first_vertex", 0, big, &cell_err, path)?;
    let vertex_count = ints(cell, "vertex_count", 0, big, &cell_err, path)?;
    let first_face = ints(cell, "first_face", 0, big, &cell_err, path)?;
    let face_count = ints(cell, "face_count", 0, big, &cell_err, path)?;
    let mut vertex_start = Vec::with_capacity(n + 1);
    let mut face_start = Vec::with_capacity(n + 1);
    let (mut v_end, mut f_end) = (0i64, 0i64);
    for c in 0..n {
        if first_vertex[c] != v_end || first_face[c] != f_end {
            return Err(cell_err(
                c,
                "cells must own consecutive vertices and faces, in order".into(),
            ));
        }
        vertex_start.push(v_end as u32);
        face_start.push(f_end as u32);
        v_end = v_end.saturating_add(vertex_count[c]);
        f_end = f_end.saturating_add(face_count[c]);
    }
    if v_end != nv as i64 || f_end != nf as i64 {
        return Err(IoError::Inconsistent {
            path: path.to_path_buf(),
            message: format!(
                "the cells own {v_end} vertices and {f_end} faces, the file has {nv} and {nf}"
            ),
        });
    }
    vertex_start.push(nv as u32);
    face_start.push(nf as u32);

    let face_err = inconsistent(fe, "face");
    let owner = ints(face, "cell", 0, n as i64 - 1, &face_err, path)?;
    let neighbor = ints(face, "neighbor", -1, n as i64 - 1, &face_err, path)?;
    let corners_list = list(face, "vertex_indices", path)?;
    if corners_list.values.len() > u32::MAX as usize {
        return Err(face_err(0, "more than 2^32 face corners".into()));
    }
    let mut corner_start = Vec::with_capacity(nf + 1);
    corner_start.push(0u32);
    let mut corners = Vec::with_capacity(corners_list.values.len());
    for c in 0..n {
        let (v0, v1) = (vertex_start[c] as i64, vertex_start[c + 1] as i64);
        for f in face_start[c] as usize..face_start[c + 1] as usize {
            if owner[f] != c as i64 {
                return Err(face_err(
                    f,
                    format!("belongs to cell {} but lies in cell {c}'s rows", owner[f]),
                ));
            }
            let range =
                corners_list.range(f).ok_or_else(|| face_err(f, "bad corner list".into()))?;
            for i in range {
                let g = corners_list.values.get_i64(i).unwrap_or(-1);
                if g < v0 || g >= v1 {
                    return Err(IoError::IndexOutOfRange {
                        path: path.to_path_buf(),
                        location: at(fe, f),
                        face: f,
                        vertex: g,
                        vertex_count: nv,
                    });
                }
                corners.push((g - v0) as u32);
            }
            corner_start.push(corners.len() as u32);
        }
    }
    let face_neighbor =
        neighbor.iter().map(|&x| if x < 0 { NO_NEIGHBOR } else { x as u32 }).collect();

    let nb = list(cell, "neighbors", path)?;
    let areas = list(cell, "facet_areas", path)?;
    if nb.offsets != areas.offsets {
        return Err(cell_err(0, "the neighbors and facet_areas lists differ in length".into()));
    }
    let mut neighbors = Vec::with_capacity(nb.values.len());
    for c in 0..n {
        for i in nb.range(c).ok_or_else(|| cell_err(c, "bad neighbour list".into()))? {
            match nb.values.get_i64(i) {
                Some(x) if (0..n as i64).contains(&x) => neighbors.push(x as u32),
                x => return Err(cell_err(c, format!("neighbour {x:?} is not a cell"))),
            }
        }
    }
    if nb.values.len() > u32::MAX as usize {
        return Err(cell_err(0, "more than 2^32 neighbour entries".into()));
    }
    let adjacency = Adjacency {
        offsets: nb.offsets.iter().map(|&o| o as u32).collect(),
        neighbors,
        areas: areas.values.to_f64_vec(),
    };
    let polyhedra =
        Polyhedra { vertex_start, vertices, face_start, corner_start, corners, face_neighbor };
    Ok(Tessellation { sites, volumes, centroids, boundary, depth, polyhedra, adjacency })
}
