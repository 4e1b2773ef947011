//! The morph's target performance: the scene's `[target]` captured, tessellated and tracked as
//! the first performance is, with cache entries of its own (its keys come from its own input),
//! for the simulation's morph. Its stages are reported after the first performance's, their
//! lines and progress messages starting with `target:`.

use tessera_core::Tessellation;
use tessera_io::TrackRecord;

use super::Run;
use super::capture::Capture;
use super::keys::Keys;
use super::shot::Shot;
use crate::PipelineError;
use crate::report::{Progress, RunOptions};
use crate::scene::Scene;

/// The target performance's scene and the keys the simulation's key takes from it.
pub(crate) struct TargetPlan {
    /// The scene that captures and tracks it ([`Scene::target_scene`]).
    pub scene: Scene,
    /// Its template's and its tracks' keys.
    pub keys: [u64; 2],
}

/// The target of `scene`'s morph, planned for `options`; `None` without a morph.
///
/// # Errors
/// A morph without `[target]`, a target that cannot be planned (frames outside a sequence, a
/// source that does not load).
pub(crate) fn plan(
    scene: &Scene,
    options: &RunOptions,
) -> Result<Option<TargetPlan>, PipelineError> {
    let Some(target) = scene.target_scene()? else { return Ok(None) };
    let shot = Shot::plan(&target, options)?;
    let capture = Capture::new(target.input()?, target.capture_settings(shot.frames.clone()))?;
    let keys = Keys::new(&target, options, &shot, &capture, None)?;
    let keys = [keys.template, keys.track];
    Ok(Some(TargetPlan { scene: target, keys }))
}

/// The label of the target's lines.
fn label(text: &str) -> String {
    format!("target: {text}")
}

/// Runs the target's CVT stage and, with `track`, its template and tracking, reporting them
/// into `run`'s report; returns the template and the tracks when tracked.
///
/// # Errors
/// As the first performance's stages.
pub(crate) fn run(
    run: &mut Run<'_, '_>,
    plan: &TargetPlan,
    track: bool,
) -> Result<Option<(Tessellation, TrackRecord)>, PipelineError> {
    let options = run.options;
    let progress = &mut *run.progress;
    let mut relay = |p: &Progress| {
        let mut p = p.clone();
        p.message = label(&p.message);
        if let Some(f) = &mut p.finished {
            f.detail = label(&f.detail);
        }
        progress(&p)
    };
    let mut sub = Run::new(&plan.scene, options, &mut relay, None)?;
    let result = (|| {
        super::cvt::run(&mut sub)?;
        if !track {
            return Ok(None);
        }
        let template = super::track::template(&mut sub)?;
        let record = super::track::run(&mut sub, &template)?;
        Ok(Some((template, record)))
    })();
    let report = sub.end();
    for mut stage in report.stages {
        stage.detail = label(&stage.detail);
        run.report.stages.push(stage);
    }
    run.report.warnings.extend(report.warnings.iter().map(|w| label(w)));
    result
}
