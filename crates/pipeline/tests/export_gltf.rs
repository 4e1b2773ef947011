//! glTF export: the Khronos validator accepts it, and the gltf crate reads back the nodes,
//! meshes and animation samples that were recorded.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use tessera_core::glam::{Quat, Vec3};
use tessera_pipeline::export::{self, BodyAttributes, ExportInput, GltfSettings};

fn export(
    dir: &std::path::Path,
    input: &ExportInput<'_>,
    settings: &GltfSettings,
) -> std::path::PathBuf {
    let path = dir.join("cells.glb");
    let mut calls = Vec::new();
    let mut progress = |done: usize, total: usize| calls.push((done, total));
    let summary = export::export_gltf(input, settings, &path, Some(&mut progress)).unwrap();
    assert_eq!(calls.last(), Some(&(BODIES, BODIES)));
    assert_eq!(summary.bytes, std::fs::metadata(&path).unwrap().len());
    assert_eq!((summary.bodies, summary.frames), (BODIES, FRAMES));
    // Four distinct cells, each a cube of 6 quads: 24 vertices, 12 triangles.
    assert_eq!((summary.vertices, summary.faces), (4 * 24, 4 * 12));
    path
}

#[test]
fn khronos_validator_accepts_the_glb() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let path = export(dir.path(), &ExportInput::new(&tess, &rec), &GltfSettings::default());
    let report = validate_gltf(&path);
    eprintln!("glTF validator: {report}");
    assert_eq!(report["numErrors"], 0, "{report:#}");
    assert_eq!(report["numWarnings"], 0, "{report:#}");
    assert_eq!(report["numInfos"], 0, "{report:#}");

    // With per-body colours (one material each) it stays valid.
    let attrs =
        BodyAttributes { colors: (0..BODIES).map(|b| [b as f32 / 4.0, 0.5, 1.0]).collect() };
    let input = ExportInput { attributes: Some(&attrs), ..ExportInput::new(&tess, &rec) };
    let path = export(dir.path(), &input, &GltfSettings { planar_uvs: true, ..Default::default() });
    let report = validate_gltf(&path);
    assert_eq!(report["numErrors"], 0, "{report:#}");
    assert_eq!(report["numWarnings"], 0, "{report:#}");
    let (doc, _, _) = gltf::import(&path).unwrap();
    assert_eq!(doc.materials().count(), BODIES);
}

