//! Per-frame mesh and point sequences: file names, frame ranges, skip-existing, and the
//! contents read back.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use tessera_core::CellState;
use tessera_core::glam::{Quat, Vec3};
use tessera_pipeline::export::{
    self, BodyAttributes, ExportInput, FrameRange, MeshFormat, MeshSequenceSettings, PointsSettings,
};

fn hidden(rec: &tessera_core::SimRecording, k: usize, b: usize) -> bool {
    rec.states[k * BODIES + b].contains(CellState::HIDDEN)
}

#[test]
fn ply_frames_hold_every_visible_cell_posed_with_its_index() {
    let tess = cubes();
    let rec = recording(&tess);
    let attrs =
        BodyAttributes { colors: (0..BODIES).map(|b| [b as f32 / 4.0, 0.0, 1.0]).collect() };
    let input = ExportInput { attributes: Some(&attrs), ..ExportInput::new(&tess, &rec) };
    for ascii in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let s = export::export_mesh_sequence(
            &input,
            &MeshSequenceSettings { ascii, ..Default::default() },
            dir.path(),
            None,
        )
        .unwrap();
        assert_eq!(s.files.len(), FRAMES);
        for k in [0, HIDDEN.start, FRAMES - 1] {
            let path = dir.path().join(format!("cells.{}.ply", FIRST + k as i64));
            let ply = read_ply(&std::fs::read(&path).unwrap());
            let visible: Vec<usize> = (0..BODIES).filter(|&b| !hidden(&rec, k, b)).collect();
            assert_eq!(ply.vertices.len(), visible.len() * 8, "frame {k}");
            assert_eq!(ply.faces.len(), visible.len() * 6, "frame {k}");
            for (j, &b) in visible.iter().enumerate() {
                let cell = rec.body_cell[b] as usize;
                let faces = &ply.faces[j * 6..(j + 1) * 6];
                // Properties: cell, body, red, green, blue.
                assert!(
                    faces.iter().all(|(_, p)| p[0] == cell as i64 && p[1] == b as i64),
                    "frame {k} body {b}"
                );
                assert_eq!(faces[0].1[2], (b as f32 / 4.0 * 255.0).round() as i64);
                assert!(
                    faces
                        .iter()
                        .all(|(c, _)| c.len() == 4 && c.iter().all(|&i| (i as usize) / 8 == j))
                );
                // Vertices are the rest polyhedron posed at the frame.
                let pose = rec.poses[k * BODIES + b];
                for (i, v) in tess.polyhedra.cell(cell).vertices.iter().enumerate() {
                    let want = pose.transform_point(v.as_vec3());
                    assert!((Vec3::from_array(ply.vertices[j * 8 + i]) - want).length() < 1e-6);
                }
            }
        }
    }
}

#[test]
fn obj_frames_name_each_body_and_a_range_writes_only_its_frames() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let settings = MeshSequenceSettings {
        format: MeshFormat::Obj,
        frames: FrameRange::new(FIRST + 4, FIRST + 7),
        pattern: "shot_a_#####".into(),
        ..Default::default()
    };
    let s =
        export::export_mesh_sequence(&ExportInput::new(&tess, &rec), &settings, dir.path(), None)
            .unwrap();
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["shot_a_01005.obj", "shot_a_01006.obj", "shot_a_01007.obj", "shot_a_01008.obj"]
    );
    assert_eq!(s.files.len(), 4);
    let text = std::fs::read_to_string(dir.path().join("shot_a_01005.obj")).unwrap();
    let objects: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("o ")).collect();
    // Frame index 4 hides body 3.
    assert_eq!(objects, ["cell_00000", "cell_00001", "cell_00002", "cell_00002_1"]);
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), 4 * 8);
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), 4 * 6);
    let max_index = text
        .lines()
        .filter_map(|l| l.strip_prefix("f "))
        .flat_map(|l| l.split(' '))
        .map(|i| i.parse::<usize>().unwrap())
        .max();
    assert_eq!(max_index, Some(32));
}

