//! Issue 18's table, in the suite: bad input and faults tried against `tessera` as a hostile
//! user would, each in a fresh folder. Every case must end within its time limit (no hang),
//! with the exit code a user's script acts on (2 for bad input, 1 for a failing output),
//! with a message on standard error and never a panic (101), and leave no temporary or
//! half-written file behind. The test prints the table: cases tried, clear errors, panics,
//! hangs, files left over.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A closed unit cube as OBJ.
const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// The head of a small valid scene writing into `out/`.
const SCENE: &str = "[input]\nsource = \"builtin:runner\"\nframes = \"1-2\"\n[cvt]\ncells = 100\n\
[outputs]\ndir = \"out\"\n";

/// The files every case may use, written into `dir`.
fn fixtures(dir: &Path) {
    let w = |name: &str, bytes: &[u8]| std::fs::write(dir.join(name), bytes).unwrap();
    w("cube.obj", CUBE_OBJ.as_bytes());
    w("empty.ply", b"");
    w(
        "garbage.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\nend_header\n\x01\x02",
    );
    w("truncated.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0");
    w("binary.off", &(0..=255u8).cycle().take(300).collect::<Vec<u8>>());
    w("noverts.obj", b"f 1 2 3\n");
    w("twovertex.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n");
    w("open.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    w("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n");
    w(
        "escape.gltf",
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"../../../../etc/passwd","byteLength":12}]}"#,
    );
    w("garbage.glb", b"glTF\x02\x00\x00\x00\x08\x00\x00\x00");
    w("garbage.tracks", b"TSRTRACK\x01\x00\x00\x00garbage");
    w("notatrack.tracks", b"hello");
    w("scene_binary.toml", &[0xff, 0xfe, b'[', b'x']);
    std::fs::create_dir_all(dir.join("folder")).unwrap();
    let scene = |name: &str, extra: &str| w(name, format!("{SCENE}{extra}").as_bytes());
    scene("s_syntax.toml", "[cvt\n");
    scene("s_unknown_key.toml", "[simulation]\nstep_hzz = 60\n");
    scene("s_step_big.toml", "[simulation]\nstep_hz = 1e9\n");
    scene("s_step_small.toml", "[simulation]\nstep_hz = 1e-9\n");
    scene("s_step_nan.toml", "[simulation]\nstep_hz = nan\n");
    scene("s_stiff.toml", "[simulation.recall]\nstiffness_hz = 1e300\n");
    scene(
        "s_cells_overflow.toml",
        "[run]\nextra_time = 1\n[cvt.optimizer]\niterations = 99999999999999999999999\n",
    );
    scene("s_points_zero.toml", "[capture]\npoints = 0\n");
    scene("s_name_newline.toml", "name = \"a\\nb\"\n");
    scene("s_name_long.toml", &format!("name = \"{}\"\n", "n".repeat(300)));
    scene("s_name_nul.toml", "name = \"a\\u0000b\"\n");
    scene("s_effect_kind.toml", "[[effects]]\nkind = \"explode\"\n");
    scene("s_effect_value.toml", "[[effects]]\nkind = \"erosion\"\nspeed = -1.0\n");
    scene(
        "s_region.toml",
        "[[effects]]\nkind = \"erosion\"\ncells = { region = { kind = \"top\", fraction = 7.0 } }\n",
    );
    scene("s_prop.toml", "[[props]]\nkind = \"pendulum\"\nradius = -1.0\n");
    scene("s_old_key.toml", "[simulation]\nstiffness = 4.0\n");
    scene("s_method.toml", "[cvt.optimizer]\nmethod = \"newton\"\n");
    scene("s_surface_points.toml", "[tracking.observe]\nsurface_points = 0\n");
    scene("s_frames.toml", "[capture]\nseed = -3\n");
    scene("s_long_value.toml", &format!("[input]\nfps = \"{}\"\n", "9".repeat(1 << 20)));
    w("s_no_input.toml", b"[cvt]\ncells = 100\n");
    w(
        "s_pattern_missing.toml",
        b"[input]\npattern = \"nowhere/frame.####.ply\"\nframes = \"1-2\"\n",
    );
}

struct Case {
    args: Vec<String>,
    /// Standard output goes to /dev/full.
    full_stdout: bool,
    expect: i32,
}

fn case(args: &str, expect: i32) -> Case {
    Case { args: args.split_whitespace().map(str::to_string).collect(), full_stdout: false, expect }
}

