//! Bad input gives a clear error, never a panic.
#![allow(clippy::unwrap_used)] // helpers shared by tests unwrap like the tests do

use glam::{DVec3, Vec3};
use tessera_core::{PointCloud, TriMesh};
use tessera_cvt::{
    CloudShapeSettings, CvtError, CvtSettings, FrameSurface, Shape, ShapeSettings, VoronoiSettings,
    check_cells_for_cloud, clipped_voronoi, primitives, random_sites, tessellate,
    tessellate_surface,
};

#[test]
fn empty_and_single_point_clouds() {
    let s = CloudShapeSettings::default();
    let e = Shape::from_cloud(&PointCloud::default(), &s).unwrap_err();
    assert!(matches!(e, CvtError::Empty { what: "point cloud" }), "{e}");
    let one = PointCloud { positions: vec![Vec3::ONE], normals: Some(vec![Vec3::Y]), colors: None };
    let e = Shape::from_cloud(&one, &s).unwrap_err();
    assert!(matches!(e, CvtError::TooFewPoints { points: 1, .. }), "{e}");
    assert!(e.to_string().contains("1 point"), "{e}");
}

#[test]
fn nan_points_are_named() {
    let mut positions: Vec<Vec3> =
        (0..50).map(|i| Vec3::new(i as f32, (i * 7 % 5) as f32, (i * 3 % 11) as f32)).collect();
    positions[17].y = f32::NAN;
    let cloud = PointCloud::from_positions(positions);
    let e = Shape::from_cloud(&cloud, &CloudShapeSettings::default()).unwrap_err();
    assert!(matches!(e, CvtError::Geometry(_)), "{e}");
    assert!(e.to_string().contains("17"), "{e}");
    let mut mesh = primitives::unit_cube();
    mesh.positions[5].z = f32::INFINITY;
    let e = Shape::from_mesh(&mesh, &ShapeSettings::default()).unwrap_err();
    assert!(e.to_string().contains("vertex 5"), "{e}");
}

#[test]
fn more_cells_than_possible() {
    let cloud = PointCloud::from_positions(vec![Vec3::ZERO; 100]);
    let e = check_cells_for_cloud(&cloud, 5000).unwrap_err();
    assert!(matches!(e, CvtError::TooManyCells { requested: 5000, max: 100, .. }), "{e}");
    let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default()).unwrap();
    let e = tessellate(&shape, &CvtSettings { cells: 0, ..Default::default() }).unwrap_err();
    assert!(matches!(e, CvtError::InvalidSetting { name: "cells", .. }), "{e}");
    let e = tessellate(&shape, &CvtSettings { cells: 20, max_cells: 10, ..Default::default() })
        .unwrap_err();
    assert!(matches!(e, CvtError::InvalidSetting { name: "cells", .. }), "{e}");
    assert!(e.to_string().contains("20"), "{e}");
    assert!(random_sites(&shape, 0, 1).is_err());
    let e = clipped_voronoi(&shape, &[], &VoronoiSettings::default()).unwrap_err();
    assert!(matches!(e, CvtError::TooManyCells { .. }), "{e}");
    let e = clipped_voronoi(&shape, &[DVec3::new(0.5, f64::NAN, 0.5)], &VoronoiSettings::default())
        .unwrap_err();
    assert!(matches!(e, CvtError::NonFiniteSite { index: 0, .. }), "{e}");
}

#[test]
fn open_mesh_names_an_edge() {
    let mut mesh = primitives::icosphere(Vec3::ZERO, 1.0, 2);
    mesh.triangles.truncate(mesh.triangles.len() - 2);
    let e = Shape::from_mesh(&mesh, &ShapeSettings::default()).unwrap_err();
    match &e {
        CvtError::OpenMesh { count, edge } => {
            assert!(*count >= 4);
            assert_ne!(edge[0], edge[1]);
        }
        other => panic!("unexpected {other}"),
    }
    assert!(e.to_string().contains("boundary edge"), "{e}");
    // Welding repairs a mesh split along seams, and only when asked.
    let cube = primitives::unit_cube();
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in 0..cube.triangles.len() {
        let base = positions.len() as u32;
        positions.extend(cube.corners(t));
        triangles.push([base, base + 1, base + 2]);
    }
    let split = TriMesh::new(positions, triangles);
    assert!(matches!(
        Shape::from_mesh(&split, &ShapeSettings::default()),
        Err(CvtError::OpenMesh { .. })
    ));
    let welded =
        Shape::from_mesh(&split, &ShapeSettings { weld_tolerance: 1e-6, ..Default::default() })
            .unwrap();
    assert!((welded.volume() - 1.0).abs() < 1e-12);
    assert_eq!(welded.report().welded_vertices, 28);
}

#[test]
fn zero_volume_mesh() {
    // Two copies of a triangle, back to back: closed, but encloses nothing.
    let m = TriMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2], [0, 2, 1]]);
    let e = Shape::from_mesh(&m, &ShapeSettings::default()).unwrap_err();
    assert!(matches!(e, CvtError::ZeroVolume { .. }), "{e}");
    assert!(Shape::from_mesh(&TriMesh::default(), &ShapeSettings::default()).is_err());
    let bad = ShapeSettings { voxel_size: -1.0, ..Default::default() };
    assert!(matches!(
        Shape::from_mesh(&primitives::unit_cube(), &bad),
        Err(CvtError::InvalidSetting { .. })
    ));
}

#[test]
fn cloud_path_builds_a_shape() {
    // A sphere of oriented points through the screened Poisson reconstruction.
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let n = 4000;
    for i in 0..n {
        let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
        let r = (1.0 - z * z).sqrt();
        let phi = i as f32 * 2.399_963;
        let p = Vec3::new(r * phi.cos(), r * phi.sin(), z);
        positions.push(p * 0.3);
        normals.push(p);
    }
    let cloud = PointCloud { positions, normals: Some(normals), colors: None };
    let (shape, report) = Shape::from_cloud(&cloud, &CloudShapeSettings::default()).unwrap();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.027;
    assert!((shape.volume() / exact - 1.0).abs() < 0.05, "{} vs {exact}", shape.volume());
    assert!(report.stats.voxel_size > 0.0);
    check_cells_for_cloud(&cloud, 300).unwrap();
    let mut s = CvtSettings { cells: 300, ..Default::default() };
    s.optimizer.iterations = 2;
    let r = tessellate(&shape, &s).unwrap();
    // The reconstructed surface is faceted: hulls bridge its small dents.
    let rel = r.tessellation.total_volume() / shape.volume() - 1.0;
    assert!((0.0..0.05).contains(&rel), "{rel}");

    // The same frame through the front ends' call, which says where its time went: each
    // phase measured, the parts within their whole.
    let frame = tessellate_surface(
        FrameSurface::Cloud(&cloud),
        &CloudShapeSettings::default(),
        &s,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(frame.result.tessellation, r.tessellation, "the same cells either way");
    let p = frame.profile;
    let parts = p.normals + p.poisson_setup + p.poisson_solve + p.extraction;
    assert!(p.poisson_solve > 0.0 && p.shape > 0.0 && parts <= p.reconstruction, "{p:?}");
    let c = frame.result.phases;
    assert!(c.optimize > 0.0 && c.output > 0.0, "{c:?}");
    let sum = c.sites + c.evaluator + c.optimize + c.output;
    assert!(sum <= frame.result.seconds * (1.0 + 1e-9) + 1e-9, "{c:?}");
}
