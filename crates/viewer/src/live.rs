//! The live simulation: the shot (tessellation, tracks, props) simulated with the effects in a
//! worker thread, frame after frame, while the window keeps drawing.
//!
//! [`LiveSim`] owns one worker (`std::thread`) and two channels. A run is a *request*: the
//! settings and the timeline frame to start from. The worker builds a fresh
//! [`tessera_sim::SimWorld`] on the tracks from that frame's time on (the first pose
//! interpolated), builds the enabled effects ([`tessera_effects::EffectStack`]) and steps,
//! sending one [`LiveFrame`] per recorded frame. [`LiveSim::restart`] never waits: it bumps a
//! generation counter that the worker reads between steps (a run that is out of date stops
//! within one step), and queues the new request. Frames before the restart frame are kept, so
//! scrubbing back shows what was simulated before; frames from it on are dropped and refilled
//! as the new run streams them. [`LiveSim::poll`] takes what arrived, without blocking.
//!
//! Restarting "from the chosen frame" starts the effects and the physics afresh at that time:
//! every cell attached on its acquired pose, effect clocks as on the tracks (an erosion that
//! starts at 0 s has then been running since the start). To see the whole shot with new
//! settings, restart from frame 0.
//!
//! [`LiveSim::pace`] keeps the worker at most a given number of frames ahead of the playhead
//! while the window plays: a simulation running flat out to the end of the shot takes a core
//! that the drawing (Mesa lavapipe's threads, on a machine without a GPU) needs, and the
//! frames it has made far ahead of the playhead are of no use yet. The worker waits between
//! steps until the playhead comes within reach; paused, it runs to the end.
//!
//! [`run_to_end`] runs the same loop on the calling thread (for `tessera render`).

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Instant;

use tessera_core::glam::{DVec3, Vec3};
use tessera_core::{CellState, CellTracks, FrameStamp, RigidPose, Tessellation};
use tessera_effects::{
    DistortionSettings, EffectSettings, EffectStack, ErosionSettings, GravityPullSettings,
    HeatDiffusion, HeatSettings, Morph, MorphSettings, MorphShape, MorphTarget,
    PersistenceSettings, ReassemblySettings, RuptureSettings,
};
use tessera_sim::{Prop as SimProp, SimSettings, SimWorld};

use crate::ViewerError;
use crate::renderer::BodyShape;

/// What is simulated: the template tessellation, its tracks and the props, with the
/// per-cell data the colour modes show.
#[derive(Debug, Clone, Default)]
pub struct Shot {
    /// A name for the panel ("built-in runner", a file name).
    pub name: String,
    /// The template cells.
    pub tessellation: Tessellation,
    /// A rigid pose per template cell per tracked frame.
    pub tracks: CellTracks,
    /// Props of the scene (pendulum, blocks, projectiles).
    pub props: Vec<SimProp>,
    /// Tracking patch of each cell (colour mode "patch"); may be empty.
    pub patch_of_cell: Vec<u32>,
    /// Tracking error of each cell, metres (colour mode "tracking error"); may be empty.
    pub tracking_error: Vec<f32>,
    /// The performance a morph goes to (a pipeline scene's `[target]`): its template cells and
    /// its tracks. `None`: a morph goes to this performance itself (moved by its offset).
    pub morph_target: Option<(Tessellation, CellTracks)>,
}

/// Settings of [`Shot::builtin_runner`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuiltinSettings {
    /// Approximate number of cells. Default 5000.
    pub cells: usize,
    /// Length of the tracks, seconds. Default 2.5 (RUNNER's length).
    pub duration: f64,
    /// Whether a steel pendulum swings into the runner's path. Default true.
    pub pendulum: bool,
}

impl Default for BuiltinSettings {
    fn default() -> Self {
        BuiltinSettings { cells: 5000, duration: 2.5, pendulum: true }
    }
}

