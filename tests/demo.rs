//! End to end on a reduced demo (the built-in runner, 6 frames, 300 cells, 20 000 points):
//! every output opens in the tools that read it (the Khronos glTF validator, Pixar's
//! usd-core, three.js playing the glb as recorded, the VAT decode of the Labs shader), the
//! cache is reused stage by stage, a stopped run resumes without redoing finished frames, a
//! corrupt cache entry is recomputed, and bad scene files are refused with the key and line
//! while the cache stays intact.
#![allow(clippy::unwrap_used)]

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use tessera_core::{CellState, SimRecording};
use tessera_effects::{EffectSettings, ErosionSettings, RuptureSettings};
use tessera_pipeline::cache::{Cache, Lookup};
use tessera_pipeline::{
    PipelineError, Progress, RunOptions, RunReport, Scene, Stage, StageStatus, run_scene,
};

use tessera_test_support::clients::{
    blender_check, check_usd, expected_poses, houdini_points_check, three_js_check, validate_gltf,
};
use tessera_test_support::files_under;
use tessera_test_support::vat::Vat;

/// The reduced demo: small and quick, the same stages and outputs as `tessera demo`.
fn small_scene(out: &Path) -> Scene {
    let mut s = Scene::demo("1-6", 300, 20_000);
    s.tracking.template.patches = 12;
    s.tracking.template.surface_points = 2000;
    s.tracking.observe.surface_points = 2000;
    s.tracking.template_iterations = 10;
    s.cvt.optimizer.iterations = 3;
    s.run.extra_time = 0.3;
    s.simulation.threads = 2;
    // Effects that act within the short shot, so that changing one changes the result.
    s.effects = vec![
        EffectSettings::Rupture(RuptureSettings::default()),
        EffectSettings::Erosion(ErosionSettings {
            start_time: 0.0,
            speed: 0.2,
            ..ErosionSettings::default()
        }),
    ];
    s.outputs.dir = out.join("out").to_string_lossy().into_owned();
    s.cache.dir = Some(out.join("cache").to_string_lossy().into_owned());
    s
}

fn run(scene: &Scene) -> RunReport {
    run_scene(scene, &RunOptions::default(), &mut |_| ControlFlow::Continue(())).unwrap()
}

fn status(r: &RunReport) -> Vec<(Stage, StageStatus)> {
    r.stages.iter().map(|s| (s.stage, s.status)).collect()
}

