//! The reconstruction benchmark as a library function, so that `benches/poisson.rs` and the
//! CLI's `tessera bench` run the same workload: sphere and torus clouds with noise (plus any
//! [`BenchCase`] the caller adds, such as a frame of the capture studio's runner),
//! reconstructed several times each, with median times and accuracy against the true
//! surface.

use std::f64::consts::PI;
use std::time::Instant;

use glam::Vec3;
use tessera_core::{PointCloud, TriMesh};

use tessera_surface::metrics::{DistanceSummary, point_mesh_distances};
use tessera_surface::{PoissonSettings, Reconstruction, SurfaceError, reconstruct, shapes};

use crate::stats::median;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Points per cloud. Default 100 000 (the paper's captures).
    pub points: usize,
    /// Timed runs per case; the median is reported. Default 7.
    pub runs: usize,
    /// Gaussian noise on the positions, metres. Default 0.002.
    pub noise: f32,
    /// Also run the clouds without normals (normal estimation included). Default true.
    pub without_normals: bool,
    /// Reconstruction settings. Default [`PoissonSettings::default`].
    pub settings: PoissonSettings,
    /// Seed of the clouds. Default 1.
    pub seed: u64,
    /// A clock of the process's CPU time in seconds, read around each run when given.
    /// Default [`crate::clock::cpu_clock`] (`None` where the system gives none).
    pub cpu_clock: Option<fn() -> f64>,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            points: 100_000,
            runs: 7,
            noise: 0.002,
            without_normals: true,
            settings: PoissonSettings::default(),
            seed: 1,
            cpu_clock: crate::clock::cpu_clock(),
        }
    }
}

impl BenchConfig {
    /// A tiny configuration that runs in well under a second (for CI).
    pub fn smoke() -> Self {
        BenchConfig { points: 5_000, runs: 1, ..Self::default() }
    }
}

/// One line of the benchmark table.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    /// The case's name, with " (no normals)" when normals were estimated.
    pub case: String,
    /// Points in the cloud.
    pub points: usize,
    /// Timed runs.
    pub runs: usize,
    /// Median wall time of a whole reconstruction, seconds.
    pub median_seconds: f64,
    /// Fastest run, seconds.
    pub min_seconds: f64,
    /// Median CPU time of a run (all threads), seconds, when a CPU clock was given. Under
    /// load from other processes it is steadier than the wall time.
    pub median_cpu_seconds: Option<f64>,
    /// Median of the normal-estimation, setup, solve and extraction phases, seconds.
    pub phase_seconds: [f64; 4],
    /// Voxel size, metres.
    pub voxel_size: f32,
    /// Grid nodes per axis.
    pub dims: [usize; 3],
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Distance from points on the true surface to the mesh, metres.
    pub truth_to_mesh: DistanceSummary,
    /// Distance from the mesh vertices to the true surface, metres.
    pub mesh_to_truth: DistanceSummary,
    /// Mesh volume over the true volume, minus one.
    pub volume_error: f64,
    /// Whether the mesh is closed and consistently oriented.
    pub watertight: bool,
    /// Its genus (`None` if not closed).
    pub genus: Option<i64>,
    /// The true surface's genus.
    pub true_genus: Option<i64>,
    /// Its triangle count.
    pub triangles: usize,
    /// The reconstruction's warnings.
    pub warnings: Vec<String>,
}

/// The true surface of a case.
#[derive(Debug, Clone, PartialEq)]
pub enum Truth {
    /// The sphere of [`shapes::sphere_cloud`].
    Sphere {
        /// Radius, metres.
        radius: f32,
    },
    /// The torus of [`shapes::torus_cloud`].
    Torus {
        /// Distance from the axis to the tube's centre, metres.
        major: f32,
        /// Tube radius, metres.
        minor: f32,
    },
    /// A closed mesh (a capture's posed surface, for instance).
    Mesh(TriMesh),
}

