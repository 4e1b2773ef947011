//! Issue 18, item 9: released cells stay above the ground. In the demo, 219 released cells
//! were more than 5 cm below it at 1.75 s: cells released where the tracked feet dip into the
//! ground, cells pressed in by attached limbs (which do not feel the ground) and by the pile
//! above them. Every step of these cases is measured here from the drawn polyhedra (the
//! tessellation's vertices at the bodies' poses), against the bound of `tessera_sim::ground`:
//! at most 5% of the cell's diameter, at most 1 cm.
#![allow(clippy::unwrap_used)]

mod common;

use tessera_core::{RigidPose, Tessellation};
use tessera_sim::glam::{DVec3, Vec3};
use tessera_sim::{SimSettings, SimWorld, ground_allowance, synthetic};

/// The deepest share of its allowance that any released cell reaches below `y = 0`.
fn worst_share(world: &SimWorld, tess: &Tessellation) -> f32 {
    let b = world.bodies();
    let c = world.controls();
    let mut worst = 0.0f32;
    for cell in 0..tess.len() {
        if c.attached[cell] {
            continue;
        }
        let poly = tess.polyhedra.cell(cell);
        let (_, centroid) = poly.volume_centroid();
        let diameter = 2.0 * poly.vertices.iter().map(|v| v.distance(centroid)).fold(0.0, f64::max);
        let lowest = poly
            .vertices
            .iter()
            .map(|v| b.pose[cell].transform_point(v.as_vec3()).y)
            .fold(f32::INFINITY, f32::min);
        worst = worst.max(-lowest / ground_allowance(diameter as f32));
    }
    worst
}

fn settings() -> SimSettings {
    SimSettings { threads: 2, ..Default::default() }
}

#[test]
fn cells_released_below_the_ground_come_out_at_once() {
    // A slab of 5 cm cells tracked 6 cm below the surface (its lowest cells a whole cell
    // deep), all released at the first step.
    let tess = synthetic::block(
        DVec3::new(-0.15, -0.12, -0.15),
        DVec3::new(0.15, 0.05, 0.15),
        0.05,
        0.1,
        4,
    );
    let tracks = common::still(&tess, Vec3::ZERO, 2.0);
    let mut world = SimWorld::new(&tess, &tracks, &settings()).unwrap();
    world.controls_mut().attached.fill(false);
    let mut worst = 0.0f32;
    for _ in 0..90 {
        world.step().unwrap();
        worst = worst.max(worst_share(&world, &tess));
    }
    eprintln!(
        "{} cells released below the ground: deepest {worst:.2} of the allowance",
        tess.len()
    );
    assert!(worst <= 1.0, "{worst}");
}

#[test]
fn attached_limbs_do_not_press_released_cells_into_the_ground() {
    // Released cells resting on the ground, and an attached block (a foot) stamping down on
    // them and on into the ground: attached cells do not feel the ground.
    let tess =
        synthetic::block(DVec3::new(-0.1, 0.03, -0.1), DVec3::new(0.1, 0.2, 0.1), 0.05, 0.0, 5);
    let is_released: Vec<bool> = tess.centroids.iter().map(|c| c.y < 0.07).collect();
    let released = is_released.iter().filter(|&&r| r).count();
    assert!(released > 0 && released < tess.len());
    // The foot goes down 25 cm in 0.5 s, then stays.
    let tracks = synthetic::tracks_from(&tess, 50.0, 1.5, |t, c| {
        let down = if is_released[c] { 0.0 } else { -0.5 * t.min(0.5) as f32 };
        RigidPose::from_translation(Vec3::new(0.0, down, 0.0))
    });
    let mut world = SimWorld::new(&tess, &tracks, &settings()).unwrap();
    for (c, &r) in is_released.iter().enumerate() {
        world.controls_mut().attached[c] = !r;
    }
    let mut worst = 0.0f32;
    for _ in 0..90 {
        world.step().unwrap();
        worst = worst.max(worst_share(&world, &tess));
    }
    eprintln!(
        "{released} released cells under a stamping foot: deepest {worst:.2} of the allowance"
    );
    assert!(worst <= 1.0, "{worst}");
}
