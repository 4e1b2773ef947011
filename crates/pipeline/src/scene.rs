//! The scene file: one TOML document describing a whole shot.
//!
//! A scene is the serde form of the stage crates' own settings types under a thin top level:
//! `[capture]` is [`CaptureSettings`], `[cvt]` is [`CvtSettings`], `[tracking.template]`,
//! `[tracking.observe]` and `[tracking.fit]` are [`TemplateSettings`], [`ObserveSettings`] and
//! [`TrackSettings`], `[simulation]` is [`SimSettings`], `[run]` is [`RunSettings`], and every
//! `[[effects]]` entry is an [`EffectSettings`] chosen by `kind`. Each key is documented once,
//! on the field of the type that uses it (unit and default); only `[input]`, `[[props]]`
//! (placed against the performer's path, which needs the tracks), `[outputs]` and `[cache]`
//! belong to the pipeline itself.
//!
//! ```toml
//! [input]                      # what was captured (required)
//! source = "builtin:runner"    # or a glTF clip "walk.glb#run", or a fixed-topology mesh
//!                              # sequence "seq/mesh_####.obj"; or `pattern` below
//! # pattern = "capture/frame.####.ply"   # per-frame clouds or meshes instead of a source
//! frames = "1-126"
//! fps = 50.0                   # frames per second of the capture
//! origin_frame = 1             # the frame at time 0
//!
//! [capture]                    # tessera_capture::CaptureSettings (for a `source`)
//! points = 100000
//! [capture.studio]
//! kind = "multiview"           # a ring of cameras instead of the ideal scanner
//!
//! [cvt]                        # tessera_cvt::CvtSettings; frame f uses seed + f
//! cells = 5000
//! [cvt.optimizer]
//! iterations = 10
//!
//! [tracking]
//! template_iterations = 50     # CVT iterations of the template frame
//! [tracking.template]          # tessera_track::TemplateSettings
//! patches = 200
//!
//! [simulation]                 # tessera_sim::SimSettings
//! step_hz = 60.0
//!
//! [run]                        # tessera_sim::RunSettings
//! extra_time = 1.0
//!
//! [[props]]
//! kind = "pendulum"
//! frame = "path"               # coordinates relative to the middle of the performer's path
//! pivot = [0.0, 3.0, 0.0]
//! bob = [0.0, 1.2, 0.0]
//!
//! [[effects]]                  # tessera_effects::EffectSettings
//! kind = "erosion"
//! start_time = 1.0
//! speed = 0.05
//!
//! [outputs]
//! dir = "out/shot"
//! ```
//!
//! Every table and key is optional except `[input]`; a missing key takes the default its
//! type's documentation gives. Unknown keys, values of the wrong type and values out of range
//! are [`PipelineError::Scene`] errors naming the key's dotted path and its line; a key of the
//! scene format before the settings types were shared (`cvt.iterations`, `cells_at_time`,
//! `ground_friction`, ...) is an error that names its replacement. `assets/demo.toml` in the
//! repository is a commented example of every section.
//!
//! Relative paths (`input.pattern`, `outputs.dir`, `cache.dir`) are relative to the working
//! directory of the process, as a render-farm job expects.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tessera_capture::{CaptureSettings, SourceSpec, StudioSettings};
use tessera_core::glam::{Quat, Vec3};
use tessera_core::{CellTracks, RigidPose, Tessellation};
use tessera_cvt::CvtSettings;
use tessera_effects as fx;
use tessera_sim::{Prop, RunSettings, SimSettings};
use tessera_track::{ObserveSettings, TemplateSettings, TrackSettings};

use crate::PipelineError;

mod migrate;

/// Checks that table `table` (`input` or `target`) gives exactly one of `source` (a valid
/// source, e.g. `example`) and `pattern` (a valid frame pattern).
fn check_source_or_pattern(
    table: &str,
    source: &Option<String>,
    pattern: &Option<String>,
    example: &str,
) -> Result<(), (Vec<Seg>, String)> {
    let at = |k: &str| vec![key(table), key(k)];
    match (source, pattern) {
        (None, None) => {
            let missing = if table == "input" { "missing input: " } else { "" };
            Err((vec![key(table)], format!("{missing}give `source` (e.g. {example}) or `pattern`")))
        }
        (Some(_), Some(_)) => Err((at("pattern"), "give `source` or `pattern`, not both".into())),
        (Some(s), None) => {
            SourceSpec::parse(s).map(|_| ()).map_err(|e| (at("source"), e.to_string()))
        }
        (None, Some(p)) => tessera_io::FramePattern::parse(p)
            .map(|_| ())
            .map_err(|e| (at("pattern"), e.to_string())),
    }
}

