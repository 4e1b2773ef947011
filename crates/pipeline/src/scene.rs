//! The scene file: one TOML document describing a whole shot.
//!
//! ```toml
//! [input]                      # what was captured (required)
//! source = "builtin:runner"    # or a glTF clip "walk.glb#run"; or `pattern` below
//! # pattern = "capture/frame.####.ply"   # per-frame oriented clouds instead of a source
//! frames = "1-126"
//! fps = 50.0                   # frames per second of the capture
//! origin_frame = 1             # the frame at time 0
//!
//! [capture]                    # the virtual capture of a `source` (ignored for `pattern`)
//! points = 100000
//!
//! [cvt]
//! cells = 5000
//!
//! [tracking]
//! patches = 200
//!
//! [simulation]
//! extra_time = 1.0
//!
//! [[props]]
//! kind = "pendulum"
//! frame = "path"               # coordinates relative to the middle of the performer's path
//! pivot = [0.0, 3.0, 0.0]
//! bob = [0.0, 1.2, 0.0]
//!
//! [[effects]]
//! kind = "erosion"
//! start_time = 1.0
//! speed = 0.05
//!
//! [outputs]
//! dir = "out/shot"
//! ```
//!
//! Every table and key is optional except `[input]`; a missing key takes the default its
//! documentation gives (the defaults of the stage crates). Unknown keys, values of the wrong
//! type and values out of range are [`PipelineError::Scene`] errors naming the key's dotted
//! path and its line. `assets/demo.toml` in the repository is a commented example of every
//! section.
//!
//! Relative paths (`input.pattern`, `outputs.dir`, `cache.dir`) are relative to the working
//! directory of the process, as a render-farm job expects.

use serde::{Deserialize, Serialize};
use tessera_capture::{ActorSettings, CaptureSettings, SourceSpec};
use tessera_core::glam::{Quat, Vec3};
use tessera_core::{CellTracks, RigidPose, Tessellation};
use tessera_cvt::CvtSettings;
use tessera_effects as fx;
use tessera_sim::{CollisionSettings, Material, Prop, RecallSettings};
use tessera_track::{ObserveSettings, TemplateSettings, TrackSettings};

use crate::PipelineError;

mod inverse;

/// A whole scene. Build one with [`Scene::parse`] (or [`Scene::read`]); the fields are public
/// so that a program can change a setting before running it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// `[input]`: the capture (required in a file).
    pub input: Option<InputSection>,
    /// `[capture]`: how a `source` is captured.
    pub capture: CaptureSection,
    /// `[cvt]`: the per-frame tessellation.
    pub cvt: CvtSection,
    /// `[tracking]`: the template and the tracker.
    pub tracking: TrackingSection,
    /// `[simulation]`: the physics.
    pub simulation: SimulationSection,
    /// `[[props]]`: pendulums, blocks, projectiles.
    pub props: Vec<PropSection>,
    /// `[[effects]]`: effects, applied in order (combinable).
    pub effects: Vec<EffectSection>,
    /// `[outputs]`: what is written where.
    pub outputs: OutputsSection,
    /// `[cache]`: where stage results are kept.
    pub cache: CacheSection,
}

/// `[input]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputSection {
    /// An animated source to capture: `builtin:runner`, `builtin:jumper`, `builtin:rest`,
    /// `FILE.glb`, `FILE.glb#clip` (default none). Exactly one of `source` and `pattern`.
    pub source: Option<String>,
    /// Per-frame oriented point clouds, a pattern with a frame token: `dir/frame.####.ply`
    /// (default none).
    pub pattern: Option<String>,
    /// Frames of the shot: `1-126`, `1-240x2`, `1,5,9` (default `1-126`).
    pub frames: String,
    /// Frames per second of the capture (default 50).
    pub fps: f64,
    /// The frame number at time 0 (default 1).
    pub origin_frame: i64,
}

impl Default for InputSection {
    fn default() -> Self {
        InputSection {
            source: None,
            pattern: None,
            frames: "1-126".into(),
            fps: 50.0,
            origin_frame: 1,
        }
    }
}

/// `[capture]`: the virtual capture studio's settings (see `tessera_capture::CaptureSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaptureSection {
    /// Points per frame, outliers included (default 100 000).
    pub points: usize,
    /// Gaussian positional noise, metres (default 0.002).
    pub noise: f32,
    /// Noise on the normals' directions, radians (default 0).
    pub normal_noise: f32,
    /// Fraction of outlier points, 0 to 1 (default 0).
    pub outliers: f32,
    /// Holes per frame (default 0).
    pub holes: usize,
    /// Radius of each hole, metres (default 0.05).
    pub hole_radius: f32,
    /// Keep holes at the same place on the body (default false).
    pub holes_follow_surface: bool,
    /// Seed of every random draw (default 1).
    pub seed: u64,
    /// glTF clips loop past their end (default true).
    pub loop_clips: bool,
    /// `[capture.actor]`: the built-in actor.
    pub actor: ActorSection,
}

impl Default for CaptureSection {
    fn default() -> Self {
        let d = CaptureSettings::default();
        CaptureSection {
            points: d.points,
            noise: d.noise,
            normal_noise: d.normal_noise,
            outliers: d.outliers,
            holes: d.holes,
            hole_radius: d.hole_radius,
            holes_follow_surface: d.holes_follow_surface,
            seed: d.seed,
            loop_clips: d.loop_clips,
            actor: ActorSection::default(),
        }
    }
}

/// `[capture.actor]`: the built-in procedural actor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorSection {
    /// Grid spacing of its surface extraction, metres, 0.003 to 0.04 (default 0.02).
    pub resolution: f32,
    /// Height, metres (default 1.8).
    pub height: f32,
    /// Forward speed of the runner, metres per second (default 3).
    pub speed: f32,
    /// Length of one gait cycle, seconds (default 0.84).
    pub cycle: f32,
}

impl Default for ActorSection {
    fn default() -> Self {
        let d = ActorSettings::default();
        ActorSection { resolution: d.resolution, height: d.height, speed: d.speed, cycle: d.cycle }
    }
}

/// `[cvt]`: the clipped centroidal Voronoi tessellation of every frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CvtSection {
    /// Cells per frame, 10 to 200 000 (default 5000).
    pub cells: usize,
    /// L-BFGS iterations of every frame, 0 to 1000 (default 10).
    pub iterations: usize,
    /// L-BFGS iterations of the template frame, 0 to 1000 (default 50).
    pub template_iterations: usize,
    /// The template frame (default: the first frame of the shot).
    pub template_frame: Option<i64>,
    /// Seed of the sites; frame `f` uses `seed + f` (default 1).
    pub seed: u64,
}

impl Default for CvtSection {
    fn default() -> Self {
        CvtSection {
            cells: 5000,
            iterations: 10,
            template_iterations: 50,
            template_frame: None,
            seed: 1,
        }
    }
}

/// `[tracking]`: the template's patches and the tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingSection {
    /// Patches (rigid parts) of the template, at most the cell count (default 200).
    pub patches: usize,
    /// Surface points observed per frame (default 6000).
    pub surface_points: usize,
    /// EM iterations per frame (default: tessera-track's).
    pub em_iterations: usize,
    /// Weight of the local rigidity prior (default: tessera-track's).
    pub rigidity_weight: f64,
    /// Frames in the sliding window of the mean pose (default: tessera-track's, 10).
    pub window: usize,
    /// Seed of the patches and subsamples (default 1).
    pub seed: u64,
}

