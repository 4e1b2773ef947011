//! The CPU and GPU paths of the CVT on the same shapes: one energy-and-gradient evaluation
//! (at the sites a 10-iteration CVT reaches, after a warm-up evaluation) and the whole
//! 10-iteration CVT (`tessellate`), as medians, in cells per second, with the ratio.
//!
//! `cargo bench -p tessera-cvt --features gpu --bench gpu`. `TESSERA_BENCH_SMOKE=1` runs a
//! tiny size once (for CI); `TESSERA_BENCH_RUNS=k` sets the runs per figure (default 5).
//! Without an adapter the benchmark fails, unless `TESSERA_ALLOW_NO_GPU=1` (then it prints
//! the CPU figures only). On a software adapter (Mesa lavapipe) the "GPU" runs on the same
//! cores as the CPU path, so its figures say nothing about GPU speed.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;
use std::time::Instant;

use glam::{DVec3, Vec3};
use tessera_cvt::gpu::{AdapterChoice, GpuContext, GpuEvaluator, no_gpu_allowed};
use tessera_cvt::{
    CpuEvaluator, CvtSettings, Device, Evaluation, Evaluator, GpuSettings, Shape, ShapeSettings,
    primitives, tessellate,
};

fn median(v: Vec<f64>) -> f64 {
    tessera_bench::stats::median(&v)
}

/// Median seconds of `runs` evaluations at `sites` (after one warm-up evaluation).
fn time_eval(e: &mut dyn Evaluator, sites: &[DVec3], runs: usize) -> f64 {
    let mut out = Evaluation::default();
    e.evaluate(sites, &mut out).unwrap();
    let times = (0..runs)
        .map(|_| {
            let t = Instant::now();
            e.evaluate(sites, &mut out).unwrap();
            t.elapsed().as_secs_f64()
        })
        .collect();
    median(times)
}

fn main() {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let runs = if smoke {
        1
    } else {
        std::env::var("TESSERA_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(5usize)
    }
    .max(1);
    let threads = rayon::current_num_threads();
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("tessera-cvt gpu bench: {threads} rayon threads, nproc {nproc}, {runs} runs each");
    let context: Option<Arc<GpuContext>> = match GpuContext::shared(AdapterChoice::PreferHardware) {
        Ok(c) => {
            println!("adapter: {}", c.describe());
            if c.is_software() {
                println!(
                    "NOTE: a software adapter runs on the CPU's cores: its figures are not GPU speed"
                );
            }
            Some(c)
        }
        Err(e) if no_gpu_allowed() => {
            println!("no adapter ({e}); TESSERA_ALLOW_NO_GPU=1: CPU figures only");
            None
        }
        Err(e) => {
            eprintln!("gpu bench FAILED: {e}; set TESSERA_ALLOW_NO_GPU=1 to skip knowingly");
            std::process::exit(1);
        }
    };

    let mut shapes: Vec<(String, Shape)> = Vec::new();
    let settings = ShapeSettings::default();
    shapes.push(("cube".into(), Shape::from_mesh(&primitives::unit_cube(), &settings).unwrap()));
    if !smoke {
        let sphere = primitives::icosphere(Vec3::ZERO, 1.0, 4);
        shapes.push(("sphere".into(), Shape::from_mesh(&sphere, &settings).unwrap()));
        let spot = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data/static/spot_triangulated.obj");
        if spot.is_file() {
            let (mesh, _) = tessera_io::read_mesh(&spot).unwrap().merge_by_position(1e-6);
            shapes.push(("spot".into(), Shape::from_mesh(&mesh, &settings).unwrap()));
        } else {
            println!("spot skipped: {} not found", spot.display());
        }
    }
    let (sizes, iterations) = if smoke { (vec![300], 2) } else { (vec![5000, 50_000], 10) };

    println!(
        "{:<7} {:>6} | {:>9} {:>10} | {:>9} {:>10} {:>6} {:>6} {:>6} | {:>8} {:>8} {:>6}",
        "shape",
        "cells",
        "cpu ev s",
        "cpu cell/s",
        "gpu ev s",
        "gpu cell/s",
        "ratio",
        "gpu %",
        "recomp",
        "cpu cvt",
        "gpu cvt",
        "ratio"
    );
    for (name, shape) in &shapes {
        for &n in &sizes {
            let mut cvt = CvtSettings { cells: n, seed: 1, ..Default::default() };
            cvt.optimizer.iterations = iterations;
            let mut times = Vec::new();
            let mut sites = Vec::new();
            for _ in 0..runs {
                let t = Instant::now();
                let r = tessellate(shape, &cvt).unwrap();
                times.push(t.elapsed().as_secs_f64());
                sites = r.tessellation.sites;
            }
            let cpu_cvt = median(times);
            let mut cpu = CpuEvaluator::new(shape, &cvt.voronoi);
            let cpu_eval = time_eval(&mut cpu, &sites, runs);
            let Some(ctx) = &context else {
                println!(
                    "{name:<7} {n:>6} | {cpu_eval:>9.4} {:>10.0} | {:>9} {:>10} {:>6} {:>6} {:>6} | {cpu_cvt:>8.3} {:>8} {:>6}",
                    n as f64 / cpu_eval,
                    "-",
                    "-",
                    "-",
                    "-",
                    "-",
                    "-",
                    "-"
                );
                continue;
            };
            let mut gpu =
                GpuEvaluator::new(ctx.clone(), shape, &cvt.voronoi, &GpuSettings::default())
                    .unwrap();
            let gpu_eval = time_eval(&mut gpu, &sites, runs);
            let share = gpu.stats.gpu_cells as f64 / n as f64;
            let recomputed = gpu.stats.recomputed();
            cvt.device = Device::Gpu;
            let times = (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    tessellate(shape, &cvt).unwrap();
                    t.elapsed().as_secs_f64()
                })
                .collect();
            let gpu_cvt = median(times);
            println!(
                "{name:<7} {n:>6} | {cpu_eval:>9.4} {:>10.0} | {gpu_eval:>9.4} {:>10.0} {:>6.2} {:>6.1} {recomputed:>6} | {cpu_cvt:>8.3} {gpu_cvt:>8.3} {:>6.2}",
                n as f64 / cpu_eval,
                n as f64 / gpu_eval,
                cpu_eval / gpu_eval,
                100.0 * share,
                cpu_cvt / gpu_cvt,
            );
        }
    }
    println!(
        "ev: one energy-and-gradient evaluation at the sites of a {iterations}-iteration CVT \
         (median); cvt: the whole tessellate() with {iterations} L-BFGS iterations and the \
         output cells (median); ratio: CPU seconds / GPU seconds; gpu %: cells taken from the \
         GPU; recomp: GPU cells flagged or meeting the surface, recomputed on the CPU"
    );
}
