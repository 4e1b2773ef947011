//! Pipeline scene files ([`tessera_pipeline::Scene`], the TOML file `tessera run` takes) in the
//! viewer: their settings mapped both ways onto [`LiveSettings`], the shot their tracking
//! gives, settings saved back into the file, and background runs with progress.
//!
//! - [`is_pipeline_scene`]: a pipeline scene has an `[input]` table; the viewer's own scene
//!   file ([`crate::scene`]) never has one.
//! - [`live_settings`]: the scene's `[simulation]` and `[[effects]]` as the viewer's settings
//!   (the scene's effects first, in the scene's order and switched on, then one slot, off, for
//!   each effect the scene does not use). [`apply_settings`] is the way back. A morph is written only to a scene with a
//!   `[target]` (the performance it goes to). Both ways are plain copies: the scene file is the
//!   serde form of the same settings types the viewer edits.
//! - [`scene_text`]: the file's text with its `[simulation]` and `[[effects]]` tables
//!   replaced and every other table (input, capture, CVT, tracking, props, outputs, cache)
//!   kept as written, comments included. The result is parsed again and compared with the
//!   scene it must describe; when the splice cannot be trusted the whole file is rewritten
//!   from its parsed tables instead (the sections are kept, the comments are not).
//! - [`shot_of`]: the tracked shot ([`tessera_pipeline::TrackedShot`], from
//!   [`tessera_pipeline::track_scene`]: capture, CVT and tracking, cached) as a [`Shot`],
//!   with the scene's props placed against the performer's path.
//! - [`PipelineJob`]: a pipeline run on a helper thread, streaming the pipeline's
//!   [`Progress`] events and stopping when asked (through the progress callback, so what is
//!   finished stays cached).

use std::ops::ControlFlow;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, TryRecvError};

use tessera_effects::EffectSettings;
use tessera_pipeline::{PipelineError, Scene as PipelineScene};
pub use tessera_pipeline::{Progress, Stage, StageReport, TrackedShot};
use tessera_sim::{RunSettings, SimSettings};

use crate::ViewerError;
use crate::live::{EffectSlot, LiveSettings, Shot};

/// Whether `text` is a pipeline scene file: a TOML document with an `[input]` table. Text that
/// is not TOML counts as a pipeline scene when a line opens `[input]`, so that the pipeline's
/// parser, which names the line, reports the error.
pub fn is_pipeline_scene(text: &str) -> bool {
    match text.parse::<toml::Table>() {
        Ok(t) => t.contains_key("input"),
        Err(_) => text.lines().any(|l| l.trim_start().starts_with("[input]")),
    }
}

/// The viewer's settings of a pipeline scene: the simulation (with the viewer's own thread
/// count, [`LiveSettings::default`]'s: results do not depend on it), `record_every` and
/// `extra_time`, and the effects: the scene's, in order and switched on, then one slot, off
/// and with its defaults, for every other effect.
///
/// # Errors
/// [`ViewerError::Scene`] naming the effect when the effects crate cannot take its settings
/// (a checked scene from [`PipelineScene::parse`] never fails here).
pub fn live_settings(scene: &PipelineScene, path: &Path) -> Result<LiveSettings, ViewerError> {
    let defaults = LiveSettings::default();
    let effects = scene.effect_settings().map_err(|(i, key, message)| ViewerError::Scene {
        path: path.to_owned(),
        reason: format!("`effects[{i}].{key}`: {message}"),
    })?;
    let mut slots: Vec<EffectSlot> =
        effects.into_iter().map(|settings| EffectSlot { enabled: true, settings }).collect();
    for slot in defaults.effects {
        if !slots.iter().any(|s| s.settings.name() == slot.settings.name()) {
            slots.push(slot);
        }
    }
    let mut sim = scene.sim_settings();
    sim.threads = defaults.sim.threads;
    Ok(LiveSettings {
        sim,
        effects: slots,
        record_every: scene.run.record_every.max(1),
        extra_time: scene.run.extra_time,
    })
}

