//! Cells whose polyhedra have many nearly coplanar vertices (as the clipped boundary cells of
//! a CVT do: 40 to 75 vertices) sink into the ground under a pile and stay there, a whole
//! cell below it, while rapier pushes overlaps apart at most at its default speed of 3 length
//! units per second (0.15 m/s for 5 cm cells). With `SimSettings::max_correction_speed` at
//! 1 m/s, or with simplified colliders (`SimSettings::collider_vertices`), they rest on it;
//! with the defaults, the world's lift out of the ground (`tessera_sim::ground`) holds them.
// Tests may unwrap (house rule); clippy only exempts `#[test]` functions themselves.
#![allow(clippy::unwrap_used)]

mod common;

use tessera_core::{Polyhedra, Tessellation};
use tessera_sim::glam::{DVec3, Vec3};
use tessera_sim::{SimSettings, SimWorld, synthetic};

/// The same cells with two extra points inside each face triangle: the same solids, with
/// 112 vertices each instead of 24, most of them coplanar.
fn dense(t: &Tessellation) -> Tessellation {
    let mut p = Polyhedra::default();
    for c in 0..t.len() {
        let cell = t.polyhedra.cell(c);
        let mut v = cell.vertices.to_vec();
        let faces: Vec<Vec<u32>> = cell.faces().map(|f| f.to_vec()).collect();
        for f in &faces {
            let (a, b, d) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
            for (u, w) in [(0.1, 0.2), (0.47, 0.11)] {
                v.push(a + (b - a) * u + (d - a) * w);
            }
        }
        p.push(&v, &faces, cell.face_neighbor);
    }
    Tessellation { polyhedra: p, ..t.clone() }
}

/// Drops every cell of `tess` at once and returns the lowest centroid after 2.5 s, metres.
fn lowest_after_pile(tess: &Tessellation, settings: &SimSettings) -> f32 {
    let tracks = common::still(tess, Vec3::ZERO, 3.0);
    let mut world = SimWorld::new(tess, &tracks, settings).unwrap();
    world.controls_mut().attached.fill(false);
    for _ in 0..150 {
        world.step().unwrap();
    }
    let b = world.bodies();
    (0..tess.len())
        .map(|c| b.pose[c].transform_point(tess.centroids[c].as_vec3()).y)
        .fold(f32::INFINITY, f32::min)
}

#[test]
fn cells_with_dense_coplanar_vertices_rest_on_the_ground() {
    let block =
        synthetic::block(DVec3::new(-0.2, 0.3, -0.2), DVec3::new(0.0, 0.8, 0.0), 0.05, 0.1, 3);
    let tess = dense(&block);
    assert_eq!(tess.polyhedra.cell(0).vertices.len(), 112);
    let settings = SimSettings { threads: 2, ..Default::default() };
    let fast = SimSettings { max_correction_speed: Some(1.0), ..settings.clone() };
    let corrected = lowest_after_pile(&tess, &fast);
    let simple =
        lowest_after_pile(&tess, &SimSettings { collider_vertices: 12, ..settings.clone() });
    let default = lowest_after_pile(&tess, &settings);
    eprintln!(
        "{} cells: lowest centroid after the pile settles {corrected:.4} m (correction at 1 m/s), \
         {simple:.4} m (12-vertex hulls), {default:.4} m (defaults)",
        tess.len()
    );
    // Resting cells of 5 cm have their centroids 1 to 2.5 cm above the ground. With the
    // defaults too since the world lifts released cells out of the ground (issue 18).
    assert!(corrected > 0.01, "{corrected}");
    assert!(simple > 0.01, "{simple}");
    assert!(default > 0.01, "{default}");
}
