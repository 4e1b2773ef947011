//! The window: an eframe app around the renderer, the live simulation and the panels.
//!
//! Layout: a control column on the left (scene, effects, simulation, view, stats), the
//! timeline along the bottom (play / pause, loop, speed, the frame slider, frame counter and
//! fps), and the 3D view filling the rest. The renderer draws into an offscreen texture on
//! eframe's own wgpu device, which egui's paint callback copies into the window texel for
//! texel ([`crate::view_blit`]: cheaper on a CPU adapter than egui's blended image). Drag to orbit, right or middle drag (or shift-drag) to pan, scroll to zoom,
//! double-click or "Reset view" to frame the scene again; "follow" keeps a running performer
//! in view.
//!
//! Editing an effect or simulation setting restarts the live simulation
//! ([`crate::live::LiveSim`]) from the frame on screen, without waiting for it: the view keeps
//! showing the last frame simulated at or before the playhead until the new run reaches it.
//! Playback holds at the last simulated frame while the simulation catches up.
//!
//! [`ViewerApp::new`] shows a fixed [`ViewerScene`] (no simulation); [`ViewerApp::live`]
//! simulates a loaded [`Scene`]; [`ViewerApp::opening`] loads one on a helper thread first.
//!
//! Opening a scene (the "Open" button, or [`ViewerApp::open_path`]) never blocks the window:
//! the scene is read and its shot loaded on a [`crate::pipeline::PipelineJob`] thread. For a
//! pipeline scene that runs the capture, CVT and tracking stages (cached), and the scene panel
//! shows the pipeline's progress events (stage, done of total, the latest message, every
//! finished stage's report) with a "Cancel" button; errors (a pipeline scene's name the key
//! and line) appear in the panel in red. "Export" runs the pipeline's simulation and export of
//! the edited settings the same way; "Save scene" writes them back into the scene file.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use eframe::egui;
use tessera_core::glam::{Quat, Vec3};
use tessera_core::{CellState, RigidPose, Tessellation};

use crate::ViewerError;
use crate::headless::{FollowCamera, FrameScratch, performer_centre};
use crate::live::{LiveFrame, LiveSettings, LiveSim, Shot};
use crate::pipeline::{JobKind, JobStatus, PipelineJob};
use crate::renderer::{
    Camera, ColorInputs, ColorMode, ColorSettings, Frame, OffscreenTarget, Prop, PropShape,
    RenderSettings, Renderer, body_colors, read_texture_rgba, save_png,
};
use crate::scene::{Scene, SceneSource};
use crate::view_blit::ViewBlit;
use crate::window_times::WindowTimes;
use tessera_core::settings::{SettingVisitor, Walk};

/// What the viewer shows: a tessellation and one frame of per-body data.
#[derive(Debug, Clone, Default)]
pub struct ViewerScene {
    /// The template cells.
    pub tessellation: Tessellation,
    /// Pose of each body; empty shows every cell at rest (body `b` = cell `b`).
    pub poses: Vec<RigidPose>,
    /// State of each body; empty means attached and visible.
    pub states: Vec<CellState>,
    /// Tracking patch of each cell (colour mode "patch"); may be empty.
    pub patch_of_cell: Vec<u32>,
    /// Temperature of each body (colour mode "temperature"); may be empty.
    pub temperature: Vec<f32>,
    /// Tracking error of each cell, metres (colour mode "tracking error"); may be empty.
    pub tracking_error: Vec<f32>,
    /// Point overlay, world metres.
    pub points: Vec<Vec3>,
    /// Props.
    pub props: Vec<Prop>,
}

impl ViewerScene {
    /// The stand-in scene: [`crate::sample::figure_tessellation`] with `cells` cells, patches
    /// from a coarse grid, the cells of the right arm released and pushed outwards, a
    /// temperature rising along the left arm, and a pendulum bob beside the figure.
    pub fn sample(cells: usize) -> ViewerScene {
        let tessellation = crate::sample::figure_tessellation(cells);
        let n = tessellation.len();
        let mut poses = vec![RigidPose::IDENTITY; n];
        let mut states = vec![CellState::ATTACHED; n];
        let mut patch_of_cell = Vec::with_capacity(n);
        let mut temperature = Vec::with_capacity(n);
        for (c, site) in tessellation.sites.iter().enumerate() {
            let s = site.as_vec3();
            let g = (s / 0.15).floor().as_ivec3();
            patch_of_cell.push(((g.x + 8) + 16 * (g.y + 1) + 256 * (g.z + 8)) as u32);
            temperature.push((-s.x).max(0.0) * (1.5 - (s.y - 1.1).abs()));
            if s.x > 0.2 {
                // Turned about its own centroid and pushed away from the body: poses act on
                // rest-frame coordinates, so the turn needs the matching translation.
                let away = Vec3::new(s.x - 0.2, 0.0, s.z).normalize_or(Vec3::X);
                let turn = Quat::from_rotation_z(0.4 * (c % 5) as f32);
                let centroid = tessellation.centroids[c].as_vec3();
                poses[c] =
                    RigidPose::new(centroid + away * 0.12 - Vec3::Y * 0.05 - turn * centroid, turn);
                states[c] = CellState::default();
            }
        }
        let tracking_error =
            tessellation.depth.iter().map(|&d| (0.01 / (d + 0.02)) as f32).collect();
        let props = vec![
            Prop {
                shape: PropShape::Sphere { radius: 0.18 },
                pose: RigidPose::from_translation(Vec3::new(0.8, 1.1, 0.2)),
                color: [90, 90, 100, 255],
            },
            Prop {
                shape: PropShape::Box { half_extents: Vec3::new(0.01, 0.5, 0.01) },
                pose: RigidPose::from_translation(Vec3::new(0.8, 1.78, 0.2)),
                color: [70, 70, 80, 255],
            },
        ];
        ViewerScene {
            tessellation,
            poses,
            states,
            patch_of_cell,
            temperature,
            tracking_error,
            points: Vec::new(),
            props,
        }
    }
}

