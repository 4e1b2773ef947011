//! Acceptance: same input, same recording, bit for bit, with 1 and 2 threads (and 3, whose
//! uneven split shakes out more ordering mistakes).
// Tests may unwrap (house rule); clippy only exempts `#[test]` functions themselves.
#![allow(clippy::unwrap_used)]

use tessera_bench::sim::BenchSettings;
use tessera_sim::synthetic::{self, RunnerSettings};
use tessera_sim::{Recorder, SimSettings, SimWorld, encode};

/// A busy scene: the bench's props (pendulum, blocks, projectiles), a third of the cells
/// released half-way so that they pile up and collide with attached ones, and recorded.
fn recording(threads: usize) -> Vec<u8> {
    let (tess, tracks) =
        synthetic::runner(&RunnerSettings { cells: 800, duration: 1.5, ..Default::default() });
    let settings = SimSettings { threads, ..Default::default() };
    let mut world = SimWorld::new(&tess, &tracks, &settings).unwrap();
    let bench = BenchSettings { warmup_steps: 10, props: 20, ..Default::default() };
    for p in tessera_bench::sim::scene_props(&tess, &tracks, bench.props, 0.2) {
        world.add_prop(&p).unwrap();
    }
    let mut recorder = Recorder::new(60.0);
    for step in 0..120 {
        if step == 40 {
            let c = world.controls_mut();
            for i in (0..c.attached.len()).step_by(3) {
                c.attached[i] = false;
            }
        }
        world.step().unwrap();
        recorder.capture(&world);
    }
    let out = recorder.finish();
    let mut bytes = encode(&out.recording).unwrap();
    // The props' poses and every body's read-outs are part of the result too.
    for p in &out.prop_poses {
        bytes.extend(
            p.translation
                .to_array()
                .iter()
                .chain(&p.rotation.to_array())
                .flat_map(|x| x.to_le_bytes()),
        );
    }
    let b = world.bodies();
    // The scene really is busy: released cells lie on the ground and on each other.
    assert!(b.contact_force.iter().filter(|&&f| f > 0.0).count() > 100);
    for c in 0..b.cell.len() {
        for x in [b.recall_force[c], b.recall_torque[c], b.contact_force[c]] {
            bytes.extend(x.to_le_bytes());
        }
    }
    bytes
}

#[test]
fn same_recording_bit_for_bit_whatever_the_thread_count() {
    let one = recording(1);
    let two = recording(2);
    assert!(one == two, "1 and 2 threads differ");
    let three = recording(3);
    assert!(one == three, "1 and 3 threads differ");
}
