//! Time per simulation step: 5000 cells following a run among 20 props, then all released.
//!
//! `cargo bench -p tessera-sim --bench step` runs the full workload (release build, 2 threads;
//! `TESSERA_BENCH_THREADS=k` changes the count, `TESSERA_BENCH_COLLIDER_VERTICES=k` the
//! colliders' vertex limit, 0 for the full hulls). `TESSERA_BENCH_SMOKE=1` runs a tiny version
//! once, to check that the benchmark still works (CI).

use tessera_sim::bench::{self, BenchSettings};

/// The allocator of the `tessera` binary (see its main.rs), so the figures match it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
use tessera_sim::synthetic::{self, RunnerSettings};

/// CPU time of this process (user + system, all threads), seconds, from `/proc/self/stat`
/// (fields 14 and 15, in clock ticks of 1/100 s); 0 where there is no such file.
fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // The command name may hold spaces: the fields after it start after the last ')'.
    let Some(rest) = stat.rsplit(')').next() else { return 0.0 };
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let smoke = std::env::var_os("TESSERA_BENCH_SMOKE").is_some_and(|v| v != "0");
    let mut settings = if smoke { BenchSettings::smoke() } else { BenchSettings::default() };
    if let Some(k) = std::env::var("TESSERA_BENCH_THREADS").ok().and_then(|v| v.parse().ok()) {
        settings.sim.threads = k;
    }
    if let Some(k) =
        std::env::var("TESSERA_BENCH_COLLIDER_VERTICES").ok().and_then(|v| v.parse().ok())
    {
        settings.sim.collider_vertices = k;
    }
    if std::path::Path::new("/proc/self/stat").exists() {
        settings.cpu_clock = Some(process_cpu_seconds);
    }
    let cells = if smoke { 200 } else { 5000 };
    let (tess, tracks) = synthetic::runner(&RunnerSettings { cells, ..Default::default() });
    println!(
        "tessera-sim step benchmark (synthetic runner, {} cells{})",
        tess.len(),
        if smoke { ", smoke" } else { "" }
    );
    let figures = bench::run(&tess, &tracks, &settings)?;
    println!("{figures}");
    println!(
        "(nproc {}; wall times include waiting for other processes on a shared machine)",
        figures.cores
    );
    Ok(())
}