/// Writes the viewer's `settings` into the scene's `[simulation]`, `[run]` and `[[effects]]`
/// (the enabled effects, in the viewer's order); the scene's thread count is kept. Every
/// setting has its key in the scene file (the scene file is the serde form of the same types),
/// so nothing is lost.
///
/// # Errors
/// [`ViewerError::Scene`] when an enabled effect cannot be written to a scene file (a morph
/// in a scene without `[target]`).
pub fn apply_settings(
    scene: &mut PipelineScene,
    settings: &LiveSettings,
) -> Result<(), ViewerError> {
    let enabled: Vec<EffectSettings> =
        settings.effects.iter().filter(|e| e.enabled).map(|e| e.settings.clone()).collect();
    if scene.target.is_none() && enabled.iter().any(|e| matches!(e, EffectSettings::Morph(_))) {
        return Err(ViewerError::Scene {
            path: "(pipeline scene)".into(),
            reason: "the morph effect needs the performance to morph into, and this scene has \
                     no [target] (add one with `source` or `pattern` to the scene file); switch \
                     the morph off to save or export"
                .to_owned(),
        });
    }
    let threads = scene.simulation.threads;
    scene.simulation = SimSettings { threads, ..settings.sim.clone() };
    scene.run =
        RunSettings { record_every: settings.record_every.max(1), extra_time: settings.extra_time };
    scene.effects = enabled;
    Ok(())
}

/// `x` as the shortest decimal that gives the same `f32`, when `x` holds an `f32` exactly
/// (the scene's `f32` fields: 0.05 rather than 0.05000000074505806).
fn tidy_float(x: f64) -> f64 {
    let f = x as f32;
    if f64::from(f) == x && f.is_finite() { format!("{f}").parse().unwrap_or(x) } else { x }
}

fn tidy(value: &mut toml::Value) {
    match value {
        toml::Value::Float(f) => *f = tidy_float(*f),
        toml::Value::Array(a) => a.iter_mut().for_each(tidy),
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| tidy(v)),
        _ => {}
    }
}

/// The `[simulation]` and `[[effects]]` tables of `scene` as TOML text (`effects` left out
/// when there is none; default `cells` regions left out).
fn sections_text(scene: &PipelineScene, tidy_floats: bool) -> Result<(String, String), String> {
    let mut root = toml::Table::new();
    for (key, value) in [
        ("simulation", toml::Value::try_from(&scene.simulation)),
        ("run", toml::Value::try_from(&scene.run)),
    ] {
        let mut value = value.map_err(|e| e.to_string())?;
        if tidy_floats {
            tidy(&mut value);
        }
        root.insert(key.into(), value);
    }
    let sim_text = toml::to_string(&root).map_err(|e| e.to_string())?;
    let mut effects = Vec::new();
    for e in &scene.effects {
        let mut value = toml::Value::try_from(e).map_err(|e| e.to_string())?;
        // A selection of every cell in the rest pose is the default: leave it out.
        if let toml::Value::Table(t) = &mut value
            && t.get("cells").and_then(|c| c.as_table()).is_some_and(|c| {
                c.get("at_time").is_none()
                    && c.get("region").and_then(|r| r.get("kind")).and_then(toml::Value::as_str)
                        == Some("all")
            })
        {
            t.remove("cells");
        }
        if tidy_floats {
            tidy(&mut value);
        }
        effects.push(value);
    }
    // By hand, so that `kind` comes first and regions are inline tables.
    let mut effects_text = String::new();
    for value in &effects {
        let toml::Value::Table(t) = value else { continue };
        effects_text.push_str("[[effects]]\n");
        if let Some(kind) = t.get("kind") {
            effects_text.push_str(&format!("kind = {kind}\n"));
        }
        for (k, v) in t.iter().filter(|(k, _)| k.as_str() != "kind") {
            effects_text.push_str(&format!("{k} = {v}\n"));
        }
        effects_text.push('\n');
    }
    Ok((sim_text, effects_text))
}

/// A line of a TOML document, as the splice sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LineKind {
    /// A table header; the first segment of its key.
    Header,
    /// Blank or only a comment.
    Comment,
    /// A key/value line or the continuation of a multi-line value.
    Body,
}

