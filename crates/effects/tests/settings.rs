//! The settings types are the one description of every effect setting: their serde form is
//! the scene file's (a `kind` alone gives the defaults, a round trip gives the same value,
//! unknown keys are errors), their walk shows exactly the keys of that form, and `validate()`
//! names a bad field by its key.

use std::collections::BTreeSet;
use std::fmt::Debug;
use std::ops::RangeInclusive;

use serde::Serialize;
use serde::de::DeserializeOwned;
use tessera_core::glam::Vec3;
use tessera_core::settings::{KeyList, SettingVisitor, Walk};
use tessera_effects::{
    Deficit, DistortionField, DistortionSettings, DistortionSpace, Easing, EffectError,
    EffectSettings, ErosionSettings, GhostErosion, GlueSettings, GravityPullSettings, HeatSettings,
    HeatWeighting, Matching, MorphSettings, PersistenceSettings, ReassemblyOrder,
    ReassemblySettings, Region, RegionFrame, RuptureSettings, Selection, Surplus,
};

/// Every effect kind with its default settings.
fn defaults() -> Vec<(&'static str, EffectSettings)> {
    vec![
        ("erosion", EffectSettings::Erosion(Default::default())),
        ("rupture", EffectSettings::Rupture(Default::default())),
        ("heat", EffectSettings::Heat(Default::default())),
        ("gravity_pull", EffectSettings::GravityPull(Default::default())),
        ("persistence", EffectSettings::Persistence(Default::default())),
        ("distortion", EffectSettings::Distortion(Default::default())),
        ("reassembly", EffectSettings::Reassembly(Default::default())),
        ("morph", EffectSettings::Morph(Default::default())),
    ]
}

/// Every region kind, with values other than the defaults, nested combinations included.
fn regions() -> Vec<Region> {
    let sphere = Region::Sphere { center: Vec3::new(0.1, 1.2, -0.3), radius: 0.25 };
    let top = Region::Top { axis: Vec3::new(0.0, 0.0, 1.0), fraction: 0.3 };
    vec![
        Region::All,
        Region::None,
        Region::Box { min: Vec3::new(-0.5, 0.0, -0.4), max: Vec3::new(0.5, 1.5, 0.25) },
        sphere.clone(),
        Region::HalfSpace { point: Vec3::new(0.0, 0.9, 0.0), normal: Vec3::new(1.0, 1.0, 0.0) },
        top.clone(),
        Region::Depth { min: 0.02, max: 0.125 },
        Region::Boundary,
        Region::Cells(vec![0, 3, 17]),
        Region::Union(vec![sphere.clone(), Region::Not(Box::new(top.clone()))]),
        Region::Intersection(vec![Region::Boundary, Region::Cells(vec![2])]),
        Region::Not(Box::new(Region::Union(vec![sphere, top]))),
        Region::Union(Vec::new()),
    ]
}

/// Every distortion field kind, with values other than the defaults.
fn fields() -> Vec<DistortionField> {
    vec![
        DistortionField::Twist {
            origin: Vec3::new(0.1, 0.0, 0.2),
            axis: Vec3::new(0.0, 0.0, 1.0),
            rate: -2.5,
        },
        DistortionField::Wave {
            direction: Vec3::new(0.0, 0.0, 1.0),
            amplitude: Vec3::new(0.1, 0.0, 0.0),
            wavelength: 0.75,
            speed: 2.0,
        },
        DistortionField::Inflate { center: Vec3::new(0.0, 1.0, 0.0), factor: 0.5 },
    ]
}

