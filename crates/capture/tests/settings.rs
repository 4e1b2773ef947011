//! The settings types are the scene file's form: an empty table is the default, a value
//! survives a TOML round trip, the walk shows exactly the keys of the serde form, unknown keys
//! are errors and a bad value's error names its key.

use tessera_capture::{ActorSettings, CaptureError, CaptureSettings};
use tessera_core::settings::KeyList;
use tessera_test_support::{round_trip, toml_keys, walk_keys};

fn changed() -> CaptureSettings {
    CaptureSettings {
        points: 20_000,
        noise: 0.004,
        normal_noise: 0.1,
        outliers: 0.05,
        outlier_margin: 0.2,
        holes: 3,
        hole_radius: 0.08,
        holes_follow_surface: true,
        seed: 42,
        loop_clips: false,
        actor: ActorSettings {
            resolution: 0.025,
            height: 1.6,
            blend_radius: 0.02,
            skin_falloff: 0.03,
            speed: 2.0,
            cycle: 0.9,
        },
        ..CaptureSettings::default()
    }
}

#[test]
fn an_empty_table_is_the_default() {
    let s: CaptureSettings = toml::from_str("").expect("empty");
    assert_eq!(s, CaptureSettings::default());
    let s: CaptureSettings = toml::from_str("[actor]\n").expect("empty actor");
    assert_eq!(s, CaptureSettings::default());
    CaptureSettings::default().validate().expect("valid");
}

#[test]
fn settings_survive_a_toml_round_trip() {
    for s in [CaptureSettings::default(), changed()] {
        assert_eq!(round_trip(&s).0, s);
        s.validate().expect("valid");
    }
}

#[test]
fn the_shot_is_not_in_the_serde_form() {
    let shot = CaptureSettings { frames: vec![5, 6], fps: 24.0, origin_frame: 5, ..changed() };
    let (back, table) = round_trip(&shot);
    for key in ["frames", "fps", "origin_frame"] {
        assert!(!table.contains_key(key), "{key} is written");
        assert!(toml::from_str::<CaptureSettings>(&format!("{key} = 1\n")).is_err(), "{key}");
    }
    let d = CaptureSettings::default();
    assert_eq!((back.frames, back.fps, back.origin_frame), (d.frames, d.fps, d.origin_frame));
}

#[test]
fn the_walk_shows_every_key_of_the_serde_form() {
    for mut s in [CaptureSettings::default(), changed()] {
        let keys = toml_keys(&round_trip(&s).1);
        assert_eq!(walk_keys(&mut s), keys);
        let before = s.clone();
        let _ = KeyList::of(&mut s);
        assert_eq!(s, before, "a walk that edits nothing keeps the settings");
    }
}

#[test]
fn unknown_keys_are_errors() {
    for text in ["point = 3\n", "[actor]\nheigth = 1.7\n", "actor = { speed = \"fast\" }\n"] {
        assert!(toml::from_str::<CaptureSettings>(text).is_err(), "{text}");
    }
}

#[test]
fn a_bad_value_names_its_key() {
    let d = CaptureSettings::default;
    let actor = |a: ActorSettings| CaptureSettings { actor: a, ..d() };
    let a = ActorSettings::default;
    let cases: Vec<(CaptureSettings, &str)> = vec![
        (CaptureSettings { points: 0, ..d() }, "points"),
        (CaptureSettings { noise: -1.0, ..d() }, "noise"),
        (CaptureSettings { normal_noise: f32::NAN, ..d() }, "normal_noise"),
        (CaptureSettings { outliers: 2.0, ..d() }, "outliers"),
        (CaptureSettings { outlier_margin: -1.0, ..d() }, "outlier_margin"),
        (CaptureSettings { holes: 1, hole_radius: 0.0, ..d() }, "hole_radius"),
        (CaptureSettings { holes: 20_000, ..d() }, "holes"),
        (actor(ActorSettings { resolution: 0.1, ..a() }), "actor.resolution"),
        (actor(ActorSettings { height: -1.0, ..a() }), "actor.height"),
        (actor(ActorSettings { height: 500.0, ..a() }), "actor.height"),
        (actor(ActorSettings { blend_radius: -1.0, ..a() }), "actor.blend_radius"),
        (actor(ActorSettings { skin_falloff: 0.0, ..a() }), "actor.skin_falloff"),
        (actor(ActorSettings { speed: f32::NAN, ..a() }), "actor.speed"),
        (actor(ActorSettings { cycle: 0.0, ..a() }), "actor.cycle"),
    ];
    let keys = toml_keys(&round_trip(&d()).1);
    for (s, key) in cases {
        match s.validate() {
            Err(CaptureError::InvalidSetting { name, .. }) => assert_eq!(name, key),
            other => panic!("{key}: {other:?}"),
        }
        assert!(keys.contains(key), "{key} is not a key of the serde form");
    }
}