/// Classifies each line: headers only at the top level of values (not inside a multi-line
/// array, inline table or string). Returns the kind, the header's first key segment, and
/// whether a root-level key (before any header) names `simulation` or `effects`.
fn classify(text: &str) -> (Vec<(LineKind, String)>, bool) {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut in_multi: Option<&str> = None;
    let mut seen_header = false;
    let mut root_conflict = false;
    for line in text.lines() {
        let trimmed = line.trim();
        if in_multi.is_none() && depth == 0 {
            if trimmed.is_empty() || trimmed.starts_with('#') {
                out.push((LineKind::Comment, String::new()));
                continue;
            }
            if trimmed.starts_with('[') {
                let name = trimmed.trim_start_matches('[').trim();
                let first = name
                    .split(['.', ']'])
                    .next()
                    .unwrap_or("")
                    .trim()
                    .trim_matches(['"', '\''])
                    .to_owned();
                out.push((LineKind::Header, first));
                seen_header = true;
                continue;
            }
            if !seen_header {
                let key = trimmed.split(['=', '.']).next().unwrap_or("").trim();
                let key = key.trim_matches(['"', '\'']);
                if key == "simulation" || key == "run" || key == "effects" {
                    root_conflict = true;
                }
            }
        }
        // Track brackets and strings through the line.
        let b = line.as_bytes();
        let mut i = 0;
        while i < b.len() {
            if let Some(q) = in_multi {
                if line[i..].starts_with(q) {
                    in_multi = None;
                    i += 3;
                } else {
                    i += if b[i] == b'\\' && q == "\"\"\"" { 2 } else { 1 };
                }
                continue;
            }
            match b[i] {
                b'#' => break,
                b'"' | b'\'' => {
                    let q = b[i];
                    if line[i..].starts_with("\"\"\"") || line[i..].starts_with("'''") {
                        in_multi = Some(if q == b'"' { "\"\"\"" } else { "'''" });
                        i += 3;
                        continue;
                    }
                    i += 1;
                    while i < b.len() && b[i] != q {
                        i += if b[i] == b'\\' && q == b'"' { 2 } else { 1 };
                    }
                    i += 1;
                }
                b'[' | b'{' => {
                    depth += 1;
                    i += 1;
                }
                b']' | b'}' => {
                    depth -= 1;
                    i += 1;
                }
                _ => i += 1,
            }
        }
        depth = depth.max(0);
        out.push((LineKind::Body, String::new()));
    }
    (out, root_conflict)
}

/// The splice of [`scene_text`]; `None` when the file's layout is one it does not handle.
fn splice(original: &str, sim_text: &str, effects_text: &str) -> Option<String> {
    let (kinds, root_conflict) = classify(original);
    if root_conflict {
        return None;
    }
    let lines: Vec<&str> = original.lines().collect();
    // Chunks: a header and its body; the comments and blank lines just before a header go
    // with it.
    struct Chunk {
        group: String,
        start: usize,
        header: usize,
        end: usize,
    }
    let mut chunks: Vec<Chunk> = Vec::new();
    let mut root_end = lines.len();
    for (i, (kind, first)) in kinds.iter().enumerate() {
        if *kind != LineKind::Header {
            continue;
        }
        let mut start = i;
        while start > 0 && kinds[start - 1].0 == LineKind::Comment {
            start -= 1;
        }
        // Not into the previous chunk's header line.
        let floor = chunks.last().map_or(0, |c| c.header + 1);
        start = start.max(floor);
        if let Some(prev) = chunks.last_mut() {
            prev.end = start;
        } else {
            root_end = start;
        }
        chunks.push(Chunk { group: first.clone(), start, header: i, end: lines.len() });
    }
    let mut out: Vec<String> = lines[..root_end].iter().map(|s| (*s).to_owned()).collect();
    let (mut sim_done, mut fx_done) = (false, false);
    let push_block = |out: &mut Vec<String>, text: &str| {
        out.extend(text.trim_end().lines().map(str::to_owned));
        out.push(String::new());
    };
    for c in &chunks {
        match c.group.as_str() {
            // `sim_text` holds both `[simulation]` and `[run]`: it goes where the first of
            // them stood, and the other's tables are dropped.
            "simulation" | "run" | "effects" => {
                let is_sim = c.group != "effects";
                let done = if is_sim { &mut sim_done } else { &mut fx_done };
                if !*done {
                    *done = true;
                    out.extend(lines[c.start..c.header].iter().map(|s| (*s).to_owned()));
                    let text = if is_sim { sim_text } else { effects_text };
                    if !text.is_empty() {
                        push_block(&mut out, text);
                    }
                }
            }
            _ => out.extend(lines[c.start..c.end].iter().map(|s| (*s).to_owned())),
        }
    }
    for (done, text) in [(sim_done, sim_text), (fx_done, effects_text)] {
        if !done && !text.is_empty() {
            if out.last().is_some_and(|l| !l.trim().is_empty()) {
                out.push(String::new());
            }
            push_block(&mut out, text);
        }
    }
    while out.last().is_some_and(|l| l.trim().is_empty()) {
        out.pop();
    }
    let mut text = out.join("\n");
    text.push('\n');
    Some(text)
}

