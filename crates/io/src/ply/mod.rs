//! PLY: a reader for any PLY file (ASCII, binary little and big endian; any elements, any
//! scalar and list properties in any order) into a columnar [`PlyFile`], fast paths for point
//! clouds and meshes, and writers.
//!
//! The reader loads the whole file into memory and decodes each element in one pass. An
//! element whose properties are all scalars has a fixed entry size, so its size is checked
//! once and each column is decoded with a stride; elements with lists (faces) are decoded
//! entry by entry.
//!
//! Point clouds use the `vertex` element: `x y z` (required), `nx ny nz` (optional normals),
//! `red green blue [alpha]` (optional colours, `uchar` 0-255 or float 0-1). Meshes add the
//! `face` element's `vertex_indices` (or `vertex_index`) list; polygons are split into
//! triangle fans.

mod read;
mod types;
mod write;

use std::path::Path;

use glam::Vec3;
use tessera_core::{PointCloud, TriMesh};

pub use types::{
    CELL_ELEMENT, PlyColumn, PlyData, PlyElement, PlyElementDef, PlyFile, PlyFormat, PlyHeader,
    PlyList, PlyProperty, PlyPropertyDef, PropertyKind, ScalarType,
};

pub(crate) use read::locate;
use read::name_path;

use crate::error::{IoError, Location};
use crate::files::{read_file, write_file};

/// Reads any PLY file into its generic, columnar form.
pub fn read_ply(path: &Path) -> Result<PlyFile, IoError> {
    let bytes = read_file(path)?;
    read_ply_at(&bytes, path)
}

/// Reads a PLY file held in memory; `name` stands for the file in errors.
pub fn read_ply_from_bytes(bytes: &[u8], name: &str) -> Result<PlyFile, IoError> {
    read_ply_at(bytes, &name_path(name))
}

pub(crate) fn parse_ply_header_at(bytes: &[u8], path: &Path) -> Result<PlyHeader, IoError> {
    read::parse_header(bytes, path)
}

pub(crate) fn read_body_at(
    bytes: &[u8],
    header: &PlyHeader,
    path: &Path,
) -> Result<PlyFile, IoError> {
    read::read_body(bytes, header, path)
}

pub(crate) fn read_ply_at(bytes: &[u8], path: &Path) -> Result<PlyFile, IoError> {
    let header = read::parse_header(bytes, path)?;
    read::read_body(bytes, &header, path)
}

/// Reads only the header of a PLY file (element names, counts and properties), without
/// reading its data: what `tessera info` needs to describe a large file quickly.
pub fn read_ply_header(path: &Path) -> Result<PlyHeader, IoError> {
    read::read_header_from_file(path)
}

/// Parses the header at the start of an in-memory PLY file; `name` stands for the file in
/// errors.
pub fn parse_ply_header(bytes: &[u8], name: &str) -> Result<PlyHeader, IoError> {
    read::parse_header(bytes, &name_path(name))
}

/// Writes a generic PLY file in `file.format`.
pub fn write_ply(path: &Path, file: &PlyFile) -> Result<(), IoError> {
    let bytes = write::encode(file, path)?;
    write_file(path, &bytes)
}

/// Encodes a generic PLY file in memory; `name` stands for the file in errors.
pub fn ply_to_bytes(file: &PlyFile, name: &str) -> Result<Vec<u8>, IoError> {
    write::encode(file, &name_path(name))
}

/// Reads a point cloud from a PLY file (the `vertex` element; other elements are read and
/// ignored).
pub fn read_ply_cloud(path: &Path) -> Result<PointCloud, IoError> {
    let bytes = read_file(path)?;
    cloud_at(&bytes, path)
}

/// [`read_ply_cloud`] on bytes in memory; `name` stands for the file in errors.
pub fn read_ply_cloud_from_bytes(bytes: &[u8], name: &str) -> Result<PointCloud, IoError> {
    cloud_at(bytes, &name_path(name))
}

