//! Frame time of the renderer alone (no simulation): a stand-in figure of 5000 truncated-
//! octahedron cells, every cell re-posed each frame, 1280x720, on the preferred CPU adapter
//! (Mesa lavapipe) unless `TESSERA_BENCH_GPU=1` asks for the default adapter.
//!
//! `TESSERA_BENCH_SMOKE=1`: one tiny frame, so the benchmark cannot rot.
//! `TESSERA_BENCH_CELLS=N`, `TESSERA_BENCH_FRAMES=N`, `TESSERA_BENCH_SIZE=WxH`: other sizes.
//! `TESSERA_BENCH_RUNNER=1`: the built-in runner's CVT (tessera-cvt) instead of the stand-in.
//! Lavapipe's thread count follows `LP_NUM_THREADS` (default: every core).
//!
//! After the renderer alone, the *live* table: the built-in runner simulated in the viewer's
//! worker thread ([`tessera_viewer::live::LiveSim`], one physics thread) while frames are
//! drawn as the window would (poll the worker, colour the frame, render, wait for the GPU),
//! with a settings change (erosion toggled) restarting the simulation every second and the
//! simulation restarted whenever it reaches the end, so it runs the whole time. It prints
//! the frame rate and the longest frame within half a second of a restart.
//! `TESSERA_BENCH_LIVE_SECONDS=S` sets its length (default 12; smoke 1).
//! The worker is paced as the window paces it while playing ([`tessera_viewer::live::LiveSim::pace`],
//! 45 frames ahead of the playhead at most); `TESSERA_BENCH_LIVE_UNPACED=1` lets it run flat
//! out instead. `TESSERA_BENCH_LIVE_IDLE=1` is the control: one run, no restarts, so that after the first
//! second or two the worker is idle and the frames show what drawing alone costs on the
//! machine as it is (other processes included).
//!
//! Run: `cargo bench -p tessera-viewer --bench render`.

use std::process::ExitCode;

/// The allocator of the `tessera` binary (see the cli's main.rs), so that the figures match
/// `tessera view`.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use std::time::Instant;

use tessera_core::RigidPose;
use tessera_core::glam::{Quat, Vec3};
use tessera_viewer::renderer::gpu::no_gpu_allowed;
use tessera_viewer::renderer::{
    AdapterPreference, AdapterSettings, Camera, ColorInputs, ColorMode, ColorSettings, Frame,
    GpuContext, OffscreenTarget, RenderSettings, Renderer, body_colors,
};

/// The built-in runner at rest cut into `cells` CVT cells (10 L-BFGS iterations).
fn runner_tessellation(
    cells: usize,
) -> Result<tessera_core::Tessellation, tessera_viewer::ViewerError> {
    use tessera_capture::{ActorSettings, Motion, ProceduralActor};
    use tessera_cvt::{CvtSettings, Shape, ShapeSettings, tessellate};
    let fail = |e: String| tessera_viewer::ViewerError::Window {
        reason: format!("runner tessellation: {e}"),
    };
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default())
        .map_err(|e| fail(e.to_string()))?;
    let shape = Shape::from_mesh(actor.rest_mesh(), &ShapeSettings::default())
        .map_err(|e| fail(e.to_string()))?;
    let start = Instant::now();
    let result = tessellate(&shape, &CvtSettings { cells, ..CvtSettings::default() })
        .map_err(|e| fail(e.to_string()))?;
    println!(
        "  runner CVT   {} cells in {:.2} s",
        result.tessellation.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(result.tessellation)
}

