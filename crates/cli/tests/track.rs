//! End to end: `tessera capture` a few frames of the runner, `tessera track` them, and
//! `tessera eval-track` scores the track file against the capture's ground truth; bad input
//! exits with code 2 and a message.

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

#[test]
fn capture_track_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &["capture", "--frames", "1-4", "--points", "20000", "--out", "cap/frame.####.ply", "-q"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = tessera(
        d,
        &[
            "track",
            "cap/frame.####.ply",
            "--cells",
            "400",
            "--patches",
            "16",
            "--template-iterations",
            "10",
            "--cvt-iterations",
            "4",
            "--out",
            "run/run.tracks",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert!(d.join("run/run.tracks").exists() && d.join("run/run.template.ply").exists());
    let record = tessera_io::read_tracks(&d.join("run/run.tracks")).unwrap();
    assert_eq!(record.tracks.frame_count(), 4);
    assert_eq!(record.tracks.cell_count, 400);
    assert_eq!(record.frame_status, vec![0, 1, 1, 1]);
    // The template frame's poses are the identity.
    assert!(record.tracks.frame(0).unwrap().iter().all(|p| p.translation.length() < 1e-6));

    let out = tessera(d, &["eval-track", "run/run.tracks", "--json", "--points", "2000"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mean = v["mean_fraction"].as_f64().unwrap();
    let rms = v["rms_fraction"].as_f64().unwrap();
    assert!(mean > 0.0 && mean < 0.01, "mean error {mean} of the diagonal");
    assert!(rms < 0.015, "RMS error {rms} of the diagonal");
    assert_eq!(v["frame_numbers"].as_array().unwrap().len(), 4);

    let out = tessera(d, &["eval-track", "run/run.tracks", "--curve"]);
    assert!(text(&out).contains("drift") && text(&out).contains("stretch"), "{}", text(&out));

    // `tessera info` reads track files.
    let out = tessera(d, &["info", "run/run.tracks"]);
    assert!(out.status.success(), "{}", text(&out));
    let info = text(&out);
    assert!(info.contains("tracks: 400 cells"), "{info}");
    assert!(info.contains("frames: 4 ") && info.contains("fitted 3"), "{info}");
}

#[test]
fn bad_input_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(d, &["track", "nothing/frame.####.ply", "--out", "x.tracks"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    std::fs::write(d.join("bad.tracks"), b"TSRTRACK but cut short").unwrap();
    let out = tessera(d, &["eval-track", "bad.tracks", "--template", "t.ply", "--capture", "."]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("bad.tracks"), "{}", text(&out));
    let out = tessera(d, &["info", "bad.tracks"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("bad.tracks"), "{}", text(&out));
}
