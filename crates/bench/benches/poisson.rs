//! Screened Poisson reconstruction benchmark: median time and accuracy for 100k-point clouds
//! with 2 mm noise (a sphere, a torus and frame 40 of the capture studio's runner), at the
//! default resolution, with and without normals.
//!
//! `cargo bench -p tessera-bench --bench poisson`; `TESSERA_BENCH_SMOKE=1` runs a tiny size
//! once (CI). `TESSERA_BENCH_POINTS` and `TESSERA_BENCH_RUNS` override the size and the runs;
//! `RAYON_NUM_THREADS` the thread count. The CPU column is the process's CPU time per run
//! (1/100 s resolution), steadier than wall time when other processes load the machine.

use tessera_bench::poisson::{
    BenchCase, BenchConfig, Truth, run_cases, standard_cases, table, without_normals,
};
use tessera_capture::{ActorSettings, CaptureSettings, Motion, ProceduralActor, capture_frame};

/// Frame 40 of the capture studio's built-in runner (mid-stride, limbs apart), scanned with
/// the benchmark's point count and noise; the truth is the posed surface and a noise-free
/// scan of it.
fn runner_case(config: &BenchConfig) -> Result<BenchCase, String> {
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default())
        .map_err(|e| format!("runner: {e}"))?;
    let scan = CaptureSettings {
        points: config.points,
        noise: config.noise,
        seed: config.seed,
        ..Default::default()
    };
    let frame = capture_frame(&actor, 40, &scan).map_err(|e| format!("runner: {e}"))?;
    let exact = CaptureSettings { points: 20_000, noise: 0.0, seed: config.seed + 7, ..scan };
    let truth = capture_frame(&actor, 40, &exact).map_err(|e| format!("runner: {e}"))?;
    Ok(BenchCase {
        name: String::from("runner frame 40"),
        cloud: frame.cloud,
        truth_points: truth.cloud.positions,
        truth: Truth::Mesh(frame.surface),
    })
}

fn main() {
    let smoke = std::env::var("TESSERA_BENCH_SMOKE").is_ok_and(|v| v == "1");
    let mut config = if smoke { BenchConfig::smoke() } else { BenchConfig::default() };
    let env = |name: &str| std::env::var(name).ok().and_then(|v| v.parse::<usize>().ok());
    if let Some(p) = env("TESSERA_BENCH_POINTS") {
        config.points = p;
    }
    if let Some(r) = env("TESSERA_BENCH_RUNS") {
        config.runs = r;
    }
    let nproc = tessera_bench::clock::cores();
    println!(
        "tessera-surface poisson benchmark: {} points, {} runs, noise {} m, {} rayon threads, nproc {}",
        config.points,
        config.runs,
        config.noise,
        rayon::current_num_threads(),
        nproc
    );
    let mut cases = standard_cases(&config);
    match runner_case(&config) {
        Ok(runner) => {
            if config.without_normals {
                cases.push(without_normals(&runner));
            }
            cases.insert(2, runner);
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
    match run_cases(&cases, &config) {
        Ok(rows) => {
            print!("{}", table(&rows));
            for r in &rows {
                for w in &r.warnings {
                    println!("{}: warning: {w}", r.case);
                }
                if !r.watertight {
                    eprintln!("{}: the mesh is not watertight", r.case);
                    std::process::exit(1);
                }
            }
        }
        Err(e) => {
            eprintln!("benchmark failed: {e}");
            std::process::exit(1);
        }
    }
}
