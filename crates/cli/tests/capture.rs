//! End to end: the `tessera` binary captures the built-in runner, the files are the same on
//! a second run with the same seed, `info` describes them, and bad input gives a non-zero
//! exit with a message naming the problem.

// Helpers outside #[test] functions unwrap too: a failure there is the test failing.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

fn tessera(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tessera")).current_dir(dir).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut all = Vec::new();
    for entry in walk(dir) {
        let rel = entry.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
        all.push((rel, std::fs::read(&entry).unwrap()));
    }
    all.sort();
    all
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
    }
    out
}

/// Runs `tessera capture` of the runner, 3000 points a frame, into `out`.
fn capture(dir: &Path, out: &str, frames: &str, seed: &str) -> Output {
    let args = ["capture", "--source", "builtin:runner", "--points", "3000", "--quiet"];
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--out", out, "--frames", frames, "--seed", seed]);
    tessera(dir, &all)
}

#[test]
fn capture_twice_gives_the_same_bytes_and_info_describes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = capture(dir, "a/frame.####.ply", "1-3", "7");
    assert!(out.status.success(), "{}", text(&out));
    assert!(out.stdout.is_empty(), "--quiet prints nothing: {}", text(&out));
    for f in ["a/frame.0001.ply", "a/frame.0003.ply", "a/truth/frame.0002.ply", "a/capture.json"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    assert!(!dir.join("a/frame.0004.ply").exists());
    assert!(capture(dir, "b/frame.####.ply", "1-3", "7").status.success());
    let (fa, fb) = (files(&dir.join("a")), files(&dir.join("b")));
    assert_eq!(fa.len(), 7);
    assert_eq!(fa, fb, "same seed, different bytes");
    // Another seed changes the clouds but not the ground truth.
    assert!(capture(dir, "c/frame.####.ply", "1-3", "8").status.success());
    let read = |p: &str| std::fs::read(dir.join(p)).unwrap();
    assert_ne!(read("a/frame.0002.ply"), read("c/frame.0002.ply"));
    assert_eq!(read("a/truth/frame.0002.ply"), read("c/truth/frame.0002.ply"));
    // A render-farm chunk (frame 2 alone) writes the same frame file.
    let out = capture(dir, "d/frame.####.ply", "2", "7");
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(read("a/frame.0002.ply"), read("d/frame.0002.ply"));

    let json: String = String::from_utf8(read("a/capture.json")).unwrap();
    for key in [
        "\"fps\": 50.0",
        "\"seed\": 7",
        "\"noise\": 0.002",
        "\"truth\": \"truth/frame.####.ply\"",
        "\"source\": \"builtin:runner\"",
    ] {
        assert!(json.contains(key), "{key} not in {json}");
    }

    let info = tessera(dir, &["info", "a/frame.0001.ply"]);
    let s = text(&info);
    assert!(info.status.success(), "{s}");
    assert!(s.contains("3000 points") && s.contains("normals: yes"), "{s}");
    let info = tessera(dir, &["info", "a/truth/frame.0001.ply"]);
    let s = text(&info);
    assert!(s.contains("closed: yes") && s.contains("genus 0") && s.contains("volume"), "{s}");
    let info = tessera(dir, &["info", "a"]);
    let s = text(&info);
    assert!(s.contains("frames: 3 (1..3) at 50") && s.contains("3 of 3 present"), "{s}");
    let info = tessera(dir, &["info", "a/frame.####.ply"]);
    assert!(text(&info).contains("sequence of 3 frames"), "{}", text(&info));
}