/// The error of a morph without a target performance.
const NO_TARGET: &str = "a morph needs the performance to morph into: give a [target] table \
                         with `source` (e.g. \"builtin:jumper\") or `pattern`";

/// A whole scene. Build one with [`Scene::parse`] (or [`Scene::read`]); the fields are public
/// so that a program can change a setting before running it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// `[input]`: the capture (required in a file).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input: Option<InputSection>,
    /// `[capture]`: how a `source` is captured (its frames, rate and origin come from
    /// `[input]`).
    pub capture: CaptureSettings,
    /// `[cvt]`: the tessellation of every frame; frame `f` uses the seed `seed + f`.
    pub cvt: CvtSettings,
    /// `[tracking]`: the template and the tracker.
    pub tracking: TrackingSection,
    /// `[simulation]`: the physics.
    pub simulation: SimSettings,
    /// `[run]`: how long the shot is simulated and how often it is recorded.
    pub run: RunSettings,
    /// `[[props]]`: pendulums, blocks, projectiles.
    pub props: Vec<PropSection>,
    /// `[[effects]]`: effects, applied in order (combinable).
    pub effects: Vec<fx::EffectSettings>,
    /// `[outputs]`: what is written where.
    pub outputs: OutputsSection,
    /// `[cache]`: where stage results are kept.
    pub cache: CacheSection,
    /// `[target]`: the second performance a `morph` effect turns the first into (needed by a
    /// morph, refused without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<TargetSection>,
}

/// `[target]`: the performance a morph goes to. It is captured over the shot's frames
/// (`[input].frames`) with the scene's `[capture]`, `[cvt]` and `[tracking]` settings (its
/// template frame its first), and cached like the first performance.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetSection {
    /// An animated source, as `[input].source`: `builtin:jumper`, `FILE.glb#clip`, a
    /// fixed-topology mesh sequence `seq/mesh_####.obj` (default none). Exactly one of
    /// `source` and `pattern`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Per-frame clouds or meshes, as `[input].pattern` (default none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pattern: Option<String>,
    /// Frames per second of the target's capture (default: `[input].fps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// The target's frame number at time 0 (default: `[input].origin_frame`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin_frame: Option<i64>,
}

/// `[input]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputSection {
    /// An animated source to capture: `builtin:runner`, `builtin:jumper`, `builtin:rest`,
    /// `builtin:dancer`, `FILE.glb`, `FILE.glb#clip`, or a fixed-topology mesh sequence
    /// `seq/mesh_####.obj` (default none). Exactly one of `source` and `pattern`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Per-frame oriented point clouds, a pattern with a frame token: `dir/frame.####.ply`
    /// (default none).
    #[serde(skip_serializing_if = "Option::is_none")]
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
        let c = CaptureSettings::default();
        InputSection {
            source: None,
            pattern: None,
            frames: "1-126".into(),
            fps: c.fps,
            origin_frame: c.origin_frame,
        }
    }
}

/// `[tracking]`: the template frame and the three settings types of `tessera-track`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackingSection {
    /// The template frame (default: the first frame of the shot).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub template_frame: Option<i64>,
    /// L-BFGS iterations of the template frame's CVT, 0 to 1000 (default 50; the other frames
    /// use `cvt.optimizer.iterations`).
    pub template_iterations: usize,
    /// `[tracking.template]`: patches and surface points of the template.
    pub template: TemplateSettings,
    /// `[tracking.observe]`: what is observed of every frame.
    pub observe: ObserveSettings,
    /// `[tracking.fit]`: the per-frame fit.
    pub fit: TrackSettings,
}

