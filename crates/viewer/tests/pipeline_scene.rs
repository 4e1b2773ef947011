//! Pipeline scene files in the viewer, on a tiny scene made in code (the pipeline's built-in
//! procedural runner, 3 frames, about 80 cells: a few seconds in the ci profile): opening one
//! runs capture, CVT and tracking with the pipeline's progress reaching the app, a cancel
//! stops it, a bad scene shows the pipeline's key and line in the panel, "Save scene" writes
//! the edited settings into the file (its other tables kept) and "Export" writes the
//! pipeline's outputs.
//!
//! The window tests FAIL without an adapter unless `TESSERA_ALLOW_NO_GPU=1`; the test of the
//! scene API needs none.
#![allow(clippy::unwrap_used)]

mod common;

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::render_state;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use tessera_effects::EffectSettings;
use tessera_effects::ErosionSettings;
use tessera_pipeline::scene::MeshesOutput;
use tessera_pipeline::{Stage, StageStatus};
use tessera_viewer::scene::{Scene, SceneSource};
use tessera_viewer::{ViewerApp, ViewerOptions, ViewerScene};

/// The tiny scene: the built-in runner, 3 frames, coarse capture and CVT, one effect, a
/// glTF as the only output; cache and outputs under `dir`.
fn tiny_scene(dir: &Path) -> tessera_pipeline::Scene {
    let mut s = tessera_pipeline::Scene::demo("1-3", 80, 4000);
    s.capture.actor.resolution = 0.04;
    s.tracking.template.patches = 4;
    s.tracking.template.surface_points = 400;
    s.tracking.observe.surface_points = 400;
    s.tracking.template_iterations = 3;
    s.cvt.optimizer.iterations = 1;
    s.run.extra_time = 0.1;
    s.effects = vec![EffectSettings::Erosion(ErosionSettings {
        start_time: 0.0,
        speed: 0.2,
        ..ErosionSettings::default()
    })];
    s.outputs.dir = dir.join("out").to_string_lossy().into_owned();
    s.outputs.usd = false;
    s.outputs.vat = false;
    s.outputs.points = false;
    s.outputs.meshes = MeshesOutput::None;
    s.cache.dir = Some(dir.join("cache").to_string_lossy().into_owned());
    s
}