/// How the window opens.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerOptions {
    /// Window title. Default "tessera".
    pub title: String,
    /// Inner size of the window, logical points. Default 1280 x 800.
    pub window_size: [f32; 2],
    /// Save the 3D view as PNG after this many frames and close the window: for smoke runs
    /// under a virtual display. Default `None`.
    pub screenshot_and_exit: Option<(u32, PathBuf)>,
    /// Start with the demonstration animation on (a wave through the cells of a fixed scene,
    /// redrawn every frame). Default false.
    pub animate: bool,
    /// Start playing at once (live scenes). Default true.
    pub autoplay: bool,
    /// Measure the window's frame times for this many seconds once the scene plays (after
    /// 30 frames drawn), write the report ([`crate::window_times::WindowTimes::report`]) to
    /// the file and close the window. Default `None`.
    pub measure: Option<(f64, PathBuf)>,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        ViewerOptions {
            title: "tessera".to_owned(),
            window_size: [1280.0, 800.0],
            screenshot_and_exit: None,
            animate: false,
            autoplay: true,
            measure: None,
        }
    }
}

fn native_options(options: &ViewerOptions) -> eframe::NativeOptions {
    eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(options.window_size)
            .with_title(&options.title),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    }
}

/// Opens the viewer window on a fixed `scene` and returns when it is closed.
///
/// # Errors
/// [`ViewerError::Window`] when no window or wgpu surface can be created (no display, no
/// adapter).
pub fn run_viewer(scene: ViewerScene, options: ViewerOptions) -> Result<(), ViewerError> {
    let title = options.title.clone();
    let native = native_options(&options);
    eframe::run_native(
        &title,
        native,
        Box::new(move |_cc| Ok(Box::new(ViewerApp::new(scene, options)))),
    )
    .map_err(|e| ViewerError::Window { reason: e.to_string() })
}

/// Opens the viewer window on `scene`, simulating it live, and returns when it is closed.
///
/// # Errors
/// The scene's loading errors, and [`ViewerError::Window`] when no window or wgpu surface
/// can be created.
pub fn run_live_viewer(scene: Scene, options: ViewerOptions) -> Result<(), ViewerError> {
    // A pipeline scene may take minutes to track the first time: the window opens at once
    // and shows the pipeline's progress.
    let app = if matches!(scene.source, SceneSource::Pipeline(_)) {
        ViewerApp::opening(scene, options)
    } else {
        let shot = scene.load_shot()?;
        ViewerApp::live(scene, shot, options)?
    };
    let title = app.options.title.clone();
    let native = native_options(&app.options);
    eframe::run_native(&title, native, Box::new(move |_cc| Ok(Box::new(app))))
        .map_err(|e| ViewerError::Window { reason: e.to_string() })
}

/// The GPU side of the app, made on the first frame from eframe's device.
struct Gpu {
    renderer: Renderer,
    target: OffscreenTarget,
    /// The copy of the target into the window (see [`ViewBlit`]).
    blit: ViewBlit,
}

/// The playhead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    /// The frame shown (0-based).
    pub frame: usize,
    /// Whether it plays.
    pub playing: bool,
    /// Whether it starts again at the end.
    pub looping: bool,
    /// Playback speed, a multiple of real time (0.05 to 4).
    pub speed: f32,
    /// Seconds played since the current frame was reached.
    clock: f64,
}

impl Default for Timeline {
    fn default() -> Self {
        Timeline { frame: 0, playing: false, looping: true, speed: 1.0, clock: 0.0 }
    }
}

impl Timeline {
    /// Advances by `dt` seconds of wall time over frames `interval` seconds apart, holding at
    /// `ready` (the last simulated frame) and wrapping (or stopping) at `count`.
    fn advance(&mut self, dt: f64, interval: f64, count: usize, ready: usize) {
        if !self.playing || count == 0 || interval <= 0.0 {
            return;
        }
        self.clock += dt.clamp(0.0, 0.25) * f64::from(self.speed);
        while self.clock >= interval {
            if self.frame + 1 >= count {
                if self.looping {
                    self.frame = 0;
                } else {
                    self.playing = false;
                    self.clock = 0.0;
                    return;
                }
            } else if self.frame + 1 > ready {
                // Wait for the simulation.
                self.clock = 0.0;
                return;
            } else {
                self.frame += 1;
            }
            self.clock -= interval;
        }
    }
}

/// Figures the stats panel shows.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ViewerStats {
    /// Template cells.
    pub cells: usize,
    /// Bodies of the frame shown (cells and copies).
    pub bodies: usize,
    /// Physics time per step of the frame shown, milliseconds.
    pub physics_ms: f64,
    /// Effects' time per step of the frame shown, milliseconds.
    pub effects_ms: f64,
    /// CPU time of the last render call (encoding and upload), milliseconds.
    pub render_ms: f32,
    /// CPU time of the last whole UI frame (panels, simulation polling, render call),
    /// milliseconds.
    pub ui_ms: f32,
    /// The longest UI frame since the last restart of the simulation, milliseconds.
    pub max_ui_ms_since_restart: f32,
    /// Frames per second of the window (egui's smoothed frame time).
    pub fps: f32,
    /// Timeline frames simulated.
    pub frames_ready: usize,
    /// Timeline frames.
    pub frame_count: usize,
}

/// A shot being simulated, with the settings being edited.
struct LiveState {
    scene: Scene,
    sim: LiveSim,
    /// The settings the panels edit; a difference from the simulation's restarts it.
    edited: LiveSettings,
    scratch: FrameScratch,
    /// Shown before the first frame is simulated: every cell on its first tracked pose.
    rest: LiveFrame,
    uploaded: bool,
}

impl LiveState {
    fn new(scene: Scene, shot: Shot) -> Result<LiveState, ViewerError> {
        let shot = Arc::new(shot);
        let n = shot.tessellation.len();
        let rest = LiveFrame {
            poses: shot.tracks.frame(0).map_or_else(|| vec![RigidPose::IDENTITY; n], <[_]>::to_vec),
            states: vec![CellState::ATTACHED; n],
            body_cell: (0..n as u32).collect(),
            prop_poses: shot.props.iter().map(|p| p.start_pose()).collect(),
            ..LiveFrame::default()
        };
        let edited = scene.settings.clone();
        let sim = LiveSim::new(shot, edited.clone())?;
        Ok(LiveState {
            scene,
            sim,
            edited,
            scratch: FrameScratch::default(),
            rest,
            uploaded: false,
        })
    }
}

/// What the app shows.
enum Content {
    /// Nothing yet (a scene is being opened).
    Empty,
    Fixed(Box<ViewerScene>),
    Live(Box<LiveState>),
}

/// A scene being loaded on a helper thread.
type Loading = PipelineJob<(Scene, Shot)>;