/// The text of the scene file `original` (as read) with `scene`'s `[simulation]`, `[run]`
/// and `[[effects]]` in place of its own, every other table kept as written. The result parses
/// back to `scene` (checked); when the splice cannot give that, the document's own tables are
/// rewritten with the two replaced (comments are then lost).
///
/// # Errors
/// [`ViewerError::Scene`] when `scene` cannot be written as TOML or does not pass the
/// pipeline's own checks (a value out of range).
pub fn scene_text(original: &str, scene: &PipelineScene) -> Result<String, ViewerError> {
    let bad = |reason: String| ViewerError::Scene { path: "(pipeline scene)".into(), reason };
    let check = |text: &str| {
        PipelineScene::parse(text, "(saved scene)").ok().is_some_and(|back| back == *scene)
    };
    for tidy_floats in [true, false] {
        let (sim, fx) = sections_text(scene, tidy_floats).map_err(bad)?;
        if let Some(text) = splice(original, &sim, &fx)
            && check(&text)
        {
            return Ok(text);
        }
    }
    // The whole document from its tables (or from the scene, when the original is not TOML).
    let full = match toml::Value::try_from(scene).map_err(|e| bad(e.to_string()))? {
        toml::Value::Table(t) => t,
        _ => return Err(bad("the scene is not a table".into())),
    };
    let root = match original.parse::<toml::Table>() {
        Ok(mut root) => {
            for key in ["simulation", "run", "effects"] {
                root.remove(key);
                if let Some(v) = full.get(key) {
                    root.insert(key.into(), v.clone());
                }
            }
            root
        }
        Err(_) => full,
    };
    let text = toml::to_string(&root).map_err(|e| bad(e.to_string()))?;
    match PipelineScene::parse(&text, "(saved scene)") {
        Ok(back) if back == *scene => Ok(text),
        Ok(_) => Err(bad("the saved scene would not read back as the same settings".into())),
        Err(e) => Err(bad(format!("the saved scene would not read back: {e}"))),
    }
}

/// Writes `text` to `path` atomically (a temporary file beside it, then a rename), so a
/// crash never leaves half a scene file.
///
/// # Errors
/// [`ViewerError::Write`] when the folder cannot be written.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), ViewerError> {
    tessera_pipeline::run::write_text_atomic(path, text).map_err(|e| match e {
        PipelineError::Io { source, .. } => ViewerError::Write { path: path.to_owned(), source },
        other => ViewerError::Write {
            path: path.to_owned(),
            source: std::io::Error::other(other.to_string()),
        },
    })
}

/// The tracked shot as the viewer simulates it: the template, the tracks, the scene's props
/// placed against the performer's path, the tracking patches and per-cell errors.
pub fn shot_of(scene: &PipelineScene, tracked: TrackedShot, name: &str) -> Shot {
    let TrackedShot { tessellation, tracks: record, target, .. } = tracked;
    let n = tessellation.len();
    let props = scene.props(&tessellation, &record.tracks);
    let patch_of_cell = if record.cell_patch.len() == n {
        record.cell_patch
    } else {
        crate::live::grid_patches(&tessellation.centroids, 0.12)
    };
    let tracking_error = if record.cell_error.len() == n {
        record.cell_error.iter().map(|e| if e.is_finite() { *e } else { 0.0 }).collect()
    } else {
        Vec::new()
    };
    Shot {
        name: format!("{name} ({n} cells, {} frames tracked)", record.tracks.frame_count()),
        tessellation,
        tracks: record.tracks,
        props,
        patch_of_cell,
        tracking_error,
        morph_target: target.map(|(t, r)| (t, r.tracks)),
    }
}

