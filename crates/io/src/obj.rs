//! Wavefront OBJ: reading through `tobj` (triangulated, one index per vertex) and a small
//! writer.
//!
//! Before handing the text to `tobj`, the reader scans it once for what `tobj` reports
//! without a line number: non-finite coordinates and face indices past the vertex list.
//! Materials are not loaded.

use std::fmt::Write as _;
use std::io::BufReader;
use std::path::Path;

use glam::Vec3;
use tessera_core::{PointCloud, TriMesh};

use crate::error::{IoError, Location, excerpt};
use crate::files::{read_file, write_file};

/// Reads an OBJ file as a triangle mesh (every object and group concatenated, polygons
/// triangulated). As `tobj` does it, vertices are numbered in the order faces first use them,
/// vertices no face uses are dropped, and a vertex is split where its normals or texture
/// coordinates differ between faces.
pub fn read_obj_mesh(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_file(path)?;
    read_obj_mesh_at(&bytes, path)
}

/// [`read_obj_mesh`] on bytes in memory; `name` stands for the file in errors.
pub fn read_obj_mesh_from_bytes(bytes: &[u8], name: &str) -> Result<TriMesh, IoError> {
    read_obj_mesh_at(bytes, Path::new(name))
}

/// Reads the `v` lines of an OBJ file as a point cloud, in file order (faces are not needed),
/// with the `vn` lines as normals when there are as many as vertices (as point-cloud
/// exporters write them).
pub fn read_obj_cloud(path: &Path) -> Result<PointCloud, IoError> {
    let bytes = read_file(path)?;
    cloud(&bytes, path)
}

/// [`read_obj_cloud`] on bytes in memory; `name` stands for the file in errors.
pub fn read_obj_cloud_from_bytes(bytes: &[u8], name: &str) -> Result<PointCloud, IoError> {
    cloud(bytes, Path::new(name))
}

fn read_obj_mesh_at(bytes: &[u8], path: &Path) -> Result<TriMesh, IoError> {
    load(bytes, path)
}

/// The `v` and `vn` lines of a file, in file order.
struct Scan {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
}

/// Reads `v` and `vn` lines and checks coordinates and face indices line by line, so that
/// errors can name the line (tobj reports them without one).
fn prescan(bytes: &[u8], path: &Path) -> Result<Scan, IoError> {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut faces = 0usize;
    let mut texcoords = 0i64;
    // The largest face reference to positions, texture coordinates and normals (line, face,
    // index), checked at the end against every one the file holds.
    let mut pending: [Option<(usize, usize, i64)>; 3] = [None; 3];
    for (l, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = String::from_utf8_lossy(line);
        let mut words = line.split_whitespace();
        let keyword = words.next();
        match keyword {
            Some("v") | Some("vn") => {
                let what = if keyword == Some("v") { "vertex" } else { "normal" };
                let index = if what == "vertex" { positions.len() } else { normals.len() };
                let mut values = Vec::with_capacity(4);
                for w in words {
                    match w.parse::<f64>() {
                        Ok(x) => values.push(x),
                        Err(_) => {
                            return Err(IoError::BadValue {
                                path: path.to_path_buf(),
                                location: Location::Line(l + 1),
                                element: what.into(),
                                index,
                                property: "coordinates".into(),
                                message: format!("{} is not a number", excerpt(w)),
                            });
                        }
                    }
                }
                if values.len() < 3 {
                    return Err(IoError::BadValue {
                        path: path.to_path_buf(),
                        location: Location::Line(l + 1),
                        element: what.into(),
                        index,
                        property: "coordinates".into(),
                        message: format!("{} numbers, expected x y z", values.len()),
                    });
                }
                // What an error shows: the coordinates (and w), not a whole overlong line.
                let shown = &values[..values.len().min(4)];
                // `v x y z w` divides by w (as tobj does); `v x y z r g b` carries a colour.
                let w = if what == "vertex" && values.len() == 4 { values[3] } else { 1.0 };
                let v = [values[0] / w, values[1] / w, values[2] / w];
                if v.iter().any(|c| !c.is_finite()) {
                    return Err(IoError::NonFinite {
                        path: path.to_path_buf(),
                        location: Location::Line(l + 1),
                        element: what.into(),
                        index,
                        value: format!("{shown:?}"),
                    });
                }
                let v = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
                if !v.is_finite() {
                    return Err(IoError::NonFinite {
                        path: path.to_path_buf(),
                        location: Location::Line(l + 1),
                        element: what.into(),
                        index,
                        value: format!("{shown:?} (out of the f32 range)"),
                    });
                }
                if what == "vertex" { positions.push(v) } else { normals.push(v) }
            }
            Some("vt") => texcoords += 1,
            Some("f") => {
                // Each corner is v, v/vt, v//vn or v/vt/vn. tobj does not check relative
                // texture and normal indices that reach before the first one, so every
                // component is checked here.
                let counts = [positions.len() as i64, texcoords, normals.len() as i64];
                let mut corners = 0;
                for w in words {
                    corners += 1;
                    for (k, part) in w.split('/').enumerate().take(3) {
                        if part.is_empty() {
                            continue;
                        }
                        let Ok(i) = part.parse::<i64>() else { continue };
                        let resolved = if i < 0 { counts[k] + i } else { i - 1 };
                        if resolved < 0 || (i < 0 && resolved >= counts[k]) {
                            return Err(out_of_range(path, k, l + 1, faces, i, counts[k]));
                        }
                        if pending[k].is_none_or(|(_, _, r)| resolved > r) {
                            pending[k] = Some((l + 1, faces, resolved));
                        }
                    }
                }
                // tobj reads an `f` line of one or two corners as a point or a line, which
                // the mesh would silently lose (and a file of them would read as a point
                // cloud); OBJ writes those as `p` and `l` lines.
                if corners < 3 {
                    return Err(IoError::DegenerateFace {
                        path: path.to_path_buf(),
                        location: Location::Line(l + 1),
                        face: faces,
                        corners,
                    });
                }
                faces += 1;
            }
            _ => {}
        }
    }
    let totals = [positions.len() as i64, texcoords, normals.len() as i64];
    for (k, p) in pending.iter().enumerate() {
        if let Some((line, face, resolved)) = *p
            && resolved >= totals[k]
        {
            return Err(out_of_range(path, k, line, face, resolved + 1, totals[k]));
        }
    }
    if positions.is_empty() {
        return Err(IoError::Missing {
            path: path.to_path_buf(),
            what: "vertices ('v x y z' lines): this is not an OBJ file".into(),
        });
    }
    Ok(Scan { positions, normals })
}

