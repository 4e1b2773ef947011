//! The settings types are the scene file's form: an empty table is the default, a value
//! survives a TOML round trip, the walk shows exactly the keys of the serde form, unknown keys
//! are errors and a bad value's error names its key.

use tessera_core::settings::Walk;
use tessera_test_support::{toml_keys, walk_keys};
use tessera_track::{
    CellBlend, ObserveSettings, PatchDistance, TemplateSettings, TrackError, TrackSettings,
};

/// Checks the round trip, the walk's keys and that a walk edits nothing.
fn check<T>(mut value: T)
where
    T: serde::Serialize + serde::de::DeserializeOwned + Walk + PartialEq + Clone + std::fmt::Debug,
{
    let text = toml::to_string(&value).expect("settings serialise to TOML");
    let back: T = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back, value, "{text}");
    let table: toml::Table = toml::from_str(&text).expect("the text is a table");
    let keys = toml_keys(&table);
    let before = value.clone();
    assert_eq!(walk_keys(&mut value), keys, "{text}");
    assert_eq!(value, before, "a walk that edits nothing keeps the settings");
}

fn changed_track() -> TrackSettings {
    TrackSettings {
        em_iterations: 12,
        convergence: 0.01,
        sigma_initial: 0.7,
        sigma_first: 2.5,
        surface_sigma_min: 0.2,
        tangent_sigma: 1.5,
        inner_sigma_min: 0.3,
        normal_angle: 0.9,
        depth_tolerance: 0.5,
        outlier_sigmas: 2.5,
        search_radius_max: 3.0,
        surface_weight: 0.8,
        inner_weight: 0.4,
        rigidity_weight: 5.0,
        area_weighted_rigidity: false,
        rigidity_scale: 0.5,
        template_weight: 2.0,
        window: 7,
        mean_refresh: 3,
        mean_pose_iterations: 2,
        temporal_weight: 0.05,
        velocity_prediction: 0.5,
        damping: 1e-3,
        min_observations: 20,
        blend: CellBlend::Border { width: 0.75 },
    }
}

#[test]
fn an_empty_table_is_the_default() {
    assert_eq!(toml::from_str::<TrackSettings>("").expect("empty"), TrackSettings::default());
    assert_eq!(toml::from_str::<TemplateSettings>("").expect("empty"), TemplateSettings::default());
    assert_eq!(toml::from_str::<ObserveSettings>("").expect("empty"), ObserveSettings::default());
    TrackSettings::default().validate().expect("valid");
    TemplateSettings::default().validate().expect("valid");
    ObserveSettings::default().validate().expect("valid");
}

#[test]
fn settings_survive_a_round_trip_and_the_walk_shows_their_keys() {
    check(TrackSettings::default());
    check(changed_track());
    check(TrackSettings { blend: CellBlend::Patch, ..changed_track() });
    check(TemplateSettings::default());
    check(TemplateSettings {
        patches: 50,
        distance: PatchDistance::Euclidean,
        kmedoids_iterations: 5,
        surface_points: 3000,
        seed: 4,
    });
    check(ObserveSettings::default());
    check(ObserveSettings { surface_points: 1000, seed: 9 });
    changed_track().validate().expect("valid");
}

#[test]
fn the_blend_is_tagged_by_kind() {
    let s: TrackSettings = toml::from_str("blend = { kind = \"patch\" }\n").expect("valid");
    assert_eq!(s.blend, CellBlend::Patch);
    let s: TrackSettings =
        toml::from_str("[blend]\nkind = \"border\"\nwidth = 0.5\n").expect("valid");
    assert_eq!(s.blend, CellBlend::Border { width: 0.5 });
    let s: TemplateSettings = toml::from_str("distance = \"euclidean\"\n").expect("valid");
    assert_eq!(s.distance, PatchDistance::Euclidean);
}

