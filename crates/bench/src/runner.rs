//! The simulation benchmark's input: the built-in runner at frame 1 (time 0), tessellated,
//! and its cells carried along the run by the actor's true motion.

use tessera_capture::{ActorSettings, AnimatedSource, CaptureSettings, Motion, ProceduralActor};
use tessera_core::{CellTracks, Tessellation, TriMesh};
use tessera_cvt::{CvtSettings, Shape, ShapeSettings, tessellate};

use crate::BenchError;

/// About `cells` cells of the runner (its surface extracted on a `resolution`-metre grid), and
/// their tracks: each cell's centroid moved by the runner's motion over the default capture.
///
/// # Errors
/// The actor's, the CVT's and the kinematics' errors.
pub fn runner_cells(
    cells: usize,
    resolution: f32,
) -> Result<(Tessellation, CellTracks), BenchError> {
    let actor_settings = ActorSettings { resolution, ..Default::default() };
    let actor = ProceduralActor::new(Motion::Run, &actor_settings)?;
    let mesh = TriMesh { positions: actor.positions(0.0)?, triangles: actor.triangles().to_vec() };
    let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
    let tess = tessellate(&shape, &CvtSettings { cells, ..Default::default() })?.tessellation;
    let centroids: Vec<_> = tess.centroids.iter().map(|c| c.as_vec3()).collect();
    let capture = CaptureSettings { actor: actor_settings, ..Default::default() };
    let tracks = tessera_capture::cell_tracks(&actor, &centroids, 0.0, &capture)?;
    Ok((tess, tracks))
}
