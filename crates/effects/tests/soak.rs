//! Issue 18's soak test: the demo's shot (the built-in runner under rupture and erosion, with
//! a pendulum through its path) simulated for 60 s of animation at every extreme of the
//! documented ranges: step rate 30 and 1000 Hz, recall stiffness 0 and 1000 Hz, damping ratio
//! 0 and 10. At every checked step: no NaN, no released cell deeper in the ground than its
//! allowance (5% of its diameter, at most 1 cm, measured on the drawn polyhedra), no cell
//! faster than the world's speed cap, and the cells' energy bounded: never above what the
//! performance and the fall give them, and settled by the end (every cell is released by then
//! and the pile has come to rest, bar a few cells rocking with under a hundredth of the peak
//! energy).
#![allow(clippy::unwrap_used)]
#![allow(clippy::needless_range_loop)] // cells index several parallel arrays

mod common;

use tessera_core::Tessellation;
use tessera_effects::{Effect, EffectStack, Erosion, ErosionSettings, Rupture, RuptureSettings};
use tessera_sim::settings::{MAX_DAMPING_RATIO, MAX_STEP_HZ, MAX_STIFFNESS_HZ, MIN_STEP_HZ};
use tessera_sim::{RecallSettings, SimSettings, SimWorld, ground_allowance};

/// Animation time of each soak run, seconds.
const SECONDS: f64 = 60.0;

struct Soak {
    /// Largest depth below the ground of a released cell, as a share of its allowance.
    worst_ground: f32,
    /// Largest kinetic energy of the cells, joules.
    max_kinetic: f64,
    /// Largest kinetic energy of the cells over the last 10 s, joules.
    late_kinetic: f64,
    /// Fastest cell, metres per second.
    max_speed: f32,
    released: usize,
    seconds: f64,
}

/// The lowest point of every cell's polyhedron relative to its centroid, turned by `rotation`.
fn lowest(tess: &Tessellation, c: usize, pose: &tessera_core::RigidPose) -> f32 {
    tess.polyhedra
        .cell(c)
        .vertices
        .iter()
        .map(|v| pose.transform_point(v.as_vec3()).y)
        .fold(f32::INFINITY, f32::min)
}

fn soak(tess: &Tessellation, tracks: &tessera_core::CellTracks, sim: &SimSettings) -> Soak {
    let started = std::time::Instant::now();
    let diameters: Vec<f32> = (0..tess.len())
        .map(|c| {
            let poly = tess.polyhedra.cell(c);
            let (_, centroid) = poly.volume_centroid();
            2.0 * poly.vertices.iter().map(|v| v.distance(centroid)).fold(0.0, f64::max) as f32
        })
        .collect();
    let mut world = SimWorld::new(tess, tracks, sim).unwrap();
    for p in tessera_bench::sim::scene_props(tess, tracks, 1, 0.5) {
        world.add_prop(&p).unwrap();
    }
    // The demo's effects.
    let effects: Vec<Box<dyn Effect>> = vec![
        Box::new(Rupture::new(RuptureSettings::default()).unwrap()),
        Box::new(
            Erosion::new(ErosionSettings { start_time: 1.0, speed: 0.05, ..Default::default() })
                .unwrap(),
        ),
    ];
    let mut stack = EffectStack::new(effects);
    stack.begin(tess, &mut world).unwrap();
    let steps = (SECONDS * sim.step_hz).round() as u64;
    // At most 100 checks per second of animation (every step at 10 Hz).
    let every = (sim.step_hz / 100.0).ceil().max(1.0) as u64;
    let kinetic = |world: &SimWorld| {
        let b = world.bodies();
        (0..tess.len())
            .map(|i| 0.5 * f64::from(b.mass[i]) * f64::from(b.linvel[i].length_squared()))
            .sum::<f64>()
    };
    let mut s = Soak {
        worst_ground: 0.0,
        max_kinetic: 0.0,
        late_kinetic: 0.0,
        max_speed: 0.0,
        released: 0,
        seconds: 0.0,
    };
    for step in 1..=steps {
        stack.before_step(tess, &mut world).unwrap();
        world.step().unwrap();
        stack.after_step(tess, &mut world).unwrap();
        if step % every != 0 && step != steps {
            continue;
        }
        let (b, controls, time) = (world.bodies(), world.controls(), world.time());
        for c in 0..tess.len() {
            let p = b.pose[c];
            assert!(
                p.is_finite() && b.linvel[c].is_finite() && b.angvel[c].is_finite(),
                "cell {c} at {time} s: {p:?}"
            );
            s.max_speed = s.max_speed.max(b.linvel[c].length());
            if !controls.attached[c] && controls.collides[c] && !controls.hidden[c] {
                let depth = -lowest(tess, c, &p);
                s.worst_ground = s.worst_ground.max(depth / ground_allowance(diameters[c]));
            }
        }
        let k = kinetic(&world);
        s.max_kinetic = s.max_kinetic.max(k);
        if time > SECONDS - 10.0 {
            s.late_kinetic = s.late_kinetic.max(k);
        }
    }
    s.released = world.controls().attached.iter().filter(|a| !**a).count();
    s.seconds = started.elapsed().as_secs_f64();
    s
}

#[test]
fn sixty_seconds_at_every_extreme_of_stiffness_damping_and_step_rate() {
    let (tess, tracks) = common::runner_cvt(200);
    let mass: f64 = (0..tess.len()).map(|c| tess.volumes[c] * 1000.0).sum();
    // What the performance and the fall can give the cells: all of them at 10 m/s (the runner
    // runs at 3 m/s; the pendulum's bob reaches about 6 m/s).
    let bound = 0.5 * mass * 10.0 * 10.0;
    let mut failures = Vec::new();
    for step_hz in [MIN_STEP_HZ, MAX_STEP_HZ] {
        for stiffness_hz in [0.0, MAX_STIFFNESS_HZ] {
            for damping_ratio in [0.0, MAX_DAMPING_RATIO] {
                let sim = SimSettings {
                    threads: 2,
                    step_hz,
                    recall: RecallSettings { stiffness_hz, damping_ratio, ..Default::default() },
                    ..Default::default()
                };
                let s = soak(&tess, &tracks, &sim);
                let name = format!(
                    "{step_hz} Hz steps, recall {stiffness_hz} Hz, damping {damping_ratio}"
                );
                eprintln!(
                    "{name}: {} of {} released, deepest in the ground {:.2} of the allowance, \
                     kinetic energy max {:.1} J (bound {bound:.0} J), over the last 10 s {:.2e} J, \
                     fastest {:.1} m/s; {:.1} s",
                    s.released,
                    tess.len(),
                    s.worst_ground,
                    s.max_kinetic,
                    s.late_kinetic,
                    s.max_speed,
                    s.seconds
                );
                if s.worst_ground > 1.0 {
                    failures.push(format!("{name}: a released cell in the ground"));
                }
                if s.max_speed > sim.max_speed * 1.01 {
                    failures.push(format!("{name}: a cell at {} m/s", s.max_speed));
                }
                if s.max_kinetic > bound {
                    failures.push(format!("{name}: kinetic energy {} J", s.max_kinetic));
                }
                // Settled: over the last 10 s, under a hundredth of the peak (a few cells on
                // the ground keep rocking, below 0.1 J, where rapier's sleep does not catch
                // them; the energy does not grow).
                if s.late_kinetic > 0.01 * s.max_kinetic {
                    failures.push(format!("{name}: still moving, {} J", s.late_kinetic));
                }
                if s.released < tess.len() {
                    failures.push(format!("{name}: only {} released", s.released));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
