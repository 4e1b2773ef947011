//! End to end on a reduced morph scene (issue 19): the built-in runner morphing into the
//! built-in jumper, both captured, tessellated and tracked through the pipeline, every output
//! written; the per-frame meshes end with every cell in its target cell's shape, the USD
//! carries the changing shapes and opens in usd-core, the glTF passes the Khronos validator
//! and three.js morphs each cell's mesh into the same shape as the per-frame meshes, and a
//! second run takes both performances from the cache while a changed target
//! recomputes only the target and what follows.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use tessera_effects::{EffectSettings, Matching, MorphSettings};
use tessera_pipeline::{RunOptions, RunReport, Scene, Stage, StageStatus, run_scene};
use tessera_test_support::clients::{check_usd, three_js_check, validate_gltf};

/// The reduced morph: 8 frames, 200 cells, each cell's morph within the shot.
fn small_scene(dir: &Path, matching: Matching) -> Scene {
    let mut s = Scene::morph("1-8", 200, 10_000);
    s.tracking.template.patches = 8;
    s.tracking.template.surface_points = 2000;
    s.tracking.observe.surface_points = 2000;
    s.tracking.template_iterations = 10;
    s.cvt.optimizer.iterations = 3;
    s.run.extra_time = 0.1;
    s.simulation.threads = 2;
    s.effects = vec![EffectSettings::Morph(MorphSettings {
        start_time: 0.02,
        spread: 0.06,
        duration: 0.06,
        matching,
        ..MorphSettings::default()
    })];
    s.outputs.dir = dir.join("out").to_string_lossy().into_owned();
    s.cache.dir = Some(dir.join("cache").to_string_lossy().into_owned());
    s
}

fn run(scene: &Scene) -> RunReport {
    run_scene(scene, &RunOptions::default(), &mut |_| ControlFlow::Continue(())).unwrap()
}

/// One binary PLY frame as the format's header declares it (read by its own description,
/// as a PLY reader does): vertex positions and, per face, its corners and its `body`.
struct PlyFrame {
    /// Frame number and time, from the header's comment.
    frame: i64,
    time: f64,
    vertices: Vec<[f32; 3]>,
    faces: Vec<(Vec<u32>, i32)>,
}

fn read_ply(path: &Path) -> PlyFrame {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("format binary_little_endian 1.0"));
    let (mut nv, mut nf) = (0usize, 0usize);
    let (mut frame, mut time) = (0i64, f64::NAN);
    let mut face_props: Vec<String> = Vec::new();
    let mut in_face = false;
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["element", "vertex", n] => nv = n.parse().unwrap(),
            ["element", "face", n] => {
                nf = n.parse().unwrap();
                in_face = true;
            }
            ["property", rest @ ..] if in_face => face_props.push(rest.join(" ")),
            ["comment", "tessera", "cells,", "frame", n, "time", t] => {
                frame = n.parse().unwrap();
                time = t.parse().unwrap();
            }
            _ => {}
        }
    }
    let mut at = end;
    let mut take = |n: usize| {
        let b = &bytes[at..at + n];
        at += n;
        b
    };
    let f32_of = |b: &[u8]| f32::from_le_bytes(b.try_into().unwrap());
    let i32_of = |b: &[u8]| i32::from_le_bytes(b.try_into().unwrap());
    let vertices = (0..nv)
        .map(|_| {
            let b = take(12);
            [f32_of(&b[0..4]), f32_of(&b[4..8]), f32_of(&b[8..12])]
        })
        .collect();
    let mut faces = Vec::with_capacity(nf);
    for _ in 0..nf {
        let (mut corners, mut body) = (Vec::new(), -1);
        for p in &face_props {
            match p.as_str() {
                "list uchar int vertex_indices" => {
                    let n = take(1)[0] as usize;
                    corners = (0..n).map(|_| i32_of(take(4)) as u32).collect();
                }
                "list int int vertex_indices" => {
                    let n = i32_of(take(4)) as usize;
                    corners = (0..n).map(|_| i32_of(take(4)) as u32).collect();
                }
                "int cell" => {
                    take(4);
                }
                "int body" => body = i32_of(take(4)),
                "uchar red" | "uchar green" | "uchar blue" => {
                    take(1);
                }
                other => panic!("unexpected face property {other}"),
            }
        }
        faces.push((corners, body));
    }
    assert_eq!(at, bytes.len(), "{}: bytes after the faces", path.display());
    PlyFrame { frame, time, vertices, faces }
}

