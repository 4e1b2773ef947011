//! The settings types are the scene file's form: an empty table is the default, a value
//! survives a TOML round trip, the walk shows exactly the keys of the serde form, unknown keys
//! are errors and a bad value's error names its key.

use tessera_core::glam::Vec3;
use tessera_core::settings::KeyList;
use tessera_sim::{
    CollisionSettings, Material, RecallSettings, RunSettings, SimError, SimSettings,
};
use tessera_test_support::{round_trip, toml_keys, walk_keys};

/// Every field away from its default, with the options in both states.
fn changed() -> Vec<SimSettings> {
    let full = SimSettings {
        step_hz: 120.0,
        substeps: 6,
        gravity: Vec3::new(0.5, -3.5, 0.25),
        threads: 3,
        density: 750.0,
        shrink: 0.9,
        collider_vertices: 20,
        degenerate_volume: 1e-5,
        recall: RecallSettings {
            stiffness_hz: 4.5,
            damping_ratio: 0.7,
            feed_forward: false,
            gravity_compensation: false,
            rotation: false,
        },
        collisions: CollisionSettings {
            attached_vs_ground: true,
            attached_vs_props: false,
            copies_vs_cells: true,
        },
        cell_material: Material::new(0.3, 0.2),
        ground: Some(Material::new(0.5, 0.1)),
        ground_height: -0.25,
        length_unit: Some(0.04),
        max_speed: 50.0,
        max_correction_speed: Some(1.5),
        ccd_substeps: 2,
        contact_reuse: 0.05,
        sleeping: false,
        gyroscopic: false,
    };
    let off =
        SimSettings { ground: None, length_unit: None, max_correction_speed: None, ..full.clone() };
    vec![full, off]
}

#[test]
fn an_empty_table_is_the_default() {
    let s: SimSettings = toml::from_str("").expect("empty");
    assert_eq!(s, SimSettings::default());
    let r: RunSettings = toml::from_str("").expect("empty");
    assert_eq!(r, RunSettings::default());
    let s: SimSettings = toml::from_str("[recall]\n[ground]\n").expect("empty tables");
    assert_eq!(s.recall, RecallSettings::default());
    assert_eq!(s.ground, Some(Material::default()), "an empty ground table is a default material");
}

#[test]
fn settings_survive_a_toml_round_trip() {
    let mut all = vec![SimSettings::default()];
    all.extend(changed());
    for s in &all {
        assert_eq!(&round_trip(s).0, s);
    }
    let run = RunSettings { record_every: 3, extra_time: 1.5 };
    assert_eq!(round_trip(&run).0, run);
    assert_eq!(round_trip(&RunSettings::default()).0, RunSettings::default());
}

#[test]
fn off_and_values_read_as_written() {
    let s: SimSettings = toml::from_str(
        "ground = \"off\"\nlength_unit = 0.05\nmax_correction_speed = false\n\
         cell_material = { friction = 0.2 }\n",
    )
    .expect("valid");
    assert_eq!(s.ground, None);
    assert_eq!(s.length_unit, Some(0.05));
    assert_eq!(s.max_correction_speed, None);
    assert_eq!(s.cell_material, Material::new(0.2, 0.0));
    let s: SimSettings =
        toml::from_str("ground = { friction = 0.3, restitution = 0.5 }\n").expect("valid");
    assert_eq!(s.ground, Some(Material::new(0.3, 0.5)));
    let text = toml::to_string(&SimSettings::default()).expect("serialises");
    assert!(text.contains("length_unit = \"off\""), "{text}");
    assert!(text.contains("[ground]"), "{text}");
}

#[test]
fn the_walk_shows_every_key_of_the_serde_form() {
    let mut all = vec![SimSettings::default()];
    all.extend(changed());
    for mut s in all {
        let (_, table) = round_trip(&s);
        let keys = toml_keys(&table);
        assert_eq!(walk_keys(&mut s), keys);
    }
    let mut run = RunSettings::default();
    let keys = toml_keys(&round_trip(&run).1);
    assert_eq!(walk_keys(&mut run), keys);
}

#[test]
fn a_walk_that_edits_nothing_keeps_the_settings() {
    for mut s in changed() {
        let before = s.clone();
        let _ = KeyList::of(&mut s);
        assert_eq!(s, before);
    }
}

