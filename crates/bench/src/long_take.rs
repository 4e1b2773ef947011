//! The long take: the built-in runner over thousands of frames (it runs on for as long as it
//! is asked), through the whole pipeline from an empty cache, with every output. It measures
//! what a long take must not do: memory that grows with the frames (beyond the tracks and the
//! recording themselves), and stages that slow down along the take.
//!
//! The figures: each stage's seconds; its time per frame over the first and the last tenth
//! of its frames (the median over ten blocks of each tenth) (capture and CVT, and tracking, from the pipeline's per-frame progress
//! events; the simulation per recorded frame from its step events; the export from the
//! progress events of its per-frame meshes); the process's resident memory at
//! each stage's start and end, and its peak (`VmHWM`); the size of each output.
//!
//! The scene is [`long_take_scene`]: the demo's capture, CVT and tracking settings at fewer
//! cells, without props, effects or extra time, so that the simulation's own work stays the same along
//! the take (released cells piling up would slow it for reasons that are not the pipeline's).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tessera_pipeline::{PipelineError, Progress, RunOptions, RunReport, Scene, Stage, run_scene};

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct LongTakeSettings {
    /// Frames of the take (from frame 1).
    pub frames: i64,
    /// Cells of every tessellation.
    pub cells: usize,
    /// Points per captured frame.
    pub points: usize,
}

impl Default for LongTakeSettings {
    /// 2800 frames (the paper's longest capture, 56 s at 50 fps), 1000 cells, 20 000 points.
    fn default() -> Self {
        LongTakeSettings { frames: 2800, cells: 1000, points: 20_000 }
    }
}

impl LongTakeSettings {
    /// A tiny take that only checks the benchmark works.
    pub fn smoke() -> Self {
        LongTakeSettings { frames: 30, cells: 100, points: 4000 }
    }
}

/// The scene of the long take: the built-in runner over `frames`, no props and no effects,
/// no extra time after the last frame (nothing has to finish falling; the simulation's pace
/// is the take's), every output.
pub fn long_take_scene(s: &LongTakeSettings) -> Scene {
    let mut scene = Scene::demo(&format!("1-{}", s.frames), s.cells, s.points);
    scene.props.clear();
    scene.effects.clear();
    scene.run.extra_time = 0.0;
    scene.outputs.name = "long".into();
    scene
}

/// Time per item over the first and the last tenth of a stage.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pace {
    /// Items the figures cover (frames, or recorded frames).
    pub items: u64,
    /// Milliseconds per item over the first tenth.
    pub first_ms: f64,
    /// Milliseconds per item over the last tenth.
    pub last_ms: f64,
}

impl Pace {
    /// `last / first - 1`: how much slower the end of the stage is than its start.
    pub fn change(&self) -> f64 {
        if self.first_ms > 0.0 { self.last_ms / self.first_ms - 1.0 } else { 0.0 }
    }

    /// The pace of items done at `times` (seconds, item `k` done at `times[k]`, in order).
    pub fn of(times: &[f64]) -> Pace {
        let done: Vec<(f64, f64)> =
            times.iter().enumerate().map(|(k, &t)| (t, (k + 1) as f64)).collect();
        Pace::of_counts(&done)
    }

    /// The pace of `(seconds, items done so far)` samples, in order: over each tenth of the
    /// samples, the median of the paces of its ten blocks (so that one slow moment, a disk
    /// flush or another process, does not decide a tenth's figure; a block spans several
    /// items, so frames finishing a batch at a time still count evenly).
    pub fn of_counts(done: &[(f64, f64)]) -> Pace {
        let n = done.len();
        let items = done.last().map_or(0.0, |d| d.1).round() as u64;
        if n < 4 {
            return Pace { items, ..Pace::default() };
        }
        let tenth = (n / 10).max(2);
        let per = |a: usize, b: usize| {
            let items = done[b].1 - done[a].1;
            if items > 0.0 { Some((done[b].0 - done[a].0) / items * 1e3) } else { None }
        };
        let median_pace = |from: usize, to: usize| {
            let blocks = ((to - from) / 2).clamp(1, 10);
            let mut paces: Vec<f64> = (0..blocks)
                .filter_map(|k| {
                    let a = from + (to - from) * k / blocks;
                    let b = from + (to - from) * (k + 1) / blocks;
                    per(a, b)
                })
                .collect();
            paces.sort_by(f64::total_cmp);
            paces.get(paces.len() / 2).copied().unwrap_or(0.0)
        };
        Pace { items, first_ms: median_pace(0, tenth), last_ms: median_pace(n - 1 - tenth, n - 1) }
    }
}