/// Reads a triangle mesh from a PLY file (`vertex` and `face`; polygons become triangle fans).
pub fn read_ply_mesh(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_file(path)?;
    mesh_at(&bytes, path)
}

/// [`read_ply_mesh`] on bytes in memory; `name` stands for the file in errors.
pub fn read_ply_mesh_from_bytes(bytes: &[u8], name: &str) -> Result<TriMesh, IoError> {
    mesh_at(bytes, &name_path(name))
}

/// Writes a point cloud: `x y z` as float, plus `nx ny nz` (float) and
/// `red green blue alpha` (uchar) when the cloud has them.
pub fn write_ply_cloud(path: &Path, cloud: &PointCloud, format: PlyFormat) -> Result<(), IoError> {
    let file = cloud_to_ply(cloud, format, path)?;
    write_ply(path, &file)
}

/// Writes a triangle mesh: `vertex` (`x y z` float) and `face` (`vertex_indices`, a
/// `uchar`-counted list of `uint`).
pub fn write_ply_mesh(path: &Path, mesh: &TriMesh, format: PlyFormat) -> Result<(), IoError> {
    let file = mesh_to_ply(mesh, format);
    write_ply(path, &file)
}

/// The generic PLY form of a point cloud, as [`write_ply_cloud`] writes it. Fails when the
/// normals or colours do not have one entry per point.
pub fn point_cloud_to_ply(cloud: &PointCloud, format: PlyFormat) -> Result<PlyFile, IoError> {
    cloud_to_ply(cloud, format, Path::new("<point cloud>"))
}

fn cloud_to_ply(cloud: &PointCloud, format: PlyFormat, path: &Path) -> Result<PlyFile, IoError> {
    let n = cloud.positions.len();
    let mut properties = xyz_properties(&cloud.positions, ["x", "y", "z"]);
    if let Some(normals) = &cloud.normals {
        if normals.len() != n {
            return Err(IoError::Inconsistent {
                path: path.to_path_buf(),
                message: format!("the cloud has {n} points but {} normals", normals.len()),
            });
        }
        properties.extend(xyz_properties(normals, ["nx", "ny", "nz"]));
    }
    if let Some(colors) = &cloud.colors {
        if colors.len() != n {
            return Err(IoError::Inconsistent {
                path: path.to_path_buf(),
                message: format!("the cloud has {n} points but {} colours", colors.len()),
            });
        }
        for (k, name) in ["red", "green", "blue", "alpha"].into_iter().enumerate() {
            properties.push(PlyProperty {
                name: name.into(),
                data: PlyData::Scalar(PlyColumn::U8(colors.iter().map(|c| c[k]).collect())),
            });
        }
    }
    Ok(PlyFile {
        format,
        comments: vec!["written by tessera".into()],
        obj_info: vec![],
        elements: vec![PlyElement { name: "vertex".into(), count: n, properties }],
    })
}

/// The generic PLY form of a triangle mesh, as [`write_ply_mesh`] writes it.
pub fn mesh_to_ply(mesh: &TriMesh, format: PlyFormat) -> PlyFile {
    let properties = xyz_properties(&mesh.positions, ["x", "y", "z"]);
    let offsets = (0..=mesh.triangles.len()).map(|i| 3 * i).collect();
    let values = PlyColumn::U32(mesh.triangles.iter().flatten().copied().collect());
    PlyFile {
        format,
        comments: vec!["written by tessera".into()],
        obj_info: vec![],
        elements: vec![
            PlyElement { name: "vertex".into(), count: mesh.positions.len(), properties },
            PlyElement {
                name: "face".into(),
                count: mesh.triangles.len(),
                properties: vec![PlyProperty {
                    name: "vertex_indices".into(),
                    data: PlyData::List(PlyList { count_type: ScalarType::U8, offsets, values }),
                }],
            },
        ],
    }
}

fn xyz_properties(v: &[Vec3], names: [&str; 3]) -> Vec<PlyProperty> {
    (0..3)
        .map(|k| PlyProperty {
            name: names[k].into(),
            data: PlyData::Scalar(PlyColumn::F32(v.iter().map(|p| p[k]).collect())),
        })
        .collect()
}

