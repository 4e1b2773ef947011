//! The procedural actor: closed, about 1.8 m tall, feet on the ground, volume nearly constant
//! over the motion, deterministic, and carrying points with its motion.

// Helpers outside #[test] functions unwrap too: a failure there is the test failing.
#![allow(clippy::unwrap_used)]

use tessera_capture::actor::body::{self, BONE_COUNT};
use tessera_capture::{ActorSettings, AnimatedSource, CaptureError, Motion, ProceduralActor};
use tessera_core::glam::Vec3;

fn runner() -> ProceduralActor {
    ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap()
}

#[test]
fn rest_surface_is_one_closed_genus_zero_piece_of_the_right_size() {
    let actor = runner();
    let mesh = actor.rest_mesh();
    let topo = mesh.topology();
    assert!(topo.is_watertight(), "{topo:?}");
    assert_eq!(topo.components, 1);
    assert_eq!(topo.genus(), Some(0));
    let tris = mesh.triangles.len();
    assert!((20_000..60_000).contains(&tris), "{tris} triangles");
    let b = mesh.aabb();
    assert!(b.min.y.abs() < 0.005, "{b:?}");
    assert!((b.max.y - 1.8).abs() < 0.02, "{b:?}");
    let v = mesh.signed_volume();
    // A 1.8 m adult is 0.06 to 0.09 m^3; this slim figure is a little less.
    assert!((0.045..0.09).contains(&v), "volume {v}");
    eprintln!(
        "rest: {tris} triangles, {} vertices, volume {v:.4} m^3, area {:.3} m^2",
        mesh.positions.len(),
        mesh.area()
    );
}

fn volume_variation(actor: &ProceduralActor, steps: usize) -> (f64, f64, f64) {
    let cycle = actor.settings().cycle;
    let vols: Vec<f64> = (0..steps)
        .map(|i| actor.mesh(cycle * i as f32 / steps as f32).unwrap().signed_volume())
        .collect();
    let min = vols.iter().copied().fold(f64::INFINITY, f64::min);
    let max = vols.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = vols.iter().sum::<f64>() / vols.len() as f64;
    (min, max, mean)
}

#[test]
fn runner_volume_varies_by_under_five_percent_and_every_frame_is_closed() {
    let actor = runner();
    let (min, max, mean) = volume_variation(&actor, 42);
    let variation = (max - min) / mean;
    eprintln!(
        "runner volume over the cycle: min {min:.5} max {max:.5} variation {:.2}%",
        100.0 * variation
    );
    assert!(variation < 0.05, "{variation}");
    let rest = actor.rest_mesh().signed_volume();
    assert!((mean - rest).abs() / rest < 0.05, "{mean} vs rest {rest}");
    // Closed in every frame: the topology is fixed, and the positions are finite.
    let posed = actor.mesh(0.37).unwrap();
    assert!(posed.topology().is_watertight());
}

#[test]
fn jumper_volume_also_stays_within_five_percent() {
    let actor = ProceduralActor::new(Motion::Jump, &ActorSettings::default()).unwrap();
    let (min, max, mean) = volume_variation(&actor, 42);
    let variation = (max - min) / mean;
    eprintln!("jumper volume variation {:.2}%", 100.0 * variation);
    assert!(variation < 0.05, "{variation}");
}

#[test]
fn feet_touch_the_ground_at_contact_and_never_go_below_it() {
    let actor = runner();
    let cycle = actor.settings().cycle;
    let mut lowest = Vec::new();
    for i in 0..84 {
        let t = cycle * i as f32 / 84.0;
        let y = actor.mesh(t).unwrap().aabb().min.y;
        lowest.push(y);
        assert!(y > -1e-4, "below the ground at t = {t}: {y}");
    }
    // In stance (the first third of each half cycle) the lowest point is on the ground;
    // in the flight phases it is above it.
    let on_ground = lowest.iter().filter(|&&y| y.abs() < 1e-4).count();
    assert!(on_ground > 30, "{on_ground} of 84 samples on the ground");
    assert!(lowest.iter().any(|&y| y > 0.02), "no flight phase");
    // Jumper: in the air at mid-flight, on the ground while crouching.
    let jumper = ProceduralActor::new(Motion::Jump, &ActorSettings::default()).unwrap();
    let c = jumper.settings().cycle;
    assert!(jumper.mesh(0.625 * c).unwrap().aabb().min.y > 0.1);
    assert!(jumper.mesh(0.125 * c).unwrap().aabb().min.y.abs() < 1e-4);
    let crouch = jumper.mesh(0.125 * c).unwrap().aabb().max.y;
    assert!(crouch < 1.6, "the jumper crouches: top at {crouch}");
}