/// One stage's figures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StageFigures {
    /// The stage's name.
    pub name: String,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Its pace along the take, wall-clock.
    pub pace: Pace,
    /// Its pace in the process's CPU time (all threads), which other processes on a shared
    /// machine disturb much less; `None` for the export (timed by its files) or where the
    /// system does not give CPU time.
    pub cpu_pace: Option<Pace>,
    /// Resident memory at its first and its last progress event, MiB.
    pub rss_mib: (f64, f64),
}

/// The long take's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct LongTake {
    /// What ran.
    pub settings: LongTakeSettings,
    /// The run's report.
    pub report: RunReport,
    /// Per stage: capture and CVT, track, simulate, export.
    pub stages: Vec<StageFigures>,
    /// The process's peak resident memory, MiB (`None` where the system does not say).
    pub peak_mib: Option<f64>,
    /// Output sizes: what, files, bytes.
    pub outputs: Vec<(String, usize, u64)>,
}

impl std::fmt::Display for LongTake {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.settings;
        writeln!(
            f,
            "long take: frames 1-{}, {} cells, {} points per frame, {} recorded frames",
            s.frames, s.cells, s.points, self.report.recorded_frames
        )?;
        writeln!(
            f,
            "{:<12} {:>9} {:>6} {:>24} {:>24} {:>18}",
            "stage",
            "seconds",
            "items",
            "wall ms first/last 10%",
            "CPU ms first/last 10%",
            "resident MiB"
        )?;
        for st in &self.stages {
            let cpu = match &st.cpu_pace {
                Some(c) => {
                    format!("{:.1} / {:.1} ({:+.1}%)", c.first_ms, c.last_ms, c.change() * 100.0)
                }
                None => "-".into(),
            };
            let p = &st.pace;
            let wall =
                format!("{:.1} / {:.1} ({:+.1}%)", p.first_ms, p.last_ms, p.change() * 100.0);
            writeln!(
                f,
                "{:<12} {:>9.1} {:>6} {:>24} {:>24} {:>8.0} -> {:<8.0}",
                st.name, st.seconds, p.items, wall, cpu, st.rss_mib.0, st.rss_mib.1
            )?;
        }
        match self.peak_mib {
            Some(p) => writeln!(f, "peak resident memory {p:.0} MiB")?,
            None => writeln!(f, "peak resident memory: not measured on this system")?,
        }
        write!(f, "outputs:")?;
        for (what, files, bytes) in &self.outputs {
            write!(f, " {what} {files} files {:.1} MiB;", *bytes as f64 / 1048576.0)?;
        }
        Ok(())
    }
}

