//! End-to-end timing of the CVT from a mesh, with a phase breakdown and the process's CPU
//! time: `cargo run --release -p tessera-bench --example cvt_bench -- [runner|spot|sphere|cube] cells iterations runs`.
//! (`tessera bench cvt` prints the full table.)

use std::error::Error;
use std::time::Instant;

use glam::Vec3;
use tessera_bench::stats::median;
use tessera_capture::{ActorSettings, AnimatedSource, Motion, ProceduralActor};
use tessera_core::TriMesh;
use tessera_cvt::{CvtSettings, Shape, ShapeSettings, primitives, tessellate_with};

/// CPU time of the process's threads, seconds (0 where the system does not say).
fn cpu_seconds() -> f64 {
    tessera_bench::clock::live_threads_cpu_seconds().unwrap_or(0.0)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("runner");
    let cells: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let iterations: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let runs: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(3).max(1);
    let mesh: TriMesh = match which {
        "spot" => {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../../shared/data/static/spot_triangulated.obj");
            tessera_io::read_mesh(&path)?.merge_by_position(1e-6).0
        }
        "sphere" => primitives::icosphere(Vec3::ZERO, 1.0, 4),
        "cube" => primitives::unit_cube(),
        _ => {
            let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default())?;
            TriMesh::new(actor.positions(0.3)?, actor.rest_mesh().triangles.clone())
        }
    };
    let mut walls = Vec::new();
    let mut cpus = Vec::new();
    for _ in 0..runs {
        let (w0, c0) = (Instant::now(), cpu_seconds());
        let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
        let t_shape = w0.elapsed().as_secs_f64();
        let mut s = CvtSettings { cells, ..Default::default() };
        s.optimizer.iterations = iterations;
        let r = tessellate_with(&shape, &s, &mut |_| {})?;
        let wall = w0.elapsed().as_secs_f64();
        let cpu = cpu_seconds() - c0;
        walls.push(wall);
        cpus.push(cpu);
        let opt = r.history.last().map_or(0.0, |h| h.seconds);
        println!(
            "{which} {cells} x {iterations}: wall {wall:.3} s, cpu {cpu:.3} s | shape {t_shape:.3} s, optimise {opt:.3} s ({} evaluations), output {:.3} s | boundary cells {}, energy {:.4e}",
            r.history.last().map_or(0, |h| h.evaluations),
            r.output_stats.seconds,
            r.eval_stats.boundary_cells,
            r.energy,
        );
    }
    println!(
        "median wall {:.3} s, median cpu {:.3} s over {runs} runs, {} threads",
        median(&walls),
        median(&cpus),
        rayon::current_num_threads()
    );
    Ok(())
}