/// The viewer app. See the [module docs](self).
pub struct ViewerApp {
    content: Content,
    options: ViewerOptions,
    gpu: Option<Gpu>,
    /// Whether the window is cleared to the panels' colour (eframe, see
    /// [`eframe::App::clear_color`]): the panels then leave their background unpainted.
    panels_on_clear: bool,
    /// Set when the GPU side failed; shown instead of the view.
    error: Option<String>,
    /// Whether [`ViewerApp::status`] reports a failure (shown in red).
    status_is_error: bool,
    /// The pipeline's export of the edited settings, while it runs.
    exporting: Option<PipelineJob<tessera_pipeline::RunReport>>,
    /// What the last opening or export reported, kept for the panel once it ended.
    last_job: Option<JobStatus>,
    /// The report of the last export that finished.
    last_export: Option<tessera_pipeline::RunReport>,
    camera: Camera,
    follow: bool,
    follower: FollowCamera,
    /// Whether the camera still has to be framed on the scene.
    needs_framing: bool,
    color_mode: ColorMode,
    color_settings: ColorSettings,
    colors: Vec<[u8; 4]>,
    /// Last colour error (a mode without data), shown in the panel.
    color_error: Option<String>,
    colors_dirty: bool,
    animate: bool,
    started: Instant,
    animated_poses: Vec<RigidPose>,
    frames: u32,
    timeline: Timeline,
    last_frame_start: Option<Instant>,
    stats: ViewerStats,
    /// The render settings to give the renderer once it exists.
    pending_render_settings: Option<RenderSettings>,
    status: String,
    builtin: crate::live::BuiltinSettings,
    open_path: String,
    save_path: String,
    screenshot_path: String,
    loading: Option<Loading>,
    last_restart: Option<Instant>,
    window_times: WindowTimes,
    /// The 3D view's size in pixels, for the measurement's report.
    view_px: [u32; 2],
}

/// Frames the simulation may run ahead of the playhead while playing (1.5 s at the default
/// 30 recorded frames per second).
const PACE_LEAD_FRAMES: usize = 45;

/// Seconds between restarts while a setting is being dragged.
const DRAG_RESTART_S: f64 = 0.3;

impl ViewerApp {
    fn with_content(content: Content, options: ViewerOptions) -> ViewerApp {
        let animate = options.animate;
        let playing = options.autoplay;
        let save_path = match &content {
            Content::Live(l) => {
                l.scene.path.as_ref().map_or("scene.toml".into(), |p| p.display().to_string())
            }
            Content::Fixed(_) | Content::Empty => "scene.toml".into(),
        };
        ViewerApp {
            content,
            options,
            gpu: None,
            panels_on_clear: false,
            error: None,
            status_is_error: false,
            exporting: None,
            last_job: None,
            last_export: None,
            camera: Camera::default(),
            follow: true,
            follower: FollowCamera::default(),
            needs_framing: true,
            color_mode: ColorMode::Patch,
            color_settings: ColorSettings::default(),
            colors: Vec::new(),
            color_error: None,
            colors_dirty: true,
            animate,
            started: Instant::now(),
            animated_poses: Vec::new(),
            frames: 0,
            timeline: Timeline { playing, ..Timeline::default() },
            last_frame_start: None,
            stats: ViewerStats::default(),
            pending_render_settings: None,
            status: String::new(),
            builtin: crate::live::BuiltinSettings::default(),
            open_path: String::new(),
            save_path,
            screenshot_path: "tessera-####.png".into(),
            loading: None,
            last_restart: None,
            window_times: WindowTimes::default(),
            view_px: [0, 0],
        }
    }

    /// An app showing the fixed `scene` (no simulation, no timeline).
    pub fn new(scene: ViewerScene, options: ViewerOptions) -> ViewerApp {
        ViewerApp::with_content(Content::Fixed(Box::new(scene)), options)
    }

    /// An app that opens `scene` on a helper thread (for a pipeline scene: its capture, CVT
    /// and tracking, with progress in the scene panel) and then simulates it live.
    pub fn opening(scene: Scene, options: ViewerOptions) -> ViewerApp {
        let mut app = ViewerApp::with_content(Content::Empty, options);
        if let Some(p) = &scene.path {
            app.open_path = p.display().to_string();
            app.save_path = p.display().to_string();
        }
        app.start_loading(move |progress| {
            let shot = scene.load_shot_with(progress)?;
            Ok((scene, shot))
        });
        app
    }

    /// Starts opening `path` (a pipeline or viewer scene file, a track file, a folder) on a
    /// helper thread, as the "Open" button does; the current content stays on screen until
    /// it is loaded.
    pub fn open_path(&mut self, path: &std::path::Path) {
        self.open_path = path.display().to_string();
        let path = path.to_owned();
        self.start_loading(move |progress| {
            let scene = Scene::open(&path)?;
            let shot = scene.load_shot_with(progress)?;
            Ok((scene, shot))
        });
    }

    /// Starts the pipeline's simulation and export of the edited settings of a pipeline
    /// scene on a helper thread, as the "Export" button does.
    pub fn start_export(&mut self) {
        if self.exporting.is_some() {
            return;
        }
        let Some(scene) = self.scene() else {
            self.set_error("nothing to export: open a pipeline scene first".into());
            return;
        };
        match PipelineJob::spawn(JobKind::Export, move |progress| scene.export(progress)) {
            Ok(job) => self.exporting = Some(job),
            Err(e) => self.set_error(format!("export failed: {e}")),
        }
    }

    /// Saves the scene (source, edited settings) to `path`, as "Save scene" does: a
    /// pipeline scene keeps its other tables. Sets the status line.
    pub fn save_scene(&mut self, path: &std::path::Path) {
        match self.scene().map(|s| s.save(path)) {
            Some(Ok(())) => self.set_status(format!("saved {}", path.display())),
            Some(Err(e)) => self.set_error(format!("save failed: {e}")),
            None => self.set_error("a fixed scene has no settings to save".into()),
        }
    }

    /// The status line (the last thing opened, saved or exported, or what failed).
    pub fn status(&self) -> &str {
        &self.status
    }

    /// Whether the status line reports a failure.
    pub fn status_is_error(&self) -> bool {
        self.status_is_error
    }

    /// What the scene being opened has reported (its pipeline progress), while it loads.
    pub fn loading_status(&self) -> Option<&JobStatus> {
        self.loading.as_ref().map(PipelineJob::status)
    }

    /// What the running export has reported.
    pub fn export_status(&self) -> Option<&JobStatus> {
        self.exporting.as_ref().map(PipelineJob::status)
    }

    /// What the last opening or export that ended reported.
    pub fn last_job(&self) -> Option<&JobStatus> {
        self.last_job.as_ref()
    }

