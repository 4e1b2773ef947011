//! Prints the CVT's energy and gradient norm at every iteration of a long optimisation of the
//! runner, to see where it stops improving:
//! `cargo run --release -p tessera-bench --example cvt_convergence -- [cells] [iterations] [cube]`
//! (the runner by default).

use std::error::Error;

use tessera_capture::{ActorSettings, AnimatedSource, Motion, ProceduralActor};
use tessera_core::TriMesh;
use tessera_cvt::{CvtSettings, Shape, ShapeSettings, tessellate_with};

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let iterations: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let mesh = if args.get(3).is_some_and(|s| s == "cube") {
        tessera_cvt::primitives::unit_cube()
    } else {
        let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default())?;
        TriMesh::new(actor.positions(0.3)?, actor.rest_mesh().triangles.clone())
    };
    let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
    let mut s = CvtSettings { cells, ..Default::default() };
    s.optimizer.iterations = iterations;
    s.optimizer.relative_tolerance = 0.0;
    let mut first = None;
    let r = tessellate_with(&shape, &s, &mut |it| {
        let g0 = *first.get_or_insert(it.gradient_norm);
        println!(
            "{:>5} energy {:.9e} gradient {:.4e} ({:.3e} of the first) {:.2} s",
            it.iteration,
            it.energy,
            it.gradient_norm,
            it.gradient_norm / g0,
            it.seconds
        );
    })?;
    println!("final energy {:.9e} after {} iterations", r.energy, r.history.len() - 1);
    Ok(())
}