/// Every effect with every field changed from its default, every plain enum variant and the
/// optional values turned off (or on where they default off).
fn changed() -> Vec<EffectSettings> {
    let at = |region: Region, t: f64| Selection { region, frame: RegionFrame::AcquiredAt(t) };
    let mut out = vec![
        EffectSettings::Erosion(ErosionSettings {
            start_time: 0.5,
            speed: 0.25,
            reverse: true,
            jitter: 0.125,
            seed: 7,
            cells: at(Region::Boundary, 1.25),
        }),
        EffectSettings::Rupture(RuptureSettings {
            recall_threshold: None,
            contact_threshold: Some(150.0),
            start_time: 0.25,
            glue: GlueSettings {
                enabled: true,
                tear_speed: 2.5,
                carry: 0.75,
                window: 0.2,
                generations: 5,
            },
            cells: Selection::rest(Region::Depth { min: 0.0, max: 0.1 }),
        }),
        EffectSettings::Rupture(RuptureSettings {
            recall_threshold: Some(30.0),
            contact_threshold: None,
            ..Default::default()
        }),
        EffectSettings::GravityPull(GravityPullSettings {
            start_time: 1.0,
            duration: 3.0,
            final_scale: 0.25,
            cells: at(Region::Top { axis: Vec3::Y, fraction: 0.5 }, 0.5),
        }),
        EffectSettings::Persistence(PersistenceSettings {
            start_time: 0.5,
            interval: 0.5,
            end_time: Some(3.0),
            lifetime: 2.0,
            deceleration: 1.0,
            erosion_start: 0.5,
            erosion: GhostErosion::Fall,
            max_copies: 8,
            cells: Selection::rest(Region::Boundary),
        }),
        EffectSettings::Morph(MorphSettings {
            start_time: 1.0,
            spread: 2.0,
            duration: 0.25,
            target_time_offset: -0.5,
            target_offset: Vec3::new(1.0, 0.0, -1.0),
            surplus: Surplus::Vanish,
            deficit: Deficit::Leave,
            easing: Easing::Linear,
            matching: Matching::Spatial,
        }),
    ];
    for weighting in [HeatWeighting::Combinatorial, HeatWeighting::FacetArea] {
        out.push(EffectSettings::Heat(HeatSettings {
            source: at(Region::Sphere { center: Vec3::Y, radius: 0.1 }, 0.75),
            source_temperature: 2.0,
            hold_source: false,
            threshold: 0.25,
            diffusivity: 0.125,
            start_time: 0.5,
            weighting,
            tolerance: 1e-9,
            cells: Selection::rest(Region::Boundary),
        }));
    }
    for (field, space) in fields().into_iter().zip([
        DistortionSpace::World,
        DistortionSpace::Rest,
        DistortionSpace::World,
    ]) {
        out.push(EffectSettings::Distortion(DistortionSettings {
            field,
            space,
            strength: -0.5,
            start_time: 0.25,
            ramp: 1.0,
            cells: Selection::rest(Region::None),
        }));
    }
    for order in [
        ReassemblyOrder::InsideOut,
        ReassemblyOrder::OutsideIn,
        ReassemblyOrder::LastReleasedFirst,
        ReassemblyOrder::FirstReleasedFirst,
        ReassemblyOrder::Nearest,
    ] {
        out.push(EffectSettings::Reassembly(ReassemblySettings {
            start_time: 2.0,
            spread: 0.5,
            ramp: 0.25,
            initial_scale: 0.1,
            pass_through: false,
            order,
            cells: Selection::rest(Region::HalfSpace { point: Vec3::Y, normal: Vec3::X }),
        }));
    }
    out
}

/// The TOML of `value`, checking that it reads back as the same value.
fn round_trip<T: Serialize + DeserializeOwned + PartialEq + Debug>(value: &T) -> String {
    let text = toml::to_string(value).unwrap_or_else(|e| panic!("{value:?}: {e}"));
    let back: T = toml::from_str(&text).unwrap_or_else(|e| panic!("{text}\n{e}"));
    assert_eq!(&back, value, "{text}");
    text
}

/// The dotted keys of the leaves of a TOML document (an array, of tables or not, is one leaf).
fn leaves(text: &str) -> BTreeSet<String> {
    fn walk(table: &toml::Table, prefix: &str, out: &mut BTreeSet<String>) {
        for (k, v) in table {
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                toml::Value::Table(t) => walk(t, &key, out),
                _ => {
                    out.insert(key);
                }
            }
        }
    }
    let table: toml::Table = toml::from_str(text).unwrap_or_else(|e| panic!("{text}\n{e}"));
    let mut out = BTreeSet::new();
    walk(&table, "", &mut out);
    out
}

fn walk_keys(settings: &mut dyn Walk) -> BTreeSet<String> {
    KeyList::of(settings).into_iter().collect()
}

#[test]
fn a_kind_alone_gives_the_defaults() {
    for (kind, want) in defaults() {
        let got = toml::from_str::<EffectSettings>(&format!("kind = \"{kind}\""));
        assert_eq!(got.as_ref().ok(), Some(&want), "{kind}: {got:?}");
        assert_eq!(want.name(), kind);
    }
    // An empty selection table is every cell in the rest frame.
    let s = toml::from_str::<ErosionSettings>("cells = {}").ok();
    assert_eq!(s.map(|s| s.cells), Some(Selection::all()));
    assert!(toml::from_str::<ErosionSettings>("cells = {}\nspeed = 0.5").is_ok());
}