#[test]
fn khronos_validator_accepts_tumbling_truncated_octahedra() {
    // Hexagonal faces, releases and hidden bodies from the benchmark workload.
    let tess = tessera_bench::export::synthetic_cells(60, 0.05);
    let rec = tessera_bench::export::synthetic_recording(&tess, 20, 30.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("octahedra.glb");
    export::export_gltf(&ExportInput::new(&tess, &rec), &GltfSettings::default(), &path, None)
        .unwrap();
    let report = validate_gltf(&path);
    assert_eq!(
        (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
        (Some(0), Some(0)),
        "{report:#}"
    );
}

#[test]
fn gltf_reads_back_nodes_meshes_and_samples() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let path = export(dir.path(), &ExportInput::new(&tess, &rec), &GltfSettings::default());
    let (doc, buffers, _) = gltf::import(&path).unwrap();

    // One node per body plus the parent; one mesh per cell, the copy shares cell 2's.
    assert_eq!(doc.nodes().count(), BODIES + 1);
    assert_eq!(doc.meshes().count(), 4);
    let names: Vec<String> =
        doc.nodes().take(BODIES).map(|n| n.name().unwrap().to_string()).collect();
    assert_eq!(names, ["cell_00000", "cell_00001", "cell_00002", "cell_00003", "cell_00002_1"]);
    let mesh_of = |i: usize| doc.nodes().nth(i).unwrap().mesh().unwrap().index();
    assert_eq!(mesh_of(2), mesh_of(4));

    // Mesh positions are relative to the cell's centroid: a cube of edge EDGE about 0.
    let mesh = doc.meshes().next().unwrap();
    let prim = mesh.primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(positions.len(), 24);
    let h = (EDGE / 2.0) as f32;
    assert!(positions.iter().flatten().all(|&x| (x.abs() - h).abs() < 1e-6));
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    assert!(normals.iter().all(|n| (Vec3::from_array(*n).length() - 1.0).abs() < 1e-6));

    // Channels: translation and rotation per body, scale for the two bodies ever hidden.
    let anim = doc.animations().next().unwrap();
    assert_eq!(anim.channels().count(), 2 * BODIES + 2);
    for ch in anim.channels() {
        let r = ch.reader(|b| Some(&buffers[b.index()]));
        let times: Vec<f32> = r.read_inputs().unwrap().collect();
        assert_eq!(times.len(), FRAMES);
        assert!((times[FRAMES - 1] - (FRAMES - 1) as f32 / FPS as f32).abs() < 1e-6);
        let b = ch.target().node().index();
        use gltf::animation::util::ReadOutputs;
        match r.read_outputs().unwrap() {
            ReadOutputs::Translations(t) => {
                let t: Vec<[f32; 3]> = t.collect();
                assert_eq!(t.len(), FRAMES);
                for (k, p) in t.iter().enumerate() {
                    let (want, _) = motion(&tess, b, k);
                    assert!((Vec3::from_array(*p) - want).length() < 1e-5, "body {b} frame {k}");
                }
            }
            ReadOutputs::Rotations(q) => {
                let q: Vec<[f32; 4]> = q.into_f32().collect();
                assert_eq!(q.len(), FRAMES);
                for (k, q) in q.iter().enumerate() {
                    let (_, want) = motion(&tess, b, k);
                    assert!(
                        Quat::from_array(*q).dot(want).abs() > 1.0 - 1e-6,
                        "body {b} frame {k}"
                    );
                }
            }
            ReadOutputs::Scales(s) => {
                assert!(b == 3 || b == 4, "only bodies 3 and 4 are ever hidden, not {b}");
                assert_eq!(ch.sampler().interpolation(), gltf::animation::Interpolation::Step);
                let s: Vec<[f32; 3]> = s.collect();
                for (k, s) in s.iter().enumerate() {
                    let hidden = (b == 3 && HIDDEN.contains(&k)) || (b == 4 && k < SPAWN);
                    assert_eq!(s[0], if hidden { 0.0 } else { 1.0 }, "body {b} frame {k}");
                }
            }
            ReadOutputs::MorphTargetWeights(_) => panic!("no morph targets are written"),
        }
    }

    // The release and state runs are in the node extras.
    let extras: serde_json::Value =
        serde_json::from_str(doc.nodes().nth(1).unwrap().extras().as_ref().unwrap().get()).unwrap();
    assert_eq!(extras["cell"], 1);
    assert_eq!(extras["released_frame"], FIRST + RELEASE as i64);
    assert_eq!(extras["attached"], serde_json::json!([[FIRST, FIRST + RELEASE as i64 - 1]]));
    let e0: serde_json::Value =
        serde_json::from_str(doc.nodes().next().unwrap().extras().as_ref().unwrap().get()).unwrap();
    assert_eq!(e0["released_frame"], FIRST, "body 0 is free from the start");
    let e2: serde_json::Value =
        serde_json::from_str(doc.nodes().nth(2).unwrap().extras().as_ref().unwrap().get()).unwrap();
    assert!(e2["released_frame"].is_null());
    let e3: serde_json::Value =
        serde_json::from_str(doc.nodes().nth(3).unwrap().extras().as_ref().unwrap().get()).unwrap();
    assert_eq!(
        e3["hidden"],
        serde_json::json!([[FIRST + HIDDEN.start as i64, FIRST + HIDDEN.end as i64 - 1]])
    );
}

#[test]
fn a_frame_range_exports_those_frames_only() {
    let tess = cubes();
    let rec = recording(&tess);
    let settings = GltfSettings {
        frames: export::FrameRange::new(FIRST + 2, FIRST + 6),
        ..Default::default()
    };
    let mut bytes = Vec::new();
    let s =
        export::write_gltf(&ExportInput::new(&tess, &rec), &settings, &mut bytes, None).unwrap();
    assert_eq!(s.frames, 5);
    let (doc, buffers, _) = gltf::import_slice(&bytes).unwrap();
    let ch = doc.animations().next().unwrap().channels().next().unwrap();
    let times: Vec<f32> = ch.reader(|b| Some(&buffers[b.index()])).read_inputs().unwrap().collect();
    assert_eq!(times.len(), 5);
    assert!((times[0] - 2.0 / FPS as f32).abs() < 1e-6);
}

#[test]
fn same_bytes_with_one_and_two_threads() {
    let tess = tessera_bench::export::synthetic_cells(40, 0.05);
    let rec = tessera_bench::export::synthetic_recording(&tess, 15, 30.0);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut bytes = Vec::new();
            export::write_gltf(
                &ExportInput::new(&tess, &rec),
                &GltfSettings::default(),
                &mut bytes,
                None,
            )
            .unwrap();
            bytes
        })
    };
    assert_eq!(run(1), run(2));
}

/// Issue 17, item 4: the skinned layout (a joint per cell, skins of 250) is valid glTF and
/// plays the recording in three.js and Blender as the node layout does, hidden cells
/// included.
#[test]
fn the_skinned_layout_is_valid_and_plays_the_recording() {
    use tessera_pipeline::export::GltfLayout;
    use tessera_test_support::clients::{blender_check, expected_poses, three_js_check};
    // 600 cells: three skins, the last one partial; releases and hidden bodies.
    let tess = tessera_bench::export::synthetic_cells(600, 0.05);
    let rec = tessera_bench::export::synthetic_recording(&tess, 20, 30.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("skinned.glb");
    let settings = GltfSettings { layout: GltfLayout::Skinned, ..Default::default() };
    export::export_gltf(&ExportInput::new(&tess, &rec), &settings, &path, None).unwrap();
    let report = validate_gltf(&path);
    eprintln!("glTF validator, skinned: {report}");
    assert_eq!(
        (report["numErrors"].as_u64(), report["numWarnings"].as_u64()),
        (Some(0), Some(0)),
        "{report:#}"
    );
    let (doc, _, _) = gltf::import(&path).unwrap();
    assert_eq!(doc.skins().count(), 3);
    assert_eq!(doc.skins().map(|s| s.joints().count()).sum::<usize>(), rec.body_count());
    let poses = expected_poses(&rec, &tess.centroids);
    assert!(!poses["hidden"].as_array().unwrap().is_empty(), "a hidden cell at some sample");
    let expected = dir.path().join("expected.json");
    std::fs::write(&expected, serde_json::to_vec(&poses).unwrap()).unwrap();
    let three = three_js_check(&path, &expected);
    eprintln!("three.js, skinned: {three}");
    if let Some(blender) = blender_check(Some(&path), None, &expected) {
        eprintln!("Blender, skinned: {blender}");
        assert_eq!(blender["gltf"]["cells_as_bones"], rec.body_count(), "{blender:#}");
    }
}