/// Reads the header and body, keeping the header for locating errors afterwards.
fn parse_all(bytes: &[u8], path: &Path) -> Result<(PlyHeader, PlyFile), IoError> {
    let header = read::parse_header(bytes, path)?;
    let file = read::read_body(bytes, &header, path)?;
    Ok((header, file))
}

/// The `vertex` element, or an error naming what is missing.
fn vertex_element<'a>(file: &'a PlyFile, path: &Path) -> Result<(usize, &'a PlyElement), IoError> {
    file.elements.iter().enumerate().find(|(_, e)| e.name == "vertex").ok_or_else(|| {
        IoError::Missing { path: path.to_path_buf(), what: "the 'vertex' element".into() }
    })
}

/// Three scalar columns as vectors, checking that each value is finite.
fn vec3_columns(
    bytes: &[u8],
    header: &PlyHeader,
    (e, element): (usize, &PlyElement),
    names: [&str; 3],
    what: &str,
    path: &Path,
) -> Result<Option<Vec<Vec3>>, IoError> {
    let cols: Vec<Option<&PlyColumn>> = names.iter().map(|n| element.scalar(n)).collect();
    let (Some(x), Some(y), Some(z)) = (cols[0], cols[1], cols[2]) else {
        if cols.iter().all(Option::is_none) {
            return Ok(None);
        }
        return Err(IoError::Missing {
            path: path.to_path_buf(),
            what: format!(
                "one of the scalar properties {} of element '{}'",
                names.join(", "),
                element.name
            ),
        });
    };
    let out: Vec<Vec3> = match (x, y, z) {
        (PlyColumn::F32(x), PlyColumn::F32(y), PlyColumn::F32(z)) => {
            x.iter().zip(y).zip(z).map(|((&x, &y), &z)| Vec3::new(x, y, z)).collect()
        }
        _ => {
            let (x, y, z) = (x.to_f32_vec(), y.to_f32_vec(), z.to_f32_vec());
            x.iter().zip(&y).zip(&z).map(|((&x, &y), &z)| Vec3::new(x, y, z)).collect()
        }
    };
    if let Some(index) = out.iter().position(|v| !v.is_finite()) {
        return Err(IoError::NonFinite {
            path: path.to_path_buf(),
            location: locate(bytes, header, e, index),
            element: what.to_string(),
            index,
            value: format!("{:?}", out[index]),
        });
    }
    Ok(Some(out))
}