/// Each body's volume (its faces fanned into triangles) in a PLY frame.
fn body_volumes(frame: &PlyFrame) -> BTreeMap<i32, f64> {
    let mut volumes = BTreeMap::new();
    for (corners, body) in &frame.faces {
        let p = |k: u32| {
            let v = frame.vertices[k as usize];
            [v[0] as f64, v[1] as f64, v[2] as f64]
        };
        let a = p(corners[0]);
        for w in corners[1..].windows(2) {
            let (b, c) = (p(w[0]), p(w[1]));
            let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
            *volumes.entry(*body).or_insert(0.0) += det / 6.0;
        }
    }
    volumes
}

/// The volume of every morphing node's mesh at its weights' last key, read through the
/// `gltf` crate's reader: positions plus each morph target's displacements times its weight.
fn gltf_last_volumes(path: &Path) -> Vec<f64> {
    use gltf::animation::util::{MorphTargetWeights, ReadOutputs};
    let (doc, buffers, _) = gltf::import(path).unwrap();
    let data = |b: gltf::Buffer<'_>| Some(&*buffers[b.index()]);
    let mut last_weights: BTreeMap<usize, Vec<f32>> = BTreeMap::new();
    for animation in doc.animations() {
        for channel in animation.channels() {
            let node = channel.target().node().index();
            if let Some(ReadOutputs::MorphTargetWeights(MorphTargetWeights::F32(w))) =
                channel.reader(data).read_outputs()
            {
                last_weights.insert(node, w.collect());
            }
        }
    }
    let mut volumes = Vec::new();
    for node in doc.nodes() {
        let (Some(mesh), Some(weights)) = (node.mesh(), last_weights.get(&node.index())) else {
            continue;
        };
        for primitive in mesh.primitives() {
            let reader = primitive.reader(data);
            let mut p: Vec<[f64; 3]> =
                reader.read_positions().unwrap().map(|v| v.map(f64::from)).collect();
            // The last key's weights: one per morph target.
            let targets = primitive.morph_targets().count();
            let last = &weights[weights.len() - targets..];
            for ((displacements, _, _), &w) in reader.read_morph_targets().zip(last) {
                for (q, d) in p.iter_mut().zip(displacements.unwrap()) {
                    for k in 0..3 {
                        q[k] += f64::from(w) * f64::from(d[k]);
                    }
                }
            }
            let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            let volume: f64 = indices
                .chunks_exact(3)
                .map(|t| {
                    let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
                    (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                        + a[2] * (b[0] * c[1] - b[1] * c[0]))
                        / 6.0
                })
                .sum();
            volumes.push(volume);
        }
    }
    volumes
}