    /// The pipeline's report of the last export that finished.
    pub fn last_export(&self) -> Option<&tessera_pipeline::RunReport> {
        self.last_export.as_ref()
    }

    /// Whether a scene is being opened or an export runs.
    pub fn is_busy(&self) -> bool {
        self.loading.is_some() || self.exporting.is_some()
    }

    fn set_status(&mut self, text: String) {
        self.status = text;
        self.status_is_error = false;
    }

    fn set_error(&mut self, text: String) {
        self.status = text;
        self.status_is_error = true;
    }

    /// An app simulating `shot` (loaded from `scene`) live with the scene's settings.
    ///
    /// # Errors
    /// [`ViewerError::Window`] when the simulation thread cannot start.
    pub fn live(
        scene: Scene,
        shot: Shot,
        options: ViewerOptions,
    ) -> Result<ViewerApp, ViewerError> {
        let builtin = match &scene.source {
            SceneSource::Builtin(b) => Some(*b),
            SceneSource::Files { .. } | SceneSource::Pipeline(_) => None,
        };
        let mut app =
            ViewerApp::with_content(Content::Live(Box::new(LiveState::new(scene, shot)?)), options);
        if let Some(b) = builtin {
            app.builtin = b;
        }
        Ok(app)
    }

    /// The live simulation, for a live scene.
    pub fn simulation(&self) -> Option<&LiveSim> {
        match &self.content {
            Content::Live(l) => Some(&l.sim),
            Content::Fixed(_) | Content::Empty => None,
        }
    }

    /// The simulation, to wait on in tests and tools.
    pub fn simulation_mut(&mut self) -> Option<&mut LiveSim> {
        match &mut self.content {
            Content::Live(l) => Some(&mut l.sim),
            Content::Fixed(_) | Content::Empty => None,
        }
    }

    /// The settings the panels hold (the simulation takes them at the next frame).
    pub fn edited_settings(&self) -> Option<&LiveSettings> {
        match &self.content {
            Content::Live(l) => Some(&l.edited),
            Content::Fixed(_) | Content::Empty => None,
        }
    }

    /// The scene (source, settings as edited, file) of a live app, as "Save scene" writes it.
    pub fn scene(&self) -> Option<Scene> {
        match &self.content {
            Content::Live(l) => Some(Scene { settings: l.edited.clone(), ..l.scene.clone() }),
            Content::Fixed(_) | Content::Empty => None,
        }
    }

    /// The playhead.
    pub fn timeline(&self) -> &Timeline {
        &self.timeline
    }

    /// The playhead, to move.
    pub fn timeline_mut(&mut self) -> &mut Timeline {
        &mut self.timeline
    }

    /// The stats panel's figures.
    pub fn stats(&self) -> ViewerStats {
        self.stats
    }

    /// The colour mode.
    pub fn color_mode(&self) -> ColorMode {
        self.color_mode
    }

    /// The renderer's settings, once the renderer exists (after the first frame).
    pub fn render_settings(&self) -> Option<&RenderSettings> {
        self.gpu.as_ref().map(|g| &g.renderer.settings)
    }

    /// Replaces the renderer's settings (now, or when the renderer is made).
    pub fn set_render_settings(&mut self, settings: RenderSettings) {
        match &mut self.gpu {
            Some(g) => g.renderer.settings = settings,
            None => self.pending_render_settings = Some(settings),
        }
    }

    /// The timeline frame on screen: the simulated frame at or before the playhead (`None`
    /// before the first is simulated, or for a fixed scene).
    pub fn shown_frame(&self) -> Option<usize> {
        let Content::Live(l) = &self.content else { return None };
        l.sim.frame_at_or_before(self.timeline.frame).map(|f| f.index)
    }

    fn fixed_body_count(scene: &ViewerScene) -> usize {
        if scene.poses.is_empty() { scene.tessellation.len() } else { scene.poses.len() }
    }

    fn update_fixed_colors(&mut self) {
        let Content::Fixed(scene) = &self.content else { return };
        if !self.colors_dirty {
            return;
        }
        self.colors_dirty = false;
        let inputs = ColorInputs {
            body_cell: &[],
            states: &scene.states,
            patch_of_cell: &scene.patch_of_cell,
            depth_of_cell: &scene.tessellation.depth,
            temperature: &scene.temperature,
            tracking_error: &scene.tracking_error,
        };
        match body_colors(
            self.color_mode,
            Self::fixed_body_count(scene),
            &inputs,
            &self.color_settings,
        ) {
            Ok(c) => {
                self.colors = c;
                self.color_error = None;
            }
            Err(e) => {
                self.colors.clear();
                self.color_error = Some(e.to_string());
            }
        }
    }

    fn scene_panel(&mut self, ui: &mut egui::Ui) {
        match &self.content {
            Content::Live(l) => {
                ui.label(&l.sim.shot().name);
                if let Some(p) = &l.scene.path {
                    ui.label(format!("scene file {}", p.display()));
                }
            }
            Content::Fixed(s) => {
                ui.label(format!("fixed scene, {} cells", s.tessellation.len()));
            }
            Content::Empty => {
                ui.label("no scene yet");
            }
        }
        if let Some(job) = &mut self.loading {
            if job_panel(ui, job.status()) {
                job.cancel();
            }
        } else if let Some(job) = &mut self.exporting {
            if job_panel(ui, job.status()) {
                job.cancel();
            }
        } else if let Some(status) = &self.last_job {
            egui::CollapsingHeader::new(format!("last {} run", status.kind.name()))
                .default_open(false)
                .show(ui, |ui| {
                    for r in &status.finished {
                        ui.small(format!("{}: {} ({})", r.stage, r.status.name(), r.detail));
                    }
                });
        }
        ui.horizontal(|ui| {
            let label = ui.label("cells");
            ui.add(egui::DragValue::new(&mut self.builtin.cells).range(50..=100_000).speed(50.0))
                .labelled_by(label.id);
            ui.checkbox(&mut self.builtin.pendulum, "pendulum");
        });
        if ui.button("Load built-in runner").clicked() {
            let settings = self.edited_settings().cloned().unwrap_or_default();
            let scene = Scene { source: SceneSource::Builtin(self.builtin), settings, path: None };
            self.start_loading(move |_| {
                let shot = scene.load_shot()?;
                Ok((scene, shot))
            });
        }
        ui.horizontal(|ui| {
            let label = ui.label("open");
            ui.add(
                egui::TextEdit::singleline(&mut self.open_path)
                    .hint_text("scene.toml, run.tracks or folder")
                    .desired_width(150.0),
            )
            .labelled_by(label.id);
            if ui.add_enabled(self.loading.is_none(), egui::Button::new("Open")).clicked() {
                let path = PathBuf::from(self.open_path.trim());
                self.open_path(&path);
            }
        });
        ui.horizontal(|ui| {
            let label = ui.label("save to");
            ui.add(egui::TextEdit::singleline(&mut self.save_path).desired_width(130.0))
                .labelled_by(label.id);
            if ui.button("Save scene").clicked() {
                let path = PathBuf::from(self.save_path.trim());
                self.save_scene(&path);
            }
        });
        let pipeline = matches!(&self.content,
            Content::Live(l) if matches!(l.scene.source, SceneSource::Pipeline(_)));
        if pipeline {
            let idle = self.exporting.is_none();
            let button = egui::Button::new("Export (pipeline)");
            if ui
                .add_enabled(idle, button)
                .on_hover_text(
                    "runs the pipeline's simulation and export of these settings into the \
                     scene's output folder",
                )
                .clicked()
            {
                self.start_export();
            }
        }
    }

