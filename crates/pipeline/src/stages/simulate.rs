//! The simulation stage: the template's cells pulled toward their tracks, with the scene's
//! props and effects, cached as the recording (tessera-sim `encode`).

use tessera_core::{CellState, SimRecording, Tessellation};
use tessera_io::TrackRecord;

use super::{Computed, Entry, Found, Run, cancelled};
use crate::PipelineError;
use crate::report::{Progress, Stage};

/// Runs (or takes from the cache) the simulation, and notes the recording in the report.
///
/// # Errors
/// Bad effect settings, a failing simulation, a cache that cannot be written, or a stop
/// asked by the progress callback.
pub(crate) fn run(
    run: &mut Run<'_, '_>,
    template: &Tessellation,
    record: &TrackRecord,
) -> Result<SimRecording, PipelineError> {
    let entry = Entry { folder: "simulate", key: run.keys.sim };
    let recording = run.cached(
        Stage::Simulate,
        entry,
        |lookup| Found::of(lookup, |b| tessera_sim::decode(b).ok()),
        |rec| {
            let detail = format!("{} bodies, {} frames", rec.body_count(), rec.frame_count());
            (rec.frame_count(), detail)
        },
        |run| simulate(run, template, record),
    )?;
    run.report.sim_key = Some(entry.key);
    run.report.bodies = recording.body_count();
    run.report.recorded_frames = recording.frame_count();
    run.report.released = released_at_end(&recording);
    let settings = run.scene.sim_settings();
    run.report.ground = settings
        .ground
        .map(|_| tessera_sim::released_ground_depth(template, &recording, settings.ground_height));
    Ok(recording)
}

/// Simulates the shot, with a progress event about every hundredth of its steps.
fn simulate(
    run: &mut Run<'_, '_>,
    template: &Tessellation,
    record: &TrackRecord,
) -> Result<Computed<SimRecording>, PipelineError> {
    let scene = run.scene;
    let tracks = &record.tracks;
    let effects = scene.effect_settings().map_err(|(i, k, m)| PipelineError::Scene {
        file: "(scene)".into(),
        line: 1,
        key: format!("effects[{i}].{k}"),
        message: m,
    })?;
    let mut stack = tessera_effects::EffectStack::from_settings(&effects, None)?;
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
    Ok(Computed {
        payload: tessera_sim::encode(&rec)?,
        computed: rec.frame_count(),
        value: rec,
        resumed: 0,
        corrupt: 0,
        detail,
    })
}

/// Bodies no longer attached to their tracks in the recording's last frame.
fn released_at_end(rec: &SimRecording) -> usize {
    let Some(last) = rec.frame_count().checked_sub(1) else { return 0 };
    rec.frame_states(last)
        .map_or(0, |s| s.iter().filter(|st| !st.contains(CellState::ATTACHED)).count())
}
