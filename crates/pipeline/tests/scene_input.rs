//! Issue 18, items 7 and 8: a scene file's every fault is bad input found when it is read,
//! before any stage, with its file, line and key: a missing, non-UTF-8 or non-regular file,
//! an integer too large for its key, an output name no file system takes, a megabyte-long
//! value (not echoed whole).
#![allow(clippy::unwrap_used)]

use tessera_pipeline::{PipelineError, Scene};

const HEAD: &str = "[input]\nsource = \"builtin:runner\"\nframes = \"1-4\"\n";

fn scene_error(text: &str) -> (usize, String, String) {
    match Scene::parse(text, "s.toml").unwrap_err() {
        PipelineError::Scene { line, key, message, .. } => (line, key, message),
        other => panic!("expected a scene error, got {other}"),
    }
}

#[test]
fn unreadable_scene_files_are_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = Scene::read(&dir.path().join("none.toml")).unwrap_err();
    assert!(missing.is_bad_input() && missing.to_string().contains("none.toml"), "{missing}");
    let binary = dir.path().join("b.toml");
    std::fs::write(&binary, [0xff, 0xfe, b'[']).unwrap();
    let e = Scene::read(&binary).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("not UTF-8"), "{e}");
    let e = Scene::read(dir.path()).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("not a regular file"), "{e}");
}

#[test]
fn an_integer_too_large_names_its_key() {
    let (line, key, _) = scene_error(&format!("{HEAD}[cvt]\ncells = 99999999999999999999999\n"));
    assert_eq!((line, key.as_str()), (5, "cvt.cells"));
    let text = format!(
        "{HEAD}[[effects]]\nkind = \"erosion\"\n[[effects]]\nkind = \"heat\"\nstart_time = 1e999999999999999999999\n"
    );
    let (line, key, _) = scene_error(&text);
    assert_eq!((line, key.as_str()), (8, "effects[1].start_time"));
}

#[test]
fn output_names_no_file_system_takes_are_refused() {
    for name in ["a\\nb", "a\\u0000b", "../x", ".hidden", ""] {
        let (line, key, message) = scene_error(&format!("{HEAD}[outputs]\nname = \"{name}\"\n"));
        assert_eq!((line, key.as_str()), (5, "outputs.name"), "{name}: {message}");
    }
    let long = "n".repeat(101);
    let (_, key, message) = scene_error(&format!("{HEAD}[outputs]\nname = \"{long}\"\n"));
    assert_eq!(key, "outputs.name");
    assert!(message.len() < 200, "{message}");
    assert!(
        Scene::parse(&format!("{HEAD}[outputs]\nname = \"{}\"\n", "n".repeat(100)), "s").is_ok()
    );
}

#[test]
fn a_megabyte_value_is_not_echoed_whole() {
    let text =
        format!("[input]\nsource = \"builtin:runner\"\nframes = \"{}\"\n", "x".repeat(1 << 20));
    let e = Scene::parse(&text, "s.toml").unwrap_err().to_string();
    assert!(e.len() < 400, "{} bytes: {}", e.len(), &e[..400.min(e.len())]);
    assert!(e.contains("input.frames"), "{e}");
}

#[test]
fn effect_and_region_errors_come_before_any_stage() {
    let text = format!(
        "{HEAD}[[effects]]\nkind = \"erosion\"\ncells = {{ region = {{ kind = \"sphere\", center = [0, 1, 0], radius = -1.0 }} }}\n"
    );
    let (line, key, _) = scene_error(&text);
    assert_eq!((line, key.as_str()), (6, "effects[0].cells.region.radius"));
}