/// Resident memory of this process now and at its peak, MiB, from `/proc/self/status`
/// (`VmRSS`, `VmHWM`); `None` where there is no such file (not Linux).
pub fn resident_mib() -> Option<(f64, f64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| {
        status.lines().find_map(|l| {
            let rest = l.strip_prefix(name)?;
            rest.trim().trim_end_matches("kB").trim().parse::<f64>().ok().map(|kb| kb / 1024.0)
        })
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// How the export's progress events of the per-frame meshes begin.
const MESH_EVENTS: &str = "meshes: ";

/// Runs the long take in `work` (its `cache` and `out` emptied first); `progress` sees every
/// event.
///
/// # Errors
/// A failing stage, or folders that cannot be written.
pub fn run(
    settings: &LongTakeSettings,
    work: &Path,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<LongTake, PipelineError> {
    for sub in ["cache", "out"] {
        let dir = work.join(sub);
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .map_err(|e| PipelineError::Io { path: dir, source: e })?;
        }
    }
    let scene = long_take_scene(settings);
    let out = work.join("out");
    let options = RunOptions {
        cache_dir: Some(work.join("cache")),
        out_dir: Some(out.clone()),
        ..RunOptions::default()
    };
    let start = Instant::now();
    // Per stage: (seconds since the start, items done) of every event, and resident memory.
    let stages = [Stage::Cvt, Stage::Track, Stage::Simulate, Stage::Export];
    let mut events: Vec<Vec<(f64, Option<f64>, u64)>> = vec![Vec::new(); stages.len()];
    let mut rss: Vec<Vec<f64>> = vec![Vec::new(); stages.len()];
    let report = {
        let mut watch = |p: &Progress| {
            // A stage's final report (after storing its result) is not an item's work; of the
            // export's, the per-frame meshes' frames (the other outputs are single files).
            let item = p.finished.is_none()
                && (p.stage != Stage::Export || p.message.starts_with(MESH_EVENTS));
            if let Some(k) = stages.iter().position(|&s| s == p.stage && item) {
                let cpu = crate::clock::process_cpu_seconds();
                events[k].push((start.elapsed().as_secs_f64(), cpu, p.done));
                if let Some((now, _)) = resident_mib() {
                    rss[k].push(now);
                }
            }
            progress(p)
        };
        run_scene(&scene, &options, &mut watch)?
    };
    let peak_mib = resident_mib().map(|(_, peak)| peak);
    let mut figures = Vec::new();
    for (k, &stage) in stages.iter().enumerate() {
        let seconds = report.stage(stage).map_or(0.0, |r| r.seconds);
        let wall: Vec<(f64, u64)> = events[k].iter().map(|e| (e.0, e.2)).collect();
        let cpu: Option<Vec<(f64, u64)>> = events[k].iter().map(|e| Some((e.1?, e.2))).collect();
        let mut pace = pace_of_events(&wall, stage, &report);
        if stage == Stage::Export {
            // Its counts begin after the single-file outputs: the items are the mesh files.
            pace.items = report.recorded_frames as u64;
        }
        let cpu_pace = cpu.map(|c| pace_of_events(&c, stage, &report));
        let rss_k = &rss[k];
        figures.push(StageFigures {
            name: match stage {
                Stage::Cvt => "capture+cvt".into(),
                Stage::Export => "export".into(),
                s => s.name().into(),
            },
            seconds,
            pace,
            cpu_pace,
            rss_mib: (rss_k.first().copied().unwrap_or(0.0), rss_k.last().copied().unwrap_or(0.0)),
        });
    }
    Ok(LongTake {
        settings: settings.clone(),
        outputs: output_sizes(&out, &report.outputs),
        report,
        stages: figures,
        peak_mib,
    })
}

/// The pace of a stage from its progress events: per frame for the per-frame stages (the
/// CVT's frames finish a batch at a time, one per thread, so the events are spread over
/// items, not batches), per recorded frame for the simulation (its events come every
/// hundredth of its steps).
fn pace_of_events(events: &[(f64, u64)], stage: Stage, report: &RunReport) -> Pace {
    // The first event of each item count: the time the item was done.
    let mut done: Vec<(f64, u64)> = Vec::new();
    for &(t, d) in events {
        if done.last().is_none_or(|last| last.1 != d) {
            done.push((t, d));
        }
    }
    // Items per event unit: steps per recorded frame for the simulation.
    let unit = match stage {
        Stage::Simulate => {
            let steps = done.last().map_or(1, |d| d.1.max(1)) as f64;
            steps / report.recorded_frames.max(1) as f64
        }
        _ => 1.0,
    };
    let counts: Vec<(f64, f64)> = done.iter().map(|&(t, d)| (t, d as f64 / unit)).collect();
    Pace::of_counts(&counts)
}

/// Files and bytes per output (the file at the top of `out`, or the folder under it).
fn output_sizes(out: &Path, files: &[PathBuf]) -> Vec<(String, usize, u64)> {
    let mut sizes: Vec<(String, usize, u64)> = Vec::new();
    for f in files {
        let rel = f.strip_prefix(out).unwrap_or(f);
        let what = match rel.components().count() {
            1 => rel.to_string_lossy().into_owned(),
            _ => rel.iter().next().map(|c| c.to_string_lossy().into_owned()).unwrap_or_default(),
        };
        let bytes = std::fs::metadata(f).map_or(0, |m| m.len());
        match sizes.iter_mut().find(|(w, _, _)| *w == what) {
            Some(entry) => {
                entry.1 += 1;
                entry.2 += bytes;
            }
            None => sizes.push((what, 1, bytes)),
        }
    }
    sizes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pace_compares_the_first_and_last_tenth() {
        // 100 items, 10 ms each for the first half, 20 ms for the second.
        let mut t = 0.0;
        let times: Vec<f64> = (0..100)
            .map(|k| {
                t += if k < 50 { 0.010 } else { 0.020 };
                t
            })
            .collect();
        let p = Pace::of(&times);
        assert!((p.first_ms - 10.0).abs() < 1e-6 && (p.last_ms - 20.0).abs() < 1e-6, "{p:?}");
        assert!((p.change() - 1.0).abs() < 1e-6);
    }
}