#[test]
fn skip_existing_leaves_written_frames_alone_and_fills_the_rest() {
    let tess = cubes();
    let rec = recording(&tess);
    let input = ExportInput::new(&tess, &rec);
    let dir = tempfile::tempdir().unwrap();
    let first =
        MeshSequenceSettings { frames: FrameRange::new(FIRST, FIRST + 5), ..Default::default() };
    export::export_mesh_sequence(&input, &first, dir.path(), None).unwrap();
    let marker = dir.path().join(format!("cells.{FIRST}.ply"));
    std::fs::write(&marker, b"kept").unwrap();
    let all = MeshSequenceSettings { skip_existing: true, ..Default::default() };
    let mut calls = Vec::new();
    let mut progress = |d: usize, t: usize| calls.push((d, t));
    let s = export::export_mesh_sequence(&input, &all, dir.path(), Some(&mut progress)).unwrap();
    assert_eq!((s.skipped.len(), s.files.len()), (6, FRAMES - 6));
    assert_eq!(std::fs::read(&marker).unwrap(), b"kept");
    assert_eq!(calls.last(), Some(&(FRAMES, FRAMES)));
    // No temporary file is left behind.
    assert!(
        std::fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".partial"))
    );
}

/// `[key, value, key, value, ...]` arrays of the .geo format, looked up by key.
fn get<'a>(list: &'a serde_json::Value, key: &str) -> &'a serde_json::Value {
    let a = list.as_array().unwrap();
    let i = a.iter().position(|k| k == key).unwrap_or_else(|| panic!("no key {key}"));
    &a[i + 1]
}

fn point_attr<'a>(
    geo: &'a serde_json::Value,
    name: &str,
) -> (&'a serde_json::Value, &'a serde_json::Value) {
    let attrs = get(get(geo, "attributes"), "pointattributes").as_array().unwrap();
    let a = attrs
        .iter()
        .find(|a| get(&a[0], "name") == name)
        .unwrap_or_else(|| panic!("no attribute {name}"));
    (&a[0], &a[1])
}

fn floats(v: &serde_json::Value) -> Vec<Vec<f32>> {
    let values = get(v, "values");
    let size = get(values, "size").as_u64().unwrap();
    let rows = if size == 1 {
        get(values, "arrays")[0]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| serde_json::json!([x]))
            .collect()
    } else {
        get(values, "tuples").as_array().unwrap().clone()
    };
    rows.iter()
        .map(|t| t.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect())
        .collect()
}