impl Shot {
    /// The built-in runner: `tessera-sim`'s synthetic runner (a ten-segment figure of
    /// truncated-octahedron cells running along +z at 3 m/s, tracks made by its procedural
    /// kinematics, no capture, CVT or tracking: ready in well under a second for 5000 cells),
    /// patches from a 12 cm grid of the rest centroids, and optionally a pendulum that meets the
    /// runner 4 m down the track.
    pub fn builtin_runner(settings: &BuiltinSettings) -> Shot {
        let (tessellation, tracks) =
            tessera_sim::synthetic::runner(&tessera_sim::synthetic::RunnerSettings {
                cells: settings.cells.max(1),
                duration: settings.duration.max(0.1),
                ..Default::default()
            });
        let patch_of_cell = grid_patches(&tessellation.centroids, 0.12);
        let props = if settings.pendulum {
            // Hangs from 2.6 m above z = 4 m and is let go at 0.7 s from 70 degrees; it swings
            // through the runner's chest height as the runner passes (about 1.3 s).
            vec![SimProp::pendulum(
                Vec3::new(0.0, 2.6, 4.0),
                Vec3::new(0.0, 1.25, 4.0),
                0.22,
                Vec3::Z,
                1.2,
                0.7,
            )]
        } else {
            Vec::new()
        };
        Shot {
            name: format!("built-in runner ({} cells)", tessellation.len()),
            tessellation,
            tracks,
            props,
            patch_of_cell,
            tracking_error: Vec::new(),
            morph_target: None,
        }
    }
}

/// Patch ids from a grid of `size` metres over the points (for shots without tracking
/// patches).
pub fn grid_patches(points: &[DVec3], size: f64) -> Vec<u32> {
    points
        .iter()
        .map(|p| {
            let g = (*p / size.max(1e-6)).floor().as_ivec3();
            let h = (g.x as u32).wrapping_mul(73_856_093)
                ^ (g.y as u32).wrapping_mul(19_349_663)
                ^ (g.z as u32).wrapping_mul(83_492_791);
            h % 100_003
        })
        .collect()
}

/// One effect of the stack and whether it is on.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectSlot {
    /// Whether the effect runs.
    pub enabled: bool,
    /// Its settings.
    pub settings: EffectSettings,
}

/// Everything a run depends on besides the shot.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveSettings {
    /// The simulation. Default [`SimSettings::default`] with one thread (the other core
    /// draws).
    pub sim: SimSettings,
    /// The effects, in stack order. Default one slot per effect, all off, each with its
    /// default settings (morph: the performance itself, 1.2 m to the side).
    pub effects: Vec<EffectSlot>,
    /// A frame is recorded every this many steps. Default 2 (30 frames per second at the
    /// default 60 Hz).
    pub record_every: u32,
    /// Simulated time after the last tracked frame, seconds. Default 0.5.
    pub extra_time: f64,
}

impl Default for LiveSettings {
    fn default() -> Self {
        let slot = |settings| EffectSlot { enabled: false, settings };
        LiveSettings {
            sim: SimSettings { threads: 1, ..SimSettings::default() },
            effects: vec![
                slot(EffectSettings::Rupture(RuptureSettings::default())),
                slot(EffectSettings::Heat(HeatSettings::default())),
                slot(EffectSettings::Erosion(ErosionSettings::default())),
                slot(EffectSettings::Persistence(PersistenceSettings::default())),
                slot(EffectSettings::Morph(MorphSettings {
                    target_offset: Vec3::new(1.2, 0.0, 0.0),
                    ..MorphSettings::default()
                })),
                slot(EffectSettings::GravityPull(GravityPullSettings::default())),
                slot(EffectSettings::Distortion(DistortionSettings::default())),
                slot(EffectSettings::Reassembly(ReassemblySettings::default())),
            ],
            record_every: 2,
            extra_time: 0.5,
        }
    }
}

impl LiveSettings {
    /// The slot of the effect named `name` ([`EffectSettings::name`]).
    pub fn effect(&self, name: &str) -> Option<&EffectSlot> {
        self.effects.iter().find(|e| e.settings.name() == name)
    }

    /// The slot of the effect named `name`, to change.
    pub fn effect_mut(&mut self, name: &str) -> Option<&mut EffectSlot> {
        self.effects.iter_mut().find(|e| e.settings.name() == name)
    }

    /// Seconds between two recorded frames.
    pub fn frame_interval(&self) -> f64 {
        f64::from(self.record_every.max(1)) / self.sim.step_hz
    }
}

