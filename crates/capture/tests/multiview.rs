//! The multi-view studio: points only where a camera sees the body, the floor and clusters
//! of strays as asked, normals facing the cameras with a few flipped, the same points
//! whatever the thread count, and errors naming a bad setting.

#![allow(clippy::unwrap_used)]

use tessera_capture::{
    ActorSettings, CaptureError, CaptureSettings, Motion, ProceduralActor, StudioSettings,
    capture_frame,
};
use tessera_core::glam::Vec3;

fn settings(points: usize) -> CaptureSettings {
    CaptureSettings { points, studio: StudioSettings::multiview(), ..Default::default() }
}

#[test]
fn the_cameras_see_the_body_the_floor_and_clusters_of_strays() {
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap();
    let s = settings(60_000);
    let f = capture_frame(&actor, 10, &s).unwrap();
    assert_eq!(f.cloud.len(), 60_000);
    let normals = f.cloud.normals.as_ref().unwrap();
    let studio = &s.studio;
    let clustered = studio.clusters * studio.cluster_points;
    let (mut body, mut floor, mut flipped) = (0usize, 0usize, 0usize);
    let vertex_normals = f.surface.vertex_normals();
    let mut facing_down = 0usize;
    for (i, truth) in f.truth.iter().enumerate() {
        let p = f.cloud.positions[i];
        match truth {
            Some(t) => {
                body += 1;
                let on = t.position(&f.surface.triangles, &f.surface.positions).unwrap();
                // Along the ray, within a few depth deviations at these distances.
                assert!(p.distance(on) < 0.03, "point {i} is {} m off", p.distance(on));
                let tri = f.surface.triangles[t.triangle as usize];
                let n: Vec3 =
                    (0..3).map(|k| vertex_normals[tri[k] as usize] * t.barycentric[k]).sum();
                if normals[i].dot(n) < 0.0 {
                    flipped += 1;
                }
                // No camera looks up from under the floor: surfaces facing straight down
                // (the soles) are not seen.
                if n.normalize().y < -0.95 && on.y < 0.03 {
                    facing_down += 1;
                }
            }
            None if i < f.cloud.len() - clustered && p.y.abs() < 0.02 => floor += 1,
            None => {}
        }
    }
    eprintln!(
        "body {body}, floor {floor}, strays {}, flipped normals {flipped} ({:.2}%), soles seen {facing_down}",
        f.cloud.len() - body - floor,
        100.0 * flipped as f64 / body as f64
    );
    assert!(body > 35_000, "{body}");
    assert!(floor > 3_000 && floor < 20_000, "{floor}");
    assert_eq!(facing_down, 0);
    let rate = flipped as f64 / body as f64;
    assert!(
        rate > 0.5 * f64::from(studio.flipped_normals)
            && rate < 3.0 * f64::from(studio.flipped_normals),
        "{rate}"
    );
    // The clusters: tight groups of points off the body.
    let strays = &f.cloud.positions[f.cloud.len() - clustered..];
    for c in strays.chunks(studio.cluster_points) {
        assert!(c.iter().all(|p| p.distance(c[0]) <= studio.cluster_radius * 1.001));
    }
}

#[test]
fn the_same_points_whatever_the_thread_count() {
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap();
    let s = settings(20_000);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| capture_frame(&actor, 7, &s).unwrap().cloud)
    };
    let (one, two) = (run(1), run(2));
    assert!(one == two, "the clouds differ");
    // Another frame draws other points.
    let other = capture_frame(&actor, 8, &s).unwrap().cloud;
    assert!(other.positions[..100] != one.positions[..100]);
}

#[test]
fn bad_studio_settings_are_named() {
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap();
    let bad = |studio: StudioSettings, name: &str| {
        let s = CaptureSettings { points: 1000, studio, ..Default::default() };
        match capture_frame(&actor, 1, &s) {
            Err(CaptureError::InvalidSetting { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    };
    let mv = StudioSettings::multiview;
    bad(StudioSettings { ring_radius: 0.0, ..mv() }, "studio.ring_radius");
    bad(StudioSettings { ring_cameras: 0, top_height: 0.0, ..mv() }, "studio.ring_cameras");
    bad(StudioSettings { flipped_normals: 2.0, ..mv() }, "studio.flipped_normals");
    bad(StudioSettings { depth_noise: f32::NAN, ..mv() }, "studio.depth_noise");
    bad(StudioSettings { cluster_radius: 0.0, ..mv() }, "studio.cluster_radius");
    bad(StudioSettings { floor_density: -0.5, ..mv() }, "studio.floor_density");
    // A scene file's table reads, and an unknown key is an error.
    let s: CaptureSettings =
        toml::from_str("[studio]\nkind = \"multiview\"\nring_cameras = 6\n").unwrap();
    assert_eq!((s.studio.kind, s.studio.ring_cameras), (tessera_capture::StudioKind::Multiview, 6));
    assert!(toml::from_str::<CaptureSettings>("[studio]\ncameras = 6\n").is_err());
}