    fn start_loading(
        &mut self,
        load: impl FnOnce(crate::scene::ProgressCallback<'_>) -> Result<(Scene, Shot), ViewerError>
        + Send
        + 'static,
    ) {
        // A newer opening replaces one in progress (which stops at its next event).
        if let Some(mut old) = self.loading.take() {
            old.cancel();
        }
        match PipelineJob::spawn(JobKind::Open, load) {
            Ok(job) => self.loading = Some(job),
            Err(e) => self.set_error(format!("could not start loading: {e}")),
        }
    }

    fn poll_export(&mut self) {
        let Some(job) = &mut self.exporting else { return };
        let Some(result) = job.poll(256) else { return };
        self.last_job = Some(job.status().clone());
        self.exporting = None;
        match result {
            Ok(report) => {
                self.set_status(format!(
                    "exported {} files to {}",
                    report.outputs.len(),
                    report.out_dir.display()
                ));
                self.last_export = Some(report);
            }
            Err(e) => self.set_error(format!("export failed: {e}")),
        }
    }

    fn poll_loading(&mut self) {
        let Some(job) = &mut self.loading else { return };
        // Bounded, so a burst of events never makes one UI frame long.
        let Some(result) = job.poll(256) else { return };
        self.last_job = Some(job.status().clone());
        self.loading = None;
        match result
            .and_then(|(scene, shot)| LiveState::new(scene, shot).map_err(|e| e.to_string()))
        {
            Ok(state) => {
                if let Some(p) = &state.scene.path {
                    self.save_path = p.display().to_string();
                }
                self.set_status(format!("opened {}", state.sim.shot().name));
                self.content = Content::Live(Box::new(state));
                self.timeline.frame = 0;
                self.needs_framing = true;
                self.colors_dirty = true;
            }
            Err(e) => self.set_error(format!("open failed: {e}")),
        }
    }

    fn effects_panel(ui: &mut egui::Ui, live: &mut LiveState) {
        for slot in &mut live.edited.effects {
            let name = slot.settings.name();
            ui.checkbox(&mut slot.enabled, name);
            egui::CollapsingHeader::new(format!("{name} settings"))
                .default_open(false)
                .show(ui, |ui| slot.settings.walk(&mut PanelVisitor::new(ui)));
        }
    }

    fn view_panel(&mut self, ui: &mut egui::Ui) {
        let before = self.color_mode;
        egui::ComboBox::from_label("colour").selected_text(self.color_mode.name()).show_ui(
            ui,
            |ui| {
                for mode in ColorMode::ALL {
                    ui.selectable_value(&mut self.color_mode, mode, mode.name());
                }
            },
        );
        if before != self.color_mode {
            self.colors_dirty = true;
        }
        if let Some(e) = &self.color_error {
            ui.colored_label(egui::Color32::LIGHT_RED, e);
        }
        if let Some(gpu) = &mut self.gpu {
            let s = &mut gpu.renderer.settings;
            ui.add(egui::Slider::new(&mut s.shrink, 0.2..=1.0).text("shrink"));
            ui.checkbox(&mut s.shadows, "shadows");
            ui.checkbox(&mut s.ground, "ground");
            ui.checkbox(&mut s.contact_shadow, "contact shadow");
        }
        if matches!(self.content, Content::Fixed(_)) {
            ui.checkbox(&mut self.animate, "animate");
        } else {
            ui.checkbox(&mut self.follow, "follow");
        }
        if ui.button("Reset view").clicked() {
            self.needs_framing = true;
        }
        ui.horizontal(|ui| {
            let label = ui.label("png");
            ui.add(egui::TextEdit::singleline(&mut self.screenshot_path).desired_width(130.0))
                .labelled_by(label.id);
            if ui.button("Screenshot").clicked() {
                let path = PathBuf::from(
                    self.screenshot_path.replace("####", &format!("{:04}", self.timeline.frame)),
                );
                self.status = match self.save_view(&path) {
                    Ok(()) => format!("saved {}", path.display()),
                    Err(e) => format!("screenshot failed: {e}"),
                };
            }
        });
    }

    fn stats_panel(&self, ui: &mut egui::Ui) {
        let s = &self.stats;
        ui.label(format!("{} cells, {} bodies", s.cells, s.bodies));
        if self.simulation().is_some() {
            ui.label(format!(
                "physics {:.2} ms/step, effects {:.2} ms/step",
                s.physics_ms, s.effects_ms
            ));
        }
        ui.label(format!("draw {:.1} ms/frame (CPU side), UI {:.1} ms", s.render_ms, s.ui_ms));
        ui.label(format!("longest UI frame since restart {:.1} ms", s.max_ui_ms_since_restart));
        ui.label(format!("{:.1} fps", s.fps));
        if let Some(sim) = self.simulation() {
            ui.label(format!(
                "simulated {}/{} frames{}, world built in {:.0} ms",
                s.frames_ready,
                s.frame_count,
                if sim.is_running() { " (running)" } else { "" },
                sim.build_ms()
            ));
            if let Some(e) = sim.error() {
                ui.colored_label(egui::Color32::LIGHT_RED, e);
            }
        }
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("tessera");
        egui::ScrollArea::vertical().show(ui, |ui| {
            egui::CollapsingHeader::new("Scene")
                .default_open(true)
                .show(ui, |ui| self.scene_panel(ui));
            if let Content::Live(live) = &mut self.content {
                egui::CollapsingHeader::new("Effects").default_open(true).show(ui, |ui| {
                    Self::effects_panel(ui, live);
                    ui.small(format!(
                        "changes restart the simulation from the frame shown ({})",
                        self.timeline.frame
                    ));
                    if ui.button("Restart from frame 0").clicked() {
                        let settings = live.edited.clone();
                        live.sim.restart(settings, 0);
                        self.stats.max_ui_ms_since_restart = 0.0;
                    }
                });
                egui::CollapsingHeader::new("Simulation").default_open(false).show(ui, |ui| {
                    live.edited.sim.walk(&mut PanelVisitor::new(ui));
                });
            }
            egui::CollapsingHeader::new("View")
                .default_open(true)
                .show(ui, |ui| self.view_panel(ui));
            egui::CollapsingHeader::new("Stats")
                .default_open(true)
                .show(ui, |ui| self.stats_panel(ui));
            if self.status_is_error {
                ui.colored_label(egui::Color32::LIGHT_RED, &self.status);
            } else if !self.status.is_empty() {
                ui.label(&self.status);
            }
        });
    }

    fn timeline_bar(&mut self, ui: &mut egui::Ui) {
        let Content::Live(live) = &self.content else { return };
        let count = live.sim.frame_count();
        let interval = live.sim.frame_interval();
        let t = &mut self.timeline;
        ui.horizontal(|ui| {
            let label = if t.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                t.playing = !t.playing;
            }
            ui.checkbox(&mut t.looping, "loop");
            ui.add(
                egui::Slider::new(&mut t.speed, 0.05..=4.0)
                    .logarithmic(true)
                    .text("playback speed"),
            );
            let last = count.saturating_sub(1);
            let before = t.frame;
            ui.spacing_mut().slider_width = (ui.available_width() - 260.0).max(120.0);
            ui.add(egui::Slider::new(&mut t.frame, 0..=last).text("frame"));
            if t.frame != before {
                t.clock = 0.0;
            }
            ui.label(format!(
                "{} / {}  {:.2} s  {:.0} fps",
                t.frame,
                last,
                live.sim.start_time() + t.frame as f64 * interval,
                self.stats.fps
            ));
        });
    }

