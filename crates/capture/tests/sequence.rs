//! Fixed-topology mesh sequences as sources: files read by frame number, blended between
//! files, per-vertex motions that carry the rest surface onto each frame, and clear errors
//! for frames outside the sequence or files of another topology.

#![allow(clippy::unwrap_used)]

use glam::{Quat, Vec3};
use tessera_capture::{
    AnimatedSource, CaptureError, CaptureSettings, MeshSequenceSource, SourceSpec, check_frames,
    open_source,
};
use tessera_core::TriMesh;

/// A closed octahedron stretched along x, so that no two vertices coincide.
fn octahedron() -> TriMesh {
    let positions = vec![
        Vec3::new(0.3, 0.0, 0.0),
        Vec3::new(-0.3, 0.0, 0.0),
        Vec3::new(0.0, 0.2, 0.0),
        Vec3::new(0.0, -0.2, 0.0),
        Vec3::new(0.0, 0.0, 0.1),
        Vec3::new(0.0, 0.0, -0.1),
    ];
    let triangles = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    TriMesh::new(positions, triangles)
}

/// Frame `f` of the sequence: the octahedron turned by 0.2 f radians about an oblique axis
/// and moved by 0.1 f along x.
fn pose(f: i64) -> (Quat, Vec3) {
    (
        Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.2 * f as f32),
        Vec3::X * 0.1 * f as f32,
    )
}

fn write_sequence(dir: &std::path::Path, frames: std::ops::RangeInclusive<i64>) -> String {
    let rest = octahedron();
    for f in frames {
        let (q, t) = pose(f);
        let mesh = TriMesh::new(
            rest.positions.iter().map(|&p| q * p + t).collect(),
            rest.triangles.clone(),
        );
        tessera_io::write_obj(&dir.join(format!("mesh_{f:03}.obj")), &mesh).unwrap();
    }
    dir.join("mesh_###.obj").to_string_lossy().into_owned()
}

#[test]
fn frames_are_the_files_and_vertices_follow_rigidly() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = write_sequence(dir.path(), 1..=4);
    let settings = CaptureSettings { frames: vec![1, 2, 3, 4], ..Default::default() };
    let spec = SourceSpec::parse(&pattern).unwrap();
    let source = open_source(&spec, &settings).unwrap();
    assert_eq!(source.rest_mesh().positions.len(), 6);
    let fps = settings.fps as f32;
    let (t1, t4) = source.time_range().unwrap();
    assert_eq!((t1, t4), (0.0, 3.0 / fps));
    check_frames(source.as_ref(), &settings).unwrap();
    // The OBJ reader numbers vertices by first use; the rest surface is the first file's.
    let rest = source.rest_mesh().positions.clone();
    for f in 1..=4 {
        let t = settings.time_of(f) as f32;
        let ((q, shift), (q1, shift1)) = (pose(f), pose(1));
        let rotation = q * q1.inverse();
        let positions = source.positions(t).unwrap();
        let transforms = source.vertex_transforms(t).unwrap();
        for (v, p) in rest.iter().enumerate() {
            let expected = rotation * (*p - shift1) + shift;
            assert!(positions[v].distance(expected) < 1e-5, "frame {f} vertex {v}");
            // Each vertex's motion carries its rest position onto the frame's, turning as the
            // whole body turns.
            let m = transforms[v];
            assert!(m.transform_point3(*p).distance(positions[v]) < 1e-5);
            let (_, r, _) = m.to_scale_rotation_translation();
            let angle = r.angle_between(rotation);
            assert!(angle < 1e-3, "frame {f} vertex {v}: {angle}");
        }
    }
    // Halfway between two files, the vertices are halfway.
    let mid = source.positions((settings.time_of(2) + 0.5 / settings.fps) as f32).unwrap();
    let (a, b) = (
        source.positions(settings.time_of(2) as f32).unwrap(),
        source.positions(settings.time_of(3) as f32).unwrap(),
    );
    for v in 0..6 {
        assert!(mid[v].distance((a[v] + b[v]) * 0.5) < 1e-5);
    }
    // Outside the sequence: refused, before and after.
    assert!(matches!(source.positions(-1.0 / fps), Err(CaptureError::BadSourceSpec { .. })));
    assert!(source.positions(4.0 / fps).is_err());
    let long = CaptureSettings { frames: (1..=9).collect(), ..Default::default() };
    let err = check_frames(source.as_ref(), &long).unwrap_err();
    assert!(matches!(err, CaptureError::FramesOutsideSource { first: 1, last: 4, .. }), "{err}");
    assert!(err.to_string().contains("5, 6, 7, 8, 9"), "{err}");
    assert!(err.is_bad_input());
}

#[test]
fn a_file_of_another_topology_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = write_sequence(dir.path(), 1..=3);
    let mut other = octahedron();
    other.triangles.swap(0, 1);
    tessera_io::write_obj(&dir.path().join("mesh_002.obj"), &other).unwrap();
    let settings = CaptureSettings { frames: vec![1, 2, 3], ..Default::default() };
    let source = MeshSequenceSource::open(&pattern, &settings).unwrap();
    source.positions(0.0).unwrap();
    let err = source.positions(settings.time_of(2) as f32).unwrap_err();
    assert!(matches!(&err, CaptureError::SequenceFrame { frame: 2, .. }), "{err}");
    assert!(
        err.to_string().contains("mesh_002.obj") && err.to_string().contains("triangles"),
        "{err}"
    );
    assert!(err.is_bad_input());
    // No file at all, or no token: the pattern is named.
    let none = MeshSequenceSource::open(&dir.path().join("x_###.obj").to_string_lossy(), &settings);
    assert!(matches!(none, Err(CaptureError::BadSourceSpec { .. })));
}