#[test]
fn every_settings_type_survives_a_round_trip() {
    for (_, s) in defaults() {
        round_trip(&s);
    }
    for s in changed() {
        round_trip(&s);
    }
    for region in regions() {
        round_trip(&region);
        for frame in [RegionFrame::Rest, RegionFrame::AcquiredAt(1.5)] {
            let sel = Selection { region: region.clone(), frame };
            round_trip(&sel);
            round_trip(&EffectSettings::Erosion(ErosionSettings {
                cells: sel,
                ..Default::default()
            }));
        }
    }
    for field in fields() {
        round_trip(&field);
    }
    // A region kind's default is what a panel puts in place; it must be writable too.
    for kind in Region::KINDS {
        let r = Region::default_of(kind).unwrap_or_else(|| panic!("{kind}"));
        assert_eq!(r.kind(), kind);
        assert!(round_trip(&r).contains(&format!("kind = \"{kind}\"")));
    }
    for kind in DistortionField::KINDS {
        let f = DistortionField::default_of(kind).unwrap_or_else(|| panic!("{kind}"));
        assert_eq!(f.kind(), kind);
        // A kind alone gives that kind's defaults.
        let read = toml::from_str::<DistortionField>(&format!("kind = \"{kind}\""));
        assert_eq!(read.ok(), Some(f));
    }
}

#[test]
fn every_walk_shows_exactly_the_keys_of_the_serde_form() {
    for mut s in defaults().into_iter().map(|d| d.1).chain(changed()) {
        let mut keys = leaves(&round_trip(&s));
        assert!(keys.remove("kind"));
        assert_eq!(walk_keys(&mut s), keys, "{s:?}");
    }
    for mut f in fields() {
        let keys = leaves(&round_trip(&f));
        assert_eq!(walk_keys(&mut f), keys, "{f:?}");
        let mut s = DistortionSettings { field: f, ..Default::default() };
        let keys: BTreeSet<String> = leaves(&round_trip(&s));
        assert!(keys.contains("field.kind"));
        assert_eq!(walk_keys(&mut s), keys);
    }
    for region in regions() {
        let mut sel = Selection { region, frame: RegionFrame::AcquiredAt(0.5) };
        let file = leaves(&round_trip(&sel));
        let walked = walk_keys(&mut sel);
        assert!(walked.is_subset(&file), "{sel:?}: {walked:?} not in {file:?}");
        assert!(walked.contains("region.kind") && walked.contains("at_time"));
        // Only the part a panel cannot edit (a list, a list of regions, a region inside a
        // complement) is missing from the walk, and nothing else.
        let only = sel.region.file_only_key().map(|k| format!("region.{k}"));
        for key in file.difference(&walked) {
            let prefix = only.as_deref().unwrap_or_else(|| panic!("{sel:?}: {key} not walked"));
            assert!(key == prefix || key.starts_with(&format!("{prefix}.")), "{key}");
        }
        if let Some(prefix) = only {
            assert!(file.iter().any(|k| k.starts_with(&prefix)), "{file:?}");
        }
    }
}

#[test]
fn unknown_keys_are_errors_that_name_them() {
    for (text, key) in [
        ("kind = \"erosion\"\nsped = 0.1", "sped"),
        ("kind = \"rupture\"\nglue = { tear_sped = 1.0 }", "tear_sped"),
        ("kind = \"heat\"\nsource = { region = { kind = \"top\", fractoin = 0.2 } }", "fractoin"),
        ("kind = \"gravity_pull\"\ncells = { at_tim = 1.0 }", "at_tim"),
        ("kind = \"distortion\"\nfield = { kind = \"inflate\", centre = [0, 1, 0] }", "centre"),
        ("kind = \"reassembly\"\ncells = { region = { kind = \"cells\", lst = [1] } }", "lst"),
        ("kind = \"morph\"\ntarget = \"b\"", "target"),
    ] {
        let err = toml::from_str::<EffectSettings>(text).map(|_| ()).err();
        let message = err.map(|e| e.to_string()).unwrap_or_default();
        assert!(message.contains(key), "{text}: {message:?}");
    }
    assert!(toml::from_str::<EffectSettings>("kind = \"explosion\"").is_err());
    assert!(toml::from_str::<EffectSettings>("kind = \"reassembly\"\norder = \"random\"").is_err());
}