impl Default for TrackingSection {
    fn default() -> Self {
        let t = TrackSettings::default();
        TrackingSection {
            patches: TemplateSettings::default().patches,
            surface_points: ObserveSettings::default().surface_points,
            em_iterations: t.em_iterations,
            rigidity_weight: t.rigidity_weight,
            window: t.window,
            seed: 1,
        }
    }
}

/// `[simulation]`: the rigid-body world (see `tessera_sim::SimSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulationSection {
    /// Steps per second (default 60); one output frame per `record_every` steps.
    pub step_hz: f64,
    /// Solver substeps per step, 1 to 64 (default 4).
    pub substeps: usize,
    /// Gravity, metres per second squared (default [0, -9.81, 0]).
    pub gravity: [f32; 3],
    /// Threads, 0 for all cores (default 0). Results do not depend on it.
    pub threads: usize,
    /// Density of the cells, kg per cubic metre (default 1000).
    pub density: f64,
    /// Colliders shrink by this factor about the centroid, (0, 1] (default 0.95).
    pub shrink: f64,
    /// Most vertices per collider, 0 for all (default 0).
    pub collider_vertices: usize,
    /// Length unit of the solver, metres (default: the cell size).
    pub length_unit: Option<f32>,
    /// A ground plane (default true).
    pub ground: bool,
    /// Height of the ground, metres (default 0).
    pub ground_height: f32,
    /// Friction of the ground (default 0.8).
    pub ground_friction: f32,
    /// Friction of the cells (default 0.6).
    pub cell_friction: f32,
    /// Restitution of the cells (default 0).
    pub cell_restitution: f32,
    /// Record one frame every this many steps, at least 1 (default 1).
    pub record_every: u32,
    /// Seconds simulated after the last captured frame, at least 0 (default 0).
    pub extra_time: f64,
    /// `[simulation.recall]`: the spring to the tracked pose.
    pub recall: RecallSection,
    /// `[simulation.collisions]`: who collides with whom.
    pub collisions: CollisionsSection,
}

impl Default for SimulationSection {
    fn default() -> Self {
        let d = tessera_sim::SimSettings::default();
        SimulationSection {
            step_hz: d.step_hz,
            substeps: d.substeps,
            gravity: d.gravity.to_array(),
            threads: d.threads,
            density: d.density,
            shrink: d.shrink,
            collider_vertices: d.collider_vertices,
            length_unit: d.length_unit,
            ground: d.ground.is_some(),
            ground_height: d.ground_height,
            ground_friction: d.ground.map_or(0.8, |m| m.friction),
            cell_friction: d.cell_material.friction,
            cell_restitution: d.cell_material.restitution,
            record_every: 1,
            extra_time: 0.0,
            recall: RecallSection::default(),
            collisions: CollisionsSection::default(),
        }
    }
}

/// `[simulation.recall]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecallSection {
    /// Natural frequency of the spring, Hz, at least 0 (default 10).
    pub stiffness_hz: f64,
    /// Damping ratio, at least 0 (default 1: critical).
    pub damping_ratio: f64,
    /// Feed the tracked velocity forward (default true).
    pub feed_forward: bool,
    /// Cancel gravity on attached cells (default true).
    pub gravity_compensation: bool,
    /// Recall the rotation too (default true).
    pub rotation: bool,
}

impl Default for RecallSection {
    fn default() -> Self {
        let d = RecallSettings::default();
        RecallSection {
            stiffness_hz: d.stiffness_hz,
            damping_ratio: d.damping_ratio,
            feed_forward: d.feed_forward,
            gravity_compensation: d.gravity_compensation,
            rotation: d.rotation,
        }
    }
}

/// `[simulation.collisions]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionsSection {
    /// Attached cells collide with the ground (default false).
    pub attached_vs_ground: bool,
    /// Attached cells collide with props (default true).
    pub attached_vs_props: bool,
    /// Copies made by effects collide with cells (default false).
    pub copies_vs_cells: bool,
}

impl Default for CollisionsSection {
    fn default() -> Self {
        let d = CollisionSettings::default();
        CollisionsSection {
            attached_vs_ground: d.attached_vs_ground,
            attached_vs_props: d.attached_vs_props,
            copies_vs_cells: d.copies_vs_cells,
        }
    }
}

/// The frame prop coordinates are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PropFrame {
    /// World coordinates, metres (default).
    #[default]
    World,
    /// Relative to the middle of the performer's path on the ground: x along the path, y up,
    /// z to the side. A pendulum without `release_time` is then released so that it reaches
    /// its lowest point when the performer passes the middle of the path.
    Path,
}

/// `[[props]]`: one prop, chosen by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PropSection {
    /// A heavy ball swinging on a pivot.
    Pendulum {
        /// Coordinate frame (default `world`).
        #[serde(default)]
        frame: PropFrame,
        /// The joint, metres (default [0, 3, 0]).
        #[serde(default = "default_pivot")]
        pivot: [f32; 3],
        /// The ball at rest, metres (default [0, 1.2, 0]).
        #[serde(default = "default_bob")]
        bob: [f32; 3],
        /// Radius, metres (default 0.2).
        #[serde(default = "default_radius")]
        radius: f32,
        /// Swing axis (default [1, 0, 0]: in the path frame, swings across the path).
        #[serde(default = "default_axis")]
        axis: [f32; 3],
        /// Angle it is let go from, radians (default 1.1).
        #[serde(default = "default_angle")]
        start_angle: f32,
        /// When it is let go, seconds (default: see [`PropFrame::Path`]; 0 in `world`).
        #[serde(default)]
        release_time: Option<f64>,
        /// Density, kg per cubic metre (default 7800, steel).
        #[serde(default = "default_steel")]
        density: f32,
    },
    /// A fixed box.
    Block {
        /// Coordinate frame (default `world`).
        #[serde(default)]
        frame: PropFrame,
        /// Centre, metres (default [0, 0.3, 0]).
        #[serde(default = "default_block_center")]
        center: [f32; 3],
        /// Half extents, metres (default [0.2, 0.3, 0.4]).
        #[serde(default = "default_half_extents")]
        half_extents: [f32; 3],
    },
    /// A ball launched at a time.
    Projectile {
        /// Coordinate frame (default `world`).
        #[serde(default)]
        frame: PropFrame,
        /// Start, metres (default [0, 1.1, -2]).
        #[serde(default = "default_projectile_start")]
        start: [f32; 3],
        /// Radius, metres (default 0.08).
        #[serde(default = "default_projectile_radius")]
        radius: f32,
        /// Density, kg per cubic metre (default 500).
        #[serde(default = "default_projectile_density")]
        density: f32,
        /// Velocity, metres per second (default [0, 2, 12]).
        #[serde(default = "default_projectile_velocity")]
        velocity: [f32; 3],
        /// Launch time, seconds (default 0).
        #[serde(default)]
        launch_time: f64,
    },
}

fn default_pivot() -> [f32; 3] {
    [0.0, 3.0, 0.0]
}
fn default_bob() -> [f32; 3] {
    [0.0, 1.2, 0.0]
}
fn default_radius() -> f32 {
    0.2
}
fn default_axis() -> [f32; 3] {
    [1.0, 0.0, 0.0]
}
fn default_angle() -> f32 {
    1.1
}
fn default_steel() -> f32 {
    7800.0
}
fn default_block_center() -> [f32; 3] {
    [0.0, 0.3, 0.0]
}
fn default_half_extents() -> [f32; 3] {
    [0.2, 0.3, 0.4]
}
fn default_projectile_start() -> [f32; 3] {
    [0.0, 1.1, -2.0]
}
fn default_projectile_radius() -> f32 {
    0.08
}
fn default_projectile_density() -> f32 {
    500.0
}
fn default_projectile_velocity() -> [f32; 3] {
    [0.0, 2.0, 12.0]
}