/// What a [`PipelineJob`] does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    /// Opening a scene: capture, CVT and tracking (cached), then the live simulation.
    Open,
    /// The pipeline's simulation and export of the current settings.
    Export,
}

impl JobKind {
    /// Its name for the panel ("opening", "exporting").
    pub fn name(self) -> &'static str {
        match self {
            JobKind::Open => "opening",
            JobKind::Export => "exporting",
        }
    }
}

/// What a job has reported so far.
#[derive(Debug, Clone, PartialEq)]
pub struct JobStatus {
    /// What the job does.
    pub kind: JobKind,
    /// The latest progress event, if any.
    pub latest: Option<Progress>,
    /// The report of every stage finished so far, in order.
    pub finished: Vec<StageReport>,
    /// Progress events received.
    pub events: usize,
    /// Whether a stop was asked for.
    pub cancelled: bool,
}

enum JobMessage<T> {
    Progress(Progress),
    Done(Result<T, String>),
}

/// A pipeline run on a helper thread. [`PipelineJob::poll`] takes its progress events and,
/// at the end, its result, without blocking; [`PipelineJob::cancel`] asks it to stop at its
/// next progress event (the pipeline then returns `Cancelled`, and what is finished stays in
/// the cache).
pub struct PipelineJob<T> {
    status: JobStatus,
    rx: Receiver<JobMessage<T>>,
    cancel: Arc<AtomicBool>,
}

impl<T> std::fmt::Debug for PipelineJob<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PipelineJob").field("status", &self.status).finish_non_exhaustive()
    }
}

impl<T: Send + 'static> PipelineJob<T> {
    /// Starts `work` on a thread named `tessera-pipeline`; `work` gets the progress callback
    /// to hand to the pipeline.
    ///
    /// # Errors
    /// [`ViewerError::Window`] when the thread cannot be started.
    pub fn spawn(
        kind: JobKind,
        work: impl FnOnce(&mut dyn FnMut(&Progress) -> ControlFlow<()>) -> Result<T, ViewerError>
        + Send
        + 'static,
    ) -> Result<PipelineJob<T>, ViewerError> {
        let (tx, rx) = mpsc::channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let stop = cancel.clone();
        std::thread::Builder::new()
            .name("tessera-pipeline".into())
            .spawn(move || {
                let events = tx.clone();
                let mut progress = |p: &Progress| {
                    let _ = events.send(JobMessage::Progress(p.clone()));
                    if stop.load(Ordering::SeqCst) {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                };
                let result = work(&mut progress).map_err(|e| e.to_string());
                let _ = tx.send(JobMessage::Done(result));
            })
            .map_err(|e| ViewerError::Window {
                reason: format!("the pipeline thread could not start: {e}"),
            })?;
        Ok(PipelineJob {
            status: JobStatus {
                kind,
                latest: None,
                finished: Vec::new(),
                events: 0,
                cancelled: false,
            },
            rx,
            cancel,
        })
    }
}

impl<T> PipelineJob<T> {
    /// What the job has reported.
    pub fn status(&self) -> &JobStatus {
        &self.status
    }