impl Truth {
    /// Enclosed volume, cubic metres.
    pub fn volume(&self) -> f64 {
        match self {
            Truth::Sphere { radius } => 4.0 / 3.0 * PI * (*radius as f64).powi(3),
            Truth::Torus { major, minor } => {
                2.0 * PI * PI * *major as f64 * (*minor as f64).powi(2)
            }
            Truth::Mesh(mesh) => mesh.signed_volume(),
        }
    }

    /// Genus of the surface (`None` for a mesh that is not closed).
    pub fn genus(&self) -> Option<i64> {
        match self {
            Truth::Sphere { .. } => Some(0),
            Truth::Torus { .. } => Some(1),
            Truth::Mesh(mesh) => mesh.topology().genus(),
        }
    }

    /// Unsigned distance of each point to the surface, metres.
    pub fn distances(&self, points: &[Vec3]) -> Vec<f32> {
        match self {
            Truth::Sphere { radius } => {
                points.iter().map(|&p| shapes::sphere_distance(*radius, p).abs()).collect()
            }
            Truth::Torus { major, minor } => {
                points.iter().map(|&p| shapes::torus_distance(*major, *minor, p).abs()).collect()
            }
            Truth::Mesh(mesh) => point_mesh_distances(points, mesh),
        }
    }
}

/// One benchmark case: a cloud and the surface it was sampled from.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchCase {
    /// Its name in the table.
    pub name: String,
    /// The cloud to reconstruct (with or without normals).
    pub cloud: PointCloud,
    /// Points exactly on the true surface, for the distance from the truth to the mesh.
    pub truth_points: Vec<Vec3>,
    /// The true surface.
    pub truth: Truth,
}

/// The standard cases: a sphere of radius 0.3 m and a torus of radii 0.3 m and 0.1 m, with
/// normals and (if asked) without.
pub fn standard_cases(config: &BenchConfig) -> Vec<BenchCase> {
    let (r, big, small) = (0.3f32, 0.3f32, 0.1f32);
    let sphere = shapes::sphere_cloud(r, config.points, config.noise, config.seed);
    let torus = shapes::torus_cloud(big, small, config.points, config.noise, config.seed + 1);
    let mut cases = vec![
        BenchCase {
            name: format!("sphere r={r}"),
            cloud: sphere,
            truth_points: shapes::sphere_surface_points(r, 20_000, config.seed + 2),
            truth: Truth::Sphere { radius: r },
        },
        BenchCase {
            name: format!("torus R={big} r={small}"),
            cloud: torus,
            truth_points: shapes::torus_surface_points(big, small, 20_000, config.seed + 3),
            truth: Truth::Torus { major: big, minor: small },
        },
    ];
    if config.without_normals {
        let bare: Vec<BenchCase> = cases.iter().map(without_normals).collect();
        cases.extend(bare);
    }
    cases
}

/// The same case with the cloud's normals removed (so they are estimated).
pub fn without_normals(case: &BenchCase) -> BenchCase {
    BenchCase {
        name: format!("{} (no normals)", case.name),
        cloud: PointCloud::from_positions(case.cloud.positions.clone()),
        ..case.clone()
    }
}

/// Runs the standard cases ([`standard_cases`]).
///
/// # Errors
/// Whatever [`reconstruct`] returns for the configured settings.
pub fn poisson_benchmark(config: &BenchConfig) -> Result<Vec<BenchRow>, SurfaceError> {
    run_cases(&standard_cases(config), config)
}

