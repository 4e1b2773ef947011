//! The simulation stage: the template's cells pulled toward their tracks, with the scene's
//! props and effects, cached as the recording (tessera-sim `encode`). A morph's scene caches
//! the morph's shape schedules with it (see [`encode_shaped`]).

use tessera_core::{CellState, SimRecording, Tessellation};
use tessera_effects::{Easing, MorphTarget, ShapeSchedule};
use tessera_io::TrackRecord;

use super::{Computed, Entry, Found, Run, cancelled};
use crate::PipelineError;
use crate::report::{Progress, Stage};

/// What the simulation stage gives the export: the recording and, for a morph, which bodies
/// change shape into which target cells when.
#[derive(Debug, Clone, Default)]
pub(crate) struct Simulated {
    pub recording: SimRecording,
    pub shapes: Vec<ShapeSchedule>,
}

/// A morph's target performance: its template tessellation and its track record.
pub(crate) type Target<'t> = Option<(&'t Tessellation, &'t TrackRecord)>;

/// Runs (or takes from the cache) the simulation, and notes the recording in the report.
///
/// # Errors
/// Bad effect settings, a failing simulation, a cache that cannot be written, or a stop
/// asked by the progress callback.
pub(crate) fn run(
    run: &mut Run<'_, '_>,
    template: &Tessellation,
    record: &TrackRecord,
    target: Target<'_>,
) -> Result<Simulated, PipelineError> {
    let entry = Entry { folder: "simulate", key: run.keys.sim };
    let shaped = target.is_some();
    let simulated = run.cached(
        Stage::Simulate,
        entry,
        |lookup| Found::of(lookup, |b| decode_shaped(b, shaped)),
        |s| {
            let rec = &s.recording;
            let detail = format!("{} bodies, {} frames", rec.body_count(), rec.frame_count());
            (rec.frame_count(), detail)
        },
        |run| simulate(run, template, record, target),
    )?;
    let recording = &simulated.recording;
    run.report.sim_key = Some(entry.key);
    run.report.bodies = recording.body_count();
    run.report.recorded_frames = recording.frame_count();
    run.report.released = released_at_end(recording);
    let settings = run.scene.sim_settings();
    run.report.ground = settings
        .ground
        .map(|_| tessera_sim::released_ground_depth(template, recording, settings.ground_height));
    Ok(simulated)
}

/// Simulates the shot, with a progress event about every hundredth of its steps.
fn simulate(
    run: &mut Run<'_, '_>,
    template: &Tessellation,
    record: &TrackRecord,
    target: Target<'_>,
) -> Result<Computed<Simulated>, PipelineError> {
    let scene = run.scene;
    let tracks = &record.tracks;
    let effects = scene.effect_settings().map_err(|(i, k, m)| PipelineError::Scene {
        file: "(scene)".into(),
        line: 1,
        key: format!("effects[{i}].{k}"),
        message: m,
    })?;
    let morph_target =
        target.map(|(tessellation, r)| MorphTarget { tessellation, tracks: &r.tracks });
    let mut stack = tessera_effects::EffectStack::from_settings(&effects, morph_target)?;
    let props = scene.props(template, tracks);
    let settings = scene.sim_settings();
    let mut last = 0u64;
    let mut stop = false;
    let progress = &mut run.progress;
    let out = tessera_effects::run_shot(
        template,
        tracks,
        &settings,
        &props,
        &mut stack,
        &scene.run_settings(),
        |step, total| {
            if step == total || step >= last + (total / 100).max(1) {
                last = step;
                let p = Progress {
                    stage: Stage::Simulate,
                    done: step,
                    total,
                    message: format!("step {step}"),
                    finished: None,
                };
                stop |= progress(&p).is_break();
            }
        },
    )?;
    if stop {
        return Err(cancelled(Stage::Simulate, last, last));
    }
    let rec = out.sim.recording;
    for w in &out.sim.warnings {
        run.report.warnings.push(format!("simulation: {w}"));
    }
    let ms = out.timings.physics.median;
    let detail = format!(
        "{} bodies, {} frames, {} steps, physics {ms:.1} ms per step (median), {} released",
        rec.body_count(),
        rec.frame_count(),
        out.timings.steps,
        out.releases.released_count()
    );
    let simulated = Simulated { recording: rec, shapes: out.outputs.morphs };
    Ok(Computed {
        payload: encode_shaped(&simulated, target.is_some())?,
        computed: simulated.recording.frame_count(),
        value: simulated,
        resumed: 0,
        corrupt: 0,
        detail,
    })
}