/// One recorded frame of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiveFrame {
    /// Timeline index (0 at the tracks' first frame).
    pub index: usize,
    /// Time, seconds on the tracks' clock.
    pub time: f64,
    /// Pose of every body (template cells first, then copies).
    pub poses: Vec<RigidPose>,
    /// State of every body.
    pub states: Vec<CellState>,
    /// Template cell of every body.
    pub body_cell: Vec<u32>,
    /// Temperature of every template cell when heat diffusion runs, else empty.
    pub temperature: Vec<f32>,
    /// Pose of every prop, in the shot's order.
    pub prop_poses: Vec<RigidPose>,
    /// Physics time per step since the previous frame (mean), milliseconds.
    pub physics_ms: f64,
    /// Effects' time per step since the previous frame (mean), milliseconds.
    pub effects_ms: f64,
    /// The shapes of the bodies whose morph has begun (each changing from its cell into its
    /// target cell); empty without a morph.
    pub shapes: Vec<BodyShape>,
}

/// What the worker reports.
#[derive(Debug, Clone)]
pub enum LiveEvent {
    /// A run started (its world is built).
    Started {
        /// The run's generation.
        generation: u64,
        /// Its first timeline frame.
        from_frame: usize,
        /// Milliseconds taken to build the world and begin the effects.
        build_ms: f64,
    },
    /// A frame of a run.
    Frame {
        /// The run's generation.
        generation: u64,
        /// The frame.
        frame: Arc<LiveFrame>,
    },
    /// A run reached the end of the shot.
    Finished {
        /// The run's generation.
        generation: u64,
    },
    /// A run failed (bad settings, a simulation error); the message says why.
    Failed {
        /// The run's generation.
        generation: u64,
        /// What went wrong.
        message: String,
    },
}

/// A run to do.
#[derive(Debug, Clone)]
struct Request {
    generation: u64,
    from_frame: usize,
    settings: LiveSettings,
}

/// The live simulation of a shot: a worker thread and the frames it streamed. See the
/// [module docs](self).
pub struct LiveSim {
    shot: Arc<Shot>,
    settings: LiveSettings,
    requests: Option<Sender<Request>>,
    events: Receiver<LiveEvent>,
    latest: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    /// The last frame the worker may simulate now ([`LiveSim::pace`]); `usize::MAX`: any.
    limit: Arc<AtomicUsize>,
    worker: Option<JoinHandle<()>>,
    frames: Vec<Option<Arc<LiveFrame>>>,
    generation: u64,
    from_frame: usize,
    running: bool,
    error: Option<String>,
    build_ms: f64,
    restarts: u64,
}

impl std::fmt::Debug for LiveSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSim")
            .field("shot", &self.shot.name)
            .field("generation", &self.generation)
            .field("frames", &self.frames.len())
            .field("running", &self.running)
            .finish_non_exhaustive()
    }
}

/// Number of timeline frames of `shot` under `settings`: every recorded frame from the tracks'
/// first time to the last plus the extra time.
pub fn frame_count(shot: &Shot, settings: &LiveSettings) -> usize {
    let (Some(first), Some(last)) = (shot.tracks.stamps.first(), shot.tracks.stamps.last()) else {
        return 0;
    };
    let span = (last.time - first.time).max(0.0) + settings.extra_time.max(0.0);
    let steps = (span * settings.sim.step_hz).round().max(0.0) as usize;
    steps / settings.record_every.max(1) as usize + 1
}

