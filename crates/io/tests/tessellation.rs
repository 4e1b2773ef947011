//! Tessellations as PLY: exact round trips, and mesh tools' view of the file.

// Tests may unwrap: a failure is the report.
#![allow(clippy::unwrap_used)]

mod common;

use common::row_of_cubes;
use glam::DVec3;
use tessera_io::PlyFormat;

#[test]
fn tessellation_round_trip_is_bit_exact() {
    let t = row_of_cubes(5);
    t.validate().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for format in [PlyFormat::BinaryLittleEndian, PlyFormat::Ascii, PlyFormat::BinaryBigEndian] {
        let path = dir.path().join("cells.ply");
        tessera_io::write_tessellation(&path, &t, format).unwrap();
        let back = tessera_io::read_tessellation(&path).unwrap();
        assert_eq!(back, t, "{format:?}");
        let bits =
            |v: &[DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&back.polyhedra.vertices), bits(&t.polyhedra.vertices));
        assert_eq!(bits(&back.sites), bits(&t.sites));
        assert!(tessera_io::is_tessellation_ply(&path).unwrap());
    }
}

#[test]
fn mesh_tools_see_one_closed_polyhedron_per_cell() {
    let t = row_of_cubes(3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cells.ply");
    tessera_io::write_tessellation(&path, &t, PlyFormat::BinaryLittleEndian).unwrap();
    // A reader that only knows vertex and face (as Blender and MeshLab do).
    let mesh = tessera_io::read_mesh(&path).unwrap();
    assert_eq!(mesh.positions.len(), 3 * 8, "vertices are written once per cell");
    assert_eq!(mesh.triangles.len(), 3 * 12);
    let topo = mesh.topology();
    assert!(topo.is_watertight(), "{topo:?}");
    assert_eq!(topo.components, 3);
    assert!((mesh.signed_volume() - 3.0).abs() < 1e-5);
    let header = tessera_io::read_ply_header(&path).unwrap();
    assert_eq!(header.element("cell").map(|e| e.count), Some(3));
    // A plain mesh is not a tessellation.
    let plain = dir.path().join("plain.ply");
    tessera_io::write_ply_mesh(&plain, &mesh, PlyFormat::Ascii).unwrap();
    assert!(!tessera_io::is_tessellation_ply(&plain).unwrap());
    assert!(tessera_io::read_tessellation(&plain).is_err());
}

#[test]
fn inconsistent_tessellations_are_refused() {
    let mut t = row_of_cubes(2);
    t.volumes.pop();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.ply");
    assert!(tessera_io::write_tessellation(&path, &t, PlyFormat::Ascii).is_err());

    // A face pointing at another cell's vertex.
    let t = row_of_cubes(2);
    tessera_io::write_tessellation(&path, &t, PlyFormat::Ascii).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let body_start = text.find("end_header\n").unwrap() + "end_header\n".len();
    let mut lines: Vec<String> = text[body_start..].lines().map(str::to_string).collect();
    // The first face line follows the 16 vertex lines: "4 0 2 3 1 0 -1" -> use vertex 9.
    assert!(lines[16].starts_with("4 0 2 3 1"), "{}", lines[16]);
    lines[16] = lines[16].replacen("4 0 2", "4 9 2", 1);
    let broken = format!("{}{}\n", &text[..body_start], lines.join("\n"));
    match tessera_io::read_tessellation_from_bytes(broken.as_bytes(), "broken.ply") {
        Err(tessera_io::IoError::IndexOutOfRange { face: 0, vertex: 9, location, .. }) => {
            assert_eq!(
                location,
                tessera_io::Location::Line(text[..body_start].lines().count() + 17)
            );
        }
        other => panic!("{other:?}"),
    }
}