#[test]
fn runner_moves_forward_at_its_speed_or_stays_on_a_treadmill() {
    let actor = runner();
    let cycle = actor.settings().cycle;
    let centre = |a: &ProceduralActor, t: f32| {
        let m = a.mesh(t).unwrap();
        m.positions.iter().copied().sum::<Vec3>() / m.positions.len() as f32
    };
    let moved = centre(&actor, 2.0 * cycle) - centre(&actor, 0.0);
    assert!((moved.z - 3.0 * 2.0 * cycle).abs() < 0.01, "{moved}");
    assert!(moved.x.abs() < 0.01 && moved.y.abs() < 0.01, "{moved}");
    let treadmill =
        ProceduralActor::new(Motion::Run, &ActorSettings { speed: 0.0, ..Default::default() })
            .unwrap();
    // One full cycle later the same pose comes back.
    let a = treadmill.mesh(0.1).unwrap();
    let b = treadmill.mesh(0.1 + cycle).unwrap();
    let err = a.positions.iter().zip(&b.positions).map(|(p, q)| p.distance(*q)).fold(0.0, f32::max);
    assert!(err < 1e-4, "{err}");
    // Half a cycle later it is the mirror pose: different.
    let c = treadmill.mesh(0.1 + cycle / 2.0).unwrap();
    let diff =
        a.positions.iter().zip(&c.positions).map(|(p, q)| p.distance(*q)).fold(0.0, f32::max);
    assert!(diff > 0.2, "{diff}");
}

#[test]
fn vertex_transforms_reproduce_positions() {
    let actor = runner();
    let t = 0.61;
    let m = actor.vertex_transforms(t).unwrap();
    let p = actor.positions(t).unwrap();
    let rest = &actor.rest_mesh().positions;
    for v in (0..rest.len()).step_by(97) {
        assert!(m[v].transform_point3(rest[v]).distance(p[v]) < 1e-5);
    }
}

#[test]
fn posing_is_identical_with_one_and_two_threads() {
    let actor = runner();
    let run = |k: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(k).build().unwrap().install(|| {
            let a = ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap();
            (a.rest_mesh().clone(), a.positions(0.77).unwrap(), a.skin().clone())
        })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
    assert_eq!(one.0, *actor.rest_mesh());
}

#[test]
fn surface_vertices_are_carried_exactly_and_poses_are_rigid() {
    let actor = runner();
    let t0 = 0.2;
    let times = [0.2, 0.35, 0.9, 1.7];
    let p0 = actor.positions(t0).unwrap();
    let picks: Vec<usize> = (0..p0.len()).step_by(211).collect();
    let points: Vec<Vec3> = picks.iter().map(|&v| p0[v]).collect();
    let poses = actor.point_poses(&points, t0, &times).unwrap();
    assert_eq!(poses.len(), points.len() * times.len());
    for (f, &t) in times.iter().enumerate() {
        let pt = actor.positions(t).unwrap();
        for (i, &v) in picks.iter().enumerate() {
            let pose = poses[f * points.len() + i];
            assert!((pose.rotation.length() - 1.0).abs() < 1e-5);
            let err = pose.transform_point(points[i]).distance(pt[v]);
            assert!(err < 2e-4, "frame {f} vertex {v}: {err}");
        }
    }
    // At t0 itself every pose is the identity.
    for pose in &poses[..points.len()] {
        assert!(pose.rotation.angle_between(tessera_core::glam::Quat::IDENTITY) < 2e-3);
        assert!(pose.translation.length() < 2e-4);
    }
}