#[test]
fn unknown_keys_and_names_are_errors() {
    // serde ignores extra keys beside the tag of a variant without fields
    // (`{ kind = "patch", width = 1.0 }` reads as `patch`); keys of a variant with fields are
    // checked.
    for text in [
        "em_iteration = 3\n",
        "blend = { kind = \"smooth\" }\n",
        "blend = { kind = \"border\", widht = 1.0 }\n",
    ] {
        assert!(toml::from_str::<TrackSettings>(text).is_err(), "{text}");
    }
    assert!(toml::from_str::<TemplateSettings>("distance = \"manhattan\"\n").is_err());
    assert!(toml::from_str::<TemplateSettings>("patch = 3\n").is_err());
    assert!(toml::from_str::<ObserveSettings>("points = 3\n").is_err());
}

fn bad_name(r: Result<(), TrackError>) -> &'static str {
    match r {
        Err(TrackError::InvalidSetting { name, .. }) => name,
        other => panic!("expected an invalid setting, got {other:?}"),
    }
}

#[test]
fn a_bad_value_names_its_key() {
    let d = TrackSettings::default;
    let cases: Vec<(TrackSettings, &str)> = vec![
        (TrackSettings { em_iterations: 0, ..d() }, "em_iterations"),
        (TrackSettings { window: 0, ..d() }, "window"),
        (TrackSettings { convergence: -1.0, ..d() }, "convergence"),
        (TrackSettings { sigma_initial: 0.0, ..d() }, "sigma_initial"),
        (TrackSettings { sigma_first: f64::NAN, ..d() }, "sigma_first"),
        (TrackSettings { surface_sigma_min: 0.0, ..d() }, "surface_sigma_min"),
        (TrackSettings { tangent_sigma: 0.0, ..d() }, "tangent_sigma"),
        (TrackSettings { inner_sigma_min: 0.0, ..d() }, "inner_sigma_min"),
        (TrackSettings { depth_tolerance: -1.0, ..d() }, "depth_tolerance"),
        (TrackSettings { outlier_sigmas: 0.0, ..d() }, "outlier_sigmas"),
        (TrackSettings { search_radius_max: 0.0, ..d() }, "search_radius_max"),
        (TrackSettings { surface_weight: -1.0, ..d() }, "surface_weight"),
        (TrackSettings { inner_weight: -1.0, ..d() }, "inner_weight"),
        (TrackSettings { rigidity_weight: -1.0, ..d() }, "rigidity_weight"),
        (TrackSettings { rigidity_scale: -1.0, ..d() }, "rigidity_scale"),
        (TrackSettings { template_weight: -1.0, ..d() }, "template_weight"),
        (TrackSettings { temporal_weight: -1.0, ..d() }, "temporal_weight"),
        (TrackSettings { damping: -1.0, ..d() }, "damping"),
        (TrackSettings { normal_angle: 0.0, ..d() }, "normal_angle"),
        (TrackSettings { velocity_prediction: 3.0, ..d() }, "velocity_prediction"),
        (TrackSettings { blend: CellBlend::Border { width: -1.0 }, ..d() }, "blend.width"),
        (TrackSettings { surface_weight: 0.0, inner_weight: 0.0, ..d() }, "surface_weight"),
    ];
    let keys = toml_keys(&toml::from_str(&toml::to_string(&d()).expect("ser")).expect("de"));
    // The names are the serde keys.
    for (s, key) in cases {
        assert_eq!(bad_name(s.validate()), key);
        assert!(keys.contains(key), "{key} is not a key of the serde form");
    }
    let t = TemplateSettings::default;
    assert_eq!(bad_name(TemplateSettings { patches: 0, ..t() }.validate()), "patches");
    // Issue 18: `track --surface-points 0` was accepted (the fit then held the inner sites
    // alone). The template and every frame take 100 to 1 000 000 surface points.
    for n in [0, 99, 1_000_001, usize::MAX] {
        let template = TemplateSettings { surface_points: n, ..t() };
        assert_eq!(bad_name(template.validate()), "surface_points", "{n}");
        let observe = ObserveSettings { surface_points: n, ..Default::default() };
        assert_eq!(bad_name(observe.validate()), "surface_points", "{n}");
    }
    for n in [100, 6000, 1_000_000] {
        assert!(TemplateSettings { surface_points: n, ..t() }.validate().is_ok());
        assert!(ObserveSettings { surface_points: n, ..Default::default() }.validate().is_ok());
    }
}