    fn save_view(&self, path: &std::path::Path) -> Result<(), ViewerError> {
        save_png(&self.view_image()?, path)
    }

    /// The 3D view as last drawn (sRGB-encoded RGBA, the view's size in pixels): what the
    /// window shows right of the panel and above the timeline, and what `--screenshot` saves.
    ///
    /// # Errors
    /// [`ViewerError::Window`] before the first frame is drawn; the read-back's errors.
    pub fn view_image(&self) -> Result<crate::image::RgbaImage, ViewerError> {
        let Some(gpu) = &self.gpu else {
            return Err(ViewerError::Window { reason: "no view has been drawn yet".to_owned() });
        };
        read_texture_rgba(gpu.renderer.device(), gpu.renderer.queue(), &gpu.target.texture)
    }

    /// Restarts the simulation when the panels changed its settings: at once, or while a
    /// slider is being dragged at most every [`DRAG_RESTART_S`] (each restart rebuilds the
    /// world, so restarting at every mouse move would never let a run get going).
    fn sync_simulation(&mut self, dragging: bool) {
        let Content::Live(live) = &mut self.content else { return };
        let due = !dragging
            || self.last_restart.is_none_or(|t| t.elapsed().as_secs_f64() >= DRAG_RESTART_S);
        if live.edited != *live.sim.settings() && due {
            live.sim.restart(live.edited.clone(), self.timeline.frame);
            self.stats.max_ui_ms_since_restart = 0.0;
            self.last_restart = Some(Instant::now());
        }
        // Playing, the worker keeps only so far ahead of the playhead: the drawing needs the
        // other core (see `LiveSim::pace`). Paused, it simulates the rest of the shot.
        live.sim.pace(self.timeline.playing.then_some(self.timeline.frame), PACE_LEAD_FRAMES);
        // Bounded, so a burst of frames never makes one UI frame long.
        live.sim.poll(64);
        self.timeline.frame = self.timeline.frame.min(live.sim.frame_count().saturating_sub(1));
    }

    fn view(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        let size = ui.available_size();
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        self.handle_input(ui, &response, rect);
        let message = |ui: &egui::Ui, text: &str| {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                text,
                egui::FontId::proportional(16.0),
                egui::Color32::LIGHT_RED,
            );
        };
        let Some(rs) = render_state else {
            message(ui, "the viewer needs eframe's wgpu renderer");
            return;
        };
        if let Some(e) = &self.error {
            message(ui, e);
            return;
        }
        let ppp = ui.ctx().pixels_per_point();
        let width = ((rect.width() * ppp).round() as u32).clamp(1, 8192);
        let height = ((rect.height() * ppp).round() as u32).clamp(1, 8192);
        self.view_px = [width, height];
        if let Err(e) = self.prepare_gpu(rs, width, height) {
            self.error = Some(e.to_string());
            return;
        }
        let started = Instant::now();
        let drawn = match &mut self.content {
            Content::Fixed(_) => self.draw_fixed(),
            Content::Live(_) => self.draw_live(),
            Content::Empty => {
                let text =
                    if self.loading.is_some() { "opening the scene…" } else { "open a scene" };
                message(ui, text);
                ui.ctx().request_repaint();
                return;
            }
        };
        if let Err(e) = drawn {
            self.error = Some(e.to_string());
            return;
        }
        self.stats.render_ms = started.elapsed().as_secs_f32() * 1000.0;
        if let Some(copy) = self.gpu.as_ref().and_then(|gpu| gpu.blit.callback(rect)) {
            ui.painter().add(copy);
        }
        self.frames += 1;
        if let Some((after, path)) = self.options.screenshot_and_exit.clone()
            && self.frames >= after
        {
            self.status = match self.save_view(&path) {
                Ok(()) => format!("saved {}", path.display()),
                Err(e) => format!("screenshot failed: {e}"),
            };
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
        let live_busy = self.simulation().is_some_and(|s| s.is_running()) || self.timeline.playing;
        if self.animate
            || live_busy
            || self.loading.is_some()
            || self.exporting.is_some()
            || self.options.screenshot_and_exit.is_some()
        {
            ui.ctx().request_repaint();
        }
    }

