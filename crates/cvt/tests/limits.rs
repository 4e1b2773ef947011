//! Issue 18, items 5 and 7: every number a user gives the CVT is checked against its
//! documented range before any work, and the weld tolerance is a length bounded by the
//! mesh's size.
#![allow(clippy::unwrap_used)]

use glam::Vec3;
use tessera_cvt::primitives::cuboid;
use tessera_cvt::{CvtError, CvtSettings, Shape, ShapeSettings, tessellate};

fn setting_of(e: &CvtError) -> &'static str {
    match e {
        CvtError::InvalidSetting { name, .. } => name,
        other => panic!("expected a bad setting, got {other}"),
    }
}

#[test]
fn a_micrometre_cube_keeps_its_corners_under_the_default_weld() {
    // `tessera cvt --weld` defaults to 1e-6 m, the size of this whole cube.
    let cube = cuboid(Vec3::ZERO, Vec3::splat(1e-6));
    let settings = ShapeSettings { weld_tolerance: 1e-6, ..Default::default() };
    let shape = Shape::from_mesh(&cube, &settings).unwrap();
    assert!((shape.volume() - 1e-18).abs() < 1e-21, "volume {}", shape.volume());
    let cells = tessellate(&shape, &CvtSettings { cells: 20, ..Default::default() }).unwrap();
    let total: f64 = cells.tessellation.volumes.iter().sum();
    assert!((total - 1e-18).abs() < 1e-20, "the cells fill the cube: {total}");
}

#[test]
fn bad_weld_tolerances_and_cell_counts_are_errors_naming_the_setting() {
    let cube = cuboid(Vec3::ZERO, Vec3::ONE);
    for weld in [f32::NAN, -1.0, f32::INFINITY] {
        let settings = ShapeSettings { weld_tolerance: weld, ..Default::default() };
        let e = Shape::from_mesh(&cube, &settings).unwrap_err();
        assert_eq!(setting_of(&e), "weld_tolerance", "{weld}: {e}");
    }
    let shape = Shape::from_mesh(&cube, &ShapeSettings::default()).unwrap();
    // Ten million cells would need about 70 GB: refused at once, naming the memory.
    let e =
        tessellate(&shape, &CvtSettings { cells: 10_000_000, ..Default::default() }).unwrap_err();
    assert_eq!(setting_of(&e), "cells");
    assert!(e.to_string().contains("7 KB of memory per cell"), "{e}");
    let mut s = CvtSettings { cells: 20, ..Default::default() };
    s.optimizer.iterations = usize::MAX;
    assert_eq!(setting_of(&tessellate(&shape, &s).unwrap_err()), "optimizer.iterations");
}

#[test]
fn a_long_optimisation_stops_once_converged() {
    // Issue 18: 1e5 iterations took 18.8 s for the energy of 1e3. Now the run stops when 10
    // iterations gain less than 1e-7 of the energy.
    let shape =
        Shape::from_mesh(&tessera_cvt::primitives::unit_cube(), &ShapeSettings::default()).unwrap();
    let mut s = CvtSettings { cells: 100, ..Default::default() };
    s.optimizer.iterations = 1000;
    let stopped = tessellate(&shape, &s).unwrap();
    let ran = stopped.history.len() - 1;
    assert!(ran < 300, "stopped after {ran} iterations");
    s.optimizer.stall_tolerance = 0.0;
    s.optimizer.iterations = 300;
    let longer = tessellate(&shape, &s).unwrap();
    assert_eq!(longer.history.len() - 1, 300, "0 never stops early");
    let gain = (stopped.energy - longer.energy) / longer.energy;
    assert!((0.0..1e-4).contains(&gain), "what the stop left: {gain:e} of the energy");
    // The demo's 10 iterations never stop early.
    let mut s = CvtSettings { cells: 100, ..Default::default() };
    s.optimizer.iterations = 10;
    assert_eq!(tessellate(&shape, &s).unwrap().history.len() - 1, 10);
}
