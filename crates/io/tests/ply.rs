//! PLY reading and writing: round trips, every type and byte order, properties in any order,
//! files made by hand (independent of the writer).

// Tests may unwrap: a failure is the report.
#![allow(clippy::unwrap_used)]

use glam::Vec3;
use tessera_core::{PointCloud, Rng, TriMesh};
use tessera_io::ply::{
    PlyColumn, PlyData, PlyElement, PlyFile, PlyFormat, PlyList, PlyProperty, ScalarType,
    parse_ply_header, ply_to_bytes, read_ply_cloud_from_bytes, read_ply_from_bytes,
    read_ply_mesh_from_bytes,
};

const FORMATS: [PlyFormat; 3] =
    [PlyFormat::Ascii, PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian];

/// Awkward floats: extremes, subnormals, negative zero, values with many digits.
fn awkward_cloud(n: usize) -> PointCloud {
    let mut rng = Rng::new(7);
    let special = [
        0.0f32,
        -0.0,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        1.0e-45, // smallest subnormal
        1.0 / 3.0,
        std::f32::consts::PI,
        -1.0e30,
        16_777_217.0,
    ];
    let positions = (0..n)
        .map(|i| {
            if i < special.len() {
                Vec3::new(special[i], -special[i], special[(i + 3) % special.len()])
            } else {
                Vec3::new(rng.f32() - 0.5, (rng.f32() - 0.5) * 1e-3, (rng.f32() - 0.5) * 1e4)
            }
        })
        .collect();
    let normals = Some((0..n).map(|_| rng.unit_vec3()).collect());
    let colors = Some(
        (0..n).map(|i| [(i % 256) as u8, (i * 7 % 256) as u8, 3, (255 - i % 256) as u8]).collect(),
    );
    PointCloud { positions, normals, colors }
}

fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter().map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect()
}

#[test]
fn point_cloud_round_trip_is_lossless_in_every_format() {
    let cloud = awkward_cloud(500);
    let dir = tempfile::tempdir().unwrap();
    for format in FORMATS {
        let path = dir.path().join(format!("{format:?}.ply"));
        tessera_io::write_ply_cloud(&path, &cloud, format).unwrap();
        let back = tessera_io::read_point_cloud(&path).unwrap();
        assert_eq!(bits(&back.positions), bits(&cloud.positions), "{format:?}");
        assert_eq!(bits(back.normals.as_ref().unwrap()), bits(cloud.normals.as_ref().unwrap()));
        assert_eq!(back.colors, cloud.colors);
        // Writing what was read gives the same bytes.
        let again = dir.path().join("again.ply");
        tessera_io::write_ply_cloud(&again, &back, format).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&again).unwrap());
    }
}

#[test]
fn cloud_without_normals_or_colours_reads_back_without_them() {
    let cloud = PointCloud::from_positions(vec![Vec3::X, Vec3::Y]);
    let file = tessera_io::ply::point_cloud_to_ply(&cloud, PlyFormat::Ascii).unwrap();
    let bytes = ply_to_bytes(&file, "mem").unwrap();
    let back = read_ply_cloud_from_bytes(&bytes, "mem").unwrap();
    assert_eq!(back, cloud);
}