/// Writes `scene` as a scene file with a comment and returns its path.
fn write_scene(dir: &Path, scene: &tessera_pipeline::Scene) -> PathBuf {
    let path = dir.join("shot.toml");
    let text = format!("# a tiny shot for the viewer's tests\n{}", toml::to_string(scene).unwrap());
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_pipeline_scene_loads_saves_and_exports_through_the_scene_api() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(dir.path(), &tiny_scene(dir.path()));
    let mut scene = Scene::open(&path).unwrap();
    assert!(matches!(scene.source, SceneSource::Pipeline(_)));
    assert!(scene.settings.effect("erosion").unwrap().enabled);
    let mut events = Vec::new();
    let start = Instant::now();
    let shot = scene
        .load_shot_with(&mut |p| {
            events.push((p.stage, p.done, p.total, p.finished.as_ref().map(|r| r.status)));
            ControlFlow::Continue(())
        })
        .unwrap();
    eprintln!("tracked the tiny scene in {:.1} s", start.elapsed().as_secs_f64());
    assert_eq!(shot.tracks.frame_count(), 3);
    assert_eq!(shot.tracks.cell_count, shot.tessellation.len());
    assert_eq!(shot.patch_of_cell.len(), shot.tessellation.len());
    assert_eq!(shot.props.len(), 1, "the demo's pendulum");
    // Every stage reported, the tracking computed, simulation and export not run.
    let finished: Vec<(Stage, StageStatus)> =
        events.iter().filter_map(|e| e.3.map(|s| (e.0, s))).collect();
    assert_eq!(
        finished,
        vec![
            (Stage::Capture, StageStatus::Computed),
            (Stage::Cvt, StageStatus::Computed),
            (Stage::Track, StageStatus::Computed),
            (Stage::Simulate, StageStatus::Skipped),
            (Stage::Export, StageStatus::Skipped),
        ]
    );
    assert!(events.iter().any(|e| e.0 == Stage::Track && e.3.is_none() && e.1 < e.2));
    // The second time, from the cache.
    let again = scene.load_shot().unwrap();
    assert_eq!(again.tracks, shot.tracks);

    // Save: heat on, erosion faster; the file keeps its comment and other tables.
    scene.settings.effect_mut("heat").unwrap().enabled = true;
    if let Some(EffectSettings::Erosion(e)) =
        scene.settings.effect_mut("erosion").map(|s| &mut s.settings)
    {
        e.speed = 0.35;
    }
    scene.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("# a tiny shot for the viewer's tests\n"), "{text}");
    let back = Scene::open(&path).unwrap();
    let before = tiny_scene(dir.path());
    let SceneSource::Pipeline(p) = &back.source else { panic!("not a pipeline scene") };
    assert_eq!(
        (&p.scene.input, &p.scene.cvt, &p.scene.outputs),
        (&before.input, &before.cvt, &before.outputs)
    );
    assert_eq!(p.scene.props, before.props);
    // The enabled effects, in the viewer's order, with their settings.
    let enabled = |s: &Scene| -> Vec<EffectSettings> {
        s.settings.effects.iter().filter(|e| e.enabled).map(|e| e.settings.clone()).collect()
    };
    assert_eq!(enabled(&back), enabled(&scene));
    let names: Vec<&str> = back.settings.effects.iter().map(|e| e.settings.name()).collect();
    assert_eq!(&names[..2], ["erosion", "heat"]);

    // Export: the pipeline's simulation and export of those settings.
    let report = back.export(&mut |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(report.stage(Stage::Track).unwrap().status, StageStatus::Cached);
    assert_eq!(report.stage(Stage::Simulate).unwrap().status, StageStatus::Computed);
    let glb = dir.path().join("out/demo.glb");
    assert!(report.outputs.contains(&glb), "{:?}", report.outputs);
    assert_eq!(&std::fs::read(&glb).unwrap()[..4], b"glTF");
    assert!(report.released > 0, "erosion at 0.35 m/s from 0 s released nothing");

    // A morph cannot go into a scene file: save and export say so, nothing is written.
    let mut morph = back.clone();
    morph.settings.effect_mut("morph").unwrap().enabled = true;
    let err = morph.save(&path).unwrap_err().to_string();
    assert!(err.contains("morph"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
}

fn harness(rs: egui_wgpu::RenderState, app: ViewerApp) -> Harness<'static, ViewerApp> {
    Harness::builder()
        .with_size(egui::Vec2::new(900.0, 800.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs.clone()))
        .build_ui_state(move |ui, app: &mut ViewerApp| app.show(ui, Some(&rs)), app)
}

/// Steps the UI until the app is idle; returns the progress events the job delivered.
fn run_until_idle(harness: &mut Harness<'_, ViewerApp>, timeout: Duration) -> usize {
    let start = Instant::now();
    let mut events = 0;
    harness.run_steps(1);
    while harness.state().is_busy() {
        assert!(start.elapsed() < timeout, "still busy after {timeout:?}");
        let s = harness.state();
        let seen = s.loading_status().or(s.export_status()).map_or(0, |j| j.events);
        events = events.max(seen);
        std::thread::sleep(Duration::from_millis(20));
        harness.run_steps(1);
    }
    // A quick job may have finished before the loop looked: its final status counts too.
    events.max(harness.state().last_job().map_or(0, |j| j.events))
}

#[test]
fn the_panel_opens_a_pipeline_scene_with_progress_saves_exports_and_cancels() {
    use egui::accesskit::Role;
    let Some(rs) = render_state() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(dir.path(), &tiny_scene(dir.path()));
    let options = ViewerOptions { autoplay: false, ..ViewerOptions::default() };
    let mut harness = harness(rs, ViewerApp::new(ViewerScene::sample(100), options));
    harness.run_steps(1);

    // Open: the pipeline's events reach the app while it runs; the UI keeps drawing.
    harness.state_mut().open_path(&path);
    let events = run_until_idle(&mut harness, Duration::from_secs(300));
    let app = harness.state();
    assert!(!app.status_is_error(), "{}", app.status());
    assert!(events > 0, "no progress event reached the app");
    let job = app.last_job().unwrap();
    let stages: Vec<Stage> = job.finished.iter().map(|r| r.stage).collect();
    assert_eq!(stages, Stage::ALL.to_vec());
    assert!(job.events >= 3 + 5, "{} events", job.events);
    // The scene's settings drive the live simulation: its erosion is on.
    let sim = app.simulation().unwrap();
    assert!(sim.settings().effect("erosion").unwrap().enabled);
    assert_eq!(sim.shot().tracks.frame_count(), 3);
    assert_eq!(sim.shot().props.len(), 1);
    let sim = harness.state_mut().simulation_mut().unwrap();
    assert!(sim.wait(Duration::from_secs(60)), "{:?}", sim.error());

    // Heat switched on in the panel, then "Save scene" writes it into the file.
    harness.get_by_role_and_label(Role::CheckBox, "heat").click();
    harness.run_steps(2);
    harness.get_by_label("Save scene").click();
    harness.run_steps(2);
    assert!(!harness.state().status_is_error(), "{}", harness.state().status());
    let saved = tessera_pipeline::Scene::read(&path).unwrap();
    let kinds: Vec<&str> = saved.effects.iter().map(|e| e.name()).collect();
    assert_eq!(kinds, ["erosion", "heat"]);
    assert_eq!(saved.outputs, tiny_scene(dir.path()).outputs);

    // "Export (pipeline)": simulation and export of these settings, with progress.
    harness.get_by_label("Export (pipeline)").click();
    let events = run_until_idle(&mut harness, Duration::from_secs(300));
    let app = harness.state();
    assert!(!app.status_is_error(), "{}", app.status());
    assert!(events > 0, "no export progress reached the app");
    let report = app.last_export().unwrap();
    assert!(report.outputs.iter().any(|f| f.ends_with("demo.glb") && f.exists()));
    assert_eq!(report.stage(Stage::Simulate).unwrap().status, StageStatus::Computed);

    // A bigger shot: "Cancel" stops it at the pipeline's next event, the panel says so, and
    // the shot on screen stays the first one.
    let other_dir = dir.path().join("bigger");
    std::fs::create_dir_all(&other_dir).unwrap();
    let mut other = tiny_scene(&other_dir);
    other.input.as_mut().unwrap().frames = "1-40".into();
    other.cvt.cells = 1500;
    other.capture.points = 20_000;
    let other_path = write_scene(&other_dir, &other);
    harness.state_mut().open_path(&other_path);
    harness.run_steps(1);
    harness.get_by_label("Cancel").click();
    run_until_idle(&mut harness, Duration::from_secs(300));
    let app = harness.state();
    assert!(app.status_is_error(), "{}", app.status());
    assert!(app.status().contains("stopped during"), "{}", app.status());
    assert_eq!(app.simulation().unwrap().shot().tracks.frame_count(), 3);
}

#[test]
fn a_bad_pipeline_scene_shows_the_key_and_line_in_the_panel() {
    let Some(rs) = render_state() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[input]\nsource = \"builtin:runner\"\n\n[cvt]\ncels = 10\n").unwrap();
    let mut harness =
        harness(rs, ViewerApp::new(ViewerScene::sample(100), ViewerOptions::default()));
    harness.run_steps(1);
    harness.state_mut().open_path(&path);
    run_until_idle(&mut harness, Duration::from_secs(30));
    let app = harness.state();
    assert!(app.status_is_error());
    let status = app.status().to_owned();
    assert!(status.contains(":5:") && status.contains("cvt.cels"), "{status}");
    // It is on screen, and the fixed scene is still shown.
    harness.get_by_label_contains("cvt.cels");
    assert!(harness.state().simulation().is_none());
}