impl LiveSim {
    /// Starts the worker and a first run from frame 0.
    ///
    /// # Errors
    /// [`ViewerError::Window`] when the thread cannot be started.
    pub fn new(shot: Arc<Shot>, settings: LiveSettings) -> Result<LiveSim, ViewerError> {
        let (req_tx, req_rx) = mpsc::channel::<Request>();
        let (ev_tx, ev_rx) = mpsc::channel::<LiveEvent>();
        let latest = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let limit = Arc::new(AtomicUsize::new(usize::MAX));
        let worker = {
            let (shot, latest, stop) = (shot.clone(), latest.clone(), stop.clone());
            let limit = limit.clone();
            std::thread::Builder::new()
                .name("tessera-sim".into())
                .spawn(move || worker_loop(&shot, &req_rx, &ev_tx, &latest, &stop, &limit))
                .map_err(|e| ViewerError::Window {
                    reason: format!("the simulation thread could not start: {e}"),
                })?
        };
        let mut live = LiveSim {
            frames: vec![None; frame_count(&shot, &settings)],
            shot,
            settings: settings.clone(),
            requests: Some(req_tx),
            events: ev_rx,
            latest,
            stop,
            limit,
            worker: Some(worker),
            generation: 0,
            from_frame: 0,
            running: false,
            error: None,
            build_ms: 0.0,
            restarts: 0,
        };
        live.restart(settings, 0);
        Ok(live)
    }

    /// The shot simulated.
    pub fn shot(&self) -> &Arc<Shot> {
        &self.shot
    }

    /// The settings of the latest run asked for.
    pub fn settings(&self) -> &LiveSettings {
        &self.settings
    }

    /// Number of timeline frames.
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// Seconds between two timeline frames.
    pub fn frame_interval(&self) -> f64 {
        self.settings.frame_interval()
    }

    /// The tracks' first time, seconds (timeline frame 0).
    pub fn start_time(&self) -> f64 {
        self.shot.tracks.stamps.first().map_or(0.0, |s| s.time)
    }

    /// Frame `index`, if it has been simulated (by the latest run or, before its first
    /// frame, by an earlier one).
    pub fn frame(&self, index: usize) -> Option<&Arc<LiveFrame>> {
        self.frames.get(index).and_then(Option::as_ref)
    }

    /// The nearest simulated frame at or before `index`.
    pub fn frame_at_or_before(&self, index: usize) -> Option<&Arc<LiveFrame>> {
        let end = (index + 1).min(self.frames.len());
        self.frames[..end].iter().rev().find_map(Option::as_ref)
    }

    /// Frames simulated so far (of the whole timeline).
    pub fn frames_ready(&self) -> usize {
        self.frames.iter().filter(|f| f.is_some()).count()
    }

    /// Whether a run is in progress.
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// The generation of the latest run asked for (one more per restart).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The first frame of the latest run.
    pub fn from_frame(&self) -> usize {
        self.from_frame
    }

    /// Why the latest run failed, if it did.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Milliseconds the latest run took to build its world and begin its effects.
    pub fn build_ms(&self) -> f64 {
        self.build_ms
    }

    /// Restarts asked for so far (the first run included).
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// Paces the worker: with `Some(playhead)`, it simulates at most `lead` frames past the
    /// playhead and then waits for it (between steps, so a restart still stops it at once);
    /// with `None` it runs to the end. Takes effect at the worker's next step.
    pub fn pace(&self, playhead: Option<usize>, lead: usize) {
        let limit = playhead.map_or(usize::MAX, |p| p.saturating_add(lead));
        self.limit.store(limit, Ordering::SeqCst);
    }

    /// Asks for a run with `settings` from timeline frame `from_frame` (clamped to the
    /// timeline). Returns at once: the current run stops at its next step, frames from
    /// `from_frame` on are dropped, the new run refills them.
    pub fn restart(&mut self, settings: LiveSettings, from_frame: usize) {
        let count = frame_count(&self.shot, &settings);
        if count != self.frames.len()
            || settings.record_every != self.settings.record_every
            || settings.sim.step_hz != self.settings.sim.step_hz
        {
            // Another timeline: nothing before can be kept.
            self.frames = vec![None; count];
        }
        let from_frame = from_frame.min(count.saturating_sub(1));
        if from_frame == 0 {
            self.frames.iter_mut().for_each(|f| *f = None);
        }
        for f in self.frames.iter_mut().skip(from_frame) {
            *f = None;
        }
        self.generation += 1;
        self.restarts += 1;
        self.latest.store(self.generation, Ordering::SeqCst);
        self.settings = settings.clone();
        self.from_frame = from_frame;
        self.running = true;
        self.error = None;
        let request = Request { generation: self.generation, from_frame, settings };
        let sent = self.requests.as_ref().is_some_and(|tx| tx.send(request).is_ok());
        if !sent {
            self.running = false;
            self.error = Some("the simulation thread has stopped".into());
        }
    }

