//! The CVT workload: the whole CVT from a mesh (shape build, random sites, optimisation,
//! output cells) for 5000 and 14455 cells, 0 and 10 iterations, on the built-in runner and on
//! `spot_triangulated.obj` of the data folder (skipped, and said, when absent), with the
//! quality figures of the last run, and the marching-cubes voxel baseline at the same cell
//! counts (Table 1 of the paper).

use std::path::PathBuf;
use std::time::Instant;

use tessera_capture::{ActorSettings, AnimatedSource, Motion, ProceduralActor};
use tessera_core::TriMesh;
use tessera_cvt::baseline::marching_cubes_baseline;
use tessera_cvt::metrics::{
    Quality, mesh_surface_distance, quality, tessellation_surface_distance,
};
use tessera_cvt::{CvtPhases, CvtSettings, Device, Shape, ShapeSettings, tessellate};

use crate::BenchError;
use crate::stats::{median, time_runs};

/// What to run.
#[derive(Debug, Clone)]
pub struct CvtBenchSettings {
    /// Runs per configuration; the median is reported. Default 5.
    pub runs: usize,
    /// Cell counts. Default 5000 and 14455 (the paper's).
    pub cells: Vec<usize>,
    /// Optimisation iterations. Default 0 and 10.
    pub iterations: Vec<usize>,
    /// Grid spacing of the runner's surface, metres. Default the actor's.
    pub resolution: f32,
    /// The data folder holding `static/spot_triangulated.obj`, when spot is wanted.
    pub data: Option<PathBuf>,
    /// Surface points sampled for the input-to-boundary distance. Default 50 000.
    pub points: usize,
    /// Where the energy and gradient are evaluated. Default the CPU.
    pub device: Device,
}

impl Default for CvtBenchSettings {
    fn default() -> Self {
        CvtBenchSettings {
            runs: 5,
            cells: vec![5000, 14455],
            iterations: vec![0, 10],
            resolution: ActorSettings::default().resolution,
            data: Some(PathBuf::from("../shared/data")),
            points: 50_000,
            device: Device::Cpu,
        }
    }
}

impl CvtBenchSettings {
    /// A tiny size, once, on the runner alone (the test command's smoke run).
    pub fn smoke() -> Self {
        CvtBenchSettings {
            runs: 1,
            cells: vec![400],
            iterations: vec![0, 2],
            resolution: 0.04,
            data: None,
            points: 2000,
            ..Default::default()
        }
    }
}

/// One row of the table: a CVT, or the voxel baseline (`iterations` `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct CvtRow {
    /// The shape and its triangle count.
    pub shape: String,
    /// Cells asked for (voxels for the baseline).
    pub cells: usize,
    /// Iterations, `None` for the marching-cubes baseline.
    pub iterations: Option<usize>,
    /// Median seconds of the runs (the baseline runs once).
    pub median_s: f64,
    /// The CVT energy of the last run.
    pub energy: Option<f64>,
    /// The quality figures of the last run.
    pub quality: Option<Quality>,
    /// Mean distance from the surface samples to the cells' boundary surface, metres.
    pub mean_distance: f64,
    /// Median seconds of each phase over the runs (`None` for the baseline): building the
    /// shape from the mesh, then the CVT's own (sites, evaluator, iterations, output).
    pub phases: Option<(f64, CvtPhases)>,
}

impl CvtRow {
    /// The table's header line.
    pub fn header() -> String {
        format!(
            "{:<20} {:>6} {:>4} {:>9} {:>11} {:>8} {:>8} {:>6} {:>6} {:>8} {:>11}  {}",
            "shape",
            "cells",
            "it",
            "median s",
            "energy",
            "G int",
            "G all",
            "14f %",
            "CV",
            "vol rat",
            "mean dist",
            "(shape / sites / iterations / output s, medians)"
        )
    }
}

impl std::fmt::Display for CvtRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let it = self.iterations.map_or_else(|| "MC".to_string(), |i| i.to_string());
        let phases = self.phases.map_or(String::new(), |(shape, p)| {
            format!(
                "  ({shape:.3} / {:.3} / {:.3} / {:.3})",
                p.sites + p.evaluator,
                p.optimize,
                p.output
            )
        });
        match (&self.quality, self.energy) {
            (Some(q), Some(energy)) => write!(
                f,
                "{:<20} {:>6} {:>4} {:>9.3} {:>11.4e} {:>8.5} {:>8.5} {:>6.1} {:>6.3} {:>8.5} {:>11.4e}",
                self.shape,
                self.cells,
                it,
                self.median_s,
                energy,
                q.g_interior,
                q.g_all,
                100.0 * q.fourteen_face_share,
                q.volume_cv,
                q.volume_ratio,
                self.mean_distance
            )
            .and_then(|()| f.write_str(&phases)),
            _ => write!(
                f,
                "{:<20} {:>6} {:>4} {:>9.3} {:>11} {:>8} {:>8} {:>6} {:>6} {:>8} {:>11.4e}",
                self.shape,
                self.cells,
                it,
                self.median_s,
                "-",
                "-",
                "-",
                "-",
                "-",
                "-",
                self.mean_distance
            ),
        }
    }
}

