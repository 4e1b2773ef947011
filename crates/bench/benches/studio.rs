//! Timings of the capture studio: actor extraction, posing, sampling and cell kinematics.
//!
//! `cargo bench -p tessera-bench --bench studio` prints a table (median of 7 runs).
//! `TESSERA_BENCH_SMOKE=1` measures each figure once at a small size, as CI does so that the
//! benchmark cannot rot.

use tessera_bench::stats::{median, time_runs};
use tessera_capture::{
    ActorSettings, AnimatedSource, CaptureSettings, Motion, ProceduralActor, capture_frame,
    sample_frame,
};
use tessera_core::glam::Vec3;

/// Median wall time of `runs` calls, milliseconds, and the last result.
fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let Ok((seconds, last)) = time_runs(runs, || Ok::<T, std::convert::Infallible>(f()));
    (1e3 * median(&seconds), last)
}

fn row(what: &str, ms: f64) {
    println!("{what:<48} {ms:>10.2}");
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let runs = if smoke { 1 } else { 7 };
    let threads = rayon::current_num_threads();
    println!("capture studio: {threads} rayon threads, median of {runs} runs");
    println!("{:<48} {:>10}", "what", "ms");
    let resolutions: &[f32] = if smoke { &[0.04] } else { &[0.02, 0.01] };
    for &resolution in resolutions {
        let settings = ActorSettings { resolution, ..Default::default() };
        let (ms, actor) = time(runs, || ProceduralActor::new(Motion::Run, &settings));
        let tris = actor?.rest_mesh().triangles.len();
        row(&format!("extract + skin runner, grid {resolution} m ({tris} tris)"), ms);
    }
    let actor_settings =
        ActorSettings { resolution: if smoke { 0.04 } else { 0.02 }, ..Default::default() };
    let actor = ProceduralActor::new(Motion::Run, &actor_settings)?;
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    if !smoke {
        let (ms, _) =
            one.install(|| time(runs, || ProceduralActor::new(Motion::Run, &actor_settings)));
        row("  the same on 1 thread", ms);
    }
    let (ms, _) = time(runs, || actor.mesh(0.3));
    row("pose the runner, one frame", ms);

    let points = if smoke { 5_000 } else { 100_000 };
    let settings = CaptureSettings { points, ..Default::default() };
    let (ms, frame) = time(runs, || capture_frame(&actor, 17, &settings));
    row(&format!("capture one frame (pose + scan), {} points", frame?.cloud.len()), ms);
    let posed = actor.mesh(0.32)?;
    let (ms, _) = time(runs, || sample_frame(&posed, 17, &settings, None));
    row(&format!("scan a posed mesh, {points} points"), ms);
    let (ms, _) = one.install(|| time(runs, || sample_frame(&posed, 17, &settings, None)));
    row("  the same on 1 thread", ms);

    let cells = if smoke { 200 } else { 5000 };
    let frames = if smoke { 5 } else { 126 };
    let points: Vec<Vec3> = (0..cells)
        .map(|i| {
            let s = i as f32 / cells as f32;
            Vec3::new(0.1 * (s * 40.0).sin(), 0.2 + 1.4 * s, 0.05 * (s * 30.0).cos())
        })
        .collect();
    let times: Vec<f32> = (0..frames).map(|f| f as f32 / 50.0).collect();
    let (ms, _) = time(runs.min(3), || actor.point_poses(&points, 0.0, &times));
    row(&format!("cell kinematics, {cells} points x {frames} frames"), ms);
    Ok(())
}