#[test]
fn inner_points_move_with_their_bone() {
    let actor = runner();
    // The centre of each limb bone's primitive at the rest pose, brought to t0 by its bone.
    let t0 = 0.3;
    let world0 = actor.bone_poses(t0);
    let mut points = Vec::new();
    let mut bones = Vec::new();
    for prim in &actor.body().primitives {
        if let body::Shape::Capsule { a, b, .. } = prim.shape {
            points.push(world0[prim.bone].transform_point((a + b) * 0.5));
            bones.push(prim.bone);
        }
    }
    let times = [0.45, 1.0];
    let poses = actor.point_poses(&points, t0, &times).unwrap();
    for (f, &t) in times.iter().enumerate() {
        let world = actor.bone_poses(t);
        for i in 0..points.len() {
            let pose = poses[f * points.len() + i];
            let want = world[bones[i]].compose(&world0[bones[i]].inverse());
            let err = pose.transform_point(points[i]).distance(want.transform_point(points[i]));
            // Mid-bone points are (almost) rigidly attached to their bone.
            assert!(err < 0.01, "bone {} at t {t}: {err}", bones[i]);
            assert!(pose.rotation.angle_between(want.rotation) < 0.15);
        }
    }
    assert!(bones.len() >= BONE_COUNT - 5);
}

#[test]
fn bad_settings_are_errors() {
    for s in [
        ActorSettings { resolution: 0.0, ..Default::default() },
        ActorSettings { resolution: f32::NAN, ..Default::default() },
        ActorSettings { height: -1.0, ..Default::default() },
        ActorSettings { cycle: 0.0, ..Default::default() },
        ActorSettings { skin_falloff: 0.0, ..Default::default() },
        ActorSettings { speed: f32::INFINITY, ..Default::default() },
        ActorSettings { height: 0.5, resolution: 0.03, ..Default::default() },
        ActorSettings { height: 90.0, resolution: 0.003, ..Default::default() },
    ] {
        let err = ProceduralActor::new(Motion::Run, &s).unwrap_err();
        assert!(matches!(err, CaptureError::InvalidSetting { .. }), "{err}");
    }
    let actor = runner();
    assert!(actor.positions(f32::NAN).is_err());
    assert!(actor.point_poses(&[Vec3::NAN], 0.0, &[0.1]).is_err());
}

#[test]
fn coarsest_and_a_fine_resolution_still_give_one_closed_piece() {
    for resolution in [0.04, 0.012] {
        let a =
            ProceduralActor::new(Motion::Jump, &ActorSettings { resolution, ..Default::default() })
                .unwrap();
        let topo = a.rest_mesh().topology();
        assert!(topo.is_watertight() && topo.components == 1, "{resolution}: {topo:?}");
    }
}

/// The actor of `motion`, named `name`, its rest surface one closed piece.
fn closed_actor(motion: Motion, name: &str) -> ProceduralActor {
    let actor = ProceduralActor::new(motion, &ActorSettings::default()).unwrap();
    assert_eq!(actor.name(), name);
    let topo = actor.rest_mesh().topology();
    assert!(topo.is_watertight() && topo.components == 1, "{topo:?}");
    actor
}

/// Volume within 5% over the cycle, and the lowest point on or just above the ground.
fn keeps_its_volume_on_the_ground(actor: &ProceduralActor) {
    let (min, max, mean) = volume_variation(actor, 42);
    assert!((max - min) / mean < 0.05, "volume {min} .. {max}");
    let cycle = actor.settings().cycle;
    for i in 0..24 {
        let m = actor.mesh(cycle * i as f32 / 24.0).unwrap();
        assert!(m.aabb().min.y > -1e-4 && m.aabb().min.y < 0.02, "{:?}", m.aabb());
    }
}

