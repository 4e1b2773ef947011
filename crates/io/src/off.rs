//! OFF (Object File Format, as Geomview and libigl write it): `OFF`, `COFF`, `NOFF` and
//! `CNOFF` headers, `#` comments, polygons split into triangle fans, and a writer.
//!
//! The reader is line based: each vertex and each face is one line (what every common writer
//! produces), so errors can name the line. Vertex colours (`COFF`) and normals (`NOFF`) are
//! read for point clouds; face colours are ignored.

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;
use tessera_core::{PointCloud, TriMesh};

use crate::error::{IoError, Location, excerpt};
use crate::files::{read_file, write_file};

/// What an OFF file holds.
struct OffData {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    colors: Option<Vec<[u8; 4]>>,
    triangles: Vec<[u32; 3]>,
}

/// Reads an OFF file as a triangle mesh.
pub fn read_off_mesh(path: &Path) -> Result<TriMesh, IoError> {
    let bytes = read_file(path)?;
    let d = parse(&bytes, path)?;
    Ok(TriMesh { positions: d.positions, triangles: d.triangles })
}

/// [`read_off_mesh`] on bytes in memory; `name` stands for the file in errors.
pub fn read_off_mesh_from_bytes(bytes: &[u8], name: &str) -> Result<TriMesh, IoError> {
    let d = parse(bytes, Path::new(name))?;
    Ok(TriMesh { positions: d.positions, triangles: d.triangles })
}

/// Reads the vertices of an OFF file as a point cloud (with normals for `NOFF`, colours for
/// `COFF`).
pub fn read_off_cloud(path: &Path) -> Result<PointCloud, IoError> {
    let bytes = read_file(path)?;
    let d = parse(&bytes, path)?;
    Ok(PointCloud { positions: d.positions, normals: d.normals, colors: d.colors })
}

/// [`read_off_cloud`] on bytes in memory; `name` stands for the file in errors.
pub fn read_off_cloud_from_bytes(bytes: &[u8], name: &str) -> Result<PointCloud, IoError> {
    let d = parse(bytes, Path::new(name))?;
    Ok(PointCloud { positions: d.positions, normals: d.normals, colors: d.colors })
}

/// Non-empty lines without comments, with their 1-based line numbers.
fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, String)> + '_ {
    bytes.split(|&b| b == b'\n').enumerate().filter_map(|(i, raw)| {
        let text = String::from_utf8_lossy(raw);
        let text = text.split('#').next().unwrap_or("").trim();
        (!text.is_empty()).then(|| (i + 1, text.to_string()))
    })
}

