//! Reliability of the command line (issue 18):
//! - a failing standard output is an ordinary error, never a panic (exit 101): `tessera info
//!   FILE > /dev/full` exits 1 with a message; `tessera info FILE | head -1` (the reader
//!   closes the pipe early) exits 0 quietly, as Unix tools do;
//! - `tessera cvt cap/frame.####.ply --out cap/frame.####.ply` refuses before writing
//!   anything, and the capture is unchanged;
//! - `tessera track --surface-points 0` is refused before any file is read;
//! - a headless `tessera render` without a desktop session prints no "XDG_RUNTIME_DIR is
//!   invalid" lines (Mesa's device-select layer).

// Helpers outside #[test] functions unwrap too: a failure there is the test failing.
#![allow(clippy::unwrap_used)]

use std::process::{Command, Stdio};

/// A capture folder with a description, whose `info` prints several lines.
fn capture(dir: &std::path::Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_tessera"))
        .current_dir(dir)
        .args(["capture", "--frames", "1-2", "--points", "2000", "--out", "cap/frame.####.ply"])
        .args(["--actor-resolution", "0.04", "--quiet"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_full_stdout_is_an_error_and_a_closed_pipe_a_quiet_exit() {
    let dir = tempfile::tempdir().unwrap();
    capture(dir.path());
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let out = Command::new(env!("CARGO_BIN_EXE_tessera"))
            .current_dir(dir.path())
            .args(["info", "cap"])
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("cannot write to standard output"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    } else {
        eprintln!("skipped the /dev/full case: this system has no /dev/full");
    }
    // The reader is gone before the writer writes (the pipe is closed right after the
    // spawn, while the command still reads its files): every write fails with EPIPE.
    for _ in 0..5 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tessera"))
            .current_dir(dir.path())
            .args(["info", "cap"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{err}");
        assert!(err.is_empty(), "a closed pipe is no error: {err}");
    }
}

#[test]
fn track_checks_its_settings_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    // The capture does not exist: the settings are named first.
    for (flag, value) in [("--surface-points", "0"), ("--surface-points", "99"), ("--patches", "0")]
    {
        let run = Command::new(env!("CARGO_BIN_EXE_tessera"))
            .current_dir(dir.path())
            .args(["track", "nowhere/frame.####.ply", flag, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag), "{flag} {value}: {err}");
        assert!(!err.contains("nowhere"), "{flag} {value}: {err}");
    }
}

#[test]
fn cvt_refuses_to_overwrite_its_input() {
    let dir = tempfile::tempdir().unwrap();
    capture(dir.path());
    let before = std::fs::read(dir.path().join("cap/frame.0001.ply")).unwrap();
    for out in ["cap/frame.####.ply", "cap/../cap/frame.####.ply"] {
        let run = Command::new(env!("CARGO_BIN_EXE_tessera"))
            .current_dir(dir.path())
            .args(["cvt", "cap/frame.####.ply", "--cells", "100", "--out", out])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{err}");
        assert!(err.contains("would overwrite the input"), "{err}");
    }
    let single = Command::new(env!("CARGO_BIN_EXE_tessera"))
        .current_dir(dir.path())
        .args(["cvt", "cap/frame.0002.ply", "--cells", "100", "--out", "cap/frame.0002.ply"])
        .output()
        .unwrap();
    assert_eq!(single.status.code(), Some(2));
    assert_eq!(std::fs::read(dir.path().join("cap/frame.0001.ply")).unwrap(), before);
}

#[test]
fn tessera_tessellates_its_own_capture() {
    // Issue 18, item 6: `tessera capture --frames 6 --points 200000` then `tessera cvt` on that
    // frame failed with "the mesh is not manifold": `--weld` (default 1e-6 m) welded the
    // reconstruction's own vertices.
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_tessera"))
            .current_dir(dir.path())
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    run(&["capture", "--frames", "6", "--points", "200000", "--out", "c/frame.####.ply", "-q"]);
    run(&[
        "cvt",
        "c/frame.0006.ply",
        "--cells",
        "300",
        "--iterations",
        "1",
        "--out",
        "t.ply",
        "-q",
    ]);
    assert!(dir.path().join("t.ply").is_file());
}

#[test]
fn a_headless_render_prints_no_session_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_tessera"))
        .current_dir(dir.path())
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .env_remove("WAYLAND_DISPLAY")
        .args(["render", "builtin", "--frames", "1", "--cells", "300", "--quiet"])
        .args(["--width", "64", "--height", "64", "--out", "f.####.png"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    if !run.status.success() && err.contains("adapter") {
        eprintln!("skipped: no GPU adapter (install Mesa lavapipe): {err}");
        return;
    }
    assert!(run.status.success(), "{err}");
    assert!(dir.path().join("f.0001.png").exists());
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn cvt_rebuilds_open_and_non_manifold_meshes() {
    // Issue 16, item 1: scanned meshes with holes or edges shared by three triangles are made
    // whole by reconstruction instead of refused ("the mesh is not manifold").
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tessera = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_tessera")).current_dir(d).args(args).output().unwrap()
    };
    let out = tessera(&["capture", "--frames", "1", "--points", "1000", "--out", "c/f.####.ply"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let closed = tessera_io::read_mesh(&d.join("c/truth/f.0001.ply")).unwrap();
    let volume = closed.signed_volume();
    // Open: no triangle under the ankles (holes under the feet).
    let floor = closed.aabb().min.y + 0.04;
    let mut open = closed.clone();
    open.triangles.retain(|t| t.iter().any(|&v| open.positions[v as usize].y > floor));
    assert!(open.triangles.len() < closed.triangles.len());
    // Not manifold: a fin on one edge, which three triangles then share.
    let mut fin = closed.clone();
    let [a, b, _] = fin.triangles[0];
    let tip = fin.positions[a as usize] + tessera_core::glam::Vec3::new(0.0, 0.0, 0.01);
    fin.positions.push(tip);
    fin.triangles.push([a, b, fin.positions.len() as u32 - 1]);
    for (name, mesh) in [("open.obj", &open), ("fin.ply", &fin)] {
        tessera_io::write_mesh(&d.join(name), mesh).unwrap();
        let out = tessera(&["cvt", name, "--cells", "300", "--iterations", "2", "--out", "t.ply"]);
        let said = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "{name}: {said}");
        assert!(said.contains("open or not manifold"), "{name}: a warning says so: {said}");
        let cells = tessera_io::read_tessellation(&d.join("t.ply")).unwrap();
        let rebuilt: f64 = cells.volumes.iter().sum();
        eprintln!("{name}: {} cells, volume {rebuilt:.5} m3 against {volume:.5}", cells.len());
        assert!((rebuilt / volume - 1.0).abs() < 0.05, "{name}: {rebuilt} against {volume}");
    }
}