#[test]
fn optional_settings_read_off_and_missing_keys_keep_defaults() {
    let read = |text: &str| toml::from_str::<RuptureSettings>(text).ok();
    assert_eq!(read("recall_threshold = \"off\"").map(|s| s.recall_threshold), Some(None));
    assert_eq!(read("recall_threshold = false").map(|s| s.recall_threshold), Some(None));
    assert_eq!(read("recall_threshold = 30").map(|s| s.recall_threshold), Some(Some(30.0)));
    assert_eq!(read("").map(|s| s.recall_threshold), Some(Some(40.0)));
    assert_eq!(read("contact_threshold = 80.5").map(|s| s.contact_threshold), Some(Some(80.5)));
    assert!(read("recall_threshold = \"loud\"").is_none());
    let p = |text: &str| toml::from_str::<PersistenceSettings>(text).ok().map(|s| s.end_time);
    assert_eq!(p("end_time = 2.5"), Some(Some(2.5)));
    assert_eq!(p("end_time = \"off\""), Some(None));
    let frame = |text: &str| toml::from_str::<Selection>(text).ok().map(|s| s.frame);
    assert_eq!(frame("at_time = 1.2"), Some(RegionFrame::AcquiredAt(1.2)));
    assert_eq!(frame("at_time = \"off\""), Some(RegionFrame::Rest));
    assert_eq!(frame(""), Some(RegionFrame::Rest));
    let top = toml::from_str::<Region>("kind = \"top\"\nfraction = 0.2").ok();
    assert_eq!(top, Some(Region::Top { axis: Vec3::Y, fraction: 0.2 }));
    // Everything but a top's axis is required in a region.
    assert!(toml::from_str::<Region>("kind = \"sphere\"\nradius = 0.2").is_err());
}

#[test]
fn bad_values_are_errors_that_name_the_key() {
    for (text, key) in [
        ("kind = \"erosion\"\nspeed = 0", "speed"),
        ("kind = \"erosion\"\ncells = { at_time = nan }", "cells.at_time"),
        (
            "kind = \"erosion\"\ncells = { region = { kind = \"sphere\", center = [0, 1, 0], radius = -1 } }",
            "cells.region.radius",
        ),
        (
            "kind = \"erosion\"\ncells = { region = { kind = \"box\", min = [0, 0, 0], max = [1, inf, 1] } }",
            "cells.region.max",
        ),
        (
            "kind = \"reassembly\"\ncells = { region = { kind = \"half_space\", point = [0, 1, 0], normal = [0, 0, 0] } }",
            "cells.region.normal",
        ),
        (
            "kind = \"gravity_pull\"\ncells = { region = { kind = \"depth\", min = nan, max = 1 } }",
            "cells.region.min",
        ),
        ("kind = \"rupture\"\nrecall_threshold = -1", "recall_threshold"),
        ("kind = \"rupture\"\ncontact_threshold = nan", "contact_threshold"),
        ("kind = \"rupture\"\nglue = { tear_speed = -1 }", "glue.tear_speed"),
        ("kind = \"rupture\"\nglue = { carry = 1.5 }", "glue.carry"),
        ("kind = \"rupture\"\nglue = { window = -0.1 }", "glue.window"),
        ("kind = \"rupture\"\nglue = { generations = 5000 }", "glue.generations"),
        (
            "kind = \"heat\"\nsource = { region = { kind = \"top\", fraction = 2 } }",
            "source.region.fraction",
        ),
        (
            "kind = \"heat\"\nsource = { region = { kind = \"top\", axis = [0, 0, 0], fraction = 0.1 } }",
            "source.region.axis",
        ),
        ("kind = \"heat\"\nsource = { at_time = inf }", "source.at_time"),
        ("kind = \"heat\"\ndiffusivity = -0.1", "diffusivity"),
        ("kind = \"heat\"\ntolerance = 2", "tolerance"),
        ("kind = \"heat\"\nthreshold = nan", "threshold"),
        ("kind = \"heat\"\nsource_temperature = inf", "source_temperature"),
        ("kind = \"gravity_pull\"\nfinal_scale = 0", "final_scale"),
        ("kind = \"gravity_pull\"\nduration = -1", "duration"),
        ("kind = \"persistence\"\nmax_copies = 0", "max_copies"),
        ("kind = \"persistence\"\nend_time = nan", "end_time"),
        ("kind = \"persistence\"\ninterval = 0", "interval"),
        ("kind = \"persistence\"\nlifetime = 0", "lifetime"),
        ("kind = \"persistence\"\ndeceleration = -1", "deceleration"),
        ("kind = \"persistence\"\nerosion_start = 1.5", "erosion_start"),
        ("kind = \"distortion\"\nstrength = nan", "strength"),
        ("kind = \"distortion\"\nramp = -1", "ramp"),
        ("kind = \"distortion\"\nfield = { kind = \"inflate\", factor = nan }", "field.factor"),
        (
            "kind = \"distortion\"\nfield = { kind = \"inflate\", center = [0, nan, 0] }",
            "field.center",
        ),
        ("kind = \"distortion\"\nfield = { kind = \"wave\", wavelength = 0 }", "field.wavelength"),
        (
            "kind = \"distortion\"\nfield = { kind = \"wave\", direction = [0, 0, 0] }",
            "field.direction",
        ),
        (
            "kind = \"distortion\"\nfield = { kind = \"wave\", amplitude = [0, inf, 0] }",
            "field.amplitude",
        ),
        ("kind = \"distortion\"\nfield = { kind = \"wave\", speed = nan }", "field.speed"),
        ("kind = \"distortion\"\nfield = { kind = \"twist\", axis = [0, 0, 0] }", "field.axis"),
        (
            "kind = \"distortion\"\nfield = { kind = \"twist\", origin = [nan, 0, 0] }",
            "field.origin",
        ),
        ("kind = \"distortion\"\nfield = { kind = \"twist\", rate = inf }", "field.rate"),
        ("kind = \"reassembly\"\ninitial_scale = 0", "initial_scale"),
        ("kind = \"reassembly\"\nspread = -1", "spread"),
        ("kind = \"reassembly\"\nstart_time = nan", "start_time"),
        ("kind = \"morph\"\nduration = -1", "duration"),
        ("kind = \"morph\"\ntarget_offset = [0, nan, 0]", "target_offset"),
        ("kind = \"morph\"\ntarget_time_offset = inf", "target_time_offset"),
    ] {
        let mut settings =
            toml::from_str::<EffectSettings>(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let err = settings.validate();
        let name = match &err {
            Err(EffectError::BadSetting { name, .. }) => *name,
            _ => panic!("{text}: {err:?}"),
        };
        assert_eq!(name, key, "{text}");
        // The name is a key of the walk, so a panel can point at the field.
        assert!(walk_keys(&mut settings).contains(key), "{text}: {key} is not a walk key");
        // The effect refuses to be built with it.
        assert!(settings.build(None).is_err(), "{text}");
    }
    // A fault inside a combination names the combination's list.
    let text = "kind = \"erosion\"\n[cells.region]\nkind = \"not\"\nregion = { kind = \"top\", fraction = 3 }";
    let s = toml::from_str::<EffectSettings>(text).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        matches!(s.validate(), Err(EffectError::BadSetting { name: "cells.region.region", .. })),
        "{:?}",
        s.validate()
    );
    for (_, s) in defaults() {
        assert_eq!(s.validate(), Ok(()), "{s:?}");
    }
    for s in changed() {
        assert_eq!(s.validate(), Ok(()), "{s:?}");
    }
}