/// A file with every scalar type and lists of every count type, with extreme values.
fn every_type_file(format: PlyFormat) -> PlyFile {
    let n = 5;
    let scalar = |name: &str, data: PlyColumn| PlyProperty {
        name: name.into(),
        data: PlyData::Scalar(data),
    };
    let props = vec![
        scalar("a", PlyColumn::I8(vec![i8::MIN, -1, 0, 1, i8::MAX])),
        scalar("b", PlyColumn::U8(vec![0, 1, 2, 254, 255])),
        scalar("c", PlyColumn::I16(vec![i16::MIN, -300, 0, 300, i16::MAX])),
        scalar("d", PlyColumn::U16(vec![0, 1, 1000, 60000, u16::MAX])),
        scalar("e", PlyColumn::I32(vec![i32::MIN, -70000, 0, 70000, i32::MAX])),
        scalar("f", PlyColumn::U32(vec![0, 1, 70000, 4_000_000_000, u32::MAX])),
        scalar("g", PlyColumn::F32(vec![f32::MIN, -1.5e-40, 0.1, 1e38, f32::MAX])),
        scalar("h", PlyColumn::F64(vec![f64::MIN, -5e-324, 0.1, 1e300, f64::MAX])),
    ];
    let mut elements = vec![PlyElement { name: "thing".into(), count: n, properties: props }];
    let mut lists = Vec::new();
    for (k, count_type) in ScalarType::ALL.into_iter().filter(|t| !t.is_float()).enumerate() {
        let item = ScalarType::ALL[(k + 3) % 8];
        let mut values = PlyColumn::with_capacity(item, 0);
        let lens = [0usize, 1, 3, 2, 7];
        let mut offsets = vec![0];
        let mut total = 0;
        for &l in &lens {
            total += l;
            offsets.push(total);
        }
        match &mut values {
            PlyColumn::I8(v) => v.extend((0..total).map(|i| i as i8 - 3)),
            PlyColumn::U8(v) => v.extend((0..total).map(|i| i as u8)),
            PlyColumn::I16(v) => v.extend((0..total).map(|i| i as i16 * -1000)),
            PlyColumn::U16(v) => v.extend((0..total).map(|i| i as u16 * 1000)),
            PlyColumn::I32(v) => v.extend((0..total).map(|i| i as i32 * -100_000)),
            PlyColumn::U32(v) => v.extend((0..total).map(|i| i as u32 * 100_000)),
            PlyColumn::F32(v) => v.extend((0..total).map(|i| i as f32 / 7.0)),
            PlyColumn::F64(v) => v.extend((0..total).map(|i| i as f64 / 7.0)),
        }
        lists.push(PlyProperty {
            name: format!("list{k}"),
            data: PlyData::List(PlyList { count_type, offsets, values }),
        });
    }
    elements.push(PlyElement { name: "lists".into(), count: 5, properties: lists });
    elements.push(PlyElement { name: "empty".into(), count: 0, properties: vec![] });
    PlyFile {
        format,
        comments: vec!["a comment".into(), "".into()],
        obj_info: vec!["made in a test".into()],
        elements,
    }
}

#[test]
fn generic_round_trip_of_every_type_and_format() {
    for format in FORMATS {
        let file = every_type_file(format);
        let bytes = ply_to_bytes(&file, "mem").unwrap();
        let back = read_ply_from_bytes(&bytes, "mem").unwrap();
        assert_eq!(back, file, "{format:?}");
        assert_eq!(ply_to_bytes(&back, "mem").unwrap(), bytes);
        let header = parse_ply_header(&bytes, "mem").unwrap();
        assert_eq!(header.elements[0].fixed_row_size(), Some(1 + 1 + 2 + 2 + 4 + 4 + 4 + 8));
        assert_eq!(header.elements[1].fixed_row_size(), None);
    }
}

#[test]
fn properties_in_any_order_with_type_aliases_and_crlf() {
    let text = "ply\r\nformat ascii 1.0\r\ncomment shuffled\r\nelement vertex 2\r\n\
        property uint8 red\r\nproperty float64 z\r\nproperty float32 nz\r\nproperty int16 junk\r\n\
        property float x\r\nproperty float ny\r\nproperty uchar green\r\nproperty double y\r\n\
        property float nx\r\nproperty uchar blue\r\nend_header\r\n\
        10 3.5 1 -7 1.25 0 20 2.5 0 30\r\n\
        11 -3.5 0 8 -1.25 1 21 -2.5 0 31\r\n";
    let cloud = read_ply_cloud_from_bytes(text.as_bytes(), "shuffled.ply").unwrap();
    assert_eq!(cloud.positions, vec![Vec3::new(1.25, 2.5, 3.5), Vec3::new(-1.25, -2.5, -3.5)]);
    assert_eq!(cloud.normals, Some(vec![Vec3::Z, Vec3::Y]));
    assert_eq!(cloud.colors, Some(vec![[10, 20, 30, 255], [11, 21, 31, 255]]));
}