    /// Takes the events that arrived (at most `max_events`), without blocking. Returns how
    /// many frames of the latest run arrived.
    pub fn poll(&mut self, max_events: usize) -> usize {
        let mut frames = 0;
        for _ in 0..max_events {
            let event = match self.events.try_recv() {
                Ok(e) => e,
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    if self.running {
                        self.running = false;
                        self.error = Some("the simulation thread has stopped".into());
                    }
                    break;
                }
            };
            match event {
                LiveEvent::Started { generation, build_ms, .. }
                    if generation == self.generation =>
                {
                    self.build_ms = build_ms;
                }
                LiveEvent::Frame { generation, frame } if generation == self.generation => {
                    if let Some(slot) = self.frames.get_mut(frame.index) {
                        *slot = Some(frame);
                        frames += 1;
                    }
                }
                LiveEvent::Finished { generation } if generation == self.generation => {
                    self.running = false;
                }
                LiveEvent::Failed { generation, message } if generation == self.generation => {
                    self.running = false;
                    self.error = Some(message);
                }
                _ => {}
            }
        }
        frames
    }

    /// Waits (polling) until the latest run has finished or failed, or `timeout` passed.
    /// Returns whether it finished. For tests and tools; the window never waits.
    pub fn wait(&mut self, timeout: std::time::Duration) -> bool {
        let start = Instant::now();
        while self.running && start.elapsed() < timeout {
            if self.poll(usize::MAX) == 0 {
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        }
        !self.running
    }
}

impl Drop for LiveSim {
    /// Tells the worker to stop and returns without waiting: the worker may be building a
    /// world (hundreds of milliseconds for thousands of cells), and the window must not wait
    /// for that when another scene is opened. It ends at its next step.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Closing the request channel wakes a worker waiting for a request.
        self.requests = None;
        drop(self.worker.take());
    }
}

fn worker_loop(
    shot: &Shot,
    requests: &Receiver<Request>,
    events: &Sender<LiveEvent>,
    latest: &AtomicU64,
    stop: &AtomicBool,
    limit: &AtomicUsize,
) {
    while let Ok(mut request) = requests.recv() {
        // Only the newest request matters.
        while let Ok(newer) = requests.try_recv() {
            request = newer;
        }
        if stop.load(Ordering::SeqCst) {
            return;
        }
        if request.generation != latest.load(Ordering::SeqCst) {
            continue;
        }
        let generation = request.generation;
        let outdated =
            || stop.load(Ordering::SeqCst) || latest.load(Ordering::SeqCst) != generation;
        let hold = |index: usize| index > limit.load(Ordering::SeqCst);
        let result = run(shot, &request.settings, request.from_frame, &outdated, &hold, |event| {
            let event = match event {
                RunEvent::Started { build_ms } => {
                    LiveEvent::Started { generation, from_frame: request.from_frame, build_ms }
                }
                RunEvent::Frame(frame) => LiveEvent::Frame { generation, frame: Arc::new(frame) },
            };
            let _ = events.send(event);
        });
        let event = match result {
            Ok(true) => LiveEvent::Finished { generation },
            Ok(false) => continue,
            Err(message) => LiveEvent::Failed { generation, message },
        };
        if events.send(event).is_err() {
            return;
        }
    }
}

/// What [`run`] reports as it goes.
enum RunEvent {
    Started { build_ms: f64 },
    Frame(LiveFrame),
}