#[test]
fn a_morph_scene_runs_through_every_stage_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small_scene(dir.path(), Matching::Depth);
    let report = run(&scene);
    // Both performances' stages, then the simulation and the export, all computed.
    let lines: Vec<(Stage, StageStatus, bool)> = report
        .stages
        .iter()
        .map(|s| (s.stage, s.status, s.detail.starts_with("target: ")))
        .collect();
    for stage in [Stage::Capture, Stage::Cvt, Stage::Track] {
        for target in [false, true] {
            assert!(
                lines.contains(&(stage, StageStatus::Computed, target)),
                "{stage} (target {target}): {lines:?}"
            );
        }
    }
    assert_eq!(report.stage(Stage::Simulate).unwrap().status, StageStatus::Computed);
    assert_eq!(report.stage(Stage::Export).unwrap().status, StageStatus::Computed);
    let out = dir.path().join("out");

    // The target's template, as its tracking stage cached it.
    let shot = tessera_pipeline::track_scene(&scene, &RunOptions::default(), &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let (target, _) = shot.target.unwrap();
    assert_eq!(target.len(), 200);

    // The last frame: every body has the shape of a target cell (equal counts: one each).
    let mut frames: Vec<PathBuf> =
        std::fs::read_dir(out.join("meshes")).unwrap().map(|e| e.unwrap().path()).collect();
    frames.sort();
    let last = read_ply(frames.last().unwrap());
    let mut got: Vec<f64> = body_volumes(&last).into_values().collect();
    let mut want = target.volumes.clone();
    assert_eq!(got.len(), want.len(), "a body per target cell");
    got.sort_by(f64::total_cmp);
    want.sort_by(f64::total_cmp);
    let worst = got.iter().zip(&want).map(|(g, w)| (g - w).abs() / w).fold(0.0f64, f64::max);
    eprintln!("last frame: each body's volume within {worst:.1e} of a target cell's");
    assert!(worst < 1e-3, "{worst}");
    // Its faces are the morph shapes' triangles; the first frame's the runner's polygons.
    assert!(last.faces.iter().all(|(c, _)| c.len() == 3));
    let first = read_ply(&frames[0]);
    assert!(first.faces.iter().any(|(c, _)| c.len() > 3));

    let usd = check_usd(&out.join("morph.usda"), report.bodies, report.recorded_frames);
    eprintln!("usd-core: {usd}");
    assert_eq!(usd["with_point_samples"], report.bodies);
    let glb = validate_gltf(&out.join("morph.glb"));
    assert_eq!(glb["numErrors"], 0, "{glb:#}");
    // The glTF read as a glTF reader does: each morphing node's mesh with its morph targets
    // weighted by its animation's last key is its target cell (volume and all).
    let mut got = gltf_last_volumes(&out.join("morph.glb"));
    assert_eq!(got.len(), want.len(), "a morph mesh per body");
    got.sort_by(f64::total_cmp);
    let worst = got.iter().zip(&want).map(|(g, w)| (g - w).abs() / w).fold(0.0f64, f64::max);
    eprintln!("glTF last key: each morph mesh's volume within {worst:.1e} of a target cell's");
    assert!(worst < 1e-3, "{worst}");
    // three.js plays it: each cell's mesh, morphed as three.js poses it at the middle of the
    // morph and at its end, has the volume of that cell in the per-frame meshes.
    let middle = read_ply(&frames[frames.len() / 3]);
    let mut volumes = Vec::new();
    for (sample, frame) in [&middle, &last].into_iter().enumerate() {
        for (body, volume) in body_volumes(frame) {
            volumes.push(serde_json::json!({
                "name": format!("cell_{body:05}"), "sample": sample, "volume": volume,
            }));
        }
    }
    let expected = serde_json::json!({
        "fps": 60.0,
        "samples": [
            {"frame": middle.frame, "time": middle.time},
            {"frame": last.frame, "time": last.time},
        ],
        "cells": [],
        "volumes": volumes,
    });
    let expected_path = dir.path().join("expected.json");
    std::fs::write(&expected_path, serde_json::to_vec(&expected).unwrap()).unwrap();
    let three = three_js_check(&out.join("morph.glb"), &expected_path);
    eprintln!("three.js: {three}");
    assert_eq!(three["volumes_checked"], 400);
    // Blender imports both with default options (after the README's by-hand frame rate):
    // the glTF's morph targets as shape keys, the USD's points as a mesh cache; the same
    // volumes at the same two samples.
    if let Some(blender) = tessera_test_support::clients::blender_check(
        Some(&out.join("morph.glb")),
        Some(&out.join("morph.usda")),
        &expected_path,
    ) {
        eprintln!(
            "Blender: glTF {} volumes, worst {}; USD {} volumes, worst {}",
            blender["gltf"]["volumes_checked"],
            blender["gltf"]["worst_volume_relative"],
            blender["usd"]["volumes_checked"],
            blender["usd"]["worst_volume_relative"]
        );
        assert_eq!(blender["gltf"]["volumes_checked"], 400);
        assert_eq!(blender["usd"]["volumes_checked"], 400);
    }

    // Again: both performances, the simulation and the export from the cache.
    let again = run(&scene);
    assert!(again.stages.iter().all(|s| s.status == StageStatus::Cached), "{:#?}", again.stages);
    // Another matching: only the simulation and the export run again.
    let spatial = small_scene(dir.path(), Matching::Spatial);
    let changed = run(&spatial);
    for s in &changed.stages {
        let want = match s.stage {
            Stage::Simulate | Stage::Export => StageStatus::Computed,
            _ => StageStatus::Cached,
        };
        assert_eq!(s.status, want, "{s:?}");
    }
    // Another target: its stages, the simulation and the export; the runner's stay cached.
    let mut other = spatial.clone();
    other.target.as_mut().unwrap().source = Some("builtin:rest".into());
    let changed = run(&other);
    for s in &changed.stages {
        let target = s.detail.starts_with("target: ");
        let computed = target || matches!(s.stage, Stage::Simulate | Stage::Export);
        let want = if computed { StageStatus::Computed } else { StageStatus::Cached };
        assert_eq!(s.status, want, "{s:?}");
    }
}