/// A face corner's component `k` (0: vertex, 1: texture coordinate, 2: normal) refers past
/// the `count` the file holds.
fn out_of_range(
    path: &Path,
    k: usize,
    line: usize,
    face: usize,
    index: i64,
    count: i64,
) -> IoError {
    if k == 0 {
        return IoError::IndexOutOfRange {
            path: path.to_path_buf(),
            location: Location::Line(line),
            face,
            vertex: index,
            vertex_count: count as usize,
        };
    }
    let what = if k == 1 { "texture coordinate" } else { "normal" };
    IoError::BadValue {
        path: path.to_path_buf(),
        location: Location::Line(line),
        element: "face".into(),
        index: face,
        property: format!("{what} index"),
        message: format!("{what} {index} does not exist (the file has {count})"),
    }
}

/// The `v` lines as a cloud, with the `vn` lines as normals when there is one per vertex.
fn cloud(bytes: &[u8], path: &Path) -> Result<PointCloud, IoError> {
    let scan = prescan(bytes, path)?;
    let normals = (scan.normals.len() == scan.positions.len()).then_some(scan.normals);
    Ok(PointCloud { positions: scan.positions, normals, colors: None })
}

fn load(bytes: &[u8], path: &Path) -> Result<TriMesh, IoError> {
    prescan(bytes, path)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = BufReader::new(bytes);
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| IoError::Obj { path: path.to_path_buf(), message: e.to_string() })?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len();
        let n = m.positions.len() / 3;
        positions.extend(m.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        for t in m.indices.chunks_exact(3) {
            if let Some(&bad) = t.iter().find(|&&i| i as usize >= n) {
                return Err(IoError::IndexOutOfRange {
                    path: path.to_path_buf(),
                    location: Location::Unknown,
                    face: triangles.len(),
                    vertex: bad as i64,
                    vertex_count: n,
                });
            }
            triangles.push([t[0], t[1], t[2]].map(|i| i + base as u32));
        }
    }
    if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
        return Err(IoError::NonFinite {
            path: path.to_path_buf(),
            location: Location::Unknown,
            element: "vertex".into(),
            index,
            value: format!("{:?}", positions[index]),
        });
    }
    Ok(TriMesh { positions, triangles })
}

/// The text of an OBJ file holding `mesh` (`v` and `f` lines, 1-based indices). Coordinates
/// are printed with the shortest text that reads back to the same `f32`.
pub fn obj_to_string(mesh: &TriMesh) -> String {
    let mut s = String::with_capacity(mesh.positions.len() * 32 + mesh.triangles.len() * 24);
    s.push_str("# written by tessera\n");
    for p in &mesh.positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

/// Writes a triangle mesh as OBJ.
pub fn write_obj(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    write_file(path, obj_to_string(mesh).as_bytes())
}
