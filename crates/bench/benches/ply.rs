//! PLY benchmark: a 100k-point cloud with normals written and read, binary and ASCII.
//! Prints a table of median and minimum times. `TESSERA_BENCH_SMOKE=1` runs one tiny
//! iteration (CI uses it so the benchmark cannot rot).

use tessera_bench::ply::ply_benchmark;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let (points, runs) = if smoke { (1_000, 1) } else { (100_000, 21) };
    let dir = tempfile::tempdir()?;
    let f = ply_benchmark(points, runs, dir.path())?;
    let nproc = tessera_bench::clock::cores();
    println!(
        "PLY benchmark: {} points with normals, {} runs each, 1 thread (the reader is \
         single-threaded), nproc {nproc}{}",
        f.points,
        f.runs,
        if smoke { " [smoke run]" } else { "" }
    );
    println!("{:<22} {:>12} {:>10} {:>10}", "operation", "file bytes", "median ms", "min ms");
    for (name, bytes, t) in [
        ("read binary (LE)", f.binary_bytes, f.read_binary),
        ("read ASCII", f.ascii_bytes, f.read_ascii),
        ("write binary (LE)", f.binary_bytes, f.write_binary),
        ("write ASCII", f.ascii_bytes, f.write_ascii),
    ] {
        println!("{name:<22} {bytes:>12} {:>10.3} {:>10.3}", t.median_ms, t.min_ms);
    }
    if !smoke && f.read_binary.median_ms >= 20.0 {
        println!("WARNING: binary read above the 20 ms target");
    }
    Ok(())
}