    fn draw_fixed(&mut self) -> Result<(), ViewerError> {
        self.update_fixed_colors();
        let Content::Fixed(scene) = &self.content else { return Ok(()) };
        fill_poses(
            scene,
            self.animate.then(|| self.started.elapsed().as_secs_f32()),
            &mut self.animated_poses,
        );
        let frame = Frame {
            poses: &self.animated_poses,
            body_cell: &[],
            states: &scene.states,
            colors: &self.colors,
            points: &scene.points,
            props: &scene.props,
            shapes: &[],
        };
        self.stats.cells = scene.tessellation.len();
        self.stats.bodies = frame.poses.len();
        let gpu = self.gpu.as_mut().expect("prepare_gpu made the GPU side");
        if self.needs_framing {
            self.needs_framing = false;
            self.camera = Camera::frame_bounds(&gpu.renderer.scene_bounds(&frame)?);
        }
        gpu.renderer.render(&frame, &self.camera, &gpu.target.view)?;
        Ok(())
    }

    fn draw_live(&mut self) -> Result<(), ViewerError> {
        let Content::Live(live) = &mut self.content else { return Ok(()) };
        let gpu = self.gpu.as_mut().expect("prepare_gpu made the GPU side");
        if !live.uploaded {
            gpu.renderer.set_tessellation(&live.sim.shot().tessellation)?;
            live.uploaded = true;
        }
        let shot = live.sim.shot().clone();
        let frame: &LiveFrame =
            live.sim.frame_at_or_before(self.timeline.frame).map_or(&live.rest, |f| f);
        match live.scratch.prepare(&shot, frame, self.color_mode, &self.color_settings) {
            Ok(()) => self.color_error = None,
            Err(e) => self.color_error = Some(e.to_string()),
        }
        let view = live.scratch.frame(frame);
        self.stats.cells = shot.tessellation.len();
        self.stats.bodies = frame.poses.len();
        self.stats.physics_ms = frame.physics_ms;
        self.stats.effects_ms = frame.effects_ms;
        self.stats.frames_ready = live.sim.frames_ready();
        self.stats.frame_count = live.sim.frame_count();
        if self.needs_framing {
            self.needs_framing = false;
            // The performer, not the props: a pendulum metres away would make it small.
            let performer = Frame { props: &[], ..view };
            self.camera = Camera::frame_bounds(&gpu.renderer.scene_bounds(&performer)?);
            self.follower.reset();
        }
        if self.follow {
            self.follower.follow(&mut self.camera, performer_centre(&shot, frame));
        } else {
            self.follower.reset();
        }
        gpu.renderer.render(&view, &self.camera, &gpu.target.view)?;
        Ok(())
    }

    /// Makes the renderer on first use and keeps the offscreen target at the view's size.
    fn prepare_gpu(
        &mut self,
        rs: &egui_wgpu::RenderState,
        width: u32,
        height: u32,
    ) -> Result<(), ViewerError> {
        // The target holds sRGB-encoded bytes in Rgba8Unorm (the renderer encodes them itself
        // for a non-sRGB format): the window copy passes them on to egui's usual non-sRGB
        // framebuffer as they are (see `ViewBlit`), and screenshots read them back as is.
        let format = wgpu::TextureFormat::Rgba8Unorm;
        match &mut self.gpu {
            None => {
                let mut renderer = Renderer::new(&rs.device, &rs.queue, format)?;
                renderer.settings = self.pending_render_settings.take().unwrap_or_else(|| {
                    RenderSettings::for_device_type(rs.adapter.get_info().device_type)
                });
                if let Content::Fixed(scene) = &self.content {
                    renderer.set_tessellation(&scene.tessellation)?;
                }
                let target = OffscreenTarget::new(&rs.device, width, height, format)?;
                let mut blit = ViewBlit::new(&rs.device, rs.target_format);
                blit.set_texture(&rs.device, &target.view);
                self.gpu = Some(Gpu { renderer, target, blit });
            }
            Some(gpu) if gpu.target.width != width || gpu.target.height != height => {
                gpu.target = OffscreenTarget::new(&rs.device, width, height, format)?;
                gpu.blit.set_texture(&rs.device, &gpu.target.view);
            }
            Some(_) => {}
        }
        if let Content::Live(live) = &mut self.content
            && self.gpu.is_some()
            && !live.uploaded
        {
            // A newly opened shot: its cells go up at the next draw.
            self.colors_dirty = true;
        }
        Ok(())
    }

    fn handle_input(&mut self, ui: &egui::Ui, response: &egui::Response, rect: egui::Rect) {
        let height = rect.height().max(1.0);
        let delta = response.drag_delta();
        let shift = ui.input(|i| i.modifiers.shift);
        if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (shift && response.dragged_by(egui::PointerButton::Primary))
        {
            self.camera.pan(-delta.x / height, delta.y / height);
        } else if response.dragged_by(egui::PointerButton::Primary) {
            self.camera.orbit(-delta.x * 0.01, delta.y * 0.01);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            let pinch = ui.input(|i| i.zoom_delta());
            if scroll != 0.0 {
                self.camera.zoom((-scroll * 0.002).exp());
            }
            if pinch != 1.0 {
                self.camera.zoom(1.0 / pinch);
            }
        }
        if response.double_clicked() {
            self.needs_framing = true;
        }
    }
}

/// Draws a widget per setting, walking the settings types of the stage crates (see
/// [`tessera_core::settings`]); a field inside a nested table is labelled with its dotted key
/// (`cells.region.kind`), as the scene file writes it.
struct PanelVisitor<'a> {
    ui: &'a mut egui::Ui,
    path: Vec<String>,
}

impl<'a> PanelVisitor<'a> {
    fn new(ui: &'a mut egui::Ui) -> Self {
        PanelVisitor { ui, path: Vec::new() }
    }

    /// The field's full key.
    fn label(&self, name: &str) -> String {
        let mut key = self.path.join(".");
        if !key.is_empty() {
            key.push('.');
        }
        key.push_str(name);
        key
    }
}