/// A cell selection in a scene file: `{ kind = "top", axis = [0, 1, 0], fraction = 0.2 }`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RegionSection {
    /// Every cell (default).
    #[default]
    All,
    /// No cell.
    None,
    /// Centroids inside an axis-aligned box, metres.
    Box {
        /// Lower corner.
        min: [f32; 3],
        /// Upper corner.
        max: [f32; 3],
    },
    /// Centroids inside a ball.
    Sphere {
        /// Centre, metres.
        center: [f32; 3],
        /// Radius, metres.
        radius: f32,
    },
    /// Centroids on the side of a plane the normal points to.
    HalfSpace {
        /// A point of the plane.
        point: [f32; 3],
        /// The normal.
        normal: [f32; 3],
    },
    /// The top `fraction` of the shape's extent along `axis`.
    Top {
        /// The axis (default [0, 1, 0]).
        #[serde(default = "default_up")]
        axis: [f32; 3],
        /// Fraction of the extent, 0 to 1.
        fraction: f32,
    },
    /// Cells whose depth (distance to the surface) is in `[min, max]`, metres.
    Depth {
        /// Least depth.
        min: f64,
        /// Greatest depth.
        max: f64,
    },
    /// Boundary cells.
    Boundary,
    /// These cells.
    Cells {
        /// Cell indices.
        list: Vec<u32>,
    },
    /// Any of the regions.
    Union {
        /// The regions.
        regions: Vec<RegionSection>,
    },
    /// All of the regions.
    Intersection {
        /// The regions.
        regions: Vec<RegionSection>,
    },
    /// Not the region.
    Not {
        /// The region.
        region: Box<RegionSection>,
    },
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

impl RegionSection {
    /// The effects crate's region.
    pub fn to_region(&self) -> fx::Region {
        let v = Vec3::from_array;
        match self {
            RegionSection::All => fx::Region::All,
            RegionSection::None => fx::Region::None,
            RegionSection::Box { min, max } => fx::Region::Box { min: v(*min), max: v(*max) },
            RegionSection::Sphere { center, radius } => {
                fx::Region::Sphere { center: v(*center), radius: *radius }
            }
            RegionSection::HalfSpace { point, normal } => {
                fx::Region::HalfSpace { point: v(*point), normal: v(*normal) }
            }
            RegionSection::Top { axis, fraction } => {
                fx::Region::Top { axis: v(*axis), fraction: *fraction }
            }
            RegionSection::Depth { min, max } => fx::Region::Depth { min: *min, max: *max },
            RegionSection::Boundary => fx::Region::Boundary,
            RegionSection::Cells { list } => fx::Region::Cells(list.clone()),
            RegionSection::Union { regions } => {
                fx::Region::Union(regions.iter().map(RegionSection::to_region).collect())
            }
            RegionSection::Intersection { regions } => {
                fx::Region::Intersection(regions.iter().map(RegionSection::to_region).collect())
            }
            RegionSection::Not { region } => fx::Region::Not(Box::new(region.to_region())),
        }
    }
}

fn selection(cells: &RegionSection, at: Option<f64>) -> fx::Selection {
    fx::Selection {
        region: cells.to_region(),
        frame: at.map_or(fx::RegionFrame::Rest, fx::RegionFrame::AcquiredAt),
    }
}

/// `[[effects]]`: one effect, chosen by `kind`. Every effect takes `cells` (a
/// [`RegionSection`], default every cell) and `cells_at_time` (test the region at the tracked
/// poses of that time, seconds, instead of the rest pose).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EffectSection {
    /// Cells released after a delay proportional to their depth.
    Erosion(ErosionSection),
    /// Cells knocked off their trajectory are released.
    Rupture(RuptureSection),
    /// Heat diffuses on the cell graph; hot cells are released.
    Heat(HeatSection),
    /// The recall weakens so the shape sags.
    GravityPull(GravityPullSection),
    /// Ghost copies that slow down and erode.
    Persistence(PersistenceSection),
    /// A twist, wave or inflation of the targets.
    Distortion(DistortionSection),
    /// Released cells fly back.
    Reassembly(ReassemblySection),
    /// Morphing into another performance: not available in scene files yet (it needs a
    /// second tracked performance); accepted by the parser so the error can say so.
    Morph(toml::Table),
}