fn recording(scene: &Scene, report: &RunReport) -> SimRecording {
    let cache = Cache::new(scene.cache.dir.clone().unwrap());
    match cache.get("simulate", report.sim_key.unwrap()) {
        Lookup::Hit(bytes) => tessera_sim::decode(&bytes).unwrap(),
        other => panic!("no recording in the cache: {other:?}"),
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Decodes every rest-mesh vertex at every frame as the Labs rigid shader does and returns
/// the largest distance to the recorded pose, over the diagonal of the bounds.
fn vat_worst_error(dir: &Path, name: &str, rec: &SimRecording) -> f32 {
    let vat = Vat::read(dir, name);
    assert_eq!(vat.labs["Frame Count"], rec.frame_count());
    assert_eq!(vat.positions_texture.height, rec.frame_count() * vat.rows_per_frame);
    let report = validate_gltf(&dir.join(format!("{name}_mesh.glb")));
    assert_eq!(report["numErrors"], 0, "VAT rest mesh: {report:#}");
    let bodies = rec.body_count();
    let mut worst = 0f32;
    let mut checked = 0usize;
    for (i, &p) in vat.vertices.iter().enumerate() {
        let body = vat.body_of(i);
        assert!(body < bodies, "vertex {i} points at texel {body}");
        for k in 0..rec.frame_count() {
            let (played, scale) = vat.play(i, k);
            if rec.states[k * bodies + body].contains(CellState::HIDDEN) {
                assert!(scale < 0.01, "hidden body {body} plays at scale {scale}");
                continue;
            }
            // The mesh is each cell at the first frame's pose.
            let rest = rec.poses[body].inverse().transform_point(p);
            let want = rec.poses[k * bodies + body].transform_point(rest);
            worst = worst.max((played - want).length() / vat.diagonal);
            checked += 1;
        }
    }
    assert!(checked > 1000, "only {checked} vertex samples decoded");
    worst
}

#[test]
fn reduced_demo_writes_every_format_and_each_opens() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small_scene(dir.path());
    let report = run(&scene);
    assert!(
        status(&report).iter().all(|(_, s)| *s == StageStatus::Computed),
        "{:#?}",
        report.stages
    );
    let rec = recording(&scene, &report);
    assert_eq!(report.cells, 300);
    assert!(report.bodies >= 300);
    // 6 frames at 50 fps (0.1 s) plus 0.3 s, recorded at 60 Hz: 25 frames.
    assert_eq!(rec.frame_count(), 25);
    assert!(report.released > 0, "the erosion released nothing");
    let out = dir.path().join("out");

    let glb = validate_gltf(&out.join("demo.glb"));
    eprintln!("glTF validator: {glb}");
    assert_eq!(glb["numErrors"], 0, "{glb:#}");
    let (doc, _, _) = gltf::import(out.join("demo.glb")).unwrap();
    assert_eq!(doc.nodes().count(), rec.body_count() + 1, "a node per body plus the root");
    assert_eq!(doc.animations().count(), 1);

    let usd = check_usd(&out.join("demo.usda"), rec.body_count(), rec.frame_count());
    eprintln!("usd-core: {usd}");

    // Issue 17, item 5: the programs users open the files in play them as recorded.
    let template = tessera_io::read_tessellation(&out.join("demo.template.ply")).unwrap();
    let expected = dir.path().join("expected.json");
    let poses = expected_poses(&rec, &template.centroids);
    std::fs::write(&expected, serde_json::to_vec(&poses).unwrap()).unwrap();
    let three = three_js_check(&out.join("demo.glb"), &expected);
    eprintln!("three.js: {three}");
    assert_eq!(three["cells"], rec.body_count());
    let geo: Vec<PathBuf> = poses["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| out.join(format!("points/demo.{:04}.geo", s["frame"].as_i64().unwrap())))
        .collect();
    let houdini = houdini_points_check(&geo, &expected);
    eprintln!("Houdini points: {houdini}");
    if let Some(blender) =
        blender_check(Some(&out.join("demo.glb")), Some(&out.join("demo.usda")), &expected)
    {
        eprintln!("Blender: {blender}");
        assert_eq!(
            blender["usd"]["attached_checked"],
            rec.body_count() * 3 - blender["usd"]["hidden_samples"].as_u64().unwrap() as usize
        );
    }

    let worst = vat_worst_error(&out.join("vat"), "demo", &rec);
    eprintln!("VAT: worst error {worst:e} of the bounds' diagonal");
    assert!(worst < 1e-3, "{worst}");

    let count = |sub: &str| std::fs::read_dir(out.join(sub)).unwrap().count();
    assert_eq!(count("meshes"), rec.frame_count());
    assert_eq!(count("points"), rec.frame_count());

    // The tracked performance and its template, as `tessera track` writes them (what
    // `tessera view OUTPUT_DIR` opens).
    let tracks = tessera_io::read_tracks(&out.join("demo.tracks")).unwrap();
    assert_eq!(tracks.tracks.frame_count(), 6);
    assert_eq!(template.len(), report.cells);
    // Issue 18, item 9: no released cell reaches into the ground further than its
    // allowance in any recorded frame (the drawn polyhedra, posed as recorded).
    let ground = tessera_sim::released_ground_depth(&template, &rec, 0.0);
    eprintln!("released cells in the ground: {ground:?}");
    assert!(ground.measured > 0, "{ground:?}");
    assert!(ground.worst_share <= 1.0, "{ground:?}");
    // The run's report says the same (from the in-memory template; the file's may round).
    let reported = report.ground.unwrap();
    assert!((reported.worst_share - ground.worst_share).abs() < 1e-3, "{reported:?}");

    // A second run takes everything from the cache and leaves the outputs as they were.
    let before = files_under(&out);
    let again = run(&scene);
    assert!(status(&again).iter().all(|(_, s)| *s == StageStatus::Cached), "{:#?}", again.stages);
    assert_eq!(files_under(&out), before);
    // A damaged output is written again, the same bytes as before.
    std::fs::write(out.join("demo.usda"), b"#usda 1.0\n").unwrap();
    let repaired = run(&scene);
    assert_eq!(repaired.stage(Stage::Export).unwrap().status, StageStatus::Computed);
    assert_eq!(repaired.stage(Stage::Simulate).unwrap().status, StageStatus::Cached);
    assert_eq!(files_under(&out), before);
}

#[test]
fn changing_one_effect_runs_only_the_simulation_and_the_export_again() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small_scene(dir.path());
    let first = run(&scene);
    let mut changed = scene.clone();
    tessera_bench::pipeline::change_one_effect(&mut changed);
    assert_ne!(changed, scene);
    let second = run(&changed);
    use StageStatus::{Cached, Computed};
    assert_eq!(
        status(&second),
        vec![
            (Stage::Capture, Cached),
            (Stage::Cvt, Cached),
            (Stage::Track, Cached),
            (Stage::Simulate, Computed),
            (Stage::Export, Computed),
        ]
    );
    assert_eq!(second.stage(Stage::Capture).unwrap().computed, 0, "nothing was captured again");
    // The change shows in the result (the test would pass vacuously otherwise).
    assert!(
        recording(&scene, &first) != recording(&changed, &second),
        "moving the erosion's start changed nothing"
    );
    // Going back to the first settings finds the first simulation in the cache.
    let back = run(&scene);
    assert_eq!(back.stage(Stage::Simulate).unwrap().status, Cached);
}

/// Runs the scene, asking to stop at the first event of `stage` whose `done` reaches `at`.
fn run_until(scene: &Scene, stage: Stage, at: u64) -> PipelineError {
    let mut stop = |p: &Progress| {
        if p.stage == stage && p.finished.is_none() && p.done >= at {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    run_scene(scene, &RunOptions::default(), &mut stop).unwrap_err()
}

#[test]
fn a_stopped_run_resumes_without_redoing_finished_frames() {
    let dir = tempfile::tempdir().unwrap();
    let reference = {
        let scene = small_scene(&dir.path().join("a"));
        let r = run(&scene);
        recording(&scene, &r)
    };

    // Stopped in the middle of the per-frame CVT: the finished frames are kept.
    let scene = small_scene(&dir.path().join("b"));
    let err = run_until(&scene, Stage::Cvt, 3);
    assert!(matches!(err, PipelineError::Cancelled { stage: "cvt", .. }), "{err}");
    assert!(!err.is_bad_input());
    let resumed = run(&scene);
    let cvt = resumed.stage(Stage::Cvt).unwrap();
    assert_eq!(cvt.status, StageStatus::Partial, "{cvt:?}");
    assert!(cvt.cached >= 3, "{cvt:?}");
    assert_eq!(cvt.cached + cvt.computed, 6);
    assert_eq!(resumed.stage(Stage::Capture).unwrap().computed, cvt.computed);
    assert_eq!(recording(&scene, &resumed), reference, "resuming changed the result");

    // Stopped in the middle of tracking, after the template and 3 fitted frames: no frame is
    // captured or tessellated again, and the 3 fits are not redone.
    let scene = small_scene(&dir.path().join("c"));
    let err = run_until(&scene, Stage::Track, 4);
    assert!(matches!(err, PipelineError::Cancelled { stage: "track", done: 4, .. }), "{err}");
    assert_eq!(progress_entries(&scene).len(), 1, "the tracker state is cached");
    let resumed = run(&scene);
    let cvt = resumed.stage(Stage::Cvt).unwrap();
    assert_eq!((cvt.status, cvt.computed, cvt.cached), (StageStatus::Cached, 0, 6));
    assert_eq!(resumed.stage(Stage::Capture).unwrap().computed, 0);
    let track = resumed.stage(Stage::Track).unwrap();
    assert_eq!(
        (track.status, track.computed, track.cached, track.corrupt),
        (StageStatus::Partial, 2, 4, 0),
        "{track:?}"
    );
    assert_eq!(recording(&scene, &resumed), reference, "resuming changed the result");
    assert!(progress_entries(&scene).is_empty(), "the finished tracks supersede the state");

    // A damaged tracker state is not trusted: the tracking starts again from the template.
    let scene = small_scene(&dir.path().join("d"));
    run_until(&scene, Stage::Track, 3);
    let entries = progress_entries(&scene);
    assert_eq!(entries.len(), 1);
    let mut bytes = std::fs::read(&entries[0]).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(&entries[0], &bytes).unwrap();
    let resumed = run(&scene);
    let track = resumed.stage(Stage::Track).unwrap();
    assert_eq!(
        (track.status, track.computed, track.cached, track.corrupt),
        (StageStatus::Computed, 6, 0, 1),
        "{track:?}"
    );
    assert_eq!(recording(&scene, &resumed), reference, "recomputing changed the result");
}

/// The files of the tracker-state entries in the scene's cache.
fn progress_entries(scene: &Scene) -> Vec<PathBuf> {
    let dir = Path::new(scene.cache.dir.as_deref().unwrap()).join("track-progress");
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bin"))
        .collect();
    v.sort();
    v
}

#[test]
fn corrupt_cache_entries_are_detected_and_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small_scene(dir.path());
    let first = run(&scene);
    let reference = recording(&scene, &first);
    let cache = dir.path().join("cache");
    // Truncate one frame's CVT entry and flip a bit in the middle of the track entry.
    let entry = |stage: &str| -> PathBuf {
        std::fs::read_dir(cache.join(stage)).unwrap().next().unwrap().unwrap().path()
    };
    let cvt_file = entry("cvt");
    let bytes = std::fs::read(&cvt_file).unwrap();
    std::fs::write(&cvt_file, &bytes[..bytes.len() / 2]).unwrap();
    let track_file = entry("track");
    let mut bytes = std::fs::read(&track_file).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x04;
    std::fs::write(&track_file, &bytes).unwrap();
    // And the recording's entry loses its tail.
    let sim_file = entry("simulate");
    let bytes = std::fs::read(&sim_file).unwrap();
    std::fs::write(&sim_file, &bytes[..bytes.len() - 1]).unwrap();

    let again = run(&scene);
    let cvt = again.stage(Stage::Cvt).unwrap();
    assert_eq!((cvt.status, cvt.computed, cvt.corrupt), (StageStatus::Partial, 1, 1), "{cvt:?}");
    let track = again.stage(Stage::Track).unwrap();
    assert_eq!((track.status, track.corrupt), (StageStatus::Computed, 1));
    let sim = again.stage(Stage::Simulate).unwrap();
    assert_eq!((sim.status, sim.corrupt), (StageStatus::Computed, 1));
    assert_eq!(recording(&scene, &again), reference);
}

#[test]
fn bad_scene_files_name_the_key_and_line_and_keep_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let scene = small_scene(dir.path());
    run(&scene);
    let cache = dir.path().join("cache");
    let before = files_under(&cache);
    let good = toml::to_string(&scene).unwrap();
    let line_of = |text: &str, needle: &str| {
        text.lines().position(|l| l.starts_with(needle)).map(|i| i + 1).unwrap()
    };

    // Unknown key.
    let text = good.replace("[cvt]\n", "[cvt]\ncels = 300\n");
    let e = Scene::parse(&text, "bad.toml").unwrap_err();
    assert!(e.is_bad_input());
    match &e {
        PipelineError::Scene { line, key, message, .. } => {
            assert_eq!((key.as_str(), *line), ("cvt.cels", line_of(&text, "cels")), "{e}");
            assert!(message.contains("unknown field"), "{message}");
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().starts_with(&format!("bad.toml:{}: `cvt.cels`", line_of(&text, "cels"))));
    // Wrong type.
    let text = good.replace("cells = 300", "cells = \"three hundred\"");
    let e = Scene::parse(&text, "bad.toml").unwrap_err();
    assert!(
        matches!(&e, PipelineError::Scene { key, line, .. } if key == "cvt.cells" && *line == line_of(&text, "cells =")),
        "{e}"
    );
    // Missing input.
    let start = good.find("[input]").unwrap();
    let end = start + good[start..].find("\n[").unwrap() + 1;
    let text = format!("{}{}", &good[..start], &good[end..]);
    let e = Scene::parse(&text, "bad.toml").unwrap_err();
    assert!(matches!(&e, PipelineError::Scene { key, .. } if key == "input"), "{e}");
    // Frames out of range: a single frame, a reversed range, a template outside the shot.
    for (from, to, key) in [
        ("frames = \"1-6\"", "frames = \"6-1\"", "input.frames"),
        ("frames = \"1-6\"", "frames = \"4\"", "input.frames"),
        ("[tracking]\n", "[tracking]\ntemplate_frame = 99\n", "tracking.template_frame"),
    ] {
        let text = good.replace(from, to);
        assert_ne!(text, good);
        let e = Scene::parse(&text, "bad.toml").unwrap_err();
        let needle = to.lines().last().unwrap();
        assert!(
            matches!(&e, PipelineError::Scene { key: k, line, .. } if k == key && *line == line_of(&text, needle)),
            "{to}: {e}"
        );
    }
    // A chunk outside the shot is refused before anything runs.
    let options = RunOptions { frames: Some(vec![200, 201]), ..RunOptions::default() };
    let e = run_scene(&scene, &options, &mut |_| ControlFlow::Continue(())).unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    assert!(e.to_string().contains("frame 200"), "{e}");

    // Nothing cached was lost, and the good scene still runs from the cache.
    assert_eq!(files_under(&cache), before);
    let again = run(&scene);
    assert!(status(&again).iter().all(|(_, s)| *s == StageStatus::Cached), "{:#?}", again.stages);
}

#[test]
fn the_example_scene_file_is_the_demo() {
    let path = root().join("assets/demo.toml");
    let scene = Scene::read(&path).unwrap();
    assert_eq!(scene, Scene::demo("1-126", 5000, 100_000));
}