#[test]
fn houdini_points_carry_pose_velocities_and_states() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let s = export::export_points(
        &ExportInput::new(&tess, &rec),
        &PointsSettings::default(),
        dir.path(),
        None,
    )
    .unwrap();
    assert_eq!(s.files.len(), FRAMES);
    for k in [0, RELEASE, FRAMES - 1] {
        let path = dir.path().join(format!("points.{}.geo", FIRST + k as i64));
        let geo: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(get(&geo, "pointcount"), BODIES);
        let detail = get(get(&geo, "attributes"), "globalattributes").as_array().unwrap();
        let frame = detail.iter().find(|a| get(&a[0], "name") == "frame").unwrap();
        assert_eq!(floats(&frame[1]), [[(FIRST + k as i64) as f32]]);
        let (h, p) = point_attr(&geo, "P");
        assert_eq!(get(h, "type"), "numeric");
        assert_eq!(get(h, "options")["type"]["value"], "point");
        let p = floats(p);
        let orient = floats(point_attr(&geo, "orient").1);
        let pivot = floats(point_attr(&geo, "pivot").1);
        let v = floats(point_attr(&geo, "v").1);
        let w = floats(point_attr(&geo, "w").1);
        let active = floats(point_attr(&geo, "active").1);
        let hid = floats(point_attr(&geo, "hidden").1);
        let (nh, nv) = point_attr(&geo, "name");
        assert_eq!(get(nh, "type"), "string");
        let strings: Vec<&str> =
            get(nv, "strings").as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
        assert_eq!(
            strings,
            ["cell_00000", "cell_00001", "cell_00002", "cell_00003", "cell_00002_1"]
        );
        for b in 0..BODIES {
            let (want_p, want_q) = motion(&tess, b, k);
            assert!((Vec3::from_slice(&p[b]) - want_p).length() < 1e-6);
            assert!(Quat::from_slice(&orient[b]).dot(want_q).abs() > 1.0 - 1e-6);
            // A rest point x plays at orient (x - pivot) + P.
            let x = tess.polyhedra.cell(rec.body_cell[b] as usize).vertices[5].as_vec3();
            let played = Quat::from_slice(&orient[b]) * (x - Vec3::from_slice(&pivot[b]))
                + Vec3::from_slice(&p[b]);
            assert!((played - rec.poses[k * BODIES + b].transform_point(x)).length() < 1e-5);
            let attached = rec.states[k * BODIES + b].contains(CellState::ATTACHED);
            assert_eq!(active[b][0], if attached { 0.0 } else { 1.0 });
            assert_eq!(hid[b][0], if hidden(&rec, k, b) { 1.0 } else { 0.0 });
        }
        // Body 2 moves at constant V2 and spins at constant W2 about its centroid: the
        // differences are exact there, at the ends too.
        assert!((Vec3::from_slice(&v[2]) - V2).length() < 1e-4, "frame {k}: v {:?}", v[2]);
        assert!((Vec3::from_slice(&w[2]) - W2).length() < 1e-3, "frame {k}: w {:?}", w[2]);
    }
}

#[test]
fn a_split_range_gives_the_same_files_as_one_run() {
    let tess = cubes();
    let rec = recording(&tess);
    let input = ExportInput::new(&tess, &rec);
    let whole = tempfile::tempdir().unwrap();
    let split = tempfile::tempdir().unwrap();
    export::export_points(&input, &PointsSettings::default(), whole.path(), None).unwrap();
    for (a, b) in [(FIRST, FIRST + 3), (FIRST + 4, FIRST + 11)] {
        export::export_points(
            &input,
            &PointsSettings { frames: FrameRange::new(a, b), ..Default::default() },
            split.path(),
            None,
        )
        .unwrap();
    }
    for k in 0..FRAMES {
        let name = format!("points.{}.geo", FIRST + k as i64);
        assert_eq!(
            std::fs::read(whole.path().join(&name)).unwrap(),
            std::fs::read(split.path().join(&name)).unwrap(),
            "{name}"
        );
    }
}

/// Every exporter's summary gives each file's size and checksum as they are on disk (the
/// export manifest records them without reading the files back).
#[test]
fn summaries_hold_the_size_and_checksum_of_every_file_written() {
    let tess = cubes();
    let rec = recording(&tess);
    let input = ExportInput::new(&tess, &rec);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let summaries = [
        export::export_mesh_sequence(&input, &Default::default(), &d.join("meshes"), None),
        export::export_points(&input, &Default::default(), &d.join("points"), None),
        export::export_gltf(&input, &Default::default(), &d.join("a.glb"), None),
        export::export_usd(&input, &Default::default(), &d.join("a.usda"), None),
        export::export_vat(&input, &Default::default(), &d.join("vat"), None),
    ];
    for s in summaries {
        let s = s.unwrap();
        assert!(!s.files.is_empty());
        assert_eq!(s.checksums.len(), s.files.len());
        let mut bytes = 0;
        for (path, &sum) in s.files.iter().zip(&s.checksums) {
            let content = std::fs::read(path).unwrap();
            assert_eq!(tessera_pipeline::hash::fnv1a64(&content), sum, "{}", path.display());
            bytes += content.len() as u64;
        }
        assert_eq!(s.bytes, bytes, "{:?}", s.files.first());
    }
}