fn cases() -> Vec<Case> {
    let mut all = vec![
        // Files that are not what they claim, or not files.
        case("info missing.ply", 2),
        case("info folder/", 2),
        case("info /dev/zero", 2),
        case("info empty.ply", 2),
        case("info garbage.ply", 2),
        case("info truncated.ply", 2),
        case("info binary.off", 2),
        case("info noverts.obj", 2),
        case("info twovertex.obj", 2),
        case("info escape.gltf", 2),
        case("info garbage.glb", 2),
        case("info garbage.tracks", 2),
        case("info notatrack.tracks", 2),
        // The CVT's numbers and inputs.
        case("cvt cube.obj --cells 0", 2),
        case("cvt cube.obj --cells 10000000", 2),
        case("cvt cube.obj --iterations 18446744073709551615", 2),
        case("cvt cube.obj --weld nan", 2),
        case("cvt cube.obj --weld -1", 2),
        case("cvt cube.obj --method newton", 2),
        case("cvt cube.obj --device tpu", 2),
        case("cvt cube.obj --out cube.obj", 2),
        case("cvt open.obj --cells 10", 2),
        case("cvt nan.obj --cells 10", 2),
        case("cvt twovertex.obj --cells 10", 2),
        case("cvt missing.obj", 2),
        case("cvt garbage.ply", 2),
        case("cvt builtin:nothing", 2),
        case("cvt cube.obj --cells abc", 2),
        // Tracking.
        case("track nowhere/frame.####.ply --surface-points 0", 2),
        case("track nowhere/frame.####.ply --patches 0", 2),
        case("track nowhere/frame.####.ply", 2),
        case("track nowhere/frame.####.ply --frames 5-1", 2),
        case("eval-track garbage.tracks", 2),
        case("eval-track missing.tracks", 2),
        // Capture.
        case("capture --points 0 --frames 1 --out c/frame.####.ply", 2),
        case("capture --frames 1-x --out c/frame.####.ply", 2),
        case("capture --source builtin:nothing --frames 1 --out c/frame.####.ply", 2),
        case("capture --source missing.glb --frames 1 --out c/frame.####.ply", 2),
        case("capture --fps 0 --frames 1 --out c/frame.####.ply", 2),
        case("capture --outliers 2 --frames 1 --out c/frame.####.ply", 2),
        // Scene files: every fault before any stage runs.
        case("run missing.toml", 2),
        case("run folder", 2),
        case("run scene_binary.toml", 2),
        case("run /dev/zero", 2),
    ];
    for s in [
        "syntax",
        "unknown_key",
        "step_big",
        "step_small",
        "step_nan",
        "stiff",
        "cells_overflow",
        "name_newline",
        "name_long",
        "name_nul",
        "effect_kind",
        "effect_value",
        "region",
        "prop",
        "old_key",
        "method",
        "points_zero",
        "surface_points",
        "frames",
        "long_value",
    ] {
        all.push(case(&format!("run s_{s}.toml"), 2));
    }
    all.push(case("run s_no_input.toml", 2));
    all.push(case("run s_pattern_missing.toml", 2));
    // A failing standard output is an error, not a panic.
    all.push(Case { full_stdout: true, ..case("info cube.obj", 1) });
    all.push(Case { full_stdout: true, ..case("cvt --help", 1) });
    all.push(Case { full_stdout: true, ..case("--version", 1) });
    all
}

/// Files under `dir` that look like an unfinished write.
fn leftovers(dir: &Path) -> Vec<String> {
    tessera_test_support::files_under(dir)
        .into_iter()
        .filter(|(p, _)| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            name.contains(".partial") || name.contains(".tmp")
        })
        .map(|(p, _)| p.display().to_string())
        .collect()
}

#[test]
fn hostile_input_gets_clear_errors_and_nothing_breaks() {
    let limit = Duration::from_secs(60);
    let (mut tried, mut clear, mut panics, mut hangs, mut left) = (0, 0, 0, 0, 0);
    let mut failures = Vec::new();
    for c in cases() {
        let dir = tempfile::tempdir().unwrap();
        fixtures(dir.path());
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_tessera"));
        cmd.current_dir(dir.path()).args(&c.args).arg("--quiet");
        cmd.stdin(Stdio::null()).stderr(Stdio::piped());
        if c.full_stdout {
            cmd.stdout(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
        } else {
            cmd.stdout(Stdio::null());
        }
        let mut child = cmd.spawn().unwrap();
        let started = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if started.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        tried += 1;
        let name = c.args.join(" ");
        let Some(status) = status else {
            hangs += 1;
            failures.push(format!("{name}: still running after {limit:?}"));
            continue;
        };
        let code = status.code().unwrap_or(-1);
        if code == 101 || err.contains("panicked") {
            panics += 1;
            failures.push(format!("{name}: panicked: {err}"));
        } else if code == c.expect && !err.trim().is_empty() && err.len() < 2000 {
            clear += 1;
        } else {
            failures.push(format!("{name}: exit {code}, expected {}: {err}", c.expect));
        }
        let files = leftovers(dir.path());
        if !files.is_empty() {
            left += files.len();
            failures.push(format!("{name}: left {files:?}"));
        }
    }
    eprintln!(
        "cases tried {tried}, clear errors {clear}, panics {panics}, hangs {hangs}, files left half-written {left}"
    );
    assert!(failures.is_empty(), "{failures:#?}");
}
