//! The stages of a run, one module each, and what every stage does alike.
//!
//! - [`shot`]: the frames, the chunk and the folders of a run, from the scene and the options.
//! - [`keys`]: every stage's cache key (what each one hashes is listed in [`crate::run`]).
//! - [`capture`]: the input (a virtual capture or a frame pattern) and each frame's cloud.
//! - [`cvt`]: each frame's CVT and observations, and the template frame's tessellation.
//! - [`track`]: the template and the tracking, resumable frame by frame.
//! - [`target`]: the morph's target performance, captured and tracked as the first.
//! - [`simulate`]: the simulation with props and effects.
//! - [`export`]: the output files and their manifest.
//!
//! [`Run`] is the context the stages share, and [`Run::cached`] the cached-stage helper:
//! look the entry up (a hit is decoded; an entry that fails its checks or does not decode
//! counts as corrupt and is recomputed), refuse to compute under `--only` another stage,
//! compute, store, and report the stage. [`Run::find`] and [`Run::step`] are its pieces for
//! the per-frame stage (progress events, and cancellation through the callback).

pub(crate) mod capture;
pub(crate) mod cvt;
pub(crate) mod export;
pub(crate) mod keys;
pub(crate) mod shot;
pub(crate) mod simulate;
pub(crate) mod target;
pub(crate) mod track;

use std::ops::ControlFlow;
use std::time::Instant;

use crate::PipelineError;
use crate::cache::{Cache, Lookup};
use crate::report::{Progress, ProgressFn, RunOptions, RunReport, Stage, StageReport, StageStatus};
use crate::scene::Scene;

use capture::Capture;
use keys::Keys;
use shot::Shot;

/// One cache entry: the stage folder it lives in and its key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Entry {
    /// The folder (`cvt`, `template`, `track`, `track-progress`, `simulate`, `export`).
    pub folder: &'static str,
    /// The stable hash of its inputs.
    pub key: u64,
}

/// What the cache holds for an entry, decoded.
pub(crate) enum Found<T> {
    /// A valid entry that decoded.
    Hit(T),
    /// An entry that failed the cache's checks (deleted) or the stage's decoding.
    Corrupt,
    /// No entry (or, for the export manifest, one whose files changed).
    Miss,
}

impl<T> Found<T> {
    /// A lookup decoded by `decode` (`None`: it does not decode).
    pub(crate) fn of(lookup: Lookup, decode: impl FnOnce(&[u8]) -> Option<T>) -> Found<T> {
        match lookup {
            Lookup::Hit(bytes) => decode(&bytes).map_or(Found::Corrupt, Found::Hit),
            Lookup::Corrupt(_) => Found::Corrupt,
            Lookup::Miss => Found::Miss,
        }
    }

    /// 1 for a corrupt entry, else 0 (for [`StageReport::corrupt`]).
    pub(crate) fn corrupt(&self) -> usize {
        usize::from(matches!(self, Found::Corrupt))
    }
}

/// A whole-shot stage's result as computed in this run, for [`Run::cached`].
pub(crate) struct Computed<T> {
    /// The result.
    pub value: T,
    /// Its cache entry's payload.
    pub payload: Vec<u8>,
    /// Items computed in this run.
    pub computed: usize,
    /// Items taken from an earlier, interrupted run (the tracker's state).
    pub resumed: usize,
    /// Corrupt entries met while computing (besides the stage's own entry).
    pub corrupt: usize,
    /// The report's line.
    pub detail: String,
}

/// The context of a run: the scene, the options, the plan, the keys, the cache, the input
/// and the report so far.
pub(crate) struct Run<'a, 'p> {
    pub scene: &'a Scene,
    pub options: &'a RunOptions,
    pub shot: Shot,
    pub keys: Keys<'a>,
    pub capture: Capture,
    pub cache: Cache,
    pub progress: ProgressFn<'p>,
    pub report: RunReport,
    started: Instant,
}

impl<'a, 'p> Run<'a, 'p> {
    /// Plans a run: checks the options against the scene and computes every key (`target`:
    /// the keys of the morph's target performance, which the simulation's key takes).
    pub(crate) fn new(
        scene: &'a Scene,
        options: &'a RunOptions,
        progress: ProgressFn<'p>,
        target: Option<[u64; 2]>,
    ) -> Result<Self, PipelineError> {
        let started = Instant::now();
        let shot = Shot::plan(scene, options)?;
        let capture = Capture::new(scene.input()?, scene.capture_settings(shot.frames.clone()))?;
        let keys = Keys::new(scene, options, &shot, &capture, target)?;
        let report = RunReport {
            out_dir: shot.out_dir.clone(),
            cache_dir: shot.cache_dir.clone(),
            frames: shot.frames.len(),
            ..RunReport::default()
        };
        let cache = Cache::new(&shot.cache_dir);
        Ok(Run { scene, options, shot, keys, capture, cache, progress, report, started })
    }

    /// The report of the run, its time set.
    pub(crate) fn end(mut self) -> RunReport {
        self.report.seconds = self.started.elapsed().as_secs_f64();
        self.report
    }