/// A visitor that picks the option `pick` of every `kind` choice and changes nothing else.
struct Pick(&'static str);

impl SettingVisitor for Pick {
    fn number(&mut self, _: &str, _: &mut f64, _: RangeInclusive<f64>, _: &str) {}
    fn switch(&mut self, _: &str, _: &mut bool) {}
    fn count(&mut self, _: &str, _: &mut u64, _: RangeInclusive<u64>) {}
    fn choice(&mut self, name: &str, value: &mut usize, options: &[&str]) {
        if name == "kind"
            && let Some(i) = options.iter().position(|&o| o == self.0)
        {
            *value = i;
        }
    }
    fn vector(&mut self, _: &str, _: &mut Vec3, _: RangeInclusive<f32>) {}
}

#[test]
fn a_walk_that_edits_nothing_keeps_the_value_and_a_new_kind_takes_its_default() {
    for s in changed() {
        let mut walked = s.clone();
        walked.walk(&mut Pick("no such kind"));
        assert_eq!(walked, s);
    }
    let mut sel = Selection::rest(Region::Boundary);
    sel.walk(&mut Pick("sphere"));
    assert_eq!(Some(sel.region), Region::default_of("sphere"));
    let mut field = DistortionField::twist_default();
    field.walk(&mut Pick("inflate"));
    assert_eq!(field, DistortionField::inflate_default());
}

#[test]
fn the_inflate_factor_is_relative_growth() {
    // 0.2 moves a cell 1 m from the centre to 1.2 m: the factor the docs and defaults give.
    let s = DistortionSettings { field: DistortionField::inflate_default(), ..Default::default() };
    let p = Vec3::new(1.0, 0.0, 0.0);
    let moved = s.motion(p, 0.0, 1.0).transform_point(p);
    assert!((moved.length() - 1.2).abs() < 1e-6, "{moved}");
    assert!(matches!(
        toml::from_str::<DistortionField>("kind = \"inflate\""),
        Ok(DistortionField::Inflate { factor, .. }) if factor == 0.2
    ));
}
