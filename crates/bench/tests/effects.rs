//! The benchmark workload still runs (on a tiny size) and fills its table with sane figures.
// Tests may unwrap (house rule); clippy only exempts test functions themselves.
#![allow(clippy::unwrap_used)]

use tessera_bench::effects::{self as bench, BenchSettings};

#[test]
fn smoke_benchmark_fills_its_table() {
    let settings = BenchSettings::smoke();
    let table = bench::run(&settings).unwrap();
    eprintln!("{table}");
    assert!(table.cells > 100 && table.cores >= 1 && table.threads == 2);
    let h = &table.heat;
    assert_eq!(h.cells, table.cells);
    assert!(h.edges > h.cells && h.degree >= 2 && h.tau > 0.0);
    assert!(h.median_ms > 0.0 && h.per_step.max >= h.median_ms);
    assert_eq!(table.shots.len(), 2);
    for s in &table.shots {
        assert_eq!(s.steps, 150, "{}: 2.5 s at 60 Hz", s.name);
        assert!(s.stable && s.finite, "{}", s.name);
        assert!(s.physics.median > 0.0);
        assert!(s.start_kinetic > 0.0 && s.max_kinetic >= s.start_kinetic);
    }
    let names: Vec<Vec<&str>> =
        table.shots.iter().map(|s| s.effects.iter().map(|e| e.name.as_str()).collect()).collect();
    assert_eq!(names, [vec!["erosion", "gravity_pull"], vec!["rupture"]]);
    // Erosion takes most of the figure apart; the pendulum knocks cells off.
    assert!(table.shots.iter().all(|s| s.released > 0 && s.released <= s.cells));
    assert!(table.shots[0].released > table.cells / 3);
    let text = table.to_string();
    assert!(text.contains("heat diffusion") && text.contains("pendulum + rupture"));
}
