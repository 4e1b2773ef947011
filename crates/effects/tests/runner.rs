//! Acceptance: the built-in runner (a real CVT of the procedural actor, driven by its
//! ground-truth cell kinematics) runs stable for the whole sequence with erosion plus gravity
//! pull, and with a pendulum plus rupture: no NaN, no body flying off, energy bounded; the
//! effects' cost per step is reported beside the physics'.
// Tests may unwrap (house rule); clippy only exempts test functions themselves.
#![allow(clippy::needless_range_loop)] // cells index several parallel arrays
#![allow(clippy::unwrap_used)]

mod common;

use tessera_core::{CellTracks, Tessellation};
use tessera_effects::{
    Effect, EffectStack, Erosion, ErosionSettings, GravityPull, GravityPullSettings, Rupture,
    RuptureSettings,
};

use tessera_sim::{Prop, SimSettings, SimWorld};

#[derive(Debug, Default)]
struct Watch {
    steps: u64,
    max_speed: f32,
    max_kinetic: f64,
    start_kinetic: f64,
    farthest: f32,
    lowest: f32,
    released: usize,
    physics_ms: f64,
    effects_ms: f64,
}

/// Steps the whole sequence by hand (the effect stack's own loop), checking every body at
/// every step.
fn run(
    tess: &Tessellation,
    tracks: &CellTracks,
    props: &[Prop],
    effects: Vec<Box<dyn Effect>>,
) -> Watch {
    // Contacts push overlaps apart at up to 1 m/s: at rapier's default (0.15 m/s for these
    // 5 cm cells) CVT cells pressed into the ground by the pile stay a cell below it
    // (tessera-sim's `tests/dense_hulls.rs`), and the ground check below fails.
    let sim = SimSettings { threads: 2, max_correction_speed: Some(1.0), ..Default::default() };
    let mut world = SimWorld::new(tess, tracks, &sim).unwrap();
    for p in props {
        world.add_prop(p).unwrap();
    }
    let mut stack = EffectStack::new(effects);
    stack.begin(tess, &mut world).unwrap();
    let mut w = Watch { lowest: f32::MAX, ..Default::default() };
    let total = world.steps_to_end();
    let kinetic = |world: &SimWorld| {
        let b = world.bodies();
        (0..b.mass.len())
            .map(|i| 0.5 * f64::from(b.mass[i]) * f64::from(b.linvel[i].length_squared()))
            .sum::<f64>()
    };
    w.start_kinetic = kinetic(&world);
    for _ in 0..total {
        stack.before_step(tess, &mut world).unwrap();
        let t = std::time::Instant::now();
        world.step().unwrap();
        w.physics_ms += t.elapsed().as_secs_f64() * 1e3;
        stack.after_step(tess, &mut world).unwrap();
        w.steps += 1;
        let b = world.bodies();
        let time = world.time();
        for c in 0..tess.len() {
            let p = b.pose[c];
            assert!(
                p.is_finite() && b.linvel[c].is_finite() && b.angvel[c].is_finite(),
                "cell {c} at {time}"
            );
            let x = common::centroid_at(tess, c, &p);
            let acquired = common::centroid_at(tess, c, &world.acquired_pose(c, time).unwrap());
            w.farthest = w.farthest.max((x - acquired).length());
            w.max_speed = w.max_speed.max(b.linvel[c].length());
        }
        w.max_kinetic = w.max_kinetic.max(kinetic(&world));
    }
    assert_eq!(world.time(), tracks.stamps[tracks.frame_count() - 1].time);
    w.released = stack.releases().released_count();
    // Then half a second more (the acquired poses hold the last frame), for the cells that
    // landed in the last steps: a cell landing at 5 m/s goes several centimetres into the
    // ground within a step, and rapier pushes it out at a bounded speed (3 length units per
    // second). Attached cells may be below the ground (they do not collide with it by
    // default, and gravity pull sags them); released ones must rest on it.
    for _ in 0..30 {
        stack.before_step(tess, &mut world).unwrap();
        world.step().unwrap();
        stack.after_step(tess, &mut world).unwrap();
    }
    let b = world.bodies();
    for c in 0..tess.len() {
        if !world.controls().attached[c] {
            let y = common::centroid_at(tess, c, &b.pose[c]).y;
            w.lowest = w.lowest.min(y);
        }
    }
    w.effects_ms = stack.timings().iter().map(|e| e.total_ms).sum();
    w
}

#[test]
fn runner_with_erosion_and_gravity_then_pendulum_and_rupture_stays_stable() {
    let (tess, tracks) = common::runner_cvt(400);
    let n = tess.len();
    assert_eq!(tracks.frame_count(), 126);
    let erosion = ErosionSettings { start_time: 0.3, speed: 0.08, ..Default::default() };
    let a = run(
        &tess,
        &tracks,
        &[],
        vec![
            Box::new(Erosion::new(erosion).unwrap()),
            Box::new(GravityPull::new(GravityPullSettings::default()).unwrap()),
        ],
    );
    // A heavy pendulum across the middle of the path at chest height, released at 0.5 s (as in
    // the simulation benchmark) so that it swings through the runner mid-path.
    let props = tessera_bench::sim::scene_props(&tess, &tracks, 1, 0.5);
    let b = run(
        &tess,
        &tracks,
        &props,
        vec![Box::new(Rupture::new(RuptureSettings::default()).unwrap())],
    );
    for (name, w) in [("erosion + gravity", &a), ("pendulum + rupture", &b)] {
        eprintln!(
            "{name}: {n} cells, {} steps, {} released; max speed {:.2} m/s, farthest {:.2} m from \
             its acquired pose, lowest released centroid 0.5 s after the end {:.3} m; kinetic energy at start {:.1} J, max {:.1} J; \
             physics {:.2} ms/step, effects {:.3} ms/step",
            w.steps,
            w.released,
            w.max_speed,
            w.farthest,
            w.lowest,
            w.start_kinetic,
            w.max_kinetic,
            w.physics_ms / w.steps as f64,
            w.effects_ms / w.steps as f64
        );
        assert_eq!(w.steps, 150, "2.5 s at 60 Hz");
        // Nothing flies off: released cells fall and roll a few metres at most (the runner
        // covers 7.5 m); nothing sinks through the ground; speeds stay those of a sprint, a
        // fall from head height or a knock from the ball.
        assert!(w.farthest < 8.0, "{name}: {}", w.farthest);
        assert!(w.lowest > -0.01, "{name}: {}", w.lowest);
        assert!(w.max_speed < 15.0, "{name}: {}", w.max_speed);
        // Energy bounded: never more than a few times the running figure's own.
        assert!(w.max_kinetic < 4.0 * w.start_kinetic.max(1.0), "{name}: {}", w.max_kinetic);
        assert!(w.released > 0, "{name}: the effect did something");
    }
    // Erosion takes the surface off first: a good part of the shape is gone by the end.
    assert!(a.released > n / 3, "{}", a.released);
}
