//! The programs users open tessera's exports in, driven from the tests: three.js (Node),
//! Blender (its Python module), and a reader of Houdini's JSON geometry, each through a script
//! under `tools/clients/` that prints a JSON report; and the validators under
//! `tools/validators/` (the Khronos glTF validator, Pixar's usd-core). The expected poses come from the
//! recording, in the format those scripts read. Test code: a client that cannot run panics,
//! except Blender, which needs CPython 3.13 and is skipped with a printed reason without it.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use tessera_core::glam::DVec3;
use tessera_core::{CellState, SimRecording};

/// The repository's root folder.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The cells' names in the exports: `cell_NNNNN` after the body's cell, `_K` for its K-th
/// copy (as the README's outputs table says).
pub fn body_names(rec: &SimRecording) -> Vec<String> {
    let mut seen = std::collections::HashMap::new();
    rec.body_cell
        .iter()
        .map(|&c| {
            let k = seen.entry(c).or_insert(0usize);
            let name = if *k == 0 { format!("cell_{c:05}") } else { format!("cell_{c:05}_{k}") };
            *k += 1;
            name
        })
        .collect()
}

/// What the client checks compare against, from the recording (not from any export): at the
/// first, middle and last recorded frames, each body's pose as a transform of its mesh
/// (points relative to the cell's rest centroid), in tessera's frame. The format is the one
/// `tools/clients/*` read.
pub fn expected_poses(rec: &SimRecording, centroids: &[DVec3]) -> serde_json::Value {
    let n = rec.frame_count();
    let picks = [0, n / 2, n - 1];
    let bodies = rec.body_count();
    let names = body_names(rec);
    let mut cells = Vec::new();
    let (mut hidden, mut released) = (Vec::new(), Vec::new());
    for b in 0..bodies {
        let c = centroids[rec.body_cell[b] as usize].as_vec3();
        let mut poses = Vec::new();
        for (i, &k) in picks.iter().enumerate() {
            let pose = rec.poses[k * bodies + b];
            let t = pose.transform_point(c);
            let q = pose.rotation;
            poses.push(serde_json::json!([t.x, t.y, t.z, q.x, q.y, q.z, q.w]));
            let state = rec.states[k * bodies + b];
            if state.contains(CellState::HIDDEN) {
                hidden.push(serde_json::json!([names[b], i]));
            }
            if !state.contains(CellState::ATTACHED) {
                released.push(serde_json::json!([names[b], i]));
            }
        }
        cells.push(serde_json::json!({ "name": names[b], "poses": poses }));
    }
    let samples: Vec<_> = picks
        .iter()
        // The time as glTF stores it (f32): a player at the frame's time is at or after its
        // key, so that a STEP key (a cell hidden from this frame on) shows.
        .map(|&k| {
            let time = rec.stamps[k].time as f32 as f64;
            serde_json::json!({ "frame": rec.stamps[k].number, "time": time })
        })
        .collect();
    serde_json::json!({
        "fps": rec.fps,
        "first_frame": rec.stamps[0].number,
        "last_frame": rec.stamps[n - 1].number,
        "samples": samples,
        "cells": cells,
        "hidden": hidden,
        "released": released,
    })
}

/// Plays the glb with three.js's GLTFLoader and AnimationMixer in Node
/// (`tools/clients/three/three_check.mjs`) and returns its report; fails on any mismatch.
pub fn three_js_check(glb: &Path, expected: &Path) -> serde_json::Value {
    let dir = repo_root().join("tools/clients/three");
    assert!(
        dir.join("node_modules/three").is_dir(),
        "three.js is not installed: run `npm ci` in tools/clients/three (scripts/test.sh does)"
    );
    let out = Command::new("node")
        .arg(dir.join("three_check.mjs"))
        .arg("--gltf")
        .arg(glb)
        .arg("--expected")
        .arg(expected)
        .output()
        .expect("node");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim())
            .unwrap_or_else(|e| panic!("three_check.mjs gave no report ({e}): {stderr}"));
    assert!(out.status.success(), "three.js plays the glb wrong: {report:#}\n{stderr}");
    report
}

