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

/// What the `scene` fuzz target (`fuzz/fuzz_targets/scene.rs`) checks, on one text.
fn parse_checked(text: &str) -> bool {
    match Scene::parse(text, "fuzz.toml") {
        Ok(scene) => {
            assert_eq!(Scene::parse(text, "fuzz.toml").ok(), Some(scene), "{text}");
            true
        }
        Err(PipelineError::Scene { line, key, message, .. }) => {
            assert!(line >= 1 && line <= text.lines().count() + 1, "line {line}: {text}");
            assert!(message.chars().count() <= 1000, "{message}");
            assert!(key.chars().count() <= 1000, "{} characters of key", key.chars().count());
            false
        }
        Err(other) => panic!("a scene error without its line and key: {other}\n{text}"),
    }
}

/// One to four edits of a scene's lines: a line deleted, doubled or cut, a value replaced by
/// one that breaks parsers, a character inserted.
fn mutate_scene(rng: &mut tessera_core::Rng, lines: &mut Vec<String>) {
    const VALUES: [&str; 14] = [
        "0",
        "-1",
        "1e999",
        "nan",
        "-inf",
        "18446744073709551616",
        "\"\"",
        "\"x\\u0000y\"",
        "[]",
        "{}",
        "true",
        "[1, 2]",
        "{ kind = \"top\" }",
        "\"builtin:nothing\"",
    ];
    for _ in 0..1 + rng.below(4) {
        if lines.is_empty() {
            return;
        }
        let i = rng.below(lines.len() as u64) as usize;
        match rng.below(6) {
            0 => {
                lines.remove(i);
            }
            1 => lines.insert(i, lines[i].clone()),
            2 => {
                let cut = rng.below(lines[i].len() as u64 + 1) as usize;
                let cut = (0..=cut).rev().find(|&k| lines[i].is_char_boundary(k)).unwrap_or(0);
                lines[i].truncate(cut);
            }
            3 => {
                let at = (0..=rng.below(lines[i].len() as u64 + 1) as usize)
                    .rev()
                    .find(|&k| lines[i].is_char_boundary(k))
                    .unwrap_or(0);
                let c = "[]{}=\".,#\n'\\é".chars().nth(rng.below(13) as usize).unwrap_or('=');
                lines[i].insert(at, c);
            }
            _ => {
                if let Some(eq) = lines[i].find('=') {
                    let value = VALUES[rng.below(VALUES.len() as u64) as usize];
                    let key = lines[i][..eq].to_string();
                    lines[i] = format!("{key}= {value}");
                }
            }
        }
    }
}

#[test]
fn scene_random_mutations_never_panic() {
    let demo =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/demo.toml"))
            .unwrap();
    assert!(parse_checked(&demo), "the demo scene parses");
    let seeds = [demo, format!("{HEAD}[cvt]\ncells = 300\n[[effects]]\nkind = \"heat\"\n")];
    let mut rng = tessera_core::Rng::new(18);
    let start = std::time::Instant::now();
    let (mut runs, mut ok) = (0, 0);
    while runs < 5000 && start.elapsed().as_secs_f64() < 3.0 {
        let seed = &seeds[rng.below(seeds.len() as u64) as usize];
        let mut lines: Vec<String> = seed.lines().map(str::to_string).collect();
        mutate_scene(&mut rng, &mut lines);
        ok += usize::from(parse_checked(&lines.join("\n")));
        runs += 1;
    }
    assert!(runs > 100, "only {runs} mutations ran");
    // Some mutations leave a valid scene (a comment cut): the loop reaches the success path.
    assert!(ok > 0 && ok < runs, "{ok} of {runs} mutations parsed");
}

#[test]
fn a_long_bad_source_or_key_is_not_echoed_whole() {
    // Found by `cargo fuzz run scene`: a bad `source` of 1300 characters came back whole.
    let long = "#".repeat(100_000);
    let (line, key, message) = scene_error(&format!("[input]\nsource = \"{long}\"\n"));
    assert_eq!((line, key.as_str()), (2, "input.source"));
    assert!(message.len() < 400, "{} bytes", message.len());
    let (_, key, message) = scene_error(&format!("{HEAD}[cvt]\n{long} = 1\n").replace('#', "k"));
    assert!(key.len() < 400 && message.len() < 400, "{} and {} bytes", key.len(), message.len());
}

#[test]
fn vat_engine_and_width_are_checked_when_read() {
    let scene = Scene::parse(
        &format!("{HEAD}[outputs]\nvat_engine = \"unreal\"\nvat_width = 2048\n"),
        "s.toml",
    )
    .unwrap();
    assert_eq!(scene.outputs.vat_engine, tessera_pipeline::VatEngine::Unreal);
    assert_eq!(scene.outputs.vat_width, 2048);
    let (line, key, message) = scene_error(&format!("{HEAD}[outputs]\nvat_engine = \"blender\"\n"));
    assert_eq!((line, key.as_str()), (5, "outputs.vat_engine"), "{message}");
    assert!(message.contains("unity"), "the message names the choices: {message}");
    for width in [0, 8193] {
        let (line, key, message) = scene_error(&format!("{HEAD}[outputs]\nvat_width = {width}\n"));
        assert_eq!((line, key.as_str()), (5, "outputs.vat_width"), "{message}");
    }
}
