//! Issue 18, items 2 and 3, as a user meets them:
//! - `tessera capture` killed (SIGKILL) in the middle of a take, then run again with
//!   `--skip-existing`: every file it kept is whole, and the take ends byte-identical to an
//!   uninterrupted one (before, a file cut at 2 MiB was kept and skipped);
//! - two `tessera run` processes with different settings exporting into one folder at the
//!   same time: both succeed, and every output file is one run's or the other's, never a mix
//!   (before, the export's temporary names were shared: mixed files, ENOENT).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn tessera(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tessera"));
    c.current_dir(dir);
    c
}

/// Every regular file under `dir`, relative to it, with its bytes, sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let all = tessera_test_support::files_under(dir);
    all.into_iter().map(|(p, b)| (p.strip_prefix(dir).unwrap().to_path_buf(), b)).collect()
}

const CAPTURE: [&str; 8] =
    ["capture", "--frames", "1-4", "--points", "200000", "--actor-resolution", "0.04", "--quiet"];

#[test]
fn a_killed_capture_resumes_to_whole_files() {
    let dir = tempfile::tempdir().unwrap();
    // The same command in two folders (capture.json names the output pattern).
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    std::fs::create_dir_all(&one).unwrap();
    std::fs::create_dir_all(&two).unwrap();
    let out = ["--out", "cap/frame.####.ply"];
    let clean = tessera(&one).args(CAPTURE).args(out).output().unwrap();
    assert!(clean.status.success(), "{}", String::from_utf8_lossy(&clean.stderr));
    let expected = files(&one.join("cap"));
    assert!(expected.len() >= 8, "{} files", expected.len());

    let mut child = tessera(&two).args(CAPTURE).args(out).spawn().unwrap();
    // Killed as soon as the first cloud is there: in the middle of the next file.
    let started = Instant::now();
    while !two.join("cap/frame.0001.ply").exists() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // What the killed run left under the final names is whole (temporaries aside).
    let outputs = |all: Vec<(PathBuf, Vec<u8>)>| -> Vec<(PathBuf, Vec<u8>)> {
        all.into_iter().filter(|(p, _)| !p.to_string_lossy().contains(".partial")).collect()
    };
    let kept = outputs(files(&two.join("cap")));
    assert!(kept.len() < expected.len(), "the run was killed after it finished");
    for (path, bytes) in &kept {
        let whole = expected.iter().find(|(p, _)| p == path).map(|(_, b)| b);
        assert_eq!(whole, Some(bytes), "{} is not the uninterrupted run's", path.display());
    }
    let resumed = tessera(&two).args(CAPTURE).args(out).arg("--skip-existing").output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert_eq!(outputs(files(&two.join("cap"))), expected);
}

/// A small scene whose erosion speed is `speed`, exporting into `out`, cached in `cache`.
fn scene(dir: &Path, name: &str, speed: f64, out: &str, cache: &str) -> PathBuf {
    let text = format!(
        "[input]\nsource = \"builtin:runner\"\nframes = \"1-3\"\n[capture]\npoints = 8000\n\
         [capture.actor]\nresolution = 0.04\n[cvt]\ncells = 120\noptimizer = {{ iterations = 2 }}\n\
         [tracking]\ntemplate_iterations = 3\ntemplate = {{ patches = 6, surface_points = 1000 }}\n\
         observe = {{ surface_points = 1000 }}\n[simulation]\nthreads = 1\n[run]\nextra_time = 0.2\n\
         [[effects]]\nkind = \"erosion\"\nspeed = {speed}\n\
         [outputs]\ndir = \"{out}\"\nname = \"shot\"\nmeshes = \"none\"\npoints = false\n\
         [cache]\ndir = \"{cache}\"\n"
    );
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn two_runs_exporting_into_one_folder_leave_whole_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Each run alone, for the reference outputs (and warm caches, so that the concurrent runs
    // below reach their exports at about the same time).
    let alone = [scene(d, "a.toml", 0.2, "a", "cache_a"), scene(d, "b.toml", 0.5, "b", "cache_b")];
    for s in &alone {
        let out = tessera(d).arg("run").arg(s).arg("--quiet").output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let (a, b) = (files(&d.join("a")), files(&d.join("b")));
    assert_ne!(a, b, "the two settings give different shots");
    let shared = [
        scene(d, "sa.toml", 0.2, "shared", "cache_a"),
        scene(d, "sb.toml", 0.5, "shared", "cache_b"),
    ];
    for round in 0..3 {
        let _ = std::fs::remove_dir_all(d.join("shared"));
        let children: Vec<_> = shared
            .iter()
            .map(|s| tessera(d).arg("run").arg(s).arg("--quiet").spawn().unwrap())
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            assert!(out.status.success(), "round {round}: a run failed");
        }
        for (path, bytes) in files(&d.join("shared")) {
            let of =
                |run: &[(PathBuf, Vec<u8>)]| run.iter().any(|(p, b)| *p == path && *b == bytes);
            assert!(of(&a) || of(&b), "round {round}: {} is neither run's", path.display());
        }
    }
}