/// The Khronos glTF validator's report on `path` (`tools/validators/validate-gltf.mjs`, which
/// `scripts/test.sh` installs with `npm ci`). Panics when it is not installed or gives no
/// report.
pub fn validate_gltf(path: &Path) -> serde_json::Value {
    let dir = repo_root().join("tools/validators");
    assert!(
        dir.join("node_modules/gltf-validator").is_dir(),
        "the Khronos glTF validator is not installed: run `npm ci` in tools/validators"
    );
    let out =
        Command::new("node").arg(dir.join("validate-gltf.mjs")).arg(path).output().expect("node");
    serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap_or_else(|e| {
        panic!("no validator report ({e}): {}", String::from_utf8_lossy(&out.stderr))
    })
}

/// `tools/validators/check_usd.py`'s report on `path` (Pixar's usd-core): `prims` cell prims
/// with `samples` time samples each. Panics when usd-core cannot run or a check fails.
pub fn check_usd(path: &Path, prims: usize, samples: usize) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(repo_root().join("tools/validators/check_usd.py"))
        .arg(path)
        .arg(prims.to_string())
        .arg(samples.to_string())
        .output()
        .expect("python3");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(2), "usd-core could not run: {stderr}");
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim())
            .unwrap_or_else(|e| panic!("check_usd.py gave no report ({e}): {stderr}"));
    assert!(out.status.success(), "check_usd.py: {report:#}\n{stderr}");
    report
}

/// The Python with Blender's module that `scripts/test.sh` installs (PyPI bpy 5.2.3 needs
/// CPython 3.13), if there is one.
pub fn blender_python() -> Option<PathBuf> {
    let python = repo_root().join("target/clients/bpy/bin/python");
    let ok =
        Command::new(&python).args(["-c", "import bpy"]).output().is_ok_and(|o| o.status.success());
    ok.then_some(python)
}

/// Imports the glb and the usda into Blender with its importers' default options
/// (`tools/clients/blender_check.py`), after the steps the README gives a Blender user (the
/// frame rate; for the glTF, the frame range), and checks names, frame range, hidden cells,
/// the animated attached state (USD) and every cell's world pose at each sample.
pub fn blender_check(
    glb: Option<&Path>,
    usda: Option<&Path>,
    expected: &Path,
) -> Option<serde_json::Value> {
    let Some(python) = blender_python() else {
        eprintln!(
            "SKIPPED the Blender import check: no Blender Python module in target/clients/bpy \
             (scripts/test.sh installs bpy 5.2.3 there when a CPython 3.13 is on the machine)"
        );
        return None;
    };
    let mut command = Command::new(python);
    command.arg(repo_root().join("tools/clients/blender_check.py"));
    command.arg("--by-hand").arg("--expected").arg(expected);
    if let Some(glb) = glb {
        command.arg("--gltf").arg(glb);
    }
    if let Some(usda) = usda {
        command.arg("--usd").arg(usda);
    }
    let out = command.output().expect("the Blender Python");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap_or_else(|e| {
            let tail: String = stderr.chars().rev().take(3000).collect();
            let tail: String = tail.chars().rev().collect();
            panic!("blender_check.py gave no report ({e}): {tail}")
        });
    assert!(out.status.success(), "Blender imports the exports wrong: {report:#}");
    Some(report)
}

/// Reads the per-frame Houdini points with a reader of Houdini's JSON geometry format written
/// from its description (`tools/clients/houdini_geo_check.py`) and checks each cell's point.
pub fn houdini_points_check(files: &[PathBuf], expected: &Path) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(repo_root().join("tools/clients/houdini_geo_check.py"))
        .arg("--expected")
        .arg(expected)
        .args(files)
        .output()
        .expect("python3");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim())
            .unwrap_or_else(|e| panic!("houdini_geo_check.py gave no report ({e}): {stderr}"));
    assert!(out.status.success(), "the Houdini points are wrong: {report:#}\n{stderr}");
    report
}