#[test]
fn bad_input_exits_non_zero_naming_the_problem() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cases: &[(&[&str], &str)] = &[
        (&["capture", "--frames", "5-1", "--out", "x/f.####.ply"], "5-1"),
        (
            &["capture", "--source", "missing.glb", "--frames", "1", "--out", "x/f.####.ply"],
            "missing.glb",
        ),
        (&["capture", "--source", "builtin:walker", "--out", "x/f.####.ply"], "walker"),
        (&["capture", "--points", "0", "--frames", "1", "--out", "x/f.####.ply"], "points"),
        (&["capture", "--noise", "-0.5", "--frames", "1", "--out", "x/f.####.ply"], "noise"),
        (&["capture", "--frames", "1", "--out", "x/frame.ply"], "frame.ply"),
        (&["capture", "--frames", "1", "--out", "x/f.####.obj"], ".ply"),
        (&["info", "nothing-here.ply"], "nothing-here.ply"),
    ];
    for (args, needle) in cases {
        let out = tessera(dir, args);
        let s = text(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {s}");
        assert!(s.contains("error:") && s.contains(needle), "{args:?}: {s}");
        assert!(!s.contains("panicked"), "{args:?}: {s}");
    }
    assert!(!dir.join("x").join("f.0001.ply").exists());
}

#[test]
fn demo_runs_the_whole_pipeline_and_says_what_it_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let args = ["demo", "--frames", "1-3", "--cells", "150", "--points", "8000", "--out", "demo"];
    let out = tessera(dir, &args);
    let s = text(&out);
    assert!(out.status.success(), "{s}");
    for file in ["demo.glb", "demo.usda", "demo.tracks", "demo.template.ply", "vat/demo_pos.exr"] {
        assert!(dir.join("demo").join(file).is_file(), "{file} missing: {s}");
        assert!(s.contains(file), "{file} not printed: {s}");
    }
    // Too few points for the cells asked: a clear error, said once, and exit code 2.
    let bad = ["demo", "--frames", "1-2", "--cells", "5000", "--points", "1000", "--out", "bad"];
    let out = tessera(dir, &bad);
    let s = text(&out);
    assert_eq!(out.status.code(), Some(2), "{s}");
    assert_eq!(s.matches("cannot place 5000 cells").count(), 1, "{s}");
}

#[test]
fn info_describes_a_gltf_clip() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/animated/CesiumMan.glb");
    if !path.exists() {
        eprintln!("skipping: {} is absent", path.display());
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tessera(tmp.path(), &["info", path.to_str().unwrap()]);
    let s = text(&out);
    assert!(out.status.success(), "{s}");
    assert!(s.contains("skinned (19 joints)") && s.contains("2.000 s, 48 keys"), "{s}");
    assert!(s.contains("closed: yes"), "{s}");
    // And it can be captured by clip index.
    let spec = format!("{}#0", path.display());
    let out = tessera(
        tmp.path(),
        &[
            "capture",
            "--source",
            &spec,
            "--frames",
            "1-2",
            "--points",
            "500",
            "--out",
            "g/f.####.ply",
            "--quiet",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert!(tmp.path().join("g/truth/f.0002.ply").is_file());
}

#[test]
fn info_describes_a_tessellation_ply() {
    use tessera_core::glam::DVec3;
    use tessera_core::{Adjacency, NO_NEIGHBOR, Polyhedra, Tessellation};
    // One unit cube cell.
    let corners: Vec<DVec3> = (0..8)
        .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
        .collect();
    let faces: [[u32; 4]; 6] =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut polyhedra = Polyhedra::default();
    polyhedra.push(&corners, &faces, &[NO_NEIGHBOR; 6]);
    let t = Tessellation {
        sites: vec![DVec3::splat(0.5)],
        volumes: vec![1.0],
        centroids: vec![DVec3::splat(0.5)],
        boundary: vec![true],
        depth: vec![0.0],
        polyhedra,
        adjacency: Adjacency::from_pairs(1, &[]),
    };
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("cells.ply");
    tessera_io::write_tessellation(&path, &t, tessera_io::PlyFormat::BinaryLittleEndian).unwrap();
    let out = tessera(tmp.path(), &["info", "cells.ply"]);
    let s = text(&out);
    assert!(out.status.success(), "{s}");
    assert!(s.contains("tessellation: 1 cells (1 on the boundary), volume 1.000000"), "{s}");
}