fn env_usize(name: &str) -> Option<usize> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() -> ExitCode {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let (cells, width, height, frames) =
        if smoke { (200, 64, 48, 1) } else { (5000, 1280, 720, 30) };
    let cells = env_usize("TESSERA_BENCH_CELLS").unwrap_or(cells);
    let (width, height) = std::env::var("TESSERA_BENCH_SIZE")
        .ok()
        .and_then(|v| {
            let (w, h) = v.split_once('x')?;
            Some((w.parse().ok()?, h.parse().ok()?))
        })
        .unwrap_or((width, height));
    let frames = env_usize("TESSERA_BENCH_FRAMES").unwrap_or(frames).max(1);
    let preference = if std::env::var("TESSERA_BENCH_GPU").is_ok_and(|v| v == "1") {
        AdapterPreference::HighPerformance
    } else {
        AdapterPreference::PreferCpu
    };
    let gpu = match GpuContext::new(&AdapterSettings { preference }) {
        Ok(g) => g,
        Err(e) if no_gpu_allowed() => {
            eprintln!("render bench SKIPPED: {e} (TESSERA_ALLOW_NO_GPU=1)");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("render bench FAILED: {e}; set TESSERA_ALLOW_NO_GPU=1 to skip knowingly");
            return ExitCode::FAILURE;
        }
    };
    let live_seconds = std::env::var("TESSERA_BENCH_LIVE_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(if smoke { 1.0 } else { 12.0 });
    let result = run(&gpu, cells, width, height, frames, smoke)
        .and_then(|()| run_live(&gpu, cells, width, height, live_seconds));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("render bench failed: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(
    gpu: &GpuContext,
    cells: usize,
    width: u32,
    height: u32,
    frames: usize,
    smoke: bool,
) -> Result<(), tessera_viewer::ViewerError> {
    let tess = if std::env::var("TESSERA_BENCH_RUNNER").is_ok_and(|v| v == "1") {
        runner_tessellation(cells)?
    } else {
        tessera_viewer::sample::figure_tessellation(cells)
    };
    let n = tess.len();
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut renderer = Renderer::new(&gpu.device, &gpu.queue, format)?;
    renderer.set_tessellation(&tess)?;
    let target = OffscreenTarget::new(&gpu.device, width, height, format)?;
    let patches: Vec<u32> = (0..n as u32).map(|c| c / 25).collect();
    let colors = body_colors(
        ColorMode::Patch,
        n,
        &ColorInputs { patch_of_cell: &patches, ..Default::default() },
        &ColorSettings::default(),
    )?;
    let threads = std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| {
        format!("unset (cores: {})", std::thread::available_parallelism().map_or(0, |n| n.get()))
    });
    println!("renderer benchmark");
    println!("  adapter      {}", gpu.describe());
    println!("  LP_NUM_THREADS {threads}");
    println!("  resolution   {width}x{height}");
    println!("  cells        {n} ({} triangles per pass)", renderer.cell_triangle_count());
    let warm = if smoke { 0 } else { 3 };
    println!("  frames       {frames} timed after {warm} warm-up");
    println!(
        "{:<26} {:>10} {:>8} {:>9} {:>9} {:>13}",
        "configuration", "median ms", "fps", "min ms", "max ms", "CPU ms/frame"
    );

    // The viewer's settings for this adapter first, then variations.
    let base = RenderSettings::for_device_type(gpu.info.device_type);
    let default_name = format!(
        "adapter default ({})",
        if base.shadows {
            format!("shadows {}", base.shadow_map_size)
        } else {
            "no shadows".into()
        }
    );
    let mut configs = vec![(default_name.as_str(), base)];
    if !smoke {
        configs.push((
            "shadows, map 512",
            RenderSettings { shadows: true, shadow_map_size: 512, ..base },
        ));
        configs.push((
            "shadows, map 1024",
            RenderSettings { shadows: true, shadow_map_size: 1024, ..base },
        ));
        configs.push((
            "shadows 1024, wide ground",
            RenderSettings { shadows: true, shadow_map_size: 1024, ground_extent: 6.0, ..base },
        ));
        configs.push(("no enclosed-cell culling", RenderSettings { cull_enclosed: false, ..base }));
        configs.push((
            "no turned-away face culling",
            RenderSettings { cull_turned_away: false, ..base },
        ));
        configs.push((
            "no contact shadow",
            RenderSettings { shadows: false, contact_shadow: false, ..base },
        ));
        configs.push((
            "no shadows, no ground",
            RenderSettings { shadows: false, ground: false, ..base },
        ));
    }
    let mut poses = vec![RigidPose::IDENTITY; n];
    let mut camera = None;
    for (name, settings) in configs {
        renderer.settings = settings;
        let mut times = Vec::with_capacity(frames);
        let mut cpu_start = None;
        for f in 0..warm + frames {
            if f == warm {
                cpu_start = tessera_bench::clock::process_cpu_seconds();
            }
            // New poses every frame, as a running simulation would stream them.
            let t = f as f32 / 60.0;
            for (c, pose) in poses.iter_mut().enumerate() {
                let k = c as f32;
                let turn = Quat::from_rotation_y(0.05 * (t * 3.0 + k).sin());
                let centroid = tess.centroids[c].as_vec3();
                let lift = Vec3::new(0.0, 0.01 * (t * 6.0 + k * 0.01).sin(), 0.0);
                *pose = RigidPose::new(centroid + lift - turn * centroid, turn);
            }
            let frame = Frame { poses: &poses, colors: &colors, ..Frame::default() };
            let cam = *camera.get_or_insert_with(|| {
                renderer.scene_bounds(&frame).map(|b| Camera::frame_bounds(&b)).unwrap_or_default()
            });
            let start = Instant::now();
            renderer.render(&frame, &cam, &target.view)?;
            gpu.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| tessera_viewer::ViewerError::ReadBack { reason: e.to_string() })?;
            if f >= warm {
                times.push(start.elapsed().as_secs_f64() * 1000.0);
            }
        }
        let cpu = match (cpu_start, tessera_bench::clock::process_cpu_seconds()) {
            (Some(a), Some(b)) => format!("{:.1}", (b - a) * 1000.0 / frames as f64),
            _ => "-".to_owned(),
        };
        times.sort_by(f64::total_cmp);
        let median = tessera_bench::stats::median(&times);
        println!(
            "{:<26} {:>10.2} {:>8.1} {:>9.2} {:>9.2} {:>13}",
            name,
            median,
            1000.0 / median,
            times[0],
            times[times.len() - 1],
            cpu
        );
    }
    Ok(())
}

