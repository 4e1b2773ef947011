//! Any text given to the scene parser gives a scene or an error that names its line within
//! the text and quotes a bounded excerpt, never a panic; a scene that parses parses again to
//! the same scene.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tessera_pipeline::{PipelineError, Scene};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match Scene::parse(text, "fuzz.toml") {
        Ok(scene) => {
            assert_eq!(Scene::parse(text, "fuzz.toml").ok(), Some(scene), "parsing is a function");
        }
        Err(PipelineError::Scene { line, key, message, .. }) => {
            assert!(line >= 1 && line <= text.lines().count() + 1, "line {line}");
            assert!(message.chars().count() <= 1000, "{} characters", message.chars().count());
            assert!(key.chars().count() <= 1000, "{} characters of key", key.chars().count());
        }
        Err(other) => panic!("a scene error without its line and key: {other}"),
    }
});