/// The tiny scene morphing into the built-in jumper: every cell within the shot.
fn tiny_morph_scene(dir: &Path) -> tessera_pipeline::Scene {
    let mut s = tiny_scene(dir);
    s.props.clear();
    s.effects = vec![EffectSettings::Morph(tessera_effects::MorphSettings {
        start_time: 0.0,
        spread: 0.03,
        duration: 0.04,
        target_offset: tessera_core::glam::Vec3::new(0.0, 0.0, 1.0),
        ..Default::default()
    })];
    s.target = Some(tessera_pipeline::scene::TargetSection {
        source: Some("builtin:jumper".into()),
        ..Default::default()
    });
    s
}

/// The silhouette (non-background pixels) of an image.
fn silhouette(img: &image::RgbaImage, background: [u8; 4]) -> Vec<bool> {
    img.pixels().map(|p| p.0 != background).collect()
}

#[test]
fn a_morph_scene_shows_the_cells_becoming_the_target_performance() {
    use tessera_viewer::renderer::{
        AdapterPreference, AdapterSettings, Camera, Frame, GpuContext, RenderSettings, Renderer,
    };
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(dir.path(), &tiny_morph_scene(dir.path()));
    let scene = Scene::open(&path).unwrap();
    assert!(scene.settings.effect("morph").unwrap().enabled);
    let shot = scene.load_shot().unwrap();
    let (target, target_tracks) = shot.morph_target.clone().expect("the target performance");
    assert_eq!(target_tracks.frame_count(), 3);
    let frames = tessera_viewer::live::run_to_end(&shot, &scene.settings, |_, _| {}).unwrap();
    let (first, last) = (&frames[0], frames.last().unwrap());
    // The shapes: none at the start, every body's at the end (equal counts, one each).
    assert!(first.shapes.is_empty(), "{} shapes before the morph", first.shapes.len());
    assert_eq!(last.shapes.len(), last.poses.len());
    assert_eq!(target.len(), shot.tessellation.len());

    // Headless image: the last frame draws the target performance, cell for cell, where the
    // target's tracks put it (moved by the offset).
    let Ok(gpu) = GpuContext::new(&AdapterSettings { preference: AdapterPreference::PreferCpu })
    else {
        assert!(
            tessera_viewer::renderer::gpu::no_gpu_allowed(),
            "no adapter for the image check (TESSERA_ALLOW_NO_GPU=1 skips it)"
        );
        return;
    };
    let settings = RenderSettings {
        ground: false,
        shadows: false,
        background: [10, 200, 30, 255],
        ..RenderSettings::default()
    };
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut source_r = Renderer::new(&gpu.device, &gpu.queue, format).unwrap();
    source_r.set_tessellation(&shot.tessellation).unwrap();
    source_r.settings = settings;
    let mut target_r = Renderer::new(&gpu.device, &gpu.queue, format).unwrap();
    target_r.set_tessellation(&target).unwrap();
    target_r.settings = settings;
    let motion = tessera_sim::AcquiredMotion::new(&target_tracks, target.len()).unwrap();
    let offset = tessera_core::glam::Vec3::new(0.0, 0.0, 1.0);
    let target_poses: Vec<tessera_core::RigidPose> = (0..target.len())
        .map(|c| {
            let q = motion.pose_at(c, last.time);
            tessera_core::RigidPose::new(q.translation + offset, q.rotation)
        })
        .collect();
    let target_frame = Frame { poses: &target_poses, ..Frame::default() };
    let camera = Camera::frame_bounds(&target_r.scene_bounds(&target_frame).unwrap());
    let (w, h) = (320, 240);
    let want = target_r.render_to_image(&target_frame, &camera, w, h).unwrap();
    fn frame_of(f: &tessera_viewer::live::LiveFrame) -> Frame<'_> {
        Frame {
            poses: &f.poses,
            body_cell: &f.body_cell,
            states: &f.states,
            shapes: &f.shapes,
            ..Frame::default()
        }
    }
    let got = source_r.render_to_image(&frame_of(last), &camera, w, h).unwrap();
    let start = source_r.render_to_image(&frame_of(first), &camera, w, h).unwrap();
    let (sw, sg, ss) = (
        silhouette(&want, settings.background),
        silhouette(&got, settings.background),
        silhouette(&start, settings.background),
    );
    let area = sw.iter().filter(|&&p| p).count();
    let differ = |a: &[bool], b: &[bool]| a.iter().zip(b).filter(|(x, y)| x != y).count();
    let (end_diff, start_diff) = (differ(&sw, &sg), differ(&sw, &ss));
    eprintln!(
        "the target covers {area} pixels; the morph's last frame differs in {end_diff}, its \
         first in {start_diff}"
    );
    assert!(area > 1000, "{area}");
    assert!(end_diff * 50 <= area, "the last frame is not the target: {end_diff} of {area}");
    assert!(start_diff > area / 2, "the first frame already looks like the target");
}