fn parse(bytes: &[u8], path: &Path) -> Result<OffData, IoError> {
    let p = || path.to_path_buf();
    let header_err = |line: usize, message: String| IoError::Header {
        path: p(),
        location: Location::Line(line),
        message,
    };
    let mut it = lines(bytes);
    let Some((l0, first)) = it.next() else {
        return Err(header_err(1, "empty file (expected 'OFF')".into()));
    };
    let mut words = first.split_whitespace();
    let keyword = words.next().unwrap_or("");
    let Some(prefix) = keyword.strip_suffix("OFF") else {
        return Err(header_err(
            l0,
            format!("expected 'OFF', 'COFF' or 'NOFF', found {}", excerpt(keyword)),
        ));
    };
    let mut has_color = false;
    let mut has_normal = false;
    let mut has_tex = false;
    let mut rest = prefix;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("ST") {
            has_tex = true;
            rest = r;
        } else if let Some(r) = rest.strip_prefix('C') {
            has_color = true;
            rest = r;
        } else if let Some(r) = rest.strip_prefix('N') {
            has_normal = true;
            rest = r;
        } else {
            return Err(header_err(
                l0,
                format!("{} files (4D or n-dimensional OFF) are not supported", excerpt(keyword)),
            ));
        }
    }
    // The counts may follow the keyword on the same line.
    let mut counts: Vec<String> = words.map(str::to_string).collect();
    let mut count_line = l0;
    if counts.first().map(String::as_str) == Some("BINARY") {
        return Err(header_err(l0, "binary OFF is not supported".into()));
    }
    if counts.is_empty() {
        let Some((l, text)) = it.next() else {
            return Err(header_err(l0, "missing the counts line 'VERTICES FACES EDGES'".into()));
        };
        count_line = l;
        counts = text.split_whitespace().map(str::to_string).collect();
    }
    let parse_count = |s: Option<&String>, what: &str| {
        s.and_then(|s| s.parse::<usize>().ok()).ok_or_else(|| {
            header_err(count_line, format!("the {what} count is missing or not a number"))
        })
    };
    let nv = parse_count(counts.first(), "vertex")?;
    let nf = parse_count(counts.get(1), "face")?;

    let mut positions = Vec::with_capacity(nv.min(bytes.len() / 6 + 1));
    let mut normals = Vec::new();
    let mut colors = Vec::new();
    let short = |element: &str, expected, found| IoError::ElementCount {
        path: p(),
        element: element.into(),
        expected,
        found,
        location: Location::Line(bytes.iter().filter(|&&b| b == b'\n').count() + 1),
    };
    let bad = |line, element: &str, index, property: &str, message: String| IoError::BadValue {
        path: p(),
        location: Location::Line(line),
        element: element.into(),
        index,
        property: property.into(),
        message,
    };
    for v in 0..nv {
        let Some((l, text)) = it.next() else { return Err(short("vertex", nv, v)) };
        let w: Vec<&str> = text.split_whitespace().collect();
        let num = |k: usize, what: &str| -> Result<f32, IoError> {
            let s = w.get(k).ok_or_else(|| bad(l, "vertex", v, what, "missing".into()))?;
            s.parse::<f32>()
                .map_err(|_| bad(l, "vertex", v, what, format!("{} is not a number", excerpt(s))))
        };
        let pos = Vec3::new(num(0, "x")?, num(1, "y")?, num(2, "z")?);
        if !pos.is_finite() {
            return Err(IoError::NonFinite {
                path: p(),
                location: Location::Line(l),
                element: "vertex".into(),
                index: v,
                value: format!("{pos:?}"),
            });
        }
        positions.push(pos);
        let mut k = 3;
        if has_normal {
            normals.push(Vec3::new(num(3, "nx")?, num(4, "ny")?, num(5, "nz")?));
            k = 6;
        }
        if has_color {
            let rest: Vec<&str> = w[k.min(w.len())..].to_vec();
            let float = rest.iter().any(|s| s.contains('.'));
            let mut c = [255u8; 4];
            if rest.len() < 3 {
                return Err(bad(l, "vertex", v, "color", "expected 3 or 4 colour values".into()));
            }
            for (ch, s) in c.iter_mut().zip(rest.iter().take(4)) {
                let x: f32 = s.parse().map_err(|_| {
                    bad(l, "vertex", v, "color", format!("{} is not a number", excerpt(s)))
                })?;
                let x = if float { x * 255.0 } else { x };
                *ch = x.round().clamp(0.0, 255.0) as u8;
            }
            colors.push(c);
        }
        let _ = has_tex;
    }
    let mut triangles = Vec::with_capacity(nf.min(bytes.len() / 6 + 1));
    let mut corners: Vec<u32> = Vec::new();
    for f in 0..nf {
        let Some((l, text)) = it.next() else { return Err(short("face", nf, f)) };
        let mut w = text.split_whitespace();
        let n: usize = w
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad(l, "face", f, "count", "not a corner count".into()))?;
        if n < 3 {
            return Err(IoError::DegenerateFace {
                path: p(),
                location: Location::Line(l),
                face: f,
                corners: n,
            });
        }
        corners.clear();
        for _ in 0..n {
            let s = w.next().ok_or_else(|| {
                bad(l, "face", f, "vertex_indices", format!("expected {n} vertex indices"))
            })?;
            let i: i64 = s.parse().map_err(|_| {
                bad(l, "face", f, "vertex_indices", format!("{} is not an index", excerpt(s)))
            })?;
            if i < 0 || i as usize >= nv {
                return Err(IoError::IndexOutOfRange {
                    path: p(),
                    location: Location::Line(l),
                    face: f,
                    vertex: i,
                    vertex_count: nv,
                });
            }
            corners.push(i as u32);
        }
        crate::ply::fan(&corners, &mut triangles);
    }
    if let Some((l, text)) = it.next() {
        return Err(IoError::TrailingData {
            path: p(),
            location: Location::Line(l),
            message: format!("{} after the {nf} faces the header announces", excerpt(&text)),
        });
    }
    Ok(OffData {
        positions,
        normals: has_normal.then_some(normals),
        colors: has_color.then_some(colors),
        triangles,
    })
}

/// The text of an OFF file holding `mesh`.
pub fn off_to_string(mesh: &TriMesh) -> String {
    let mut s = String::with_capacity(mesh.positions.len() * 32 + mesh.triangles.len() * 24);
    let _ = writeln!(s, "OFF\n{} {} 0", mesh.positions.len(), mesh.triangles.len());
    for p in &mesh.positions {
        let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    s
}

/// Writes a triangle mesh as OFF.
pub fn write_off(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    write_file(path, off_to_string(mesh).as_bytes())
}