#[test]
fn float_colours_are_scaled() {
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
        property float z\nproperty float red\nproperty float green\nproperty float blue\n\
        property float alpha\nend_header\n0 0 0 1 0.5 0 0.2\n";
    let cloud = read_ply_cloud_from_bytes(text.as_bytes(), "c.ply").unwrap();
    assert_eq!(cloud.colors, Some(vec![[255, 128, 0, 51]]));
}

/// A big-endian file with a list before the coordinates, bytes made by hand.
#[test]
fn hand_made_big_endian_mesh() {
    let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty short id\n\
        property double x\nproperty double y\nproperty double z\nelement face 1\n\
        property ushort flags\nproperty list uchar int vertex_index\nend_header\n"
        .to_vec();
    let corners = [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    for (i, c) in corners.iter().enumerate() {
        b.extend_from_slice(&(i as i16).to_be_bytes());
        for x in c {
            b.extend_from_slice(&x.to_be_bytes());
        }
    }
    b.extend_from_slice(&7u16.to_be_bytes());
    b.push(4);
    for i in [0i32, 1, 2, 3] {
        b.extend_from_slice(&i.to_be_bytes());
    }
    let mesh = read_ply_mesh_from_bytes(&b, "be.ply").unwrap();
    assert_eq!(mesh.positions[2], Vec3::new(1.0, 1.0, 0.0));
    assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    let file = read_ply_from_bytes(&b, "be.ply").unwrap();
    assert_eq!(file.element("face").unwrap().scalar("flags"), Some(&PlyColumn::U16(vec![7])));
}

#[test]
fn mesh_round_trip_in_every_format() {
    let mesh = TriMesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    let dir = tempfile::tempdir().unwrap();
    for format in FORMATS {
        let path = dir.path().join("m.ply");
        tessera_io::write_ply_mesh(&path, &mesh, format).unwrap();
        assert_eq!(tessera_io::read_mesh(&path).unwrap(), mesh, "{format:?}");
        // A mesh file is also a point cloud.
        assert_eq!(tessera_io::read_point_cloud(&path).unwrap().positions, mesh.positions);
    }
    // tobj numbers vertices in the order faces first use them: compare the corners.
    let path = dir.path().join("m.obj");
    tessera_io::write_mesh(&path, &mesh).unwrap();
    let back = tessera_io::read_mesh(&path).unwrap();
    let corners = |m: &TriMesh| (0..m.triangles.len()).map(|t| m.corners(t)).collect::<Vec<_>>();
    assert_eq!(corners(&back), corners(&mesh));
    assert_eq!(tessera_io::read_point_cloud(&path).unwrap().positions, mesh.positions);
    let path = dir.path().join("m.off");
    tessera_io::write_mesh(&path, &mesh).unwrap();
    assert_eq!(tessera_io::read_mesh(&path).unwrap(), mesh);
}

#[test]
fn header_only_read_reports_counts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.ply");
    tessera_io::write_ply_cloud(&path, &awkward_cloud(1234), PlyFormat::BinaryLittleEndian)
        .unwrap();
    let h = tessera_io::read_ply_header(&path).unwrap();
    assert_eq!(h.format, PlyFormat::BinaryLittleEndian);
    assert_eq!(h.element("vertex").unwrap().count, 1234);
    assert_eq!(h.element("vertex").unwrap().properties.len(), 10);
    assert!(!h.is_tessellation());
}

#[test]
fn large_binary_cloud_reads_back_exactly() {
    let mut rng = Rng::new(3);
    let normals: Vec<_> = (0..100_000).map(|_| rng.unit_vec3()).collect();
    let cloud = PointCloud { positions: normals.clone(), normals: Some(normals), colors: None };
    let file = tessera_io::ply::point_cloud_to_ply(&cloud, PlyFormat::BinaryLittleEndian).unwrap();
    let bytes = ply_to_bytes(&file, "big").unwrap();
    assert_eq!(bytes.len() - parse_ply_header(&bytes, "big").unwrap().data_offset, 100_000 * 24);
    assert_eq!(read_ply_cloud_from_bytes(&bytes, "big").unwrap(), cloud);
}