/// `kind = "erosion"` (see `tessera_effects::ErosionSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErosionSection {
    /// When erosion starts, seconds (default 0).
    pub start_time: f64,
    /// Depth eroded per second, metres per second, > 0 (default 0.1).
    pub speed: f64,
    /// Inside-out instead of outside-in (default false).
    pub reverse: bool,
    /// Random delay added per cell, seconds (default 0).
    pub jitter: f64,
    /// Seed of the jitter (default 1).
    pub seed: u64,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for ErosionSection {
    fn default() -> Self {
        let d = fx::ErosionSettings::default();
        ErosionSection {
            start_time: d.start_time,
            speed: d.speed,
            reverse: d.reverse,
            jitter: d.jitter,
            seed: d.seed,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "rupture"` (see `tessera_effects::RuptureSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuptureSection {
    /// Release when the recall acceleration passes this, m/s^2 (default 40; `none` is 0 here:
    /// give 0 to disable).
    pub recall_threshold: f32,
    /// Release when a contact force per kilogram passes this, m/s^2 (default 0: off).
    pub contact_threshold: f32,
    /// When rupture starts, seconds (default 0).
    pub start_time: f64,
    /// Neighbours of a released cell follow it (default false).
    pub glue: bool,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for RuptureSection {
    fn default() -> Self {
        let d = fx::RuptureSettings::default();
        RuptureSection {
            recall_threshold: d.recall_threshold.unwrap_or(0.0),
            contact_threshold: d.contact_threshold.unwrap_or(0.0),
            start_time: d.start_time,
            glue: d.glue.enabled,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "heat"` (see `tessera_effects::HeatSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeatSection {
    /// The heated cells (default the top 10% of the shape).
    pub source: RegionSection,
    /// Their temperature (default 1).
    pub source_temperature: f64,
    /// Keep the source at its temperature (default true).
    pub hold_source: bool,
    /// Release above this temperature (default 0.5).
    pub threshold: f64,
    /// Diffusivity, per second (default 0.05).
    pub diffusivity: f64,
    /// When heating starts, seconds (default 0).
    pub start_time: f64,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for HeatSection {
    fn default() -> Self {
        let d = fx::HeatSettings::default();
        HeatSection {
            source: RegionSection::Top { axis: [0.0, 1.0, 0.0], fraction: 0.1 },
            source_temperature: d.source_temperature,
            hold_source: d.hold_source,
            threshold: d.threshold,
            diffusivity: d.diffusivity,
            start_time: d.start_time,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "gravity_pull"` (see `tessera_effects::GravityPullSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GravityPullSection {
    /// When the recall starts weakening, seconds (default 0).
    pub start_time: f64,
    /// Seconds to reach `final_scale` (default 2).
    pub duration: f64,
    /// Recall strength at the end, 0 to 1 (default 0.05).
    pub final_scale: f32,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for GravityPullSection {
    fn default() -> Self {
        let d = fx::GravityPullSettings::default();
        GravityPullSection {
            start_time: d.start_time,
            duration: d.duration,
            final_scale: d.final_scale,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "persistence"` (see `tessera_effects::PersistenceSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PersistenceSection {
    /// First copy, seconds (default 0).
    pub start_time: f64,
    /// Seconds between copies (default 0.25).
    pub interval: f64,
    /// No copy after this time, seconds (default none).
    pub end_time: Option<f64>,
    /// Lifetime of a copy, seconds (default 1).
    pub lifetime: f64,
    /// How fast a copy slows down, per second (default 2).
    pub deceleration: f64,
    /// Share of the lifetime before a copy erodes (default 0.3).
    pub erosion_start: f64,
    /// Eroded cells `vanish` or `fall` (default `vanish`).
    pub erosion: String,
    /// Most live copies (default 4).
    pub max_copies: usize,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for PersistenceSection {
    fn default() -> Self {
        let d = fx::PersistenceSettings::default();
        PersistenceSection {
            start_time: d.start_time,
            interval: d.interval,
            end_time: d.end_time,
            lifetime: d.lifetime,
            deceleration: d.deceleration,
            erosion_start: d.erosion_start,
            erosion: "vanish".into(),
            max_copies: d.max_copies,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "distortion"`: a twist (`field = "twist"`, `origin`, `axis`, `rate`), a wave
/// (`"wave"`, `direction`, `amplitude`, `wavelength`, `wave_speed`) or an inflation
/// (`"inflate"`, `origin`, `factor`) (see `tessera_effects::DistortionSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistortionSection {
    /// `twist`, `wave` or `inflate` (default `twist`).
    pub field: String,
    /// Twist axis point / inflation centre, metres (default origin).
    pub origin: [f32; 3],
    /// Twist axis (default [0, 1, 0]).
    pub axis: [f32; 3],
    /// Twist rate, radians per metre (default 1).
    pub rate: f32,
    /// Wave direction (default [1, 0, 0]).
    pub direction: [f32; 3],
    /// Wave displacement, metres (default [0, 0.05, 0]).
    pub amplitude: [f32; 3],
    /// Wavelength, metres (default 0.5).
    pub wavelength: f32,
    /// Wave speed, metres per second (default 1).
    pub wave_speed: f32,
    /// Inflation factor (default 1.2).
    pub factor: f32,
    /// Evaluate in the `rest` pose or the `world` (default `rest`).
    pub space: String,
    /// Strength, 0 to 1 (default 1).
    pub strength: f32,
    /// Start, seconds (default 0).
    pub start_time: f64,
    /// Ramp-in, seconds (default 0.5).
    pub ramp: f64,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for DistortionSection {
    fn default() -> Self {
        let d = fx::DistortionSettings::default();
        DistortionSection {
            field: "twist".into(),
            origin: [0.0; 3],
            axis: [0.0, 1.0, 0.0],
            rate: 1.0,
            direction: [1.0, 0.0, 0.0],
            amplitude: [0.0, 0.05, 0.0],
            wavelength: 0.5,
            wave_speed: 1.0,
            factor: 1.2,
            space: "rest".into(),
            strength: d.strength,
            start_time: d.start_time,
            ramp: d.ramp,
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// `kind = "reassembly"` (see `tessera_effects::ReassemblySettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReassemblySection {
    /// When the first cell is recalled, seconds (default 1).
    pub start_time: f64,
    /// Seconds over which the cells are recalled (default 1).
    pub spread: f64,
    /// Ramp of each cell's recall, seconds (default 0.5).
    pub ramp: f64,
    /// Initial recall strength, 0 to 1 (default 0.05).
    pub initial_scale: f32,
    /// Returning cells pass through others (default true).
    pub pass_through: bool,
    /// `inside_out`, `outside_in`, `last_released_first`, `first_released_first` or
    /// `nearest` (default `inside_out`).
    pub order: String,
    /// The cells (default all).
    pub cells: RegionSection,
    /// Test `cells` at the tracked poses of this time, seconds (default: rest pose).
    pub cells_at_time: Option<f64>,
}

impl Default for ReassemblySection {
    fn default() -> Self {
        let d = fx::ReassemblySettings::default();
        ReassemblySection {
            start_time: d.start_time,
            spread: d.spread,
            ramp: d.ramp,
            initial_scale: d.initial_scale,
            pass_through: d.pass_through,
            order: "inside_out".into(),
            cells: RegionSection::All,
            cells_at_time: None,
        }
    }
}

/// Mesh sequences written by the export stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshesOutput {
    /// One PLY per frame (default).
    #[default]
    Ply,
    /// One OBJ per frame.
    Obj,
    /// None.
    None,
}

/// `[outputs]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputsSection {
    /// The folder everything is written to (default `out/shot`).
    pub dir: String,
    /// Base name of the files (default `shot`).
    pub name: String,
    /// glTF binary `NAME.glb` (default true).
    pub gltf: bool,
    /// USD text `NAME.usda` (default true).
    pub usd: bool,
    /// Rigid VAT textures under `vat/` (default true).
    pub vat: bool,
    /// Per-frame meshes under `meshes/`: `ply`, `obj` or `none` (default `ply`).
    pub meshes: MeshesOutput,
    /// Per-frame Houdini points under `points/` (default true).
    pub points: bool,
}

impl Default for OutputsSection {
    fn default() -> Self {
        OutputsSection {
            dir: "out/shot".into(),
            name: "shot".into(),
            gltf: true,
            usd: true,
            vat: true,
            meshes: MeshesOutput::Ply,
            points: true,
        }
    }
}

/// `[cache]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CacheSection {
    /// The cache folder (default `OUTPUTS_DIR/cache`).
    pub dir: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// Parsing with locations.

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn path_string(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    if s.is_empty() { "(document)".into() } else { s }
}

fn key(k: &str) -> Seg {
    Seg::Key(k.to_string())
}

/// The 1-based line of byte `offset`.
fn line_at(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The line of the deepest part of `path` present in the document (1 when none is).
fn line_of(text: &str, path: &[Seg]) -> usize {
    let Ok(doc) = toml::de::DeTable::parse(text) else { return 1 };
    let mut line = 1;
    let mut table: Option<&toml::de::DeTable<'_>> = Some(doc.get_ref());
    let mut array: Option<&toml::de::DeArray<'_>> = None;
    for seg in path {
        let next = match (seg, table, array) {
            (Seg::Key(k), Some(t), _) => {
                t.iter().find(|(name, _)| name.get_ref() == k).map(|(name, value)| {
                    line = line_at(text, name.span().start);
                    value
                })
            }
            (Seg::Index(i), _, Some(a)) => {
                a.get(*i).inspect(|value| line = line_at(text, value.span().start))
            }
            _ => None,
        };
        let Some(value) = next else { break };
        table = value.get_ref().as_table();
        array = value.get_ref().as_array();
    }
    line
}

fn scene_error(file: &str, text: &str, path: &[Seg], message: impl Into<String>) -> PipelineError {
    PipelineError::Scene {
        file: file.to_string(),
        line: line_of(text, path),
        key: path_string(path),
        message: message.into(),
    }
}

/// Finds the smallest part of the document that alone makes deserialisation fail: a single
/// key (keeping a table's `kind`), descending while a single child still fails. Returns its
/// path and the error of the deepest failing probe.
fn culprit(
    doc: &toml::Table,
    fails: &dyn Fn(&toml::Table) -> Option<String>,
) -> (Vec<Seg>, Option<String>) {
    // `wrap` rebuilds a whole document around a replacement of the current node.
    fn descend(
        node: &toml::Value,
        wrap: &dyn Fn(toml::Value) -> toml::Table,
        fails: &dyn Fn(&toml::Table) -> Option<String>,
        path: &mut Vec<Seg>,
    ) -> Option<String> {
        match node {
            toml::Value::Table(t) => {
                let kind = t.get("kind").cloned();
                if let Some(kind) = &kind {
                    let mut alone = toml::Table::new();
                    alone.insert("kind".into(), kind.clone());
                    if let Some(msg) = fails(&wrap(toml::Value::Table(alone))) {
                        path.push(key("kind"));
                        return Some(msg);
                    }
                }
                for (k, child) in t {
                    if k == "kind" {
                        continue;
                    }
                    let only = |v: toml::Value| {
                        let mut m = toml::Table::new();
                        if let Some(kind) = &kind {
                            m.insert("kind".into(), kind.clone());
                        }
                        m.insert(k.clone(), v);
                        toml::Value::Table(m)
                    };
                    if let Some(msg) = fails(&wrap(only(child.clone()))) {
                        path.push(key(k));
                        // When the key fails even with an empty value, the key itself is
                        // at fault (an unknown table), not something inside it.
                        if let Some(empty) = emptied(child)
                            && let Some(m) = fails(&wrap(only(empty)))
                        {
                            return Some(m);
                        }
                        let deeper = descend(child, &|v| wrap(only(v)), fails, path);
                        return Some(deeper.unwrap_or(msg));
                    }
                }
                None
            }
            toml::Value::Array(items) => {
                for (i, child) in items.iter().enumerate() {
                    let only = |v: toml::Value| toml::Value::Array(vec![v]);
                    if let Some(msg) = fails(&wrap(only(child.clone()))) {
                        path.push(Seg::Index(i));
                        let deeper = descend(child, &|v| wrap(only(v)), fails, path);
                        return Some(deeper.unwrap_or(msg));
                    }
                }
                None
            }
            _ => None,
        }
    }
    /// The same container with nothing in it (a table keeps its `kind`).
    fn emptied(v: &toml::Value) -> Option<toml::Value> {
        match v {
            toml::Value::Table(t) => {
                let mut m = toml::Table::new();
                if let Some(kind) = t.get("kind") {
                    m.insert("kind".into(), kind.clone());
                }
                Some(toml::Value::Table(m))
            }
            toml::Value::Array(_) => Some(toml::Value::Array(Vec::new())),
            _ => None,
        }
    }
    let mut path = Vec::new();
    let root = toml::Value::Table(doc.clone());
    let msg = descend(
        &root,
        &|v| match v {
            toml::Value::Table(t) => t,
            _ => toml::Table::new(),
        },
        fails,
        &mut path,
    );
    (path, msg)
}

/// Strips toml's own location decoration from a message (the scene error adds its own).
fn clean(message: &str) -> String {
    let first = message.lines().find(|l| !l.trim().is_empty()).unwrap_or(message);
    first.trim().trim_start_matches("TOML parse error").trim().to_string()
}

impl Scene {
    /// Reads and checks a scene file.
    pub fn read(path: &std::path::Path) -> Result<Scene, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
        Scene::parse(&text, &path.display().to_string())
    }

    /// Parses and checks a scene; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scene, PipelineError> {
        // Syntax first, with toml's own span.
        if let Err(e) = toml::de::DeTable::parse(text) {
            let line = e.span().map_or(1, |s| line_at(text, s.start));
            return Err(PipelineError::Scene {
                file: file.into(),
                line,
                key: "(document)".into(),
                message: clean(e.message()),
            });
        }
        let doc: toml::Table = toml::from_str(text).map_err(|e| PipelineError::Scene {
            file: file.into(),
            line: e.span().map_or(1, |s| line_at(text, s.start)),
            key: "(document)".into(),
            message: clean(e.message()),
        })?;
        let scene = match Scene::deserialize(toml::Value::Table(doc.clone())) {
            Ok(s) => s,
            Err(e) => {
                let fails = |t: &toml::Table| {
                    Scene::deserialize(toml::Value::Table(t.clone())).err().map(|e| e.to_string())
                };
                let (path, msg) = culprit(&doc, &fails);
                let message = clean(&msg.unwrap_or_else(|| e.to_string()));
                return Err(scene_error(file, text, &path, message));
            }
        };
        scene.check().map_err(|(path, message)| scene_error(file, text, &path, message))?;
        Ok(scene)
    }

    /// The scene of `tessera demo`: the built-in runner, eroding under gravity while a
    /// pendulum knocks chunks off; `frames` and `cells` size it.
    pub fn demo(frames: &str, cells: usize, points: usize) -> Scene {
        Scene {
            input: Some(InputSection {
                source: Some("builtin:runner".into()),
                frames: frames.into(),
                ..InputSection::default()
            }),
            capture: CaptureSection { points, ..CaptureSection::default() },
            cvt: CvtSection { cells, ..CvtSection::default() },
            tracking: TrackingSection {
                patches: (cells / 25).clamp(1, 200),
                ..TrackingSection::default()
            },
            simulation: SimulationSection { extra_time: 1.0, ..SimulationSection::default() },
            props: vec![PropSection::Pendulum {
                frame: PropFrame::Path,
                pivot: default_pivot(),
                bob: default_bob(),
                radius: default_radius(),
                axis: default_axis(),
                start_angle: default_angle(),
                release_time: None,
                density: default_steel(),
            }],
            effects: vec![
                EffectSection::Rupture(RuptureSection::default()),
                EffectSection::Erosion(ErosionSection {
                    start_time: 1.0,
                    speed: 0.05,
                    ..ErosionSection::default()
                }),
            ],
            outputs: OutputsSection {
                dir: "out/demo".into(),
                name: "demo".into(),
                ..OutputsSection::default()
            },
            cache: CacheSection::default(),
        }
    }

    /// The input section (a scene built in code may lack one: that is the error a file gets).
    pub fn input(&self) -> Result<&InputSection, PipelineError> {
        self.input.as_ref().ok_or_else(|| PipelineError::Scene {
            file: "(scene)".into(),
            line: 1,
            key: "input".into(),
            message: "missing input: give an [input] table with `source` or `pattern`".into(),
        })
    }

    /// The frames of the shot, sorted.
    pub fn frames(&self) -> Result<Vec<i64>, PipelineError> {
        let input = self.input()?;
        let mut frames =
            tessera_io::FrameSpec::parse(&input.frames).map_err(|e| PipelineError::Scene {
                file: "(scene)".into(),
                line: 1,
                key: "input.frames".into(),
                message: e.to_string(),
            })?;
        frames.sort_unstable();
        frames.dedup();
        Ok(frames)
    }

    /// The capture settings of `frames`.
    pub fn capture_settings(&self, frames: Vec<i64>) -> CaptureSettings {
        let c = &self.capture;
        let (fps, origin) = self.input.as_ref().map_or((50.0, 1), |i| (i.fps, i.origin_frame));
        CaptureSettings {
            frames,
            fps,
            origin_frame: origin,
            points: c.points,
            noise: c.noise,
            normal_noise: c.normal_noise,
            outliers: c.outliers,
            holes: c.holes,
            hole_radius: c.hole_radius,
            holes_follow_surface: c.holes_follow_surface,
            seed: c.seed,
            loop_clips: c.loop_clips,
            actor: ActorSettings {
                resolution: c.actor.resolution,
                height: c.actor.height,
                speed: c.actor.speed,
                cycle: c.actor.cycle,
                ..ActorSettings::default()
            },
            ..CaptureSettings::default()
        }
    }

    /// CVT settings of frame `frame` (the template's when `template`).
    pub fn cvt_settings(&self, frame: i64, template: bool) -> CvtSettings {
        let mut s = CvtSettings {
            cells: self.cvt.cells,
            seed: self.cvt.seed.wrapping_add(frame as u64),
            ..CvtSettings::default()
        };
        s.optimizer.iterations =
            if template { self.cvt.template_iterations } else { self.cvt.iterations };
        s
    }

    /// Template settings.
    pub fn template_settings(&self) -> TemplateSettings {
        TemplateSettings {
            patches: self.tracking.patches,
            surface_points: self.tracking.surface_points,
            seed: self.tracking.seed,
            ..TemplateSettings::default()
        }
    }

    /// Observation settings.
    pub fn observe_settings(&self) -> ObserveSettings {
        ObserveSettings { surface_points: self.tracking.surface_points, seed: self.tracking.seed }
    }

    /// Tracker settings.
    pub fn track_settings(&self) -> TrackSettings {
        TrackSettings {
            em_iterations: self.tracking.em_iterations,
            rigidity_weight: self.tracking.rigidity_weight,
            window: self.tracking.window,
            ..TrackSettings::default()
        }
    }

    /// Simulation settings.
    pub fn sim_settings(&self) -> tessera_sim::SimSettings {
        let s = &self.simulation;
        let d = tessera_sim::SimSettings::default();
        tessera_sim::SimSettings {
            step_hz: s.step_hz,
            substeps: s.substeps,
            gravity: Vec3::from_array(s.gravity),
            threads: s.threads,
            density: s.density,
            shrink: s.shrink,
            collider_vertices: s.collider_vertices,
            length_unit: s.length_unit,
            ground: s.ground.then(|| Material::new(s.ground_friction, 0.0)),
            ground_height: s.ground_height,
            cell_material: Material::new(s.cell_friction, s.cell_restitution),
            recall: RecallSettings {
                stiffness_hz: s.recall.stiffness_hz,
                damping_ratio: s.recall.damping_ratio,
                feed_forward: s.recall.feed_forward,
                gravity_compensation: s.recall.gravity_compensation,
                rotation: s.recall.rotation,
            },
            collisions: CollisionSettings {
                attached_vs_ground: s.collisions.attached_vs_ground,
                attached_vs_props: s.collisions.attached_vs_props,
                copies_vs_cells: s.collisions.copies_vs_cells,
            },
            ..d
        }
    }

    /// Run settings of the shot.
    pub fn run_settings(&self) -> tessera_sim::RunSettings {
        tessera_sim::RunSettings {
            record_every: self.simulation.record_every,
            extra_time: self.simulation.extra_time,
        }
    }

    /// The effects' settings, in order.
    ///
    /// # Errors
    /// A value the effects crate cannot take (a morph, an unknown name), naming the effect's
    /// index and key.
    pub fn effect_settings(
        &self,
    ) -> Result<Vec<fx::EffectSettings>, (usize, &'static str, String)> {
        self.effects
            .iter()
            .enumerate()
            .map(|(i, e)| effect_settings(e).map_err(|(k, m)| (i, k, m)))
            .collect()
    }

    /// The props, placed against the performer's path in `tracks` where they ask for it.
    pub fn props(&self, tessellation: &Tessellation, tracks: &CellTracks) -> Vec<Prop> {
        let path = PathFrame::of(tessellation, tracks, self.simulation.gravity);
        self.props.iter().map(|p| prop(p, &path)).collect()
    }

    /// Checks every range the stages would refuse, returning the key path and message.
    fn check(&self) -> Result<(), (Vec<Seg>, String)> {
        let Some(input) = &self.input else {
            return Err((
                vec![key("input")],
                "missing input: give an [input] table with `source` (e.g. \"builtin:runner\") \
                 or `pattern` (e.g. \"capture/frame.####.ply\")"
                    .into(),
            ));
        };
        let at = |k: &str| vec![key("input"), key(k)];
        match (&input.source, &input.pattern) {
            (None, None) => {
                return Err((
                    vec![key("input")],
                    "missing input: give `source` (e.g. \"builtin:runner\") or `pattern`".into(),
                ));
            }
            (Some(_), Some(_)) => {
                return Err((at("pattern"), "give `source` or `pattern`, not both".into()));
            }
            (Some(s), None) => {
                SourceSpec::parse(s).map_err(|e| (at("source"), e.to_string()))?;
            }
            (None, Some(p)) => {
                tessera_io::FramePattern::parse(p).map_err(|e| (at("pattern"), e.to_string()))?;
            }
        }
        let frames = self.frames().map_err(|e| (at("frames"), scene_message(e)))?;
        if frames.len() < 2 {
            return Err((at("frames"), "a shot needs at least 2 frames".into()));
        }
        if frames.len() > 100_000 {
            return Err((at("frames"), format!("{} frames: at most 100 000", frames.len())));
        }
        if !(input.fps.is_finite() && input.fps > 0.0 && input.fps <= 10_000.0) {
            return Err((
                at("fps"),
                format!("{}: must be in (0, 10000] frames per second", input.fps),
            ));
        }
        let capture = self.capture_settings(frames.clone());
        if let Err(e) = capture.validate() {
            let name = match &e {
                tessera_capture::CaptureError::InvalidSetting { name, .. } => *name,
                _ => "",
            };
            let mut path = vec![key("capture")];
            path.extend(name.split('.').filter(|s| !s.is_empty()).map(key));
            return Err((path, e.to_string()));
        }
        let cvt = |k: &str| vec![key("cvt"), key(k)];
        if !(10..=200_000).contains(&self.cvt.cells) {
            return Err((
                cvt("cells"),
                format!("{}: must be between 10 and 200 000", self.cvt.cells),
            ));
        }
        if self.cvt.iterations > 1000 {
            return Err((cvt("iterations"), format!("{}: at most 1000", self.cvt.iterations)));
        }
        if self.cvt.template_iterations > 1000 {
            return Err((
                cvt("template_iterations"),
                format!("{}: at most 1000", self.cvt.template_iterations),
            ));
        }
        if let Some(t) = self.cvt.template_frame
            && !frames.contains(&t)
        {
            return Err((
                cvt("template_frame"),
                format!("frame {t} is not among the shot's frames ({})", input.frames),
            ));
        }
        let tr = |k: &str| vec![key("tracking"), key(k)];
        if self.tracking.patches == 0 || self.tracking.patches > self.cvt.cells {
            return Err((
                tr("patches"),
                format!(
                    "{}: must be between 1 and the cell count ({})",
                    self.tracking.patches, self.cvt.cells
                ),
            ));
        }
        let track_err = |e: tessera_track::TrackError| {
            let name = match &e {
                tessera_track::TrackError::InvalidSetting { name, .. } => {
                    name.rsplit('.').next().unwrap_or(name).to_string()
                }
                _ => String::new(),
            };
            let mut path = vec![key("tracking")];
            if !name.is_empty() {
                path.push(Seg::Key(name));
            }
            (path, e.to_string())
        };
        self.template_settings().validate().map_err(track_err)?;
        self.track_settings().validate().map_err(track_err)?;
        let sim = |k: &str| vec![key("simulation"), key(k)];
        if let Err(e) = self.sim_settings().validate() {
            let mut path = vec![key("simulation")];
            if let tessera_sim::SimError::BadSetting { name, .. } = &e {
                path.extend(name.split('.').map(key));
            }
            return Err((path, e.to_string()));
        }
        if self.simulation.record_every == 0 {
            return Err((sim("record_every"), "0: must be at least 1".into()));
        }
        if !(self.simulation.extra_time.is_finite()
            && (0.0..=600.0).contains(&self.simulation.extra_time))
        {
            return Err((
                sim("extra_time"),
                format!("{}: must be between 0 and 600 seconds", self.simulation.extra_time),
            ));
        }
        let identity = PathFrame::identity();
        for (i, p) in self.props.iter().enumerate() {
            prop(p, &identity)
                .validate(i)
                .map_err(|e| (vec![key("props"), Seg::Index(i)], e.to_string()))?;
        }
        let effects = self
            .effect_settings()
            .map_err(|(i, k, m)| (vec![key("effects"), Seg::Index(i), key(k)], m))?;
        for (i, e) in effects.iter().enumerate() {
            if let Err(err) = e.build(None) {
                let mut path = vec![key("effects"), Seg::Index(i)];
                if let tessera_effects::EffectError::BadSetting { name, .. } = &err {
                    let first = name.split(['.', ' ', '/']).next().unwrap_or(name);
                    if !first.is_empty() {
                        path.push(key(first));
                    }
                }
                return Err((path, err.to_string()));
            }
        }
        let out = |k: &str| vec![key("outputs"), key(k)];
        if self.outputs.dir.trim().is_empty() {
            return Err((out("dir"), "must name a folder".into()));
        }
        if self.outputs.name.is_empty()
            || self.outputs.name.contains(['/', '\\'])
            || self.outputs.name.starts_with('.')
        {
            return Err((
                out("name"),
                format!("`{}`: must be a plain file name", self.outputs.name),
            ));
        }
        Ok(())
    }
}

fn scene_message(e: PipelineError) -> String {
    match e {
        PipelineError::Scene { message, .. } => message,
        other => other.to_string(),
    }
}

fn effect_settings(e: &EffectSection) -> Result<fx::EffectSettings, (&'static str, String)> {
    let opt = |x: f32| if x > 0.0 { Some(x) } else { None };
    Ok(match e {
        EffectSection::Erosion(s) => fx::EffectSettings::Erosion(fx::ErosionSettings {
            start_time: s.start_time,
            speed: s.speed,
            reverse: s.reverse,
            jitter: s.jitter,
            seed: s.seed,
            cells: selection(&s.cells, s.cells_at_time),
        }),
        EffectSection::Rupture(s) => fx::EffectSettings::Rupture(fx::RuptureSettings {
            recall_threshold: opt(s.recall_threshold),
            contact_threshold: opt(s.contact_threshold),
            start_time: s.start_time,
            glue: fx::GlueSettings { enabled: s.glue, ..fx::GlueSettings::default() },
            cells: selection(&s.cells, s.cells_at_time),
        }),
        EffectSection::Heat(s) => fx::EffectSettings::Heat(fx::HeatSettings {
            source: selection(&s.source, None),
            source_temperature: s.source_temperature,
            hold_source: s.hold_source,
            threshold: s.threshold,
            diffusivity: s.diffusivity,
            start_time: s.start_time,
            cells: selection(&s.cells, s.cells_at_time),
            ..fx::HeatSettings::default()
        }),
        EffectSection::GravityPull(s) => fx::EffectSettings::GravityPull(fx::GravityPullSettings {
            start_time: s.start_time,
            duration: s.duration,
            final_scale: s.final_scale,
            cells: selection(&s.cells, s.cells_at_time),
        }),
        EffectSection::Persistence(s) => {
            let erosion = match s.erosion.as_str() {
                "vanish" => fx::GhostErosion::Vanish,
                "fall" => fx::GhostErosion::Fall,
                other => {
                    return Err(("erosion", format!("`{other}`: must be \"vanish\" or \"fall\"")));
                }
            };
            fx::EffectSettings::Persistence(fx::PersistenceSettings {
                start_time: s.start_time,
                interval: s.interval,
                end_time: s.end_time,
                lifetime: s.lifetime,
                deceleration: s.deceleration,
                erosion_start: s.erosion_start,
                erosion,
                max_copies: s.max_copies,
                cells: selection(&s.cells, s.cells_at_time),
            })
        }
        EffectSection::Distortion(s) => {
            let v = Vec3::from_array;
            let field = match s.field.as_str() {
                "twist" => fx::DistortionField::Twist {
                    origin: v(s.origin),
                    axis: v(s.axis),
                    rate: s.rate,
                },
                "wave" => fx::DistortionField::Wave {
                    direction: v(s.direction),
                    amplitude: v(s.amplitude),
                    wavelength: s.wavelength,
                    speed: s.wave_speed,
                },
                "inflate" => fx::DistortionField::Inflate { center: v(s.origin), factor: s.factor },
                other => {
                    return Err((
                        "field",
                        format!("`{other}`: must be \"twist\", \"wave\" or \"inflate\""),
                    ));
                }
            };
            let space = match s.space.as_str() {
                "rest" => fx::DistortionSpace::Rest,
                "world" => fx::DistortionSpace::World,
                other => {
                    return Err(("space", format!("`{other}`: must be \"rest\" or \"world\"")));
                }
            };
            fx::EffectSettings::Distortion(fx::DistortionSettings {
                field,
                space,
                strength: s.strength,
                start_time: s.start_time,
                ramp: s.ramp,
                cells: selection(&s.cells, s.cells_at_time),
            })
        }
        EffectSection::Reassembly(s) => {
            let order = match s.order.as_str() {
                "inside_out" => fx::ReassemblyOrder::InsideOut,
                "outside_in" => fx::ReassemblyOrder::OutsideIn,
                "last_released_first" => fx::ReassemblyOrder::LastReleasedFirst,
                "first_released_first" => fx::ReassemblyOrder::FirstReleasedFirst,
                "nearest" => fx::ReassemblyOrder::Nearest,
                other => {
                    return Err((
                        "order",
                        format!(
                            "`{other}`: must be inside_out, outside_in, last_released_first, \
                             first_released_first or nearest"
                        ),
                    ));
                }
            };
            fx::EffectSettings::Reassembly(fx::ReassemblySettings {
                start_time: s.start_time,
                spread: s.spread,
                ramp: s.ramp,
                initial_scale: s.initial_scale,
                pass_through: s.pass_through,
                order,
                cells: selection(&s.cells, s.cells_at_time),
            })
        }
        EffectSection::Morph(_) => {
            return Err((
                "kind",
                "`morph` is not available in scene files yet: it needs a second tracked \
                 performance (use tessera-effects' Morph from code)"
                    .into(),
            ));
        }
    })
}

/// The frame of [`PropFrame::Path`]: the middle of the performer's path on the ground.
struct PathFrame {
    origin: Vec3,
    rotation: Quat,
    /// When the performer passes the middle, seconds.
    middle_time: f64,
    gravity: f32,
}

impl PathFrame {
    fn identity() -> PathFrame {
        PathFrame { origin: Vec3::ZERO, rotation: Quat::IDENTITY, middle_time: 0.0, gravity: 9.81 }
    }

    fn of(tess: &Tessellation, tracks: &CellTracks, gravity: [f32; 3]) -> PathFrame {
        let frames = tracks.frame_count();
        let n = tracks.cell_count.min(tess.centroids.len());
        let centre = |f: usize| -> Vec3 {
            if n == 0 {
                return Vec3::ZERO;
            }
            let sum: Vec3 = (0..n)
                .map(|c| {
                    tracks
                        .poses
                        .get(f * tracks.cell_count + c)
                        .copied()
                        .unwrap_or(RigidPose::IDENTITY)
                        .transform_point(tess.centroids[c].as_vec3())
                })
                .sum();
            sum / n as f32
        };
        if frames == 0 {
            return PathFrame::identity();
        }
        let (first, last) = (centre(0), centre(frames - 1));
        let path = Vec3::new(last.x - first.x, 0.0, last.z - first.z);
        let along = if path.length() > 0.1 { path.normalize() } else { Vec3::X };
        // x along the path, y up, z = x cross y ... a right-handed frame.
        let rotation = Quat::from_rotation_arc(Vec3::X, along);
        let mid = first + path * 0.5;
        let t0 = tracks.stamps.first().map_or(0.0, |s| s.time);
        let t1 = tracks.stamps.last().map_or(0.0, |s| s.time);
        PathFrame {
            origin: Vec3::new(mid.x, 0.0, mid.z),
            rotation,
            middle_time: 0.5 * (t0 + t1),
            gravity: Vec3::from_array(gravity).length().max(1e-3),
        }
    }

    fn point(&self, frame: PropFrame, p: [f32; 3]) -> Vec3 {
        match frame {
            PropFrame::World => Vec3::from_array(p),
            PropFrame::Path => self.origin + self.rotation * Vec3::from_array(p),
        }
    }

    fn vector(&self, frame: PropFrame, v: [f32; 3]) -> Vec3 {
        match frame {
            PropFrame::World => Vec3::from_array(v),
            PropFrame::Path => self.rotation * Vec3::from_array(v),
        }
    }
}

fn prop(p: &PropSection, path: &PathFrame) -> Prop {
    match *p {
        PropSection::Pendulum {
            frame,
            pivot,
            bob,
            radius,
            axis,
            start_angle,
            release_time,
            density,
        } => {
            let (pivot_w, bob_w) = (path.point(frame, pivot), path.point(frame, bob));
            let release = release_time.unwrap_or_else(|| match frame {
                PropFrame::World => 0.0,
                PropFrame::Path => {
                    // A quarter period of the swing, with the first amplitude correction.
                    let length = f64::from((pivot_w - bob_w).length().max(1e-3));
                    let g = f64::from(path.gravity);
                    let angle = f64::from(start_angle);
                    let quarter = std::f64::consts::FRAC_PI_2
                        * (length / g).sqrt()
                        * (1.0 + angle * angle / 16.0);
                    (path.middle_time - quarter).max(0.0)
                }
            });
            let mut prop = Prop::pendulum(
                pivot_w,
                bob_w,
                radius,
                path.vector(frame, axis),
                start_angle,
                release,
            );
            prop.density = density;
            prop
        }
        PropSection::Block { frame, center, half_extents } => {
            let mut prop = Prop::block(path.point(frame, center), Vec3::from_array(half_extents));
            if frame == PropFrame::Path {
                prop.pose.rotation = path.rotation;
            }
            prop
        }
        PropSection::Projectile { frame, start, radius, density, velocity, launch_time } => {
            Prop::projectile(
                path.point(frame, start),
                radius,
                density,
                path.vector(frame, velocity),
                launch_time,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> (usize, String, String) {
        match Scene::parse(text, "t.toml") {
            Err(PipelineError::Scene { line, key, message, .. }) => (line, key, message),
            other => panic!("expected a scene error, got {other:?}"),
        }
    }

    const GOOD: &str = "[input]\nsource = \"builtin:runner\"\nframes = \"1-10\"\n";

    #[test]
    fn a_minimal_scene_parses_with_defaults() {
        let s = Scene::parse(GOOD, "t.toml").unwrap();
        assert_eq!(s.frames().unwrap(), (1..=10).collect::<Vec<_>>());
        assert_eq!(s.cvt.cells, 5000);
        assert!(s.effects.is_empty());
    }

    #[test]
    fn unknown_keys_are_named_with_their_line() {
        let (line, key, msg) = err(&format!("{GOOD}\n[cvt]\ncells = 500\ncels = 3\n"));
        assert_eq!((line, key.as_str()), (7, "cvt.cels"), "{msg}");
        assert!(msg.contains("cels"), "{msg}");
        let (line, key, _) = err(&format!("{GOOD}[[effects]]\nkind = \"erosion\"\nsped = 1.0\n"));
        assert_eq!((line, key.as_str()), (6, "effects[0].sped"));
        let (line, key, _) = err(&format!("{GOOD}[outputz]\ndir = \"x\"\n"));
        assert_eq!((line, key.as_str()), (4, "outputz"));
    }

    #[test]
    fn wrong_types_and_ranges_are_named_with_their_line() {
        let (line, key, msg) = err(&format!("{GOOD}[cvt]\ncells = \"many\"\n"));
        assert_eq!((line, key.as_str()), (5, "cvt.cells"), "{msg}");
        let (line, key, msg) = err(&format!(
            "{GOOD}[[effects]]\nkind = \"rupture\"\n[[effects]]\nkind = \"erosion\"\nspeed = \"fast\"\n"
        ));
        assert_eq!((line, key.as_str()), (8, "effects[1].speed"), "{msg}");
        let (line, key, _) = err(&format!("{GOOD}[[effects]]\nkind = \"erosion\"\nspeed = -1.0\n"));
        assert_eq!((line, key.as_str()), (6, "effects[0].speed"));
        let (line, key, _) = err(&format!("{GOOD}[simulation]\nsubsteps = 0\n"));
        assert_eq!((line, key.as_str()), (5, "simulation.substeps"));
        let (line, key, _) = err(&format!("{GOOD}[cvt]\ntemplate_frame = 40\n"));
        assert_eq!((line, key.as_str()), (5, "cvt.template_frame"));
        let (line, key, _) = err(&format!("{GOOD}[[effects]]\nkind = \"explode\"\n"));
        assert_eq!((line, key.as_str()), (5, "effects[0].kind"));
    }

    #[test]
    fn missing_input_and_bad_frames_are_named() {
        let (_, key, msg) = err("[cvt]\ncells = 500\n");
        assert_eq!(key, "input", "{msg}");
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\nframes = \"9-3\"\n");
        assert_eq!((line, key.as_str()), (3, "input.frames"));
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\n\nframes = \"1\"\n");
        assert_eq!((line, key.as_str()), (4, "input.frames"));
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\nframes = 12\n");
        assert_eq!((line, key.as_str()), (3, "input.frames"));
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\nframes = \"1-10\n");
        assert_eq!((line, key.as_str()), (3, "(document)"));
    }

    #[test]
    fn the_demo_scene_is_valid_and_round_trips_through_toml() {
        let demo = Scene::demo("1-126", 5000, 100_000);
        demo.check().unwrap();
        let text = toml::to_string(&demo).unwrap();
        assert_eq!(Scene::parse(&text, "demo").unwrap(), demo);
    }
}