    /// Asks the job to stop at its next progress event.
    pub fn cancel(&mut self) {
        self.status.cancelled = true;
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// Takes the events that arrived (at most `max_events`) without blocking; returns the
    /// job's result once it has ended (an error's text when it failed or was stopped).
    pub fn poll(&mut self, max_events: usize) -> Option<Result<T, String>> {
        for _ in 0..max_events {
            match self.rx.try_recv() {
                Ok(JobMessage::Progress(p)) => {
                    self.status.events += 1;
                    if let Some(r) = &p.finished {
                        self.status.finished.push(r.clone());
                    }
                    self.status.latest = Some(p);
                }
                Ok(JobMessage::Done(result)) => return Some(result),
                Err(TryRecvError::Empty) => return None,
                Err(TryRecvError::Disconnected) => {
                    return Some(Err("the pipeline thread stopped".into()));
                }
            }
        }
        None
    }

    /// Polls until the job ends or `timeout` passes (for tests and tools; the window never
    /// waits).
    pub fn wait(&mut self, timeout: std::time::Duration) -> Option<Result<T, String>> {
        let start = std::time::Instant::now();
        loop {
            if let Some(r) = self.poll(usize::MAX) {
                return Some(r);
            }
            if start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_core::glam::Vec3;
    use tessera_effects::{Region, Selection};

    #[test]
    fn pipeline_scenes_are_told_apart_from_viewer_scenes() {
        assert!(is_pipeline_scene("[input]\nsource = \"builtin:runner\"\n"));
        assert!(is_pipeline_scene("[input]\nsource = = 3\n"));
        assert!(!is_pipeline_scene("[scene]\nsource = \"builtin\"\n"));
        assert!(!is_pipeline_scene("[effects.erosion]\nenabled = true\n"));
    }

    #[test]
    fn settings_map_both_ways_and_the_splice_keeps_the_other_tables() {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.toml"),
        )
        .unwrap();
        let scene = PipelineScene::parse(&text, "demo.toml").unwrap();
        let mut settings = live_settings(&scene, Path::new("demo.toml")).unwrap();
        let names: Vec<&str> = settings.effects.iter().map(|e| e.settings.name()).collect();
        assert_eq!(&names[..2], &["rupture", "erosion"]);
        assert_eq!(names.len(), 8);
        assert!(settings.effects[..2].iter().all(|e| e.enabled));
        assert!(settings.effects[2..].iter().all(|e| !e.enabled));
        assert_eq!(settings.extra_time, 1.0);
        // Unchanged settings give the same scene back.
        let mut same = scene.clone();
        apply_settings(&mut same, &settings).unwrap();
        assert_eq!(same, scene);
        // A change: erosion speed, heat on, the recall softer.
        if let Some(EffectSettings::Erosion(e)) =
            settings.effect_mut("erosion").map(|s| &mut s.settings)
        {
            e.speed = 0.3;
            e.cells = Selection::rest(Region::Top { axis: Vec3::Y, fraction: 0.25 });
        }
        settings.effect_mut("heat").unwrap().enabled = true;
        settings.sim.recall.stiffness_hz = 6.5;
        settings.extra_time = 0.25;
        let mut changed = scene.clone();
        apply_settings(&mut changed, &settings).unwrap();
        let out = scene_text(&text, &changed).unwrap();
        let back = PipelineScene::parse(&out, "saved").unwrap();
        assert_eq!(back, changed);
        assert_eq!(
            live_settings(&back, Path::new("saved")).unwrap().effects[..3],
            settings.effects[..3]
        );
        // The other tables, and their comments, as written.
        for kept in [
            "[capture.actor]",
            "# A heavy steel ball hanging over the middle of the runner's path.",
            "bob = [0.0, 1.2, 0.0]",
            "name = \"demo\"",
            "# dir = \"out/demo/cache\"    # default: OUTPUTS_DIR/cache",
        ] {
            assert!(out.contains(kept), "lost `{kept}`:\n{out}");
        }
        assert!(out.contains("stiffness_hz = 6.5"), "{out}");
        assert!(out.contains("kind = \"heat\""), "{out}");
        // A morph cannot be written to a scene without a target; with one, it is.
        settings.effect_mut("morph").unwrap().enabled = true;
        assert!(apply_settings(&mut changed, &settings).unwrap_err().to_string().contains("morph"));
        changed.target = Some(tessera_pipeline::scene::TargetSection {
            source: Some("builtin:jumper".into()),
            ..Default::default()
        });
        apply_settings(&mut changed, &settings).unwrap();
        assert!(changed.has_morph());
    }

    #[test]
    fn the_splice_handles_missing_sections_and_multi_line_values() {
        let text = "[input]\nsource = \"builtin:runner\"\nframes = \"1-4\"\n\n[[props]]\nkind = \
                    \"block\"\ncenter = [\n  0.0,\n  0.3,\n  0.0,\n]\n";
        let mut scene = PipelineScene::parse(text, "t").unwrap();
        let mut settings = live_settings(&scene, Path::new("t")).unwrap();
        settings.effect_mut("erosion").unwrap().enabled = true;
        apply_settings(&mut scene, &settings).unwrap();
        let out = scene_text(text, &scene).unwrap();
        assert!(out.starts_with("[input]\nsource = \"builtin:runner\""), "{out}");
        assert!(out.contains("center = [\n  0.0,"), "{out}");
        assert_eq!(PipelineScene::parse(&out, "t").unwrap(), scene);
    }
}
