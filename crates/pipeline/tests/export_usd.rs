//! USD export: Pixar's usd-core opens it with the right prims and time samples, hidden cells
//! scaled to 0 exactly while hidden, and the attached primvar agreeing with the attribute.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use tessera_pipeline::export::{self, BodyAttributes, ExportInput, FrameRange, UsdSettings};

#[test]
fn usd_core_opens_the_stage_with_every_cell_and_sample() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cells.usda");
    let attrs = BodyAttributes { colors: vec![[1.0, 0.0, 0.0]; BODIES] };
    let input = ExportInput { attributes: Some(&attrs), ..ExportInput::new(&tess, &rec) };
    let s = export::export_usd(&input, &UsdSettings::default(), &path, None).unwrap();
    assert_eq!((s.bodies, s.frames, s.vertices, s.faces), (BODIES, FRAMES, BODIES * 8, BODIES * 6));
    let report = check_usd(&path, BODIES, FRAMES);
    eprintln!("usd-core: {report}");
    assert_eq!(report["with_visibility_samples"], 2, "bodies 3 and 4 are hidden at some frames");
    assert_eq!(report["with_attached_primvar"], BODIES, "{report}");
    assert_eq!(report["start"], FIRST as f64);
    assert_eq!(report["end"], (FIRST + FRAMES as i64 - 1) as f64);
    assert_eq!(report["timeCodesPerSecond"], FPS);

    // A sub-range and rounded numbers open as well.
    let settings = UsdSettings {
        frames: FrameRange::new(FIRST + 3, FIRST + 8),
        decimals: Some(5),
        ..Default::default()
    };
    export::export_usd(&ExportInput::new(&tess, &rec), &settings, &path, None).unwrap();
    check_usd(&path, BODIES, 6);
}

#[test]
fn usd_core_opens_tumbling_truncated_octahedra() {
    let tess = tessera_bench::export::synthetic_cells(100, 0.05);
    let rec = tessera_bench::export::synthetic_recording(&tess, 30, 30.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("octahedra.usda");
    export::export_usd(&ExportInput::new(&tess, &rec), &UsdSettings::default(), &path, None)
        .unwrap();
    let report = check_usd(&path, 100, 30);
    assert!(report["with_visibility_samples"].as_u64().unwrap() > 0, "{report}");
}

#[test]
fn transforms_and_visibility_are_the_recorded_ones() {
    let tess = cubes();
    let rec = recording(&tess);
    let mut text = Vec::new();
    export::write_usd(&ExportInput::new(&tess, &rec), &UsdSettings::default(), &mut text, None)
        .unwrap();
    let text = String::from_utf8(text).unwrap();
    assert!(text.starts_with("#usda 1.0\n"));
    for key in [
        "upAxis = \"Y\"",
        "metersPerUnit = 1",
        "timeCodesPerSecond = 24",
        "defaultPrim = \"cells\"",
    ] {
        assert!(text.contains(key), "{key}");
    }
    // Body 2 moves its centroid at V2: check the last translate sample.
    let block = &text[text.find("def Xform \"cell_00002\"").unwrap()..];
    let translate = &block[block.find("xformOp:translate.timeSamples").unwrap()..];
    let last = FIRST + FRAMES as i64 - 1;
    let line = translate.lines().find(|l| l.trim_start().starts_with(&format!("{last}:"))).unwrap();
    let nums: Vec<f32> =
        line.split(['(', ')', ',']).filter_map(|x| x.trim().parse().ok()).collect();
    let (want, _) = motion(&tess, 2, FRAMES - 1);
    assert!(
        (nums[0] - want.x).abs() < 1e-6
            && (nums[1] - want.y).abs() < 1e-6
            && (nums[2] - want.z).abs() < 1e-6,
        "{line}"
    );
    // Body 3's visibility switches at the first and last hidden frames.
    let block = &text[text.find("def Xform \"cell_00003\"").unwrap()..];
    let vis = &block[block.find("token visibility.timeSamples").unwrap()..];
    let vis = &vis[..vis.find('}').unwrap()];
    let expect = format!(
        "{}: \"inherited\",\n            {}: \"invisible\",\n            {}: \"inherited\"",
        FIRST,
        FIRST + HIDDEN.start as i64,
        FIRST + HIDDEN.end as i64
    );
    assert!(vis.contains(&expect), "{vis}");
}

#[test]
fn same_bytes_with_one_and_two_threads() {
    let tess = tessera_bench::export::synthetic_cells(600, 0.05);
    let rec = tessera_bench::export::synthetic_recording(&tess, 6, 30.0);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut bytes = Vec::new();
            export::write_usd(
                &ExportInput::new(&tess, &rec),
                &UsdSettings::default(),
                &mut bytes,
                None,
            )
            .unwrap();
            bytes
        })
    };
    assert_eq!(run(1), run(2));
}

/// Issue 17, items 3 and 5: in Blender (its Python module, default importer options, after
/// the frame rate a user sets by hand) the cells keep their names, the hidden ones are hidden
/// exactly at their frames (body 3 at the middle sample, body 4 before it appears), the
/// attached state plays as an animated attribute, and every shown cell is where the recording
/// puts it, in the USD and the glTF alike.
#[test]
fn blender_plays_names_hidden_cells_and_attached_states() {
    use tessera_test_support::clients::{blender_check, expected_poses};
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let input = ExportInput::new(&tess, &rec);
    let usda = dir.path().join("cells.usda");
    export::export_usd(&input, &UsdSettings::default(), &usda, None).unwrap();
    let glb = dir.path().join("cells.glb");
    export::export_gltf(&input, &export::GltfSettings::default(), &glb, None).unwrap();
    let poses = expected_poses(&rec, &tess.centroids);
    assert!(!poses["hidden"].as_array().unwrap().is_empty(), "a hidden cell at some sample");
    assert!(!poses["released"].as_array().unwrap().is_empty(), "a released cell at some sample");
    let expected = dir.path().join("expected.json");
    std::fs::write(&expected, serde_json::to_vec(&poses).unwrap()).unwrap();
    if let Some(report) = blender_check(Some(&glb), Some(&usda), &expected) {
        eprintln!("Blender: {report}");
        for format in ["usd", "gltf"] {
            assert!(report[format]["hidden_samples"].as_u64().unwrap() >= 1, "{report:#}");
        }
    }
}