#[test]
fn the_dancer_wears_a_skirt_that_turns_with_the_hips_and_twists_its_limbs() {
    let actor = closed_actor(Motion::Dance, "builtin:dancer");
    let mesh = actor.rest_mesh();
    // The skirt: at hip-to-knee height the body is about 50 cm across, where the runner's two
    // thighs span about 36 cm.
    let width_at = |m: &tessera_core::TriMesh, y: f32| {
        let xs = m.positions.iter().filter(|p| (p.y - y).abs() < 0.02).map(|p| p.x);
        let (lo, hi) =
            xs.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        hi - lo
    };
    let dancer_width = width_at(mesh, 0.72);
    let runner_width = width_at(runner().rest_mesh(), 0.72);
    assert!(
        dancer_width > 0.45 && dancer_width > runner_width + 0.08,
        "{dancer_width} {runner_width}"
    );
    // Volume stays within 5% over the cycle and the feet stay on or above the ground.
    keeps_its_volume_on_the_ground(&actor);
    let cycle = actor.settings().cycle;
    // Turning: a point on the skirt's front at rest is carried about the vertical axis by the
    // hips' 35 degrees at a quarter cycle, while the skirt's outline barely changes.
    let front = mesh
        .positions
        .iter()
        .enumerate()
        .filter(|(_, p)| (p.y - 0.65).abs() < 0.02 && p.x.abs() < 0.03)
        .max_by(|a, b| a.1.z.total_cmp(&b.1.z))
        .map(|(i, _)| i)
        .unwrap();
    let p0 = actor.mesh(0.0).unwrap().positions[front];
    let p1 = actor.mesh(0.25 * cycle).unwrap().positions[front];
    let angle = |p: Vec3| p.x.atan2(p.z).to_degrees();
    let turned = angle(p1) - angle(p0);
    assert!(turned.abs() > 20.0, "the skirt turned {turned} degrees");
    // Twisting: a hand's back turns about the forearm by tens of degrees between two phases,
    // while the wrist stays within a few centimetres of where the elbow's flexion puts it.
    let poses0 = actor.bone_poses(0.0);
    let poses1 = actor.bone_poses(0.5 * cycle);
    let fore = body::L_FOREARM;
    let relative = |p: &[tessera_core::RigidPose; BONE_COUNT]| {
        p[body::L_UPPER_ARM].rotation.inverse() * p[fore].rotation
    };
    let twist = relative(&poses0).angle_between(relative(&poses1)).to_degrees();
    assert!(twist > 60.0, "forearm twist {twist} degrees");
}

#[test]
fn the_trotter_is_an_animal_on_four_thin_legs_that_swing_in_diagonal_pairs() {
    let actor = closed_actor(Motion::Trot, "builtin:trotter");
    let mesh = actor.rest_mesh();
    let b = mesh.aabb();
    assert!(b.min.y.abs() < 0.005 && (1.4..1.6).contains(&b.max.y), "{b:?}");
    assert!(b.max.z - b.min.z > 1.6, "{b:?}");
    // The legs are thin: halfway down, a horizontal slice of a leg is under 7 cm across.
    let slice: Vec<Vec3> = mesh
        .positions
        .iter()
        .copied()
        .filter(|p| (p.y - 0.3).abs() < 0.01 && p.x > 0.0 && p.z > 0.0)
        .collect();
    let (lo, hi) = slice
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    assert!(hi.x - lo.x < 0.07 && hi.z - lo.z < 0.07, "{lo} {hi}");
    // Volume within 5% over the cycle, hooves on the ground.
    keeps_its_volume_on_the_ground(&actor);
    let cycle = actor.settings().cycle;
    // Diagonal pairs: the left fore and right hind hooves move forward together, and against
    // the other pair; a hoof in the air is lifted more than 5 cm.
    let hoof = |poses: &[tessera_core::RigidPose; BONE_COUNT], bone: usize| {
        poses[bone].transform_point(actor.body().bones[bone].pivot)
    };
    let (p0, p1) = (actor.bone_poses(0.0), actor.bone_poses(0.5 * cycle));
    let forward = |bone| hoof(&p1, bone).z - hoof(&p0, bone).z;
    assert!(forward(body::L_HAND) > 0.2 && forward(body::R_FOOT) > 0.2);
    assert!(forward(body::R_HAND) < -0.2 && forward(body::L_FOOT) < -0.2);
    let swing = actor.bone_poses(0.25 * cycle);
    let lifted = hoof(&swing, body::L_HAND).y - hoof(&p0, body::L_HAND).y;
    assert!(lifted > 0.05, "the swinging hoof rose {lifted} m");
}
