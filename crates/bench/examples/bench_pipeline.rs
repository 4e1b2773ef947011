//! The pipeline benchmark without the command line: the demo scene from nothing, from the
//! warm cache, and with one effect setting changed, with per-stage seconds.
//!
//! `cargo run --release -p tessera-bench --example bench_pipeline -- [FRAMES CELLS POINTS WORK]`
//! (default `1-126 5000 100000 out/bench-pipeline`). `tessera bench pipeline` prints the same
//! table with progress bars.

use std::ops::ControlFlow;
use std::path::PathBuf;

/// The allocator of the `tessera` binary (see its main.rs), so the figures match it.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames = args.first().cloned().unwrap_or_else(|| "1-126".into());
    let cells: usize = args.get(1).map_or(Ok(5000), |s| s.parse())?;
    let points: usize = args.get(2).map_or(Ok(100_000), |s| s.parse())?;
    let work = PathBuf::from(args.get(3).cloned().unwrap_or_else(|| "out/bench-pipeline".into()));
    let scene = tessera_pipeline::Scene::demo(&frames, cells, points);
    let mut last = std::time::Instant::now();
    let mut show = |p: &tessera_pipeline::Progress| {
        if let Some(r) = &p.finished {
            eprintln!(
                "{:>9}: {} in {:.2} s ({})",
                r.stage.name(),
                r.status.name(),
                r.seconds,
                r.detail
            );
        } else if last.elapsed().as_secs_f64() > 10.0 {
            last = std::time::Instant::now();
            eprintln!("{:>9}: {}/{} {}", p.stage.name(), p.done, p.total, p.message);
        }
        ControlFlow::Continue(())
    };
    let b = tessera_bench::pipeline::bench_pipeline(&scene, &work, &mut show)?;
    println!(
        "bench pipeline: demo frames {frames}, {cells} cells, {points} points; {}",
        tessera_bench::clock::machine_line()
    );
    println!("{b}");
    Ok(())
}