/// A named mesh of the workload.
pub type NamedMesh = (String, TriMesh);

/// The shapes of the workload: the runner at 0.3 s, and spot when the data folder has it.
/// Returns the shapes and a line for each one skipped.
///
/// # Errors
/// The actor's errors, and spot's reading errors.
pub fn shapes(settings: &CvtBenchSettings) -> Result<(Vec<NamedMesh>, Vec<String>), BenchError> {
    let actor = ProceduralActor::new(
        Motion::Run,
        &ActorSettings { resolution: settings.resolution, ..Default::default() },
    )?;
    let posed = TriMesh::new(actor.positions(0.3)?, actor.rest_mesh().triangles.clone());
    let mut shapes = vec![(format!("runner ({} tris)", posed.triangles.len()), posed)];
    let mut skipped = Vec::new();
    if let Some(data) = &settings.data {
        let spot = data.join("static/spot_triangulated.obj");
        if spot.is_file() {
            let (mesh, _) = tessera_io::read_mesh(&spot)?.merge_by_position(1e-6);
            shapes.push((format!("spot ({} tris)", mesh.triangles.len()), mesh));
        } else {
            skipped.push(format!("spot skipped: {} not found (pass --data)", spot.display()));
        }
    }
    Ok((shapes, skipped))
}

/// Runs every configuration on every shape, calling `row` as each row is measured (the
/// table takes minutes at full size), and returns the rows.
///
/// # Errors
/// The shapes' and the CVT's errors.
pub fn run(
    settings: &CvtBenchSettings,
    shapes: &[NamedMesh],
    row: &mut dyn FnMut(&CvtRow),
) -> Result<Vec<CvtRow>, BenchError> {
    let mut rows = Vec::new();
    let mut push = |r: CvtRow| {
        row(&r);
        rows.push(r);
    };
    let shape_settings = ShapeSettings::default();
    for (name, mesh) in shapes {
        let shape = Shape::from_mesh(mesh, &shape_settings)?;
        let points = shape.sample_surface(settings.points, 7);
        for &cells in &settings.cells {
            for &iterations in &settings.iterations {
                let mut phases = Vec::new();
                let (seconds, last) = time_runs(settings.runs, || {
                    // From the mesh: the shape's build is part of the time.
                    let built = Instant::now();
                    let shape = Shape::from_mesh(mesh, &shape_settings)?;
                    let shape_s = built.elapsed().as_secs_f64();
                    let mut s = CvtSettings {
                        cells,
                        seed: 1,
                        device: settings.device,
                        ..Default::default()
                    };
                    s.optimizer.iterations = iterations;
                    let result = tessellate(&shape, &s)?;
                    phases.push((shape_s, result.phases));
                    Ok::<_, BenchError>(result)
                })?;
                let phase = |f: fn(&(f64, CvtPhases)) -> f64| {
                    median(&phases.iter().map(f).collect::<Vec<_>>())
                };
                let phases = CvtPhases {
                    sites: phase(|(_, p)| p.sites),
                    evaluator: phase(|(_, p)| p.evaluator),
                    optimize: phase(|(_, p)| p.optimize),
                    output: phase(|(_, p)| p.output),
                };
                push(CvtRow {
                    shape: name.clone(),
                    cells,
                    iterations: Some(iterations),
                    median_s: median(&seconds),
                    energy: Some(last.energy),
                    quality: Some(quality(&last.tessellation, shape.volume())),
                    mean_distance: tessellation_surface_distance(&last.tessellation, &points).mean,
                    phases: Some((phase(|(s, _)| *s), phases)),
                });
            }
            let start = Instant::now();
            let mc = marching_cubes_baseline(&shape, cells)?;
            push(CvtRow {
                shape: name.clone(),
                cells: mc.voxels,
                iterations: None,
                median_s: start.elapsed().as_secs_f64(),
                energy: None,
                quality: None,
                mean_distance: mesh_surface_distance(&mc.surface, &points).mean,
                phases: None,
            });
        }
    }
    Ok(rows)
}
