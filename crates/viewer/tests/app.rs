//! The window app driven headlessly by egui_kittest on a wgpu adapter (lavapipe on CI): the
//! renderer's image reaches the screen through egui-wgpu, and the panel's controls act on it.
//!
//! Like the renderer tests, these FAIL without an adapter unless `TESSERA_ALLOW_NO_GPU=1`.
#![allow(clippy::unwrap_used)]

mod common;

use common::render_state;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use tessera_viewer::{ViewerApp, ViewerOptions, ViewerScene};

/// Pixels right of `x0` whose channels spread by more than 60: the patch colours, not the
/// greys of the ground or the blue-grey background.
fn saturated(img: &image::RgbaImage, x0: u32) -> usize {
    img.enumerate_pixels()
        .filter(|(x, _, p)| {
            let [r, g, b, _] = p.0;
            *x >= x0 && r.max(g).max(b) - r.min(g).min(b) > 60
        })
        .count()
}

#[test]
fn the_view_shows_the_renderers_image_and_the_panel_acts_on_it() {
    let Some(rs) = render_state() else { return };
    let app = ViewerApp::new(ViewerScene::sample(400), ViewerOptions::default());
    let mut harness = Harness::builder()
        .with_size(egui::Vec2::new(640.0, 400.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs.clone()))
        .build_ui_state(move |ui, app: &mut ViewerApp| app.show(ui, Some(&rs)), app);
    harness.run_steps(2);
    let image = harness.render().unwrap();
    // The control panel is on the left; the view fills the rest.
    let coloured = saturated(&image, 320);
    if std::env::var_os("TESSERA_KEEP_IMAGES").is_some() {
        let path = std::env::temp_dir().join("tessera-viewer-app.png");
        tessera_viewer::renderer::save_png(&image, &path).unwrap();
        eprintln!("saved {}", path.display());
    }
    eprintln!("{coloured} patch-coloured pixels on screen");
    assert!(coloured > 300, "the figure is not on screen ({coloured} coloured pixels)");
    // The window shows the renderer's image itself, pixel for pixel (the copy into egui's
    // render pass loads each texel once; an sRGB window format would decode and re-encode
    // it). The harness keeps a margin around the app: the view lies within 16 pixels of the
    // bottom right corner.
    let view = harness.state().view_image().unwrap();
    assert!(view.width() > 250 && view.height() > 350, "{}x{}", view.width(), view.height());
    let off_by = |x0: u32, y0: u32| {
        let mut off_by = [0usize; 3];
        for (x, y, p) in view.enumerate_pixels() {
            let q = image.get_pixel(x0 + x, y0 + y).0;
            let d = (0..3).map(|k| p.0[k].abs_diff(q[k])).max().unwrap_or(0) as usize;
            off_by[d.min(2)] += 1;
        }
        off_by
    };
    let (right, bottom) = (image.width() - view.width(), image.height() - view.height());
    let (x0, y0, counts) = (right.saturating_sub(16)..=right)
        .flat_map(|x| (bottom.saturating_sub(16)..=bottom).map(move |y| (x, y)))
        .map(|(x, y)| (x, y, off_by(x, y)))
        .max_by_key(|(_, _, c)| c[0])
        .unwrap();
    eprintln!(
        "view {}x{} at ({x0}, {y0}) on screen: {counts:?} pixels off by 0, 1, more",
        view.width(),
        view.height()
    );
    assert_eq!(counts[2], 0, "pixels of the view differ on screen");
    assert!(counts[1] * 100 <= counts[0], "{counts:?}");
    // The bottom right of the view is ground; switched off, it becomes background.
    let corner = |img: &image::RgbaImage| img.get_pixel(img.width() - 20, img.height() - 20).0;
    let ground = corner(&image);
    harness.get_by_label("ground").click();
    harness.run_steps(2);
    let image = harness.render().unwrap();
    let background = tessera_viewer::renderer::RenderSettings::default().background;
    assert_ne!(ground, background);
    assert_eq!(corner(&image), background, "ground still drawn after unticking it");
}

