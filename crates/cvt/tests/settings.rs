//! The settings types are the scene file's form: an empty table is the default, a value
//! survives a TOML round trip, the walk shows exactly the keys of the serde form, unknown keys
//! are errors and a bad value's error names its key; bad settings stop a run before it starts.

use tessera_core::settings::KeyList;
use tessera_cvt::{
    CvtError, CvtSettings, Device, GpuSettings, Method, OptimizeSettings, Shape, ShapeSettings,
    VoronoiSettings, primitives, tessellate,
};
use tessera_test_support::{round_trip, toml_keys, walk_keys};

/// Every field away from its default, one per device and method.
fn changed() -> Vec<CvtSettings> {
    let base = CvtSettings {
        cells: 1234,
        seed: 77,
        optimizer: OptimizeSettings {
            method: Method::Lloyd,
            iterations: 33,
            history: 4,
            relative_tolerance: 0.01,
            stall_tolerance: 1e-5,
        },
        voronoi: VoronoiSettings { sites_per_bucket: 4.5, initial_box: 2.25 },
        max_cells: 50_000,
        device: Device::Gpu,
        gpu: GpuSettings {
            neighbors: 40,
            max_planes: 60,
            max_vertices: 100,
            max_rings: 3,
            sites_per_bucket: 2.5,
            chunk_sites: 4096,
        },
    };
    let mut auto = base.clone();
    auto.device = Device::Auto;
    auto.optimizer.method = Method::Lbfgs;
    vec![base, auto]
}

#[test]
fn an_empty_table_is_the_default() {
    let s: CvtSettings = toml::from_str("").expect("empty");
    assert_eq!(s, CvtSettings::default());
    let s: CvtSettings = toml::from_str("[optimizer]\n[voronoi]\n[gpu]\n").expect("empty tables");
    assert_eq!(s, CvtSettings::default());
    CvtSettings::default().validate().expect("the defaults are valid");
}

#[test]
fn settings_survive_a_toml_round_trip() {
    let mut all = vec![CvtSettings::default()];
    all.extend(changed());
    for s in &all {
        assert_eq!(&round_trip(s).0, s);
        s.validate().expect("valid");
    }
    let s: CvtSettings =
        toml::from_str("device = \"auto\"\n[optimizer]\nmethod = \"lloyd\"\n").expect("valid");
    assert_eq!((s.device, s.optimizer.method), (Device::Auto, Method::Lloyd));
    let text = toml::to_string(&CvtSettings::default()).expect("serialises");
    assert!(text.contains("device = \"cpu\""), "{text}");
    assert!(text.contains("method = \"lbfgs\""), "{text}");
}

#[test]
fn the_walk_shows_every_key_of_the_serde_form() {
    let mut all = vec![CvtSettings::default()];
    all.extend(changed());
    for mut s in all {
        let keys = toml_keys(&round_trip(&s).1);
        assert_eq!(walk_keys(&mut s), keys);
        let before = s.clone();
        let _ = KeyList::of(&mut s);
        assert_eq!(s, before, "a walk that edits nothing keeps the settings");
    }
}

#[test]
fn unknown_keys_and_names_are_errors() {
    for text in [
        "celss = 10\n",
        "[optimizer]\niteration = 3\n",
        "[gpu]\nneighbours = 3\n",
        "[voronoi]\nbox = 1.0\n",
        "device = \"cuda\"\n",
        "[optimizer]\nmethod = \"newton\"\n",
    ] {
        assert!(toml::from_str::<CvtSettings>(text).is_err(), "{text}");
    }
}

fn bad_name(s: &CvtSettings) -> &'static str {
    match s.validate() {
        Err(CvtError::InvalidSetting { name, .. }) => name,
        other => panic!("expected an invalid setting, got {other:?}"),
    }
}

#[test]
fn a_bad_value_names_its_key() {
    let d = CvtSettings::default;
    let opt = |o: OptimizeSettings| CvtSettings { optimizer: o, ..d() };
    let vor = |v: VoronoiSettings| CvtSettings { voronoi: v, ..d() };
    let gpu = |g: GpuSettings| CvtSettings { gpu: g, ..d() };
    let cases: Vec<(CvtSettings, &str)> = vec![
        (CvtSettings { cells: 9, ..d() }, "cells"),
        (CvtSettings { cells: 20, max_cells: 19, ..d() }, "cells"),
        (CvtSettings { max_cells: 5, ..d() }, "max_cells"),
        (CvtSettings { max_cells: usize::MAX, ..d() }, "max_cells"),
        (opt(OptimizeSettings { iterations: 1001, ..Default::default() }), "optimizer.iterations"),
        (opt(OptimizeSettings { history: 1000, ..Default::default() }), "optimizer.history"),
        (
            opt(OptimizeSettings { relative_tolerance: f64::NAN, ..Default::default() }),
            "optimizer.relative_tolerance",
        ),
        (
            opt(OptimizeSettings { stall_tolerance: 0.5, ..Default::default() }),
            "optimizer.stall_tolerance",
        ),
        (
            vor(VoronoiSettings { sites_per_bucket: 0.0, ..Default::default() }),
            "voronoi.sites_per_bucket",
        ),
        (
            vor(VoronoiSettings { initial_box: f64::INFINITY, ..Default::default() }),
            "voronoi.initial_box",
        ),
        (gpu(GpuSettings { neighbors: 0, ..Default::default() }), "gpu.neighbors"),
        (gpu(GpuSettings { neighbors: 65, ..Default::default() }), "gpu.neighbors"),
        (gpu(GpuSettings { max_planes: 5, ..Default::default() }), "gpu.max_planes"),
        (gpu(GpuSettings { max_vertices: 145, ..Default::default() }), "gpu.max_vertices"),
        (gpu(GpuSettings { max_rings: 65, ..Default::default() }), "gpu.max_rings"),
        (gpu(GpuSettings { sites_per_bucket: -1.0, ..Default::default() }), "gpu.sites_per_bucket"),
    ];
    let keys = toml_keys(&round_trip(&d()).1);
    for (s, key) in cases {
        assert_eq!(bad_name(&s), key);
        assert!(keys.contains(key), "{key} is not a key of the serde form");
    }
}

#[test]
fn bad_settings_stop_a_run_before_it_starts() {
    let shape = Shape::from_mesh(&primitives::unit_cube(), &ShapeSettings::default())
        .expect("the unit cube is a valid shape");
    // A million iterations would run for hours: it is refused at once.
    let mut s = CvtSettings { cells: 50, ..Default::default() };
    s.optimizer.iterations = 1_000_000;
    let e = tessellate(&shape, &s).expect_err("too many iterations");
    assert!(matches!(e, CvtError::InvalidSetting { name: "optimizer.iterations", .. }), "{e}");
    assert!(e.is_bad_input());
    let e = tessellate(&shape, &CvtSettings { cells: 3, ..Default::default() }).unwrap_err();
    assert!(matches!(e, CvtError::InvalidSetting { name: "cells", .. }), "{e}");
}