impl Default for TrackingSection {
    fn default() -> Self {
        TrackingSection {
            template_frame: None,
            template_iterations: 50,
            template: TemplateSettings::default(),
            observe: ObserveSettings::default(),
            fit: TrackSettings::default(),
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

/// Longest `outputs.name`, bytes.
pub const MAX_NAME_BYTES: usize = 100;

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
    /// How the glTF lays the cells out: `nodes` (a node and mesh per cell) or `skinned`
    /// (skinned meshes of 250 cells, a joint per cell: Blender imports it faster) (default
    /// `nodes`).
    pub gltf_layout: crate::export::GltfLayout,
    /// USD text `NAME.usda` (default true).
    pub usd: bool,
    /// Rigid VAT textures under `vat/` (default true).
    pub vat: bool,
    /// The engine whose SideFX Labs material plays the VAT: `houdini` (tessera's axes),
    /// `unity` (X mirrored) or `unreal` (Z up, centimetres) (default `houdini`).
    pub vat_engine: crate::export::VatEngine,
    /// The VAT textures' width, texels: more cells wrap onto more rows per frame; 1 to 8192
    /// (default 1024, Labs' default). A texture that would grow taller than 8192 widens.
    pub vat_width: usize,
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
            gltf_layout: crate::export::GltfLayout::Nodes,
            usd: true,
            vat: true,
            vat_engine: crate::export::VatEngine::Houdini,
            vat_width: 1024,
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
    // A bad value or key quoted in the message is not echoed whole.
    PipelineError::Scene {
        file: file.to_string(),
        line: line_of(text, path),
        key: cut(&path_string(path)),
        message: cut(&message.into()),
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

/// The dotted key path of the smallest part of `doc` that alone makes `fails` fail (a single
/// key, keeping each table's `kind`), and the message of that failure: how a TOML document
/// that a serde type refuses is turned into an error naming the key (the scene file and the
/// viewer's settings file both use it). `None` when no single part fails alone.
pub fn failing_key(
    doc: &toml::Table,
    fails: &dyn Fn(&toml::Table) -> Option<String>,
) -> Option<(String, String)> {
    let (path, message) = culprit(doc, fails);
    message.map(|m| (path_string(&path), clean(&m)))
}

/// Strips toml's own location decoration from a message (the scene error adds its own).
fn clean(message: &str) -> String {
    let first = message.lines().find(|l| !l.trim().is_empty()).unwrap_or(message);
    cut(first.trim().trim_start_matches("TOML parse error").trim())
}

/// `text` cut to [`MAX_MESSAGE_CHARS`] characters: a megabyte-long bad value is not echoed
/// whole.
fn cut(text: &str) -> String {
    match text.char_indices().nth(MAX_MESSAGE_CHARS) {
        Some((at, _)) => format!("{}... ({} more bytes)", &text[..at], text.len() - at),
        None => text.to_string(),
    }
}

/// Longest message of a scene error, characters (a bad value is quoted within it).
const MAX_MESSAGE_CHARS: usize = 200;

/// The dotted key that line `line` (from 1) of a scene assigns, under the table headers above
/// it (`cvt.cells`, `effects[1].start_time`), for errors that toml reports with a position
/// only (an integer too large); `None` when the line assigns nothing.
fn key_on_line(text: &str, line: usize) -> Option<String> {
    let mut table = String::new();
    let mut arrays: BTreeMap<String, usize> = BTreeMap::new();
    for (n, raw) in text.lines().enumerate().take(line) {
        let l = raw.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let index = arrays.entry(name.clone()).and_modify(|i| *i += 1).or_insert(0);
            table = format!("{name}[{index}]");
        } else if let Some(name) = l.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_string();
        } else if n + 1 == line {
            let (k, _) = l.split_once('=')?;
            let k = k.trim().trim_matches('"');
            if k.is_empty() || k.starts_with('#') {
                return None;
            }
            return Some(if table.is_empty() { k.to_string() } else { format!("{table}.{k}") });
        }
    }
    None
}

/// The key path of a settings error: the table's path, then the dotted field name the stage
/// crate's `validate()` gave.
fn named(mut path: Vec<Seg>, name: &str) -> Vec<Seg> {
    path.extend(name.split('.').filter(|s| !s.is_empty()).map(key));
    path
}

impl Scene {
    /// Reads and checks a scene file.
    pub fn read(path: &std::path::Path) -> Result<Scene, PipelineError> {
        // Through io: a missing, unreadable, non-UTF-8 or non-regular file is bad input.
        let text = tessera_io::read_text(path)?;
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
                key: key_on_line(text, line).map_or_else(|| "(document)".into(), |k| cut(&k)),
                message: clean(e.message()),
            });
        }
        let doc: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |s| line_at(text, s.start));
            PipelineError::Scene {
                file: file.into(),
                line,
                key: key_on_line(text, line).map_or_else(|| "(document)".into(), |k| cut(&k)),
                message: clean(e.message()),
            }
        })?;
        if let Some((path, message)) = migrate::old_key(&doc) {
            return Err(scene_error(file, text, &path, message));
        }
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

    /// The scene of `tessera demo`: the built-in runner scanned by the multi-view studio,
    /// eroding under gravity while a pendulum knocks chunks off; `frames` and `cells` size it.
    pub fn demo(frames: &str, cells: usize, points: usize) -> Scene {
        let mut tracking = TrackingSection::default();
        tracking.template.patches = (cells / 25).clamp(1, 200);
        Scene {
            input: Some(InputSection {
                source: Some("builtin:runner".into()),
                frames: frames.into(),
                ..InputSection::default()
            }),
            // Captured as a real stage does (issue 16): the multi-view studio.
            capture: CaptureSettings {
                points,
                studio: StudioSettings::multiview(),
                ..CaptureSettings::default()
            },
            cvt: CvtSettings { cells, ..CvtSettings::default() },
            tracking,
            simulation: SimSettings::default(),
            run: RunSettings { extra_time: 1.0, ..RunSettings::default() },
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
                fx::EffectSettings::Rupture(fx::RuptureSettings::default()),
                fx::EffectSettings::Erosion(fx::ErosionSettings {
                    start_time: 1.0,
                    speed: 0.05,
                    ..fx::ErosionSettings::default()
                }),
            ],
            outputs: OutputsSection {
                dir: "out/demo".into(),
                name: "demo".into(),
                ..OutputsSection::default()
            },
            cache: CacheSection::default(),
            target: None,
        }
    }

    /// The scene of `assets/morph.toml`: the built-in runner, tracked as in the demo, morphing
    /// into the built-in jumper, cell by cell from the outside in, from 1 s to 2.5 s.
    pub fn morph(frames: &str, cells: usize, points: usize) -> Scene {
        let mut scene = Scene::demo(frames, cells, points);
        scene.props.clear();
        scene.effects = vec![fx::EffectSettings::Morph(fx::MorphSettings {
            start_time: 1.0,
            spread: 1.0,
            duration: 0.5,
            ..fx::MorphSettings::default()
        })];
        scene.run.extra_time = 0.0;
        scene.target = Some(TargetSection {
            source: Some("builtin:jumper".into()),
            ..TargetSection::default()
        });
        scene.outputs.dir = "out/morph".into();
        scene.outputs.name = "morph".into();
        scene
    }

    /// Whether an effect is a morph (the scene then needs a `[target]`).
    pub fn has_morph(&self) -> bool {
        self.effects.iter().any(|e| matches!(e, fx::EffectSettings::Morph(_)))
    }

    /// The scene that captures, tessellates and tracks the morph's target performance: this
    /// scene with `[target]` as its input over the same frames, no props, no effects, its
    /// template frame the first. `None` when no effect is a morph.
    ///
    /// # Errors
    /// A morph without `[target]`, or a scene without input.
    pub fn target_scene(&self) -> Result<Option<Scene>, PipelineError> {
        if !self.has_morph() {
            return Ok(None);
        }
        let input = self.input()?;
        let Some(target) = &self.target else {
            return Err(PipelineError::Scene {
                file: "(scene)".into(),
                line: 1,
                key: "target".into(),
                message: NO_TARGET.into(),
            });
        };
        let mut scene = self.clone();
        scene.input = Some(InputSection {
            source: target.source.clone(),
            pattern: target.pattern.clone(),
            frames: input.frames.clone(),
            fps: target.fps.unwrap_or(input.fps),
            origin_frame: target.origin_frame.unwrap_or(input.origin_frame),
        });
        scene.props.clear();
        scene.effects.clear();
        scene.target = None;
        scene.tracking.template_frame = None;
        Ok(Some(scene))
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

    /// The capture settings of `frames`: `[capture]` with the rate and origin of `[input]`.
    pub fn capture_settings(&self, frames: Vec<i64>) -> CaptureSettings {
        let defaults = InputSection::default();
        let input = self.input.as_ref().unwrap_or(&defaults);
        CaptureSettings {
            frames,
            fps: input.fps,
            origin_frame: input.origin_frame,
            ..self.capture.clone()
        }
    }

    /// CVT settings of frame `frame` (the template's when `template`): `[cvt]` with the seed
    /// `seed + frame`, and `tracking.template_iterations` for the template.
    pub fn cvt_settings(&self, frame: i64, template: bool) -> CvtSettings {
        let mut s = self.cvt.for_frame(frame);
        if template {
            s.optimizer.iterations = self.tracking.template_iterations;
        }
        s
    }

    /// Template settings (`[tracking.template]`).
    pub fn template_settings(&self) -> TemplateSettings {
        self.tracking.template.clone()
    }

    /// Observation settings (`[tracking.observe]`).
    pub fn observe_settings(&self) -> ObserveSettings {
        self.tracking.observe.clone()
    }

    /// Tracker settings (`[tracking.fit]`).
    pub fn track_settings(&self) -> TrackSettings {
        self.tracking.fit.clone()
    }

    /// Simulation settings (`[simulation]`).
    pub fn sim_settings(&self) -> SimSettings {
        self.simulation.clone()
    }

    /// Run settings of the shot (`[run]`).
    pub fn run_settings(&self) -> RunSettings {
        self.run.clone()
    }

    /// The effects' settings, in order.
    ///
    /// # Errors
    /// A morph in a scene without `[target]` (the performance to morph into), naming the
    /// effect's index and key.
    pub fn effect_settings(
        &self,
    ) -> Result<Vec<fx::EffectSettings>, (usize, &'static str, String)> {
        for (i, e) in self.effects.iter().enumerate() {
            if let fx::EffectSettings::Morph(_) = e
                && self.target.is_none()
            {
                return Err((i, "kind", NO_TARGET.into()));
            }
        }
        Ok(self.effects.clone())
    }

    /// The props, placed against the performer's path in `tracks` where they ask for it.
    pub fn props(&self, tessellation: &Tessellation, tracks: &CellTracks) -> Vec<Prop> {
        let path = PathFrame::of(tessellation, tracks, self.simulation.gravity.to_array());
        self.props.iter().map(|p| prop(p, &path)).collect()
    }

    /// Checks every range the stages would refuse, returning the key path and message. Runs
    /// when the scene is read, before any stage.
    fn check(&self) -> Result<(), (Vec<Seg>, String)> {
        let frames = self.check_input()?;
        let capture = self.capture_settings(frames.clone());
        if let Err(e) = capture.validate() {
            let mut path = vec![key("capture")];
            if let tessera_capture::CaptureError::InvalidSetting { name, .. } = &e {
                path = named(path, name);
            }
            return Err((path, e.to_string()));
        }
        if let Err(e) = self.cvt.validate() {
            let mut path = vec![key("cvt")];
            if let tessera_cvt::CvtError::InvalidSetting { name, .. } = &e {
                path = named(path, name);
            }
            return Err((path, e.to_string()));
        }
        self.check_tracking(&frames)?;
        if let Err(e) = self.sim_settings().validate() {
            let mut path = vec![key("simulation")];
            if let tessera_sim::SimError::BadSetting { name, .. } = &e {
                path = named(path, name);
            }
            return Err((path, e.to_string()));
        }
        if let Err(e) = self.run.validate() {
            let mut path = vec![key("run")];
            if let tessera_sim::SimError::BadSetting { name, .. } = &e {
                path = named(path, name);
            }
            return Err((path, e.to_string()));
        }
        let run = |k: &str| vec![key("run"), key(k)];
        // A shot's tail is bounded here, so that a typing mistake cannot simulate for hours.
        if self.run.extra_time > 600.0 {
            return Err((
                run("extra_time"),
                format!("{}: must be between 0 and 600 seconds", self.run.extra_time),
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
        self.check_target()?;
        for (i, e) in effects.iter().enumerate() {
            // A morph is built with its target once that is tracked; its settings are checked
            // here.
            let checked = match e {
                fx::EffectSettings::Morph(m) => m.validate().map(|_| ()),
                _ => e.build(None).map(|_| ()),
            };
            if let Err(err) = checked {
                let mut path = vec![key("effects"), Seg::Index(i)];
                if let tessera_effects::EffectError::BadSetting { name, .. } = &err {
                    path = named(path, name);
                }
                return Err((path, err.to_string()));
            }
        }
        let out = |k: &str| vec![key("outputs"), key(k)];
        if self.outputs.dir.trim().is_empty() {
            return Err((out("dir"), "must name a folder".into()));
        }
        let width = self.outputs.vat_width;
        if !(1..=crate::export::VAT_MAX_SIZE).contains(&width) {
            return Err((
                out("vat_width"),
                format!("{width}: must be between 1 and {} texels", crate::export::VAT_MAX_SIZE),
            ));
        }
        let name = &self.outputs.name;
        // The longest output name is NAME + `_rot.exr` or `.manifest` inside `vat/`: 100
        // characters leave room under every file system's 255-byte limit.
        if name.is_empty()
            || name.contains(['/', '\\'])
            || name.starts_with('.')
            || name.chars().any(char::is_control)
            || name.len() > MAX_NAME_BYTES
        {
            let shown: String = name.chars().take(40).flat_map(char::escape_debug).collect();
            let more = if name.chars().count() > 40 { "..." } else { "" };
            return Err((
                out("name"),
                format!(
                    "`{shown}{more}`: must be a plain file name of 1 to {MAX_NAME_BYTES} bytes, \
                     without `/`, `\\`, control characters or a leading `.`"
                ),
            ));
        }
        Ok(())
    }

    /// Checks `[target]`: one of `source` and `pattern`, a rate, and a morph to use it.
    fn check_target(&self) -> Result<(), (Vec<Seg>, String)> {
        let Some(t) = &self.target else { return Ok(()) };
        let at = |k: &str| vec![key("target"), key(k)];
        if !self.has_morph() {
            return Err((
                vec![key("target")],
                "`[target]` is the performance a morph turns into, but no effect has \
                 kind = \"morph\""
                    .into(),
            ));
        }
        check_source_or_pattern("target", &t.source, &t.pattern, "\"builtin:jumper\"")?;
        if let Some(fps) = t.fps
            && !(fps.is_finite() && fps > 0.0 && fps <= 10_000.0)
        {
            return Err((at("fps"), format!("{fps}: must be in (0, 10000] frames per second")));
        }
        Ok(())
    }

    /// Checks `[input]` and returns the shot's frames.
    fn check_input(&self) -> Result<Vec<i64>, (Vec<Seg>, String)> {
        let Some(input) = &self.input else {
            return Err((
                vec![key("input")],
                "missing input: give an [input] table with `source` (e.g. \"builtin:runner\") \
                 or `pattern` (e.g. \"capture/frame.####.ply\")"
                    .into(),
            ));
        };
        let at = |k: &str| vec![key("input"), key(k)];
        check_source_or_pattern("input", &input.source, &input.pattern, "\"builtin:runner\"")?;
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
        Ok(frames)
    }

    /// Checks `[tracking]` (and the template frame against the shot's frames).
    fn check_tracking(&self, frames: &[i64]) -> Result<(), (Vec<Seg>, String)> {
        let tr = |k: &str| vec![key("tracking"), key(k)];
        if self.tracking.template_iterations > 1000 {
            return Err((
                tr("template_iterations"),
                format!("{}: at most 1000", self.tracking.template_iterations),
            ));
        }
        if let Some(t) = self.tracking.template_frame
            && !frames.contains(&t)
        {
            let shot = self.input.as_ref().map_or("", |i| i.frames.as_str());
            return Err((
                tr("template_frame"),
                format!("frame {t} is not among the shot's frames ({shot})"),
            ));
        }
        let patches = self.tracking.template.patches;
        if patches == 0 || patches > self.cvt.cells {
            return Err((
                vec![key("tracking"), key("template"), key("patches")],
                format!("{patches}: must be between 1 and the cell count ({})", self.cvt.cells),
            ));
        }
        let track_err = |table: &str, e: tessera_track::TrackError| {
            let mut path = vec![key("tracking"), key(table)];
            if let tessera_track::TrackError::InvalidSetting { name, .. } = &e {
                path = named(path, name);
            }
            (path, e.to_string())
        };
        self.tracking.template.validate().map_err(|e| track_err("template", e))?;
        self.tracking.observe.validate().map_err(|e| track_err("observe", e))?;
        self.tracking.fit.validate().map_err(|e| track_err("fit", e))?;
        Ok(())
    }
}

fn scene_message(e: PipelineError) -> String {
    match e {
        PipelineError::Scene { message, .. } => message,
        other => other.to_string(),
    }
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

    /// Every effect kind with its `kind` name.
    fn every_effect_default() -> Vec<fx::EffectSettings> {
        vec![
            fx::EffectSettings::Erosion(Default::default()),
            fx::EffectSettings::Rupture(Default::default()),
            fx::EffectSettings::Heat(Default::default()),
            fx::EffectSettings::GravityPull(Default::default()),
            fx::EffectSettings::Persistence(Default::default()),
            fx::EffectSettings::Distortion(Default::default()),
            fx::EffectSettings::Reassembly(Default::default()),
            fx::EffectSettings::Morph(Default::default()),
        ]
    }

    #[test]
    fn a_minimal_scene_parses_with_defaults() {
        let s = Scene::parse(GOOD, "t.toml").unwrap();
        assert_eq!(s.frames().unwrap(), (1..=10).collect::<Vec<_>>());
        assert_eq!(s.cvt.cells, 5000);
        assert!(s.effects.is_empty());
    }

    #[test]
    fn empty_tables_give_the_stage_crates_defaults() {
        let text = format!(
            "{GOOD}[capture]\n[cvt]\n[tracking]\n[tracking.template]\n[tracking.observe]\n\
             [tracking.fit]\n[simulation]\n[run]\n"
        );
        let s = Scene::parse(&text, "t.toml").unwrap();
        let capture = CaptureSettings::default();
        assert_eq!(s.capture_settings(capture.frames.clone()), capture);
        assert_eq!(s.cvt, CvtSettings::default());
        assert_eq!(s.tracking.template, TemplateSettings::default());
        assert_eq!(s.tracking.observe, ObserveSettings::default());
        assert_eq!(s.tracking.fit, TrackSettings::default());
        assert_eq!(s.simulation, SimSettings::default());
        assert_eq!(s.run, RunSettings::default());
        // Every effect from a table holding only its kind.
        for effect in every_effect_default() {
            let text = format!("{GOOD}[[effects]]\nkind = \"{}\"\n", effect.name());
            let doc: toml::Table = toml::from_str(&text).unwrap();
            let scene = Scene::deserialize(toml::Value::Table(doc)).unwrap();
            assert_eq!(scene.effects, std::slice::from_ref(&effect), "{}", effect.name());
            if !matches!(effect, fx::EffectSettings::Morph(_)) {
                assert_eq!(Scene::parse(&text, "t.toml").unwrap().effects, [effect]);
            }
        }
    }

    #[test]
    fn every_settings_type_round_trips_through_the_scene_file() {
        let mut scene = Scene::demo("1-40", 800, 20_000);
        scene.capture.noise = 0.003;
        scene.capture.actor.height = 1.7;
        scene.cvt.optimizer.iterations = 7;
        scene.tracking.template_frame = Some(3);
        scene.tracking.template.surface_points = 4000;
        scene.tracking.observe.seed = 5;
        scene.tracking.fit.window = 6;
        scene.simulation.ground = None;
        scene.simulation.length_unit = Some(0.03);
        scene.simulation.recall.stiffness_hz = 7.5;
        scene.run.record_every = 2;
        let mut effects = every_effect_default();
        if let fx::EffectSettings::Rupture(r) = &mut effects[1] {
            r.recall_threshold = None;
            r.contact_threshold = Some(150.0);
            r.glue.enabled = true;
            r.cells = fx::Selection {
                region: fx::Region::Top { axis: Vec3::Y, fraction: 0.3 },
                frame: fx::RegionFrame::AcquiredAt(1.5),
            };
        }
        if let fx::EffectSettings::Distortion(d) = &mut effects[5] {
            d.field =
                fx::DistortionField::Inflate { center: Vec3::new(0.0, 1.0, 0.5), factor: 0.3 };
        }
        scene.effects = effects;
        let text = toml::to_string(&scene).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        let back = Scene::deserialize(toml::Value::Table(doc)).unwrap();
        assert_eq!(back, scene, "{text}");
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
        let (line, key, _) = err(&format!("{GOOD}[simulation.recall]\nstiffnes_hz = 3.0\n"));
        assert_eq!((line, key.as_str()), (5, "simulation.recall.stiffnes_hz"));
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
        let (line, key, _) = err(&format!("{GOOD}[tracking]\ntemplate_frame = 40\n"));
        assert_eq!((line, key.as_str()), (5, "tracking.template_frame"));
        let (line, key, _) = err(&format!("{GOOD}[cvt]\ncells = 3\n"));
        assert_eq!((line, key.as_str()), (5, "cvt.cells"));
        let (line, key, _) = err(&format!("{GOOD}[[effects]]\nkind = \"explode\"\n"));
        assert_eq!((line, key.as_str()), (5, "effects[0].kind"));
        let (line, key, m) = err(&format!("{GOOD}[[effects]]\nkind = \"morph\"\n"));
        assert_eq!((line, key.as_str()), (5, "effects[0].kind"), "{m}");
        assert!(m.contains("[target]"), "{m}");
        // A morph with its target parses; a target without a morph, or with two inputs, not.
        let morph = format!("{GOOD}[[effects]]\nkind = \"morph\"\n");
        let with_target = format!("{morph}[target]\nsource = \"builtin:jumper\"\n");
        let scene = Scene::parse(&with_target, "t.toml").unwrap();
        let target = scene.target_scene().unwrap().unwrap();
        let input = target.input().unwrap();
        assert_eq!(input.source.as_deref(), Some("builtin:jumper"));
        assert_eq!(input.frames, scene.input().unwrap().frames);
        assert!(target.effects.is_empty() && target.target.is_none());
        let (line, key, m) = err(&format!("{GOOD}[target]\nsource = \"builtin:jumper\"\n"));
        assert_eq!((line, key.as_str()), (4, "target"), "{m}");
        let (_, key, m) = err(&format!("{with_target}pattern = \"f.####.ply\"\n"));
        assert_eq!(key, "target.pattern", "{m}");
        let (_, key, m) = err(&format!("{morph}[target]\nsource = \"builtin:flyer\"\n"));
        assert_eq!(key, "target.source", "{m}");
        let (_, key, m) = err(&format!("{with_target}fps = -2\n"));
        assert_eq!(key, "target.fps", "{m}");
        let (line, key, m) = err(&format!(
            "{GOOD}[[effects]]\nkind = \"rupture\"\nglue = {{ enabled = true, carry = 2.0 }}\n"
        ));
        assert_eq!((line, key.as_str()), (6, "effects[0].glue.carry"), "{m}");
    }

    #[test]
    fn old_keys_name_their_replacement() {
        let cases: &[(&str, &str, &str)] = &[
            ("[cvt]\niterations = 5\n", "cvt.iterations", "cvt.optimizer.iterations"),
            ("[cvt]\ntemplate_frame = 2\n", "cvt.template_frame", "tracking.template_frame"),
            ("[tracking]\npatches = 20\n", "tracking.patches", "tracking.template.patches"),
            ("[tracking]\nwindow = 4\n", "tracking.window", "tracking.fit.window"),
            ("[simulation]\nextra_time = 1.0\n", "simulation.extra_time", "run.extra_time"),
            ("[simulation]\nground = false\n", "simulation.ground", "\"off\""),
            (
                "[simulation]\nground_friction = 0.5\n",
                "simulation.ground_friction",
                "simulation.ground.friction",
            ),
            (
                "[[effects]]\nkind = \"erosion\"\ncells_at_time = 1.0\n",
                "effects[0].cells_at_time",
                "cells.at_time",
            ),
            (
                "[[effects]]\nkind = \"erosion\"\ncells = { kind = \"boundary\" }\n",
                "effects[0].cells",
                "cells.region",
            ),
            ("[[effects]]\nkind = \"rupture\"\nglue = true\n", "effects[0].glue", "glue.enabled"),
            (
                "[[effects]]\nkind = \"rupture\"\nrecall_threshold = 0.0\n",
                "effects[0].recall_threshold",
                "\"off\"",
            ),
            (
                "[[effects]]\nkind = \"distortion\"\nfield = \"inflate\"\n",
                "effects[0].field",
                "kind = \"twist\"",
            ),
            (
                "[[effects]]\nkind = \"distortion\"\nfactor = 1.2\n",
                "effects[0].factor",
                "field.factor",
            ),
        ];
        for (text, old, new) in cases {
            let (line, key, msg) = err(&format!("{GOOD}{text}"));
            assert_eq!(key, *old, "{msg}");
            assert!(line >= 4, "{old}: line {line}");
            assert!(msg.contains(new), "{old}: {msg}");
        }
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
        // The line's key when it assigns one, else the document.
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\nframes = \"1-10\n");
        assert_eq!((line, key.as_str()), (3, "input.frames"));
        let (line, key, _) = err("[input]\nsource = \"builtin:runner\"\n[[effects\n");
        assert_eq!((line, key.as_str()), (3, "(document)"));
        assert_eq!(key_on_line("a = 1\n[x]\n[[e]]\n[[e]]\nk = 2\n", 5).as_deref(), Some("e[1].k"));
        assert_eq!(key_on_line("# k = 1\n", 1), None);
    }

    #[test]
    fn the_demo_scene_is_valid_and_round_trips_through_toml() {
        let demo = Scene::demo("1-126", 5000, 100_000);
        demo.check().unwrap();
        let text = toml::to_string(&demo).unwrap();
        assert_eq!(Scene::parse(&text, "demo").unwrap(), demo);
    }
}