/// A live app on a small built-in runner, paused, in a harness on the test adapter.
fn live_harness(rs: egui_wgpu::RenderState) -> Harness<'static, ViewerApp> {
    use tessera_viewer::live::BuiltinSettings;
    use tessera_viewer::scene::{Scene, SceneSource};
    let scene = Scene {
        source: SceneSource::Builtin(BuiltinSettings {
            cells: 300,
            duration: 0.6,
            pendulum: false,
        }),
        ..Scene::default()
    };
    let shot = scene.load_shot().unwrap();
    let options = ViewerOptions { autoplay: false, ..ViewerOptions::default() };
    let app = ViewerApp::live(scene, shot, options).unwrap();
    Harness::builder()
        .with_size(egui::Vec2::new(900.0, 700.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs.clone()))
        .build_ui_state(move |ui, app: &mut ViewerApp| app.show(ui, Some(&rs)), app)
}

fn wait_for_simulation(harness: &mut Harness<'_, ViewerApp>) {
    let sim = harness.state_mut().simulation_mut().unwrap();
    assert!(sim.wait(std::time::Duration::from_secs(120)), "{:?}", sim.error());
}

#[test]
fn toggling_an_effect_and_moving_a_slider_change_the_simulation() {
    use egui::accesskit::Role;
    use tessera_effects::EffectSettings;
    let Some(rs) = render_state() else { return };
    let mut harness = live_harness(rs);
    harness.run_steps(2);
    let first = harness.state().simulation().unwrap().generation();
    assert!(!harness.state().simulation().unwrap().settings().effect("erosion").unwrap().enabled);

    harness.get_by_role_and_label(Role::CheckBox, "erosion").click();
    harness.run_steps(2);
    let sim = harness.state().simulation().unwrap();
    assert!(
        sim.settings().effect("erosion").unwrap().enabled,
        "the toggle did not reach the simulation"
    );
    assert_eq!(sim.generation(), first + 1, "one toggle, one restart");

    harness.get_by_label("erosion settings").click();
    harness.run_steps(2);
    harness.get_by_role_and_label(Role::Slider, "speed").set_value_accesskit(0.4);
    harness.run_steps(2);
    let sim = harness.state().simulation().unwrap();
    let EffectSettings::Erosion(e) = &sim.settings().effect("erosion").unwrap().settings else {
        panic!("the erosion slot holds another effect");
    };
    assert_eq!(e.speed, 0.4, "the slider did not reach the simulation");
    assert_eq!(sim.generation(), first + 2);

    // The run with erosion releases cells: the frames streamed show it.
    wait_for_simulation(&mut harness);
    let sim = harness.state().simulation().unwrap();
    let last = sim.frame(sim.frame_count() - 1).unwrap();
    let released =
        last.states.iter().filter(|s| !s.contains(tessera_core::CellState::ATTACHED)).count();
    assert!(released > 0, "erosion on, yet no cell released");
    // A restart never blocked a UI frame for long (300 cells; the bench measures 5000).
    let worst = harness.state().stats().max_ui_ms_since_restart;
    eprintln!("longest UI frame since the restart: {worst:.1} ms");
    assert!(worst < 100.0, "a UI frame took {worst} ms during a restart");
}

#[test]
fn the_timeline_scrubs_plays_and_shows_the_chosen_frame() {
    use egui::accesskit::Role;
    let Some(rs) = render_state() else { return };
    let mut harness = live_harness(rs);
    harness.run_steps(2);
    wait_for_simulation(&mut harness);
    harness.get_by_role_and_label(Role::Slider, "frame").set_value_accesskit(7.0);
    harness.run_steps(2);
    assert_eq!(harness.state().timeline().frame, 7);
    assert_eq!(harness.state().shown_frame(), Some(7));
    let image_at_7 = harness.render().unwrap();
    harness.get_by_role_and_label(Role::Slider, "frame").set_value_accesskit(0.0);
    harness.run_steps(2);
    assert_eq!(harness.state().shown_frame(), Some(0));
    let image_at_0 = harness.render().unwrap();
    // The runner moved between the two frames: the view differs.
    let differing =
        image_at_0.pixels().zip(image_at_7.pixels()).filter(|(a, b)| a.0 != b.0).count();
    assert!(differing > 500, "frames 0 and 7 look the same ({differing} pixels differ)");

    assert!(!harness.state().timeline().playing);
    harness.get_by_label("Play").click();
    harness.run_steps(1);
    assert!(harness.state().timeline().playing);
    // Played in real time: after 0.3 s (9 frames at 30 fps) the playhead has moved on.
    std::thread::sleep(std::time::Duration::from_millis(300));
    harness.run_steps(2);
    assert!(harness.state().timeline().frame > 0, "playback did not advance");
    harness.get_by_label("Pause").click();
    harness.run_steps(1);
    assert!(!harness.state().timeline().playing);
}
