//! Acceptance: morphing ends with every source cell at its target cell's pose and shape, at the
//! time its order gives; the counts may differ either way.
// Tests may unwrap (house rule); clippy only exempts test functions themselves.
#![allow(clippy::needless_range_loop)] // cells index several parallel arrays
#![allow(clippy::unwrap_used)]

mod common;

use tessera_core::{CellState, CellTracks, RigidPose, Tessellation};
use tessera_effects::{
    Deficit, EffectStack, Matching, Morph, MorphSettings, ShotOutput, Surplus, run_shot,
};
use tessera_sim::glam::{DVec3, Quat, Vec3};
use tessera_sim::{RunSettings, SimSettings, synthetic};

fn moving(tess: &Tessellation) -> CellTracks {
    synthetic::tracks_from(tess, 50.0, 1.6, |t, _| {
        RigidPose::new(Vec3::new(0.2 * t as f32, 0.0, 0.0), Quat::from_rotation_y(0.3 * t as f32))
    })
}

fn shot(
    source: &Tessellation,
    target: &Tessellation,
    settings: &MorphSettings,
) -> (ShotOutput, Morph) {
    let tracks = common::still(source, Vec3::ZERO, 1.6);
    let morph = Morph::new(settings.clone(), target, &moving(target)).unwrap();
    let mut stack = EffectStack::new(vec![Box::new(morph)]);
    let sim = SimSettings { threads: 2, ..Default::default() };
    let out = run_shot(source, &tracks, &sim, &[], &mut stack, &RunSettings::default(), |_, _| {})
        .unwrap();
    let morph = stack.find::<Morph>().unwrap().clone();
    (out, morph)
}

/// Checks every schedule entry: starts in order, at its pose and shape when it ends.
fn check(source: &Tessellation, target: &Tessellation, settings: &MorphSettings) -> ShotOutput {
    let (out, morph) = shot(source, target, settings);
    let sched = &out.outputs.morphs[0];
    let rec = &out.sim.recording;
    let n = sched.len();
    let size = source.mean_cell_size() as f32;
    let frame_at = |t: f64| rec.stamps.iter().position(|s| s.time >= t - 1e-9).unwrap();
    let (mut worst_pos, mut worst_rot, mut worst_shape) = (0.0f32, 0.0f32, 0.0f32);
    for e in 0..n {
        // The order gives the start: evenly spread over `spread`.
        let start = settings.start_time + settings.spread * e as f64 / (n - 1) as f64;
        assert!((sched.start[e] - start).abs() < 1e-12);
        assert!((sched.end[e] - start - settings.duration).abs() < 1e-12);
        let (b, sc, tc) =
            (sched.body[e] as usize, sched.source_cell[e] as usize, sched.target_cell[e] as usize);
        // Before its start the cell holds its own (still) pose.
        if b < source.len() {
            let before = rec.frame_poses(frame_at(start) - 1).unwrap()[b];
            let d = (common::centroid_at(source, sc, &before) - source.centroids[sc].as_vec3())
                .length();
            assert!(d < 0.01 * size, "entry {e} moved {d} m before its start");
        }
        // Halfway: a shape whose volume lies between the two cells'.
        let mid = sched.polyhedron_at(b as u32, 0.5 * (start + sched.end[e]), source, target);
        let vol = mid.unwrap().unwrap().signed_volume();
        let (vs, vt) = (source.volumes[sc], if sched.vanish[e] { 0.0 } else { target.volumes[tc] });
        let (lo, hi) = (vs.min(vt), vs.max(vt));
        assert!(vol >= lo * (1.0 - 1e-4) && vol <= hi * (1.0 + 1e-4), "entry {e}: {vol}");
        // One step after its end: at the target cell's pose ...
        let f = frame_at(sched.end[e] + 1.0 / 60.0);
        let t = rec.stamps[f].time;
        if sched.vanish[e] {
            // A vanishing cell is gone from the end of its morph.
            assert!(rec.frame_states(f).unwrap()[b].contains(CellState::HIDDEN), "entry {e}");
            continue;
        }
        let pose = rec.frame_poses(f).unwrap()[b];
        let want = morph.target_pose(source, sc, tc, t);
        let c = source.centroids[sc].as_vec3();
        worst_pos =
            worst_pos.max((pose.transform_point(c) - want.transform_point(c)).length() / size);
        worst_rot = worst_rot.max(pose.rotation.angle_between(want.rotation));
        // ... and shape: the morphed polyhedron placed by the recorded pose is the target cell
        // placed by its acquired pose.
        let mesh = sched.polyhedron_at(b as u32, t, source, target).unwrap().unwrap();
        let placed: Vec<Vec3> = mesh.positions.iter().map(|&v| pose.transform_point(v)).collect();
        let q = morph.target_pose(source, sc, tc, t);
        let shift = (source.centroids[sc] - target.centroids[tc]).as_vec3();
        let goal: Vec<Vec3> = target
            .polyhedra
            .cell(tc)
            .vertices
            .iter()
            .map(|v| q.transform_point(v.as_vec3() + shift))
            .collect();
        let near =
            |p: &Vec3, set: &[Vec3]| set.iter().map(|s| s.distance(*p)).fold(f32::MAX, f32::min);
        for p in placed.iter() {
            worst_shape = worst_shape.max(near(p, &goal) / size);
        }
        for p in goal.iter() {
            worst_shape = worst_shape.max(near(p, &placed) / size);
        }
        let vol = mesh.signed_volume();
        assert!((vol - target.volumes[tc]).abs() < 1e-4 * target.volumes[tc], "entry {e}: {vol}");
    }
    eprintln!(
        "{n} entries: after its end each is within {worst_pos:.1e} cells and {worst_rot:.1e} rad \
         of its target pose; shape vertices within {worst_shape:.1e} cells ({:.1e} m)",
        worst_shape * size
    );
    assert!(worst_pos < 0.01 && worst_rot < 0.01, "{worst_pos} {worst_rot}");
    // Shape vertices within 1e-4 m of the target polyhedron's (the bound).
    assert!(worst_shape * size < 1e-4, "{worst_shape}");
    out
}

