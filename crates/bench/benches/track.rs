//! Timings of the tracker on the built-in runner: per-frame CVT (Poisson + 10 iterations)
//! apart from the fit, 5000 cells and 200 patches, plus the block-sparse solve against a dense
//! Cholesky of the same normal equations ([`tessera_bench::track`]).
//!
//! `cargo bench -p tessera-bench --bench track` prints the table (medians over the frames;
//! `TRACK_BENCH_FRAMES` sets how many, default 12). `TESSERA_BENCH_SMOKE=1` runs it once at a
//! tiny size, as CI does so that the benchmark cannot rot. `tessera bench track` runs the
//! same workload from the command line.

use tessera_bench::track::{self, TrackBenchSettings};

/// The allocator of the `tessera` binary, so the figures match it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let settings = if smoke {
        TrackBenchSettings::smoke()
    } else {
        let frames =
            std::env::var("TRACK_BENCH_FRAMES").ok().and_then(|v| v.parse().ok()).unwrap_or(12);
        TrackBenchSettings { frames, ..Default::default() }
    };
    let figures = track::run(&settings, &mut |_, _| {})?;
    println!("{figures}");
    Ok(())
}