/// The tracks from `time` on: the first frame interpolated at `time`, then every tracked
/// frame after it. `time` at or before the first frame gives the tracks unchanged.
pub fn tracks_from_time(tracks: &CellTracks, time: f64) -> CellTracks {
    let n = tracks.cell_count;
    let Some(first) = tracks.stamps.first() else { return tracks.clone() };
    if time <= first.time + 1e-9 || tracks.stamps.len() < 2 {
        return tracks.clone();
    }
    let last = tracks.stamps.len() - 1;
    if time >= tracks.stamps[last].time - 1e-9 {
        // Past the end: one frame, the last, restamped.
        let mut stamps = vec![tracks.stamps[last]];
        stamps[0].time = time;
        let poses = tracks.frame(last).map(<[RigidPose]>::to_vec).unwrap_or_default();
        return CellTracks { cell_count: n, fps: tracks.fps, stamps, poses };
    }
    // The tracked frame at or before `time`, and the fraction to the next.
    let k = tracks.stamps.partition_point(|s| s.time <= time).saturating_sub(1).min(last - 1);
    let (s0, s1) = (tracks.stamps[k], tracks.stamps[k + 1]);
    let u = ((time - s0.time) / (s1.time - s0.time).max(1e-12)).clamp(0.0, 1.0) as f32;
    let mut stamps = vec![FrameStamp { number: s0.number, time }];
    let mut poses = Vec::with_capacity((last - k + 1) * n);
    if let (Some(a), Some(b)) = (tracks.frame(k), tracks.frame(k + 1)) {
        poses.extend(a.iter().zip(b).map(|(p, q)| p.interpolate(q, u)));
    }
    // Drop a tracked frame that lands on the interpolated one: times must increase.
    let next = if s1.time - time < 1e-6 { k + 2 } else { k + 1 };
    for f in next..=last {
        stamps.push(tracks.stamps[f]);
        if let Some(p) = tracks.frame(f) {
            poses.extend_from_slice(p);
        }
    }
    CellTracks { cell_count: n, fps: tracks.fps, stamps, poses }
}