/// The live table (see the crate docs of this bench).
fn run_live(
    gpu: &GpuContext,
    cells: usize,
    width: u32,
    height: u32,
    seconds: f64,
) -> Result<(), tessera_viewer::ViewerError> {
    use std::sync::Arc;
    use tessera_viewer::headless::FrameScratch;
    use tessera_viewer::live::{BuiltinSettings, LiveSettings, LiveSim, Shot};
    let start = Instant::now();
    let shot = Arc::new(Shot::builtin_runner(&BuiltinSettings { cells, ..Default::default() }));
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut renderer = Renderer::new(&gpu.device, &gpu.queue, format)?;
    renderer.settings = RenderSettings::for_device_type(gpu.info.device_type);
    renderer.set_tessellation(&shot.tessellation)?;
    let target = OffscreenTarget::new(&gpu.device, width, height, format)?;
    let mut settings = LiveSettings::default();
    let mut live = LiveSim::new(shot.clone(), settings.clone())?;
    let mut scratch = FrameScratch::default();
    let mut camera: Option<Camera> = None;
    let (mut times, mut after_restart, mut others) = (Vec::new(), Vec::new(), Vec::new());
    // Where the time of each frame near a restart goes: (total, poll, prepare, render call,
    // GPU wait, ms since the restart), milliseconds.
    let mut near: Vec<[f64; 6]> = Vec::new();
    let mut last_change = Instant::now();
    let mut last_restart = Instant::now();
    let mut physics = Vec::new();
    let mut physics_seen = None;
    let mut restart_call_ms: f64 = 0.0;
    let mut restarts = 0;
    let mut playhead = 0usize;
    let mut frame_clock = Instant::now();
    let idle = std::env::var("TESSERA_BENCH_LIVE_IDLE").is_ok_and(|v| v == "1");
    let unpaced = std::env::var("TESSERA_BENCH_LIVE_UNPACED").is_ok_and(|v| v == "1");
    let begin = Instant::now();
    let cpu_start = tessera_bench::clock::process_cpu_seconds();
    let threads_start = tessera_viewer::window_times::thread_cpu_seconds();
    while begin.elapsed().as_secs_f64() < seconds {
        let t0 = Instant::now();
        live.poll(64);
        let t_poll = t0.elapsed().as_secs_f64() * 1e3;
        if let Some(newest) = live.frame_at_or_before(live.frame_count().saturating_sub(1))
            && newest.physics_ms > 0.0
            && physics_seen != Some(newest.index)
        {
            physics_seen = Some(newest.index);
            physics.push(newest.physics_ms);
        }
        if idle {
            // The control: the first run only.
        } else if last_change.elapsed().as_secs_f64() >= 1.0 {
            let on = !settings.effect("erosion").is_some_and(|e| e.enabled);
            if let Some(e) = settings.effect_mut("erosion") {
                e.enabled = on;
            }
            let t = Instant::now();
            live.restart(settings.clone(), playhead);
            restart_call_ms = restart_call_ms.max(t.elapsed().as_secs_f64() * 1e3);
            last_change = Instant::now();
            last_restart = Instant::now();
            restarts += 1;
        } else if !live.is_running() {
            live.restart(settings.clone(), 0);
            playhead = 0;
            last_restart = Instant::now();
            restarts += 1;
        }
        // As the window does while playing: the worker keeps 45 frames (1.5 s) ahead at most.
        if !unpaced {
            live.pace(Some(playhead), 45);
        }
        // Play at 30 fps, holding where the simulation has not reached yet.
        if frame_clock.elapsed().as_secs_f64() >= live.frame_interval() {
            frame_clock = Instant::now();
            if live.frame(playhead + 1).is_some() {
                playhead += 1;
            }
        }
        let frame = match live.frame_at_or_before(playhead) {
            Some(f) => f.clone(),
            None => Arc::new(tessera_viewer::live::LiveFrame {
                poses: shot.tracks.frame(0).map(<[_]>::to_vec).unwrap_or_default(),
                ..Default::default()
            }),
        };
        let t1 = Instant::now();
        let _ = scratch.prepare(&shot, &frame, ColorMode::Patch, &ColorSettings::default());
        let view = scratch.frame(&frame);
        let cam = *camera.get_or_insert_with(|| {
            renderer.scene_bounds(&view).map(|b| Camera::frame_bounds(&b)).unwrap_or_default()
        });
        let t2 = Instant::now();
        renderer.render(&view, &cam, &target.view)?;
        let t3 = Instant::now();
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| tessera_viewer::ViewerError::ReadBack { reason: e.to_string() })?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        times.push(ms);
        let since = last_restart.elapsed().as_secs_f64();
        if since < 0.5 {
            after_restart.push(ms);
            let d = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            near.push([
                ms,
                t_poll,
                d(t1, t2),
                d(t2, t3),
                t3.elapsed().as_secs_f64() * 1e3,
                since * 1e3,
            ]);
        } else {
            others.push(ms);
        }
    }
    let cpu = match (cpu_start, tessera_bench::clock::process_cpu_seconds()) {
        (Some(a), Some(b)) => format!("{:.1}", (b - a) * 1000.0 / times.len().max(1) as f64),
        _ => "-".to_owned(),
    };
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (tessera_bench::stats::median(v), v.last().copied().unwrap_or(0.0))
    };
    let (median, worst) = stats(&mut times);
    let (near_median, worst_restart) = stats(&mut after_restart);
    let (other_median, other_worst) = stats(&mut others);
    let p95 = |v: &[f64]| if v.is_empty() { 0.0 } else { v[(v.len() - 1) * 95 / 100] };
    let (physics_median, _) = stats(&mut physics);
    println!();
    println!(
        "live: built-in runner, {} cells, simulation in a worker thread (1 physics thread)",
        shot.tessellation.len()
    );
    println!("  runner built in {load_ms:.0} ms; {restarts} restarts in {seconds:.0} s");
    println!("  frames drawn       {}", times.len());
    println!("  median frame       {median:.2} ms ({:.1} fps)", 1000.0 / median.max(1e-9));
    println!("  longest frame      {worst:.2} ms");
    println!("  process CPU        {cpu} ms per frame drawn (drawing and simulation together)");
    println!("  longest within 0.5 s of a restart {worst_restart:.2} ms");
    println!(
        "  near a restart     median {near_median:.1} ms, p95 {:.1} ms, max {worst_restart:.1} ms ({} frames)",
        p95(&after_restart),
        after_restart.len()
    );
    println!(
        "  other frames       median {other_median:.1} ms, p95 {:.1} ms, max {other_worst:.1} ms ({} frames)",
        p95(&others),
        others.len()
    );
    near.sort_by(|a, b| b[0].total_cmp(&a[0]));
    for f in near.iter().take(3) {
        println!(
            "  slow frame near a restart: {:.1} ms = poll {:.2} + prepare {:.2} + render call {:.1} + GPU wait {:.1}, {:.0} ms after the restart",
            f[0], f[1], f[2], f[3], f[4], f[5]
        );
    }
    println!("  longest restart call {restart_call_ms:.3} ms (the UI thread's part of a restart)");
    println!("  physics per step   {physics_median:.2} ms (median over the frames streamed)");
    let mut per_thread: Vec<(String, f64)> = tessera_viewer::window_times::thread_cpu_seconds()
        .into_iter()
        .map(|(name, t)| {
            let before = threads_start.iter().find(|(n, _)| *n == name).map_or(0.0, |e| e.1);
            (name, t - before)
        })
        .filter(|(_, t)| *t > 0.0)
        .collect();
    per_thread.sort_by(|a, b| b.1.total_cmp(&a.1));
    let line: Vec<String> = per_thread
        .iter()
        .take(6)
        .map(|(n, t)| format!("{n} {:.0}%", 100.0 * t / seconds.max(1e-9)))
        .collect();
    println!("  CPU by thread      {} (of one core, over the run)", line.join(", "));
    Ok(())
}
