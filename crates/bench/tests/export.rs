//! The export benchmark: prints the time to export each format.
//!
//! Runs at a smoke size (200 cells x 20 frames) by default so it cannot rot; set
//! `TESSERA_BENCH_FULL=1` for the real size (5000 cells x 126 frames) and run it in release:
//! `TESSERA_BENCH_FULL=1 cargo test -p tessera-bench --release --test export -- --nocapture`.
#![allow(clippy::unwrap_used)]

use tessera_bench::export as bench;

#[test]
fn export_benchmark() {
    let full = std::env::var_os("TESSERA_BENCH_FULL").is_some();
    let (cells, frames) = if full { (5000, 126) } else { (200, 20) };
    let dir = tempfile::tempdir().unwrap();
    let rows = bench::run(dir.path(), cells, frames).unwrap();
    eprintln!(
        "export benchmark: {cells} cells x {frames} frames, {} rayon threads",
        rayon::current_num_threads()
    );
    eprintln!("{:<24} {:>9} {:>12} {:>6}", "format", "seconds", "MB", "files");
    for r in &rows {
        eprintln!(
            "{:<24} {:>9.3} {:>12.2} {:>6}",
            r.format,
            r.seconds,
            r.bytes as f64 / 1e6,
            r.files
        );
        assert!(r.bytes > 0 && r.files > 0, "{r:?}");
    }
    assert_eq!(rows.len(), 6);
}
