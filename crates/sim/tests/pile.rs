//! Regression: every cell of the runner released at once falls into a sane pile. With a
//! 2 km box as the ground, contacts of 2 cm cells against its faces lost f32 precision and
//! cells were thrown out of the pile at 90 m/s.
// Tests may unwrap (house rule); clippy only exempts `#[test]` functions themselves.
#![allow(clippy::unwrap_used)]

use tessera_sim::synthetic::{self, RunnerSettings};
use tessera_sim::{SimSettings, SimWorld};

#[test]
fn released_runner_piles_up_without_ejections() {
    let (tess, tracks) = synthetic::runner(&RunnerSettings { cells: 1000, ..Default::default() });
    let mut world =
        SimWorld::new(&tess, &tracks, &SimSettings { threads: 2, ..Default::default() }).unwrap();
    world.controls_mut().attached.fill(false);
    let mut fastest_after_impact = 0.0f32;
    for step in 0..100 {
        world.step().unwrap();
        // Each step says where rapier's time went: the phases are measured (a pile has
        // contacts to compute and solve) and lie within the whole step.
        let report = world.last_step();
        let r = report.rapier;
        let phases = [
            r.broad_phase_ms,
            r.narrow_phase_ms,
            r.islands_ms,
            r.solver_ms,
            r.integrate_ms,
            r.ccd_ms,
        ];
        assert!(phases.iter().all(|t| t.is_finite() && *t >= 0.0), "{r:?}");
        assert!(phases.iter().sum::<f64>() <= report.physics_ms * 1.01 + 0.05, "{report:?}");
        if step >= 50 {
            assert!(report.touching > 0 && r.narrow_phase_ms > 0.0 && r.solver_ms > 0.0, "{r:?}");
            let b = world.bodies();
            fastest_after_impact =
                b.linvel.iter().map(|v| v.length()).fold(fastest_after_impact, f32::max);
        }
    }
    let b = world.bodies();
    let lowest = (0..tess.len())
        .map(|c| b.pose[c].transform_point(tess.centroids[c].as_vec3()).y)
        .fold(f32::INFINITY, f32::min);
    eprintln!("fastest after impact {fastest_after_impact} m/s, lowest centroid {lowest} m");
    // Cells land at about 6 m/s (from 1.7 m); after the impact nothing goes faster.
    assert!(fastest_after_impact < 6.0, "{fastest_after_impact}");
    // No cell sank into the ground (a cell's centroid is at least ~1 cm above it when resting).
    assert!(lowest > 0.0, "{lowest}");
}