    /// Looks an entry up and decodes it.
    pub(crate) fn find<T>(
        &self,
        entry: Entry,
        decode: impl FnOnce(&[u8]) -> Option<T>,
    ) -> Found<T> {
        Found::of(self.cache.get(entry.folder, entry.key), decode)
    }

    /// An entry an earlier stage must have cached: its decoded payload, or the error that
    /// says to run `stage` first.
    pub(crate) fn need<T>(
        &self,
        stage: Stage,
        entry: Entry,
        decode: impl FnOnce(&[u8]) -> Option<T>,
    ) -> Result<T, PipelineError> {
        match self.find(entry, decode) {
            Found::Hit(v) => Ok(v),
            Found::Corrupt | Found::Miss => Err(self.missing(stage)),
        }
    }

    /// Stores an entry.
    pub(crate) fn store(&self, entry: Entry, payload: &[u8]) -> Result<(), PipelineError> {
        self.cache.put(entry.folder, entry.key, payload)
    }

    /// Refuses to compute `stage` when `--only` names another one.
    pub(crate) fn require(&self, stage: Stage) -> Result<(), PipelineError> {
        if self.options.only.is_none_or(|o| o == stage) { Ok(()) } else { Err(self.missing(stage)) }
    }

    /// The error for a stage whose cached result is not there.
    pub(crate) fn missing(&self, stage: Stage) -> PipelineError {
        match self.options.only {
            Some(o) => PipelineError::Options(format!(
                "--only {o}: the {stage} stage's result for this scene is not in the cache; run \
                 the earlier stages first (without --only, or --only {stage})"
            )),
            None => PipelineError::Options(format!(
                "the {stage} stage's cached result disappeared during the run; run again"
            )),
        }
    }

    /// A progress event; what the callback answered.
    pub(crate) fn emit(
        &mut self,
        stage: Stage,
        done: u64,
        total: u64,
        message: String,
    ) -> ControlFlow<()> {
        (self.progress)(&Progress { stage, done, total, message, finished: None })
    }

    /// A progress event of `done` of `total` items; [`PipelineError::Cancelled`] when the
    /// callback asked to stop.
    pub(crate) fn step(
        &mut self,
        stage: Stage,
        done: u64,
        total: u64,
        message: String,
    ) -> Result<(), PipelineError> {
        match self.emit(stage, done, total, message) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(cancelled(stage, done, total)),
        }
    }

    /// Reports a finished stage (its last progress event) and keeps its report.
    pub(crate) fn finish(&mut self, r: StageReport) {
        let total = (r.computed + r.cached) as u64;
        let _ = (self.progress)(&Progress {
            stage: r.stage,
            done: total,
            total,
            message: format!("{} ({})", r.status.name(), r.detail),
            finished: Some(r.clone()),
        });
        self.report.stages.push(r);
    }

    /// Reports stages that do not run.
    pub(crate) fn skip(&mut self, stages: &[Stage], why: &str) {
        for &stage in stages {
            self.finish(StageReport {
                stage,
                status: StageStatus::Skipped,
                computed: 0,
                cached: 0,
                corrupt: 0,
                seconds: 0.0,
                detail: why.into(),
            });
        }
    }

    /// The cached-stage helper of a whole-shot stage: `read` makes the lookup of `entry` a
    /// hit, a corrupt entry or a miss; a hit is reported as cached (`hit` gives the items and
    /// the line); otherwise the stage must be allowed to compute, `compute` runs (its progress
    /// through [`Run::step`]), its payload is stored and the stage reported.
    pub(crate) fn cached<T>(
        &mut self,
        stage: Stage,
        entry: Entry,
        read: impl FnOnce(Lookup) -> Found<T>,
        hit: impl FnOnce(&T) -> (usize, String),
        compute: impl FnOnce(&mut Self) -> Result<Computed<T>, PipelineError>,
    ) -> Result<T, PipelineError> {
        let t = Instant::now();
        let found = read(self.cache.get(entry.folder, entry.key));
        if let Found::Hit(value) = found {
            let (cached, detail) = hit(&value);
            self.finish(StageReport {
                stage,
                status: StageStatus::Cached,
                computed: 0,
                cached,
                corrupt: 0,
                seconds: t.elapsed().as_secs_f64(),
                detail,
            });
            return Ok(value);
        }
        self.require(stage)?;
        let c = compute(self)?;
        self.store(entry, &c.payload)?;
        self.finish(StageReport {
            stage,
            status: match c.resumed {
                0 => StageStatus::Computed,
                _ => StageStatus::of(c.computed, c.resumed),
            },
            computed: c.computed,
            cached: c.resumed,
            corrupt: found.corrupt() + c.corrupt,
            seconds: t.elapsed().as_secs_f64(),
            detail: c.detail,
        });
        Ok(c.value)
    }
}

/// The error of a stage stopped through the progress callback.
pub(crate) fn cancelled(stage: Stage, done: u64, total: u64) -> PipelineError {
    PipelineError::Cancelled { stage: stage.name(), done, total }
}