#[test]
fn unknown_keys_are_errors() {
    for text in ["stepp_hz = 60.0\n", "[recall]\nstiffness = 3.0\n", "ground = { frict = 1.0 }\n"] {
        let e = toml::from_str::<SimSettings>(text).expect_err(text);
        assert!(e.to_string().contains("unknown field"), "{text}: {e}");
    }
    assert!(toml::from_str::<SimSettings>("ground = \"gravel\"\n").is_err());
    assert!(toml::from_str::<RunSettings>("every = 2\n").is_err());
}

fn bad_name(s: &SimSettings) -> &'static str {
    match s.validate() {
        Err(SimError::BadSetting { name, .. }) => name,
        other => panic!("expected a bad setting, got {other:?}"),
    }
}

#[test]
fn a_bad_value_names_its_key() {
    let d = SimSettings::default;
    let cases: Vec<(SimSettings, &str)> = vec![
        (SimSettings { step_hz: 0.0, ..d() }, "step_hz"),
        // Issue 18: 1e-9 gave a one-frame animation, 1e9 simulated for minutes.
        (SimSettings { step_hz: 1e-9, ..d() }, "step_hz"),
        (SimSettings { step_hz: 1e9, ..d() }, "step_hz"),
        (SimSettings { step_hz: 29.9, ..d() }, "step_hz"),
        (SimSettings { substeps: 0, ..d() }, "substeps"),
        (SimSettings { gravity: Vec3::NAN, ..d() }, "gravity"),
        (SimSettings { threads: 5000, ..d() }, "threads"),
        (SimSettings { density: -1.0, ..d() }, "density"),
        (SimSettings { shrink: 1.5, ..d() }, "shrink"),
        (SimSettings { degenerate_volume: f64::NAN, ..d() }, "degenerate_volume"),
        (
            SimSettings {
                recall: RecallSettings { stiffness_hz: -1.0, ..Default::default() },
                ..d()
            },
            "recall.stiffness_hz",
        ),
        (
            SimSettings {
                recall: RecallSettings { damping_ratio: f64::NAN, ..Default::default() },
                ..d()
            },
            "recall.damping_ratio",
        ),
        // Issue 18: the recall had no upper bound (1e200 Hz overflows the spring constant).
        (
            SimSettings {
                recall: RecallSettings { stiffness_hz: 1000.5, ..Default::default() },
                ..d()
            },
            "recall.stiffness_hz",
        ),
        (
            SimSettings {
                recall: RecallSettings { damping_ratio: 10.5, ..Default::default() },
                ..d()
            },
            "recall.damping_ratio",
        ),
        (SimSettings { cell_material: Material::new(-1.0, 0.0), ..d() }, "cell_material.friction"),
        (
            SimSettings { cell_material: Material::new(0.5, -1.0), ..d() },
            "cell_material.restitution",
        ),
        (SimSettings { ground: Some(Material::new(f32::NAN, 0.0)), ..d() }, "ground.friction"),
        (SimSettings { ground: Some(Material::new(0.5, -0.5)), ..d() }, "ground.restitution"),
        (SimSettings { ground_height: f32::INFINITY, ..d() }, "ground_height"),
        (SimSettings { length_unit: Some(0.0), ..d() }, "length_unit"),
        (SimSettings { max_speed: 0.0, ..d() }, "max_speed"),
        (SimSettings { max_correction_speed: Some(-1.0), ..d() }, "max_correction_speed"),
        (SimSettings { ccd_substeps: 100, ..d() }, "ccd_substeps"),
        (SimSettings { contact_reuse: 2.0, ..d() }, "contact_reuse"),
    ];
    let keys = toml_keys(&round_trip(&SimSettings::default()).1);
    for (s, key) in cases {
        assert_eq!(bad_name(&s), key);
        assert!(keys.contains(key), "{key} is not a key of the serde form");
    }
    let run = |record_every, extra_time| RunSettings { record_every, extra_time }.validate();
    assert!(matches!(run(0, 0.0), Err(SimError::BadSetting { name: "record_every", .. })));
    assert!(matches!(run(1, -1.0), Err(SimError::BadSetting { name: "extra_time", .. })));
    assert!(run(1, 0.0).is_ok());
    for s in changed() {
        s.validate().expect("the changed settings are valid");
    }
}
