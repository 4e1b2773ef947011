//! Time per simulation step: 5000 cells following a run among 20 props, then all released.
//!
//! `cargo bench -p tessera-bench --bench step` runs the full workload (release build, 2 threads;
//! `TESSERA_BENCH_THREADS=k` changes the count, `TESSERA_BENCH_COLLIDER_VERTICES=k` the
//! colliders' vertex limit, 0 for the full hulls; `TESSERA_BENCH_SUBSTEPS=k` the solver
//! substeps, `TESSERA_BENCH_CONTACT_REUSE=r` the contact reuse distance in cell sizes).
//! `TESSERA_BENCH_SMOKE=1` runs a tiny version
//! once, to check that the benchmark still works (CI).

use tessera_bench::sim::{self as bench, BenchSettings};
use tessera_sim::synthetic::{self, RunnerSettings};

/// The allocator of the `tessera` binary (see its main.rs), so the figures match it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    if let Some(k) = std::env::var("TESSERA_BENCH_SUBSTEPS").ok().and_then(|v| v.parse().ok()) {
        settings.sim.substeps = k;
    }
    if let Some(r) = std::env::var("TESSERA_BENCH_CONTACT_REUSE").ok().and_then(|v| v.parse().ok())
    {
        settings.sim.contact_reuse = r;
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