/// The magic of a recording cached with shape schedules.
const SHAPED_MAGIC: &[u8; 8] = b"TSSHAPE1";

/// The stage's payload: the recording alone (tessera-sim `encode`) for a scene without a
/// morph; for a morph's scene `TSSHAPE1`, the recording's length (u64) and bytes, the number
/// of schedules (u32), and per schedule its easing (u8: 0 linear, 1 smooth), its entry count
/// (u32) and per entry body, source cell and target cell (u32), start and end (f64) and
/// vanish (u8), all little-endian.
fn encode_shaped(s: &Simulated, shaped: bool) -> Result<Vec<u8>, PipelineError> {
    let rec = tessera_sim::encode(&s.recording)?;
    if !shaped {
        return Ok(rec);
    }
    let mut out = Vec::with_capacity(rec.len() + 64);
    out.extend_from_slice(SHAPED_MAGIC);
    out.extend_from_slice(&(rec.len() as u64).to_le_bytes());
    out.extend_from_slice(&rec);
    out.extend_from_slice(&(s.shapes.len() as u32).to_le_bytes());
    for sched in &s.shapes {
        out.push(u8::from(sched.easing == Easing::Smooth));
        out.extend_from_slice(&(sched.len() as u32).to_le_bytes());
        for e in 0..sched.len() {
            for v in [sched.body[e], sched.source_cell[e], sched.target_cell[e]] {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&sched.start[e].to_le_bytes());
            out.extend_from_slice(&sched.end[e].to_le_bytes());
            out.push(u8::from(sched.vanish[e]));
        }
    }
    Ok(out)
}

/// Reads [`encode_shaped`]'s payload; `None` when it does not decode or is not of the kind
/// the scene asks (`shaped`).
fn decode_shaped(bytes: &[u8], shaped: bool) -> Option<Simulated> {
    if !shaped {
        let recording = tessera_sim::decode(bytes).ok()?;
        return Some(Simulated { recording, shapes: Vec::new() });
    }
    let mut at = 0usize;
    let mut take = |n: usize| -> Option<&[u8]> {
        let end = at.checked_add(n)?;
        let b = bytes.get(at..end)?;
        at = end;
        Some(b)
    };
    if take(8)? != SHAPED_MAGIC {
        return None;
    }
    let len = usize::try_from(u64::from_le_bytes(take(8)?.try_into().ok()?)).ok()?;
    let recording = tessera_sim::decode(take(len)?).ok()?;
    let u32_of = |b: &[u8]| Some(u32::from_le_bytes(b.try_into().ok()?));
    let f64_of = |b: &[u8]| Some(f64::from_le_bytes(b.try_into().ok()?));
    let count = u32_of(take(4)?)?;
    let mut shapes = Vec::new();
    for _ in 0..count {
        let easing = match take(1)?[0] {
            0 => Easing::Linear,
            1 => Easing::Smooth,
            _ => return None,
        };
        let n = u32_of(take(4)?)? as usize;
        // Each entry is 29 bytes: a count beyond what is left is corrupt.
        if n.checked_mul(29)? > bytes.len() {
            return None;
        }
        let mut sched = ShapeSchedule { easing, ..ShapeSchedule::default() };
        for _ in 0..n {
            let body = u32_of(take(4)?)?;
            if body as usize >= recording.body_count() {
                return None;
            }
            sched.body.push(body);
            sched.source_cell.push(u32_of(take(4)?)?);
            sched.target_cell.push(u32_of(take(4)?)?);
            sched.start.push(f64_of(take(8)?)?);
            sched.end.push(f64_of(take(8)?)?);
            sched.vanish.push(take(1)?[0] != 0);
        }
        shapes.push(sched);
    }
    if at != bytes.len() {
        return None;
    }
    Some(Simulated { recording, shapes })
}

/// Bodies no longer attached to their tracks in the recording's last frame.
fn released_at_end(rec: &SimRecording) -> usize {
    let Some(last) = rec.frame_count().checked_sub(1) else { return 0 };
    rec.frame_states(last)
        .map_or(0, |s| s.iter().filter(|st| !st.contains(CellState::ATTACHED)).count())
}