#[test]
fn the_panel_previews_a_morph_scene_live() {
    use egui::accesskit::Role;
    let Some(rs) = render_state() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = write_scene(dir.path(), &tiny_morph_scene(dir.path()));
    let scene = Scene::open(&path).unwrap();
    let shot = scene.load_shot().unwrap();
    let options = ViewerOptions { autoplay: false, ..ViewerOptions::default() };
    let app = ViewerApp::live(scene, shot, options).unwrap();
    let mut harness = harness(rs, app);
    harness.run_steps(2);
    // The morph is on, with its window and matching in the panel.
    harness.get_by_label("morph settings").click();
    harness.run_steps(2);
    harness.get_by_role_and_label(Role::Slider, "spread");
    harness.get_by_label("matching");
    let sim = harness.state_mut().simulation_mut().unwrap();
    assert!(sim.wait(Duration::from_secs(120)), "{:?}", sim.error());
    let sim = harness.state().simulation().unwrap();
    assert!(sim.settings().effect("morph").unwrap().enabled);
    let last = sim.frame(sim.frame_count() - 1).unwrap();
    assert_eq!(last.shapes.len(), last.poses.len(), "every cell has its target's shape");
    // The shown frame changes with the playhead: the first and the last differ on screen.
    harness.get_by_role_and_label(Role::Slider, "frame").set_value_accesskit(0.0);
    harness.run_steps(2);
    let at_start = harness.render().unwrap();
    let end = (harness.state().simulation().unwrap().frame_count() - 1) as f64;
    harness.get_by_role_and_label(Role::Slider, "frame").set_value_accesskit(end);
    harness.run_steps(2);
    let at_end = harness.render().unwrap();
    let differing = at_start.pixels().zip(at_end.pixels()).filter(|(a, b)| a.0 != b.0).count();
    eprintln!("{differing} pixels differ between the morph's first and last frames");
    assert!(differing > 500, "{differing}");
}