/// Runs the shot from timeline frame `from_frame` to the end, calling `emit` for the start and
/// every recorded frame. Returns `Ok(false)` when `outdated` said to stop. Before the steps
/// towards frame `index`, waits while `hold(index)` (the pacing).
fn run(
    shot: &Shot,
    settings: &LiveSettings,
    from_frame: usize,
    outdated: &dyn Fn() -> bool,
    hold: &dyn Fn(usize) -> bool,
    mut emit: impl FnMut(RunEvent),
) -> Result<bool, String> {
    let start = Instant::now();
    let record_every = settings.record_every.max(1);
    let t0 = shot.tracks.stamps.first().map_or(0.0, |s| s.time);
    let time = t0 + from_frame as f64 * settings.frame_interval();
    let tracks = tracks_from_time(&shot.tracks, time);
    let tess = &shot.tessellation;
    let mut world = SimWorld::new(tess, &tracks, &settings.sim).map_err(|e| e.to_string())?;
    for p in &shot.props {
        world.add_prop(p).map_err(|e| e.to_string())?;
    }
    let enabled: Vec<EffectSettings> =
        settings.effects.iter().filter(|e| e.enabled).map(|e| e.settings.clone()).collect();
    let target = match &shot.morph_target {
        Some((t, tracks)) => MorphTarget { tessellation: t, tracks },
        None => MorphTarget { tessellation: tess, tracks: &shot.tracks },
    };
    let mut stack =
        EffectStack::from_settings(&enabled, Some(target)).map_err(|e| e.to_string())?;
    stack.begin(tess, &mut world).map_err(|e| e.to_string())?;
    emit(RunEvent::Started { build_ms: start.elapsed().as_secs_f64() * 1e3 });
    let total_frames = frame_count(shot, settings);
    let steps = (total_frames.saturating_sub(from_frame + 1)) as u64 * u64::from(record_every);
    // Each morphing body's shape, built when its morph begins.
    let mut shape_cache: HashMap<u32, Option<MorphShape>> = HashMap::new();
    let mut capture = |world: &SimWorld, stack: &EffectStack, index: usize, phys: f64, fx: f64| {
        let shapes = morph_shapes(stack, tess, &mut shape_cache, world.time());
        let bodies = world.bodies();
        let temperature = stack
            .find::<HeatDiffusion>()
            .map(|h| h.temperatures().iter().map(|&t| t as f32).collect())
            .unwrap_or_default();
        LiveFrame {
            index,
            time: world.time(),
            poses: bodies.pose.clone(),
            states: (0..world.body_count()).map(|b| world.state_flags(b)).collect(),
            body_cell: bodies.cell.clone(),
            temperature,
            prop_poses: world.props().pose.clone(),
            physics_ms: phys,
            effects_ms: fx,
            shapes,
        }
    };
    emit(RunEvent::Frame(capture(&world, &stack, from_frame, 0.0, 0.0)));
    let (mut phys, mut fx) = (0.0, 0.0);
    for step in 1..=steps {
        if outdated() {
            return Ok(false);
        }
        let next = from_frame + ((step - 1) / u64::from(record_every)) as usize + 1;
        while hold(next) {
            if outdated() {
                return Ok(false);
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        let t = Instant::now();
        stack.before_step(tess, &mut world).map_err(|e| e.to_string())?;
        let t1 = Instant::now();
        world.step().map_err(|e| e.to_string())?;
        let t2 = Instant::now();
        stack.after_step(tess, &mut world).map_err(|e| e.to_string())?;
        phys += (t2 - t1).as_secs_f64() * 1e3;
        fx += ((t1 - t) + t2.elapsed()).as_secs_f64() * 1e3;
        if step % u64::from(record_every) == 0 {
            let n = f64::from(record_every);
            let index = from_frame + (step / u64::from(record_every)) as usize;
            emit(RunEvent::Frame(capture(&world, &stack, index, phys / n, fx / n)));
            (phys, fx) = (0.0, 0.0);
        }
    }
    Ok(true)
}

/// The shapes at `time` of the bodies whose morph (the stack's first [`Morph`]) has begun,
/// relative to their cells' rest centroids as the renderer wants them; each body's
/// [`MorphShape`] is built once, into `cache`.
fn morph_shapes(
    stack: &EffectStack,
    tess: &Tessellation,
    cache: &mut HashMap<u32, Option<MorphShape>>,
    time: f64,
) -> Vec<BodyShape> {
    let Some(morph) = stack.find::<Morph>() else { return Vec::new() };
    let schedule = morph.schedule();
    let mut out = Vec::new();
    for e in 0..schedule.len() {
        let s = schedule.progress(e, time);
        let (body, cell) = (schedule.body[e], schedule.source_cell[e] as usize);
        if s <= 0.0 || cell >= tess.len() {
            continue;
        }
        let shape =
            cache.entry(body).or_insert_with(|| schedule.shape(e, tess, morph.target()).ok());
        let Some(shape) = shape else { continue };
        let c = tess.centroids[cell];
        out.push(BodyShape {
            body,
            vertices: shape.vertices_at(s).iter().map(|&v| (v - c).as_vec3()).collect(),
            triangles: shape.triangles.clone(),
        });
    }
    out
}

/// Simulates the whole shot on the calling thread and returns every timeline frame, calling
/// `progress(frame, frames)` after each.
///
/// # Errors
/// The simulation's or an effect's error, as text in [`ViewerError::Simulation`].
pub fn run_to_end(
    shot: &Shot,
    settings: &LiveSettings,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<LiveFrame>, ViewerError> {
    let total = frame_count(shot, settings);
    let mut frames = Vec::with_capacity(total);
    run(shot, settings, 0, &|| false, &|_| false, |event| {
        if let RunEvent::Frame(f) = event {
            frames.push(f);
            progress(frames.len(), total);
        }
    })
    .map_err(|reason| ViewerError::Simulation { reason })?;
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_shot() -> Arc<Shot> {
        Arc::new(Shot::builtin_runner(&BuiltinSettings {
            cells: 120,
            duration: 0.4,
            pendulum: false,
        }))
    }

    #[test]
    fn tracks_from_a_time_start_there_and_keep_the_later_frames() {
        let shot = small_shot();
        let tracks = &shot.tracks;
        let t = (tracks.stamps[3].time + tracks.stamps[4].time) / 2.0;
        let cut = tracks_from_time(tracks, t);
        assert_eq!(cut.stamps[0].time, t);
        assert_eq!(cut.frame_count(), tracks.frame_count() - 4 + 1);
        assert_eq!(cut.frame(1), tracks.frame(4));
        let mid = tracks.frame(3).unwrap()[7].interpolate(&tracks.frame(4).unwrap()[7], 0.5);
        let got = cut.frame(0).unwrap()[7];
        assert!((got.translation - mid.translation).length() < 1e-6);
        assert_eq!(tracks_from_time(tracks, -1.0), *tracks);
    }

    #[test]
    fn a_run_streams_every_frame_and_a_restart_keeps_the_earlier_ones() {
        let shot = small_shot();
        let settings = LiveSettings { extra_time: 0.0, ..LiveSettings::default() };
        let count = frame_count(&shot, &settings);
        // 0.4 s at 60 Hz recorded every 2 steps: 12 intervals, 13 frames.
        assert_eq!(count, 13);
        let mut live = LiveSim::new(shot.clone(), settings.clone()).unwrap();
        assert!(live.wait(std::time::Duration::from_secs(60)), "{:?}", live.error());
        assert_eq!(live.frames_ready(), count);
        let before = live.frame(4).unwrap().clone();
        let erosion_on = {
            let mut s = settings.clone();
            s.effect_mut("erosion").unwrap().enabled = true;
            s
        };
        live.restart(erosion_on, 6);
        // Frames before the restart frame stay; the rest are dropped until refilled.
        assert!(live.frame(5).is_some());
        assert!(live.frame(6).is_none() || live.generation() == 2);
        assert!(live.wait(std::time::Duration::from_secs(60)), "{:?}", live.error());
        assert_eq!(live.frames_ready(), count);
        assert_eq!(**live.frame(4).unwrap(), *before);
        // Erosion from the start: the surface cells are released at once.
        let f = live.frame(7).unwrap();
        let released = f.states.iter().filter(|s| !s.contains(CellState::ATTACHED)).count();
        assert!(released > 0, "no cell released after the erosion restart");
        let expected_time = live.start_time() + 7.0 * live.frame_interval();
        assert!((f.time - expected_time).abs() < 1e-9, "{} vs {expected_time}", f.time);
        let earlier = live.frame(5).unwrap();
        assert!(earlier.states.iter().all(|s| s.contains(CellState::ATTACHED)));
    }

    #[test]
    fn a_restart_during_a_run_supersedes_it() {
        let shot = small_shot();
        let mut live = LiveSim::new(shot, LiveSettings::default()).unwrap();
        for k in 0..5 {
            let mut s = LiveSettings::default();
            s.effect_mut("gravity_pull").unwrap().enabled = k % 2 == 0;
            live.restart(s, 0);
        }
        assert_eq!(live.generation(), 6);
        assert!(live.wait(std::time::Duration::from_secs(60)), "{:?}", live.error());
        assert!(live.settings().effect("gravity_pull").unwrap().enabled);
        assert_eq!(live.frames_ready(), live.frame_count());
    }

    #[test]
    fn a_paced_run_waits_for_the_playhead_and_a_restart_still_stops_it() {
        let shot = small_shot();
        let settings = LiveSettings { extra_time: 0.0, ..LiveSettings::default() };
        let mut live = LiveSim::new(shot, settings.clone()).unwrap();
        live.pace(Some(2), 3);
        // Frames 0 to 5 at most, however long it is left.
        assert!(!live.wait(std::time::Duration::from_millis(1500)));
        assert!(live.frame(5).is_some(), "{} frames ready", live.frames_ready());
        assert!(live.frames_ready() <= 6, "{} frames ready past the lead", live.frames_ready());
        // A held run is superseded by a restart at once, and unpaced it runs to the end.
        let mut erosion = settings;
        erosion.effect_mut("erosion").unwrap().enabled = true;
        live.restart(erosion, 0);
        live.pace(None, 0);
        assert!(live.wait(std::time::Duration::from_secs(60)), "{:?}", live.error());
        assert_eq!(live.frames_ready(), live.frame_count());
    }

    #[test]
    fn run_to_end_gives_every_frame_in_order() {
        let shot = small_shot();
        let settings = LiveSettings::default();
        let frames = run_to_end(&shot, &settings, |_, _| {}).unwrap();
        assert_eq!(frames.len(), frame_count(&shot, &settings));
        assert!(frames.iter().enumerate().all(|(i, f)| f.index == i));
        assert!(frames.iter().all(|f| f.poses.len() == shot.tessellation.len()));
    }
}