/// `red green blue [alpha]` as RGBA bytes (floats are taken as 0-1).
fn colors(element: &PlyElement) -> Option<Vec<[u8; 4]>> {
    let names = |n: [&'static str; 4]| n.map(|n| element.scalar(n));
    let mut cols = names(["red", "green", "blue", "alpha"]);
    if cols[0].is_none() {
        cols = names(["r", "g", "b", "a"]);
    }
    let (Some(r), Some(g), Some(b)) = (cols[0], cols[1], cols[2]) else { return None };
    let channel = |c: &PlyColumn, i: usize| -> u8 {
        let v = c.get_f64(i).unwrap_or(0.0);
        let v = if c.scalar_type().is_float() { v * 255.0 } else { v };
        v.round().clamp(0.0, 255.0) as u8
    };
    if let (PlyColumn::U8(r), PlyColumn::U8(g), PlyColumn::U8(b)) = (r, g, b) {
        let alpha = match cols[3] {
            Some(PlyColumn::U8(a)) => Some(a),
            _ => None,
        };
        if alpha.is_some() || cols[3].is_none() {
            return Some(
                (0..r.len()).map(|i| [r[i], g[i], b[i], alpha.map_or(255, |a| a[i])]).collect(),
            );
        }
    }
    Some(
        (0..r.len())
            .map(|i| {
                [
                    channel(r, i),
                    channel(g, i),
                    channel(b, i),
                    cols[3].map_or(255, |a| channel(a, i)),
                ]
            })
            .collect(),
    )
}

fn cloud_at(bytes: &[u8], path: &Path) -> Result<PointCloud, IoError> {
    let (header, file) = parse_all(bytes, path)?;
    let vertex = vertex_element(&file, path)?;
    let positions = vec3_columns(bytes, &header, vertex, ["x", "y", "z"], "vertex", path)?
        .ok_or_else(|| IoError::Missing {
            path: path.to_path_buf(),
            what: "the properties x, y, z of element 'vertex'".into(),
        })?;
    let normals = vec3_columns(bytes, &header, vertex, ["nx", "ny", "nz"], "normal", path)?;
    Ok(PointCloud { positions, normals, colors: colors(vertex.1) })
}

fn mesh_at(bytes: &[u8], path: &Path) -> Result<TriMesh, IoError> {
    let (header, file) = parse_all(bytes, path)?;
    let vertex = vertex_element(&file, path)?;
    let positions = vec3_columns(bytes, &header, vertex, ["x", "y", "z"], "vertex", path)?
        .ok_or_else(|| IoError::Missing {
            path: path.to_path_buf(),
            what: "the properties x, y, z of element 'vertex'".into(),
        })?;
    let Some((fe, face)) = file.elements.iter().enumerate().find(|(_, e)| e.name == "face") else {
        return Err(IoError::Missing {
            path: path.to_path_buf(),
            what: "the 'face' element (this PLY holds no mesh; read it as a point cloud)".into(),
        });
    };
    let list =
        face.list("vertex_indices").or_else(|| face.list("vertex_index")).ok_or_else(|| {
            IoError::Missing {
                path: path.to_path_buf(),
                what: "the list property 'vertex_indices' of element 'face'".into(),
            }
        })?;
    let triangles = fan_triangulate(list, positions.len(), |face| locate(bytes, &header, fe, face))
        .map_err(|e| e.at(path))?;
    Ok(TriMesh { positions, triangles })
}

/// What is wrong with a face, before the file name is attached.
pub(crate) enum FaceError {
    OutOfRange { location: Location, face: usize, vertex: i64, vertex_count: usize },
    Degenerate { location: Location, face: usize, corners: usize },
}

impl FaceError {
    pub(crate) fn at(self, path: &Path) -> IoError {
        let path = path.to_path_buf();
        match self {
            FaceError::OutOfRange { location, face, vertex, vertex_count } => {
                IoError::IndexOutOfRange { path, location, face, vertex, vertex_count }
            }
            FaceError::Degenerate { location, face, corners } => {
                IoError::DegenerateFace { path, location, face, corners }
            }
        }
    }
}

/// Splits every polygon of a `vertex_indices` list into a triangle fan, checking indices.
fn fan_triangulate(
    list: &PlyList,
    vertex_count: usize,
    locate: impl Fn(usize) -> Location,
) -> Result<Vec<[u32; 3]>, FaceError> {
    let mut triangles = Vec::with_capacity(list.values.len().saturating_sub(2 * list.len()));
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for face in 0..list.len() {
        let Some(range) = list.range(face) else { break };
        if range.len() < 3 {
            return Err(FaceError::Degenerate {
                location: locate(face),
                face,
                corners: range.len(),
            });
        }
        corners.clear();
        for i in range {
            let v = list.values.get_i64(i).unwrap_or(-1);
            if v < 0 || v as usize >= vertex_count {
                return Err(FaceError::OutOfRange {
                    location: locate(face),
                    face,
                    vertex: v,
                    vertex_count,
                });
            }
            corners.push(v as u32);
        }
        for k in 1..corners.len() - 1 {
            triangles.push([corners[0], corners[k], corners[k + 1]]);
        }
    }
    Ok(triangles)
}

/// Splits polygons given as index slices into triangle fans (shared with the OFF reader).
pub(crate) fn fan(corners: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..corners.len().saturating_sub(1) {
        out.push([corners[0], corners[k], corners[k + 1]]);
    }
}