impl SettingVisitor for PanelVisitor<'_> {
    fn number(
        &mut self,
        name: &str,
        value: &mut f64,
        range: std::ops::RangeInclusive<f64>,
        unit: &str,
    ) {
        let mut slider = egui::Slider::new(value, range)
            .text(self.label(name))
            .clamping(egui::SliderClamping::Never);
        if !unit.is_empty() {
            slider = slider.suffix(format!(" {unit}"));
        }
        self.ui.add(slider);
    }

    fn switch(&mut self, name: &str, value: &mut bool) {
        self.ui.checkbox(value, self.label(name));
    }

    fn toggle(&mut self, name: &str, on: &mut bool) {
        self.ui.checkbox(on, format!("{} on", self.label(name)));
    }

    fn count(&mut self, name: &str, value: &mut u64, range: std::ops::RangeInclusive<u64>) {
        let text = self.label(name);
        self.ui
            .add(egui::Slider::new(value, range).text(text).clamping(egui::SliderClamping::Never));
    }

    fn choice(&mut self, name: &str, value: &mut usize, options: &[&str]) {
        let label = self.label(name);
        let current = options.get(*value).copied().unwrap_or("?");
        egui::ComboBox::new(self.ui.scope_id().with(&label), label).selected_text(current).show_ui(
            self.ui,
            |ui| {
                for (i, option) in options.iter().enumerate() {
                    ui.selectable_value(value, i, *option);
                }
            },
        );
    }

    fn vector(&mut self, name: &str, value: &mut Vec3, range: std::ops::RangeInclusive<f32>) {
        let text = self.label(name);
        self.ui.horizontal(|ui| {
            let label = ui.label(text);
            for c in 0..3 {
                ui.add(egui::DragValue::new(&mut value[c]).speed(0.01).range(range.clone()))
                    .labelled_by(label.id);
            }
        });
    }

    fn enter(&mut self, name: &str) {
        self.path.push(name.to_owned());
    }

    fn leave(&mut self) {
        self.path.pop();
    }
}

/// Draws a running job's progress (stage, done of total, the latest message, the stages
/// finished); returns whether "Cancel" was clicked.
fn job_panel(ui: &mut egui::Ui, status: &JobStatus) -> bool {
    ui.horizontal(|ui| {
        ui.spinner();
        ui.label(match &status.latest {
            Some(p) => format!("{}: {} {}/{}", status.kind.name(), p.stage, p.done, p.total),
            None => format!("{}…", status.kind.name()),
        });
    });
    if let Some(p) = &status.latest {
        let fraction = if p.total > 0 { p.done as f32 / p.total as f32 } else { 0.0 };
        ui.add(egui::ProgressBar::new(fraction.clamp(0.0, 1.0)).show_percentage());
        ui.small(&p.message);
    }
    for r in &status.finished {
        ui.small(format!("{}: {} ({:.1} s)", r.stage, r.status.name(), r.seconds));
    }
    if status.cancelled {
        ui.label("stopping at the next step…");
        false
    } else {
        ui.button("Cancel").clicked()
    }
}

/// The poses to draw: the scene's (or every cell at rest), lifted by a travelling wave when
/// `time` (seconds) is given, so that a running frame loop is visible.
fn fill_poses(scene: &ViewerScene, time: Option<f32>, out: &mut Vec<RigidPose>) {
    out.clear();
    let n = if scene.poses.is_empty() { scene.tessellation.len() } else { scene.poses.len() };
    for b in 0..n {
        let base = scene.poses.get(b).copied().unwrap_or_default();
        let lift = time.map_or(0.0, |t| {
            let y = scene.tessellation.sites.get(b).map_or(0.0, |s| s.y as f32);
            0.03 * (t * 3.0 - y * 6.0).sin().max(0.0)
        });
        out.push(RigidPose::new(base.translation + Vec3::Y * lift, base.rotation));
    }
}

impl ViewerApp {
    /// Draws the app into `ui`: the control panel, the timeline and the 3D view.
    /// `render_state` is the wgpu side of egui (eframe's, or a test harness's); without it
    /// the view says so.
    pub fn show(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        let start = Instant::now();
        let dt = self.last_frame_start.map_or(0.0, |t| start.duration_since(t).as_secs_f64());
        self.last_frame_start = Some(start);
        self.poll_loading();
        self.poll_export();
        if let Content::Live(live) = &self.content {
            let count = live.sim.frame_count();
            // The last frame of the run of simulated frames from frame 0: playback holds there.
            let last_ready =
                (0..count).take_while(|&f| live.sim.frame(f).is_some()).last().unwrap_or(0);
            self.timeline.advance(dt, live.sim.frame_interval(), count, last_ready);
        }
        // On a CPU adapter, egui's shader costs about 0.1 us per pixel it fills: the panels'
        // backgrounds alone took more than half of egui's frame. Cleared to their colour,
        // the window needs them painted only where a host's own background would show.
        let panel_frame = {
            let frame = egui::Frame::side_top_panel(ui.style());
            if self.panels_on_clear { frame.fill(egui::Color32::TRANSPARENT) } else { frame }
        };
        egui::Panel::left("tessera controls")
            .frame(panel_frame)
            .resizable(true)
            .default_size(300.0)
            .show(ui, |ui| self.controls(ui));
        if matches!(self.content, Content::Live(_)) {
            egui::Panel::bottom("tessera timeline")
                .frame(panel_frame)
                .show(ui, |ui| self.timeline_bar(ui));
        }
        let dragging = ui.input(|i| i.pointer.any_down());
        self.sync_simulation(dragging);
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.view(ui, render_state));
        self.stats.fps = 1.0 / ui.input(|i| i.stable_dt).max(1e-6);
        self.stats.ui_ms = start.elapsed().as_secs_f32() * 1000.0;
        self.stats.max_ui_ms_since_restart =
            self.stats.max_ui_ms_since_restart.max(self.stats.ui_ms);
        self.measure_window(ui, start, dt);
    }

    /// With [`ViewerOptions::measure`], records this frame once the scene plays, and at the
    /// end of the window writes the report and closes.
    fn measure_window(&mut self, ui: &egui::Ui, start: Instant, dt: f64) {
        let Some((seconds, path)) = self.options.measure.clone() else { return };
        ui.ctx().request_repaint();
        let playing = match &self.content {
            Content::Live(_) => self.timeline.playing && self.stats.frames_ready > 0,
            Content::Fixed(_) => true,
            Content::Empty => false,
        };
        if !playing || self.frames < 30 {
            return;
        }
        let s = &self.stats;
        self.window_times.record(start, (dt * 1e3) as f32, s.ui_ms, s.render_ms);
        if self.window_times.elapsed(Instant::now()) >= seconds {
            let [w, h] = self.view_px;
            let report = self.window_times.report(seconds, w, h, self.stats.bodies);
            if let Err(e) = std::fs::write(&path, report) {
                self.status = format!("could not write {}: {e}", path.display());
            }
            self.options.measure = None;
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}

impl eframe::App for ViewerApp {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.panels_on_clear = true;
        self.show(ui, frame.wgpu_render_state());
    }
}
