//! Cost of the effects: heat diffusion per step at 5000 cells, and the built-in runner's whole
//! sequence with erosion plus gravity pull and with a pendulum plus rupture, each effect's
//! cost per step beside the physics'.
//!
//! `cargo bench -p tessera-bench --bench effects` runs the full workload (release build,
//! 2 threads; `TESSERA_BENCH_THREADS=k` changes the count). `TESSERA_BENCH_SMOKE=1` runs a
//! tiny version once, to check that the benchmark still works (CI).

use tessera_bench::effects::{self as bench, BenchSettings};

/// The allocator of the `tessera` binary (see its main.rs), so the figures match it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let smoke = std::env::var_os("TESSERA_BENCH_SMOKE").is_some_and(|v| v != "0");
    let mut settings = if smoke { BenchSettings::smoke() } else { BenchSettings::default() };
    if let Some(k) = std::env::var("TESSERA_BENCH_THREADS").ok().and_then(|v| v.parse().ok()) {
        settings.sim.threads = k;
    }
    println!(
        "tessera-effects benchmark (synthetic runner, {} cells, {} s{})",
        settings.cells,
        settings.duration,
        if smoke { ", smoke" } else { "" }
    );
    let table = bench::run(&settings)?;
    println!("{table}");
    println!(
        "(nproc {}; wall times include waiting for other processes on a shared machine)",
        table.cores
    );
    if table.shots.iter().any(|s| !s.stable) {
        return Err("a shot was not stable".into());
    }
    Ok(())
}
