//! End to end: `tessera run` on a tiny scene writes its outputs and reuses the cache; bad
//! scenes and impossible options exit with status 2 and name the key and line.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

fn tessera(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tessera")).current_dir(dir).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

const TINY: &str = r#"
[input]
source = "builtin:runner"
frames = "1-4"

[capture]
points = 10000

[cvt]
cells = 150
optimizer = { iterations = 2 }

[tracking]
template_iterations = 4
template = { patches = 6, surface_points = 1000 }
observe = { surface_points = 1000 }

[simulation]
threads = 1

[run]
extra_time = 0.1

[[effects]]
kind = "erosion"
speed = 0.2

[outputs]
dir = "out"
name = "tiny"
usd = false
vat = false
points = false
"#;

#[test]
fn run_writes_outputs_then_reuses_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    let out = tessera(dir.path(), &["run", "tiny.toml"]);
    assert!(out.status.success(), "{}", text(&out));
    let t = text(&out);
    assert!(t.contains("outputs in out"), "{t}");
    assert!(dir.path().join("out/tiny.glb").is_file());
    assert!(dir.path().join("out/meshes").is_dir());
    assert!(!dir.path().join("out/tiny.usda").exists(), "usd = false");
    let again = tessera(dir.path(), &["run", "tiny.toml", "--quiet"]);
    assert!(again.status.success(), "{}", text(&again));
    let table = tessera(dir.path(), &["run", "tiny.toml"]);
    let t = text(&table);
    for stage in ["cvt", "track", "simulate", "export"] {
        let row = t.lines().find(|l| l.trim_start().starts_with(stage)).unwrap();
        assert!(row.contains("cached"), "{stage} not cached: {row}\n{t}");
    }
    // `--only track` stops after the tracking (the later stages are not run).
    let only = tessera(dir.path(), &["run", "tiny.toml", "--only", "track"]);
    assert!(only.status.success(), "{}", text(&only));
    let t = text(&only);
    for stage in ["simulate", "export"] {
        let row = t.lines().find(|l| l.trim_start().starts_with(stage)).unwrap();
        assert!(row.contains("skipped"), "{stage} not skipped: {row}\n{t}");
    }
    // The shot's track file records its capture, so eval-track scores it with no other
    // argument, and `tessera info` reads it.
    let eval = tessera(dir.path(), &["eval-track", "out/tiny.tracks", "--json", "--points", "500"]);
    assert!(eval.status.success(), "{}", text(&eval));
    let v: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let rms = v["rms_fraction"].as_f64().unwrap();
    assert!(rms > 0.0 && rms < 0.03, "RMS error {rms} of the diagonal");
    assert_eq!(v["frame_numbers"].as_array().unwrap().len(), 4);
    let info = tessera(dir.path(), &["info", "out/tiny.tracks"]);
    let info = text(&info);
    assert!(info.contains("tracks: 150 cells"), "{info}");
    assert!(
        info.contains("capture: builtin:runner") && info.contains("template: tiny.template.ply"),
        "{info}"
    );
}

#[test]
fn bad_scenes_and_options_exit_with_status_2_naming_key_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = TINY.replace("cells = 150", "cels = 150");
    std::fs::write(dir.path().join("bad.toml"), &bad).unwrap();
    let out = tessera(dir.path(), &["run", "bad.toml"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let line = bad.lines().position(|l| l.starts_with("cels")).unwrap() + 1;
    assert!(text(&out).contains(&format!("bad.toml:{line}: `cvt.cels`")), "{}", text(&out));

    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    let out = tessera(dir.path(), &["run", "tiny.toml", "--only", "export"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("not in the cache"), "{}", text(&out));
    let out = tessera(dir.path(), &["run", "tiny.toml", "--frames", "7-9"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let out = tessera(dir.path(), &["run", "missing.toml"]);
    assert_ne!(out.status.code(), Some(0));

    // A morph without the performance to morph into: refused before anything runs.
    let dir = tempfile::tempdir().unwrap();
    let morph = TINY.replace("kind = \"erosion\"\nspeed = 0.2", "kind = \"morph\"");
    assert!(morph.contains("kind = \"morph\""));
    std::fs::write(dir.path().join("morph.toml"), &morph).unwrap();
    let out = tessera(dir.path(), &["run", "morph.toml"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("a morph needs the performance to morph into"), "{}", text(&out));
    assert!(!dir.path().join("out").exists(), "nothing is written");

    // A window measurement of no time is refused before any window opens.
    let out = tessera(dir.path(), &["view", "--measure", "0"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--measure: 0"), "{}", text(&out));
}