/// Reconstructs each case `config.runs` times and measures the last result.
///
/// # Errors
/// Whatever [`reconstruct`] returns for the configured settings.
pub fn run_cases(cases: &[BenchCase], config: &BenchConfig) -> Result<Vec<BenchRow>, SurfaceError> {
    let mut rows = Vec::new();
    for case in cases {
        let cloud = &case.cloud;
        let runs = config.runs.max(1);
        let mut times = Vec::with_capacity(runs);
        let mut cpu = Vec::with_capacity(runs);
        let mut phases: [Vec<f64>; 4] = Default::default();
        let mut last: Option<Reconstruction> = None;
        for _ in 0..runs {
            let cpu_start = config.cpu_clock.map(|f| f());
            let started = Instant::now();
            let rec = reconstruct(cloud, &config.settings)?;
            times.push(started.elapsed().as_secs_f64());
            if let (Some(clock), Some(c0)) = (config.cpu_clock, cpu_start) {
                cpu.push(clock() - c0);
            }
            let s = &rec.stats;
            for (k, v) in [s.normals_seconds, s.setup_seconds, s.solve_seconds, s.extract_seconds]
                .into_iter()
                .enumerate()
            {
                phases[k].push(v);
            }
            last = Some(rec);
        }
        let rec = last.expect("at least one run");
        let topo = rec.mesh.topology();
        rows.push(BenchRow {
            case: case.name.clone(),
            points: cloud.len(),
            runs,
            median_seconds: median(&times),
            min_seconds: times.iter().copied().fold(f64::INFINITY, f64::min),
            median_cpu_seconds: (!cpu.is_empty()).then(|| median(&cpu)),
            phase_seconds: phases.map(|v| median(&v)),
            voxel_size: rec.stats.voxel_size,
            dims: rec.stats.dims,
            iterations: rec.stats.iterations,
            truth_to_mesh: DistanceSummary::of(&point_mesh_distances(
                &case.truth_points,
                &rec.mesh,
            )),
            mesh_to_truth: DistanceSummary::of(&case.truth.distances(&rec.mesh.positions)),
            volume_error: rec.mesh.signed_volume() / case.truth.volume() - 1.0,
            watertight: topo.is_watertight(),
            genus: topo.genus(),
            true_genus: case.truth.genus(),
            triangles: rec.mesh.triangles.len(),
            warnings: rec.warnings,
        });
    }
    Ok(rows)
}

/// The rows as a plain-text table (one line per case, then the accuracy figures).
pub fn table(rows: &[BenchRow]) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{:<34} {:>7} {:>4} {:>8} {:>8} {:>30} {:>6} {:>15} {:>3}\n",
        "case",
        "points",
        "runs",
        "median s",
        "min s",
        "normals/setup/solve/extract s",
        "voxel mm",
        "grid",
        "it"
    ));
    for r in rows {
        let [a, b, c, d] = r.phase_seconds;
        out.push_str(&format!(
            "{:<34} {:>7} {:>4} {:>8.3} {:>8.3} {:>9} {:>30} {:>8.2} {:>15} {:>3}\n",
            r.case,
            r.points,
            r.runs,
            r.median_seconds,
            r.min_seconds,
            r.median_cpu_seconds.map_or(String::from("-"), |c| format!("{c:.3}")),
            format!("{a:.3}/{b:.3}/{c:.3}/{d:.3}"),
            r.voxel_size * 1000.0,
            format!("{}x{}x{}", r.dims[0], r.dims[1], r.dims[2]),
            r.iterations
        ));
    }
    out.push_str(&format!(
        "\n{:<34} {:>22} {:>22} {:>9} {:>10} {:>12} {:>9}\n",
        "case",
        "truth->mesh mean/p95 mm",
        "mesh->truth mean/p95",
        "volume %",
        "watertight",
        "genus",
        "triangles"
    ));
    for r in rows {
        out.push_str(&format!(
            "{:<34} {:>22} {:>22} {:>9.3} {:>10} {:>12} {:>9}\n",
            r.case,
            format!("{:.2} / {:.2}", r.truth_to_mesh.mean * 1e3, r.truth_to_mesh.p95 * 1e3),
            format!("{:.2} / {:.2}", r.mesh_to_truth.mean * 1e3, r.mesh_to_truth.p95 * 1e3),
            100.0 * r.volume_error,
            r.watertight,
            format!(
                "{} ({})",
                r.genus.map_or(String::from("-"), |g| g.to_string()),
                r.true_genus.map_or(String::from("-"), |g| g.to_string())
            ),
            r.triangles
        ));
    }
    out
}