fn settings() -> MorphSettings {
    MorphSettings {
        start_time: 0.2,
        spread: 0.6,
        duration: 0.3,
        target_offset: Vec3::new(0.8, 0.3, 0.0),
        ..Default::default()
    }
}

#[test]
fn more_source_cells_share_targets_and_end_on_them() {
    let source =
        synthetic::block(DVec3::new(-0.15, 0.5, -0.1), DVec3::new(0.15, 0.9, 0.1), 0.05, 0.1, 3);
    let target = synthetic::block(DVec3::ZERO, DVec3::new(0.2, 0.25, 0.2), 0.05, 0.3, 9);
    assert!(source.len() > target.len());
    let out = check(&source, &target, &settings());
    let sched = &out.outputs.morphs[0];
    assert_eq!(sched.len(), source.len());
    // Source cells in order of depth (outside-in), target cells deepest first (inside-out).
    let sd: Vec<f64> = sched.source_cell.iter().map(|&c| source.depth[c as usize]).collect();
    let td: Vec<f64> = sched.target_cell.iter().map(|&c| target.depth[c as usize]).collect();
    assert!(sd.windows(2).all(|w| w[0] <= w[1]) && td.windows(2).all(|w| w[0] >= w[1]));
    // The same with vanishing extras: as many visible at the end as there are target cells.
    let vanish = MorphSettings { surplus: Surplus::Vanish, ..settings() };
    let out = check(&source, &target, &vanish);
    let rec = &out.sim.recording;
    let last = rec.frame_states(rec.frame_count() - 1).unwrap();
    let shown = last.iter().filter(|s| !s.contains(CellState::HIDDEN)).count();
    assert_eq!(shown, target.len());
}

#[test]
fn fewer_source_cells_are_copied_to_fill_every_target() {
    let source =
        synthetic::block(DVec3::new(-0.1, 0.5, -0.1), DVec3::new(0.1, 0.75, 0.1), 0.05, 0.1, 3);
    let target = synthetic::block(DVec3::ZERO, DVec3::new(0.3, 0.25, 0.2), 0.05, 0.3, 9);
    assert!(source.len() < target.len());
    let settings = MorphSettings { deficit: Deficit::Duplicate, ..settings() };
    let out = check(&source, &target, &settings);
    let sched = &out.outputs.morphs[0];
    assert_eq!(sched.len(), target.len());
    assert_eq!(out.sim.recording.body_count(), target.len());
    let mut filled: Vec<u32> = sched.target_cell.clone();
    filled.sort_unstable();
    assert_eq!(filled, (0..target.len() as u32).collect::<Vec<_>>());
}

#[test]
fn spatial_matching_morphs_each_cell_into_its_place_one_to_one() {
    let lo = DVec3::new(-0.15, 0.5, -0.1);
    let hi = DVec3::new(0.15, 0.8, 0.1);
    let source = synthetic::block(lo, hi, 0.05, 0.1, 3);
    // The same box elsewhere, twice as large, with other cells of the same count.
    let target = synthetic::block(lo * 2.0, hi * 2.0, 0.1, 0.3, 9);
    assert_eq!(source.len(), target.len());
    for matching in [Matching::Spatial, Matching::Depth] {
        let settings = MorphSettings { matching, ..settings() };
        let out = check(&source, &target, &settings);
        let sched = &out.outputs.morphs[0];
        let mut t: Vec<u32> = sched.target_cell.clone();
        t.sort_unstable();
        assert_eq!(t, (0..target.len() as u32).collect::<Vec<_>>(), "{matching:?}: one-to-one");
        let mut s: Vec<u32> = sched.source_cell.clone();
        s.sort_unstable();
        assert_eq!(s, (0..source.len() as u32).collect::<Vec<_>>(), "{matching:?}");
        // Starts follow the source's depth, outside in.
        let sd: Vec<f64> = sched.source_cell.iter().map(|&c| source.depth[c as usize]).collect();
        assert!(sd.windows(2).all(|w| w[0] <= w[1]), "{matching:?}");
        if matching == Matching::Spatial {
            // The top of the source becomes the top of the target.
            let (sy, ty) = (source.centroids.iter(), target.centroids.iter());
            let top_s = sy.map(|c| c.y).fold(f64::MIN, f64::max);
            let top_t = ty.map(|c| c.y).fold(f64::MIN, f64::max);
            let mut ups = 0;
            let mut tops = 0;
            for e in 0..sched.len() {
                let (sc, tc) = (sched.source_cell[e] as usize, sched.target_cell[e] as usize);
                if source.centroids[sc].y > top_s - 0.06 {
                    tops += 1;
                    ups += usize::from(target.centroids[tc].y > top_t - 0.2);
                }
            }
            assert!(tops > 0 && ups * 10 >= tops * 9, "{ups} of {tops} top cells stay on top");
        }
    }
}
