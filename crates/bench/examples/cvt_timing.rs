//! Times energy-and-gradient evaluations at random sites, in process CPU time (robust to a
//! busy machine) and wall time:
//! `cargo run --release -p tessera-bench --example cvt_timing -- [cells] [cube|sphere|torus|runner] [evaluations]`.

use std::error::Error;

use glam::{DVec3, Vec3};
use tessera_capture::{ActorSettings, AnimatedSource, Motion, ProceduralActor};
use tessera_core::{Rng, TriMesh};
use tessera_cvt::{
    CpuEvaluator, Evaluation, Evaluator, Shape, ShapeSettings, VoronoiSettings, primitives,
};

/// CPU time of the process's threads, seconds (0 where the system does not say).
fn cpu_seconds() -> f64 {
    tessera_bench::clock::live_threads_cpu_seconds().unwrap_or(0.0)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let which = args.get(2).map(String::as_str).unwrap_or("cube");
    let evals: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(7);
    let mesh = match which {
        "sphere" => primitives::icosphere(Vec3::ZERO, 1.0, 4),
        "torus" => primitives::torus(1.0, 0.35, 96, 48),
        "runner" => {
            let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default())?;
            TriMesh::new(actor.positions(0.3)?, actor.rest_mesh().triangles.clone())
        }
        _ => primitives::unit_cube(),
    };
    let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
    println!("{which}: {} triangles, voxel {:.4} m", shape.triangle_count(), shape.voxel_size());
    let mut rng = Rng::new(1);
    let sites: Vec<DVec3> =
        (0..n).filter_map(|_| shape.random_point(&mut rng, 1_000_000)).collect();
    let mut ev = CpuEvaluator::new(&shape, &VoronoiSettings::default());
    let mut out = Evaluation::default();
    let mut cpu = Vec::new();
    for _ in 0..evals {
        let c0 = cpu_seconds();
        ev.evaluate(&sites, &mut out)?;
        cpu.push(cpu_seconds() - c0);
        let total: f64 = out.volumes.iter().sum();
        println!(
            "cpu {:.2} ms  wall {:.2} ms  volume error {:.2e}  {:?}",
            cpu[cpu.len() - 1] * 1e3,
            out.stats.seconds * 1e3,
            total - shape.volume(),
            out.stats
        );
    }
    let m = tessera_bench::stats::median(&cpu);
    println!(
        "median cpu per evaluation {:.2} ms = {:.2} us per cell",
        m * 1e3,
        m * 1e6 / n.max(1) as f64
    );
    Ok(())
}
