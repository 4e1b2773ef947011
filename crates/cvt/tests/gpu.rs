//! The GPU path against the CPU path (the `gpu` feature, on whatever adapter `Device::Gpu`
//! takes: Mesa lavapipe where there is no hardware GPU).
//!
//! These tests FAIL when no adapter is found. Set `TESSERA_ALLOW_NO_GPU=1` to skip them
//! knowingly (as the viewer's tests do); install Mesa's lavapipe (`mesa-vulkan-drivers`) to
//! run them without a GPU.
#![cfg(feature = "gpu")]
#![allow(clippy::unwrap_used)]

mod common;

use std::sync::Arc;

use glam::DVec3;
use tessera_core::TriMesh;
use tessera_cvt::gpu::{AdapterChoice, GpuContext, GpuEvaluator, no_gpu_allowed};
use tessera_cvt::{
    CpuEvaluator, CvtError, CvtSettings, Device, Evaluation, Evaluator, GpuSettings, Shape,
    ShapeSettings, VoronoiSettings, clipped_voronoi, random_sites, tessellate,
};

/// The context `Device::Gpu` uses, or `None` (with a loud message) when there is no adapter
/// and `TESSERA_ALLOW_NO_GPU=1` is set; otherwise no adapter fails the test.
fn context() -> Option<Arc<GpuContext>> {
    match GpuContext::shared(AdapterChoice::PreferHardware) {
        Ok(c) => Some(c),
        Err(e) if no_gpu_allowed() => {
            eprintln!(
                "\n!!!!!!!! SKIPPED: no GPU adapter ({e}); TESSERA_ALLOW_NO_GPU=1 is set !!!!!!!!\n"
            );
            None
        }
        Err(e) => panic!(
            "\n!!!!!!!! no GPU adapter: {e}. Install Mesa lavapipe \
             (apt-get install mesa-vulkan-drivers libvulkan1), or set TESSERA_ALLOW_NO_GPU=1. \
             !!!!!!!!\n"
        ),
    }
}

fn spot() -> Option<Shape> {
    let path = common::data_dir()?.join("static").join("spot_triangulated.obj");
    if !path.exists() {
        eprintln!("skipping spot: {} is absent", path.display());
        return None;
    }
    let (mesh, _): (TriMesh, _) = tessera_io::read_mesh(&path).unwrap().merge_by_position(1e-6);
    Some(Shape::from_mesh(&mesh, &ShapeSettings::default()).unwrap())
}

const CELLS: usize = 2000;

/// The counts of a GPU evaluation, without the list of sites.
fn summary(s: &tessera_cvt::gpu::GpuStats) -> String {
    format!(
        "{} cells from the GPU, {} predicted boundary, {} touched the surface, {} plane / {} \
         vertex overflows, {} security, {} degenerate; peak {} planes {} vertices, {:.1} \
         neighbours",
        s.gpu_cells,
        s.predicted_boundary,
        s.touched_surface,
        s.plane_overflow,
        s.vertex_overflow,
        s.security,
        s.degenerate,
        s.peak_planes,
        s.peak_vertices,
        s.mean_neighbors
    )
}

/// Asserts two tessellations of the same sites are the same cells: the same topology
/// (faces, neighbours, boundary flags, adjacency) and positions, volumes and centroids within
/// rounding (the local boxes the cells start from differ with what the optimiser learnt).
fn assert_same_cells(a: &tessera_core::Tessellation, b: &tessera_core::Tessellation) {
    assert_eq!(a.len(), b.len());
    assert_eq!(a.sites, b.sites);
    assert_eq!(a.boundary, b.boundary);
    assert_eq!(a.adjacency.offsets, b.adjacency.offsets);
    assert_eq!(a.adjacency.neighbors, b.adjacency.neighbors);
    for (x, y) in a.adjacency.areas.iter().zip(&b.adjacency.areas) {
        assert!((x - y).abs() <= 1e-9 * x.abs().max(1e-300), "facet area {x} vs {y}");
    }
    for i in 0..a.len() {
        let size = a.volumes[i].cbrt();
        assert!((a.volumes[i] - b.volumes[i]).abs() <= 1e-12 * a.volumes[i], "volume {i}");
        assert!((a.centroids[i] - b.centroids[i]).length() <= 1e-12 * size, "centroid {i}");
        // The same polytope, though its vertices and faces may come in another order.
        let (p, q) = (a.polyhedra.cell(i), b.polyhedra.cell(i));
        assert_eq!(p.vertices.len(), q.vertices.len(), "cell {i}: vertices");
        assert_eq!(p.face_count(), q.face_count(), "cell {i}: faces");
        let sorted = |f: &[u32]| {
            let mut v = f.to_vec();
            v.sort_unstable();
            v
        };
        assert_eq!(sorted(p.face_neighbor), sorted(q.face_neighbor), "cell {i}: neighbours");
        for u in p.vertices {
            let near = q.vertices.iter().map(|v| (*u - *v).length()).fold(f64::INFINITY, f64::min);
            assert!(near <= 1e-12 * size, "cell {i}: vertex {u} is {near:.2e} from the other's");
        }
    }
}

/// Evaluates the same sites on both paths; returns the GPU evaluator's stats too.
fn both(
    ctx: Arc<GpuContext>,
    shape: &Shape,
    sites: &[DVec3],
    gpu: &GpuSettings,
) -> (Evaluation, Evaluation, tessera_cvt::gpu::GpuStats) {
    let voronoi = VoronoiSettings::default();
    let mut cpu_eval = CpuEvaluator::new(shape, &voronoi);
    let mut a = Evaluation::default();
    cpu_eval.evaluate(sites, &mut a).unwrap();
    let mut gpu_eval = GpuEvaluator::new(ctx, shape, &voronoi, gpu).unwrap();
    let mut b = Evaluation::default();
    gpu_eval.evaluate(sites, &mut b).unwrap();
    (a, b, gpu_eval.stats.clone())
}

/// Energy, every volume and every centroid within 1e-5 relative (centroids relative to their
/// cell's size), with a real share of the cells taken from the GPU.
fn evaluation_matches(shape: &Shape, min_gpu_share: f64) {
    let Some(ctx) = context() else { return };
    let sites = random_sites(shape, CELLS, 7).unwrap();
    let (cpu, gpu, stats) = both(ctx, shape, &sites, &GpuSettings::default());
    let share = stats.gpu_cells as f64 / CELLS as f64;
    eprintln!("{} boundary on the CPU path; GPU {}", cpu.stats.boundary_cells, summary(&stats));
    assert!(share >= min_gpu_share, "only {share:.3} of the cells came from the GPU");
    let rel = (gpu.energy - cpu.energy).abs() / cpu.energy;
    assert!(rel < 1e-5, "energy {} vs {} ({rel:.2e})", gpu.energy, cpu.energy);
    let mut worst_v: f64 = 0.0;
    let mut worst_c: f64 = 0.0;
    for i in 0..CELLS {
        let (va, vb) = (cpu.volumes[i], gpu.volumes[i]);
        assert!(va > 0.0, "cell {i} is empty");
        worst_v = worst_v.max((vb - va).abs() / va);
        let size = va.cbrt();
        worst_c = worst_c.max((gpu.centroids[i] - cpu.centroids[i]).length() / size);
        let g = (gpu.gradient[i] - cpu.gradient[i]).length() / (va * size);
        assert!(g < 1e-5, "cell {i}: gradient off by {g:.2e} of m_i * size");
        assert_eq!(gpu.boundary[i], cpu.boundary[i], "cell {i}: boundary flag");
    }
    eprintln!("worst volume {worst_v:.2e}, worst centroid {worst_c:.2e} of the cell size");
    assert!(worst_v < 1e-5, "a volume is off by {worst_v:.2e}");
    assert!(worst_c < 1e-5, "a centroid is off by {worst_c:.2e} of its cell's size");
}

#[test]
fn evaluation_matches_cpu_on_the_unit_cube() {
    evaluation_matches(&common::cube(), 0.35);
}

#[test]
fn evaluation_matches_cpu_on_a_sphere() {
    evaluation_matches(&common::sphere(3), 0.25);
}

#[test]
fn evaluation_matches_cpu_on_spot() {
    let Some(shape) = spot() else { return };
    evaluation_matches(&shape, 0.18);
}

/// Ten L-BFGS iterations from the same seed on both devices: sites within 1e-4 of the mean
/// cell size, and the output tessellation is the CPU's for the final sites, bit for bit.
fn cvt_matches(shape: &Shape) {
    let Some(_) = context() else { return };
    let mut settings = CvtSettings { cells: CELLS, seed: 3, ..Default::default() };
    settings.optimizer.iterations = 10;
    let cpu = tessellate(shape, &settings).unwrap();
    settings.device = Device::Gpu;
    let gpu = tessellate(shape, &settings).unwrap();
    assert_eq!(cpu.evaluator, "cpu");
    assert!(gpu.evaluator.starts_with("gpu: "), "{}", gpu.evaluator);
    assert_eq!(gpu.history.len(), 11);
    let spacing = (shape.volume() / CELLS as f64).cbrt();
    let worst = (0..CELLS)
        .map(|i| (gpu.tessellation.sites[i] - cpu.tessellation.sites[i]).length())
        .fold(0.0, f64::max)
        / spacing;
    eprintln!("worst site difference {worst:.2e} of the mean cell size");
    assert!(worst < 1e-4, "sites differ by {worst:.2e} of the mean cell size");
    for (a, b) in cpu.history.iter().zip(&gpu.history) {
        assert!((a.energy - b.energy).abs() <= 1e-5 * a.energy, "{a:?} vs {b:?}");
    }
    // The output is built from the final sites by the CPU code whatever the device: the
    // cells of the GPU run's sites computed afresh on the CPU.
    let again = clipped_voronoi(shape, &gpu.tessellation.sites, &settings.voronoi).unwrap();
    assert_same_cells(&gpu.tessellation, &again);
    assert!((gpu.energy - cpu.energy).abs() <= 1e-5 * cpu.energy);
}

#[test]
fn ten_iterations_match_cpu_on_the_unit_cube() {
    cvt_matches(&common::cube());
}

#[test]
fn ten_iterations_match_cpu_on_a_sphere() {
    cvt_matches(&common::sphere(3));
}

#[test]
fn ten_iterations_match_cpu_on_spot() {
    let Some(shape) = spot() else { return };
    cvt_matches(&shape);
}

/// Tiny capacities: the cells that overflow are flagged, counted and recomputed on the CPU,
/// so they are the CPU path's bit for bit, and the rest still match.
#[test]
fn overflowing_cells_are_recomputed_on_the_cpu() {
    let Some(ctx) = context() else { return };
    let shape = common::cube();
    let sites = random_sites(&shape, CELLS, 11).unwrap();

    // Six planes (the box alone): every cell that needs a cut overflows, so every cell ends
    // on the CPU and the whole evaluation is the CPU's bit for bit.
    let none = GpuSettings { max_planes: 6, ..Default::default() };
    let (cpu, gpu, stats) = both(ctx.clone(), &shape, &sites, &none);
    assert_eq!(stats.gpu_cells, 0, "{}", summary(&stats));
    assert_eq!(stats.plane_overflow + stats.predicted_boundary, CELLS, "{}", summary(&stats));
    assert_eq!(stats.recomputed_sites.len(), stats.plane_overflow);
    assert_eq!(cpu.energy.to_bits(), gpu.energy.to_bits());
    assert_eq!(cpu.gradient, gpu.gradient);
    assert_eq!(cpu.volumes, gpu.volumes);
    assert_eq!(cpu.centroids, gpu.centroids);

    // Capacities most cells fit and some do not, of each kind.
    for (settings, what) in [
        (GpuSettings { max_planes: 20, ..Default::default() }, "planes"),
        (GpuSettings { max_vertices: 28, ..Default::default() }, "vertices"),
        (GpuSettings { neighbors: 14, ..Default::default() }, "neighbours"),
    ] {
        let (cpu, gpu, stats) = both(ctx.clone(), &shape, &sites, &settings);
        let flagged = match what {
            "planes" => stats.plane_overflow,
            "vertices" => stats.vertex_overflow,
            _ => stats.security,
        };
        eprintln!("{what}: {flagged} flagged, {} from the GPU", stats.gpu_cells);
        assert!(flagged > 0, "{what}: nothing overflowed: {}", summary(&stats));
        assert!(stats.gpu_cells > 0, "{what}: nothing from the GPU: {}", summary(&stats));
        assert!(stats.recomputed_sites.len() >= flagged);
        for &i in &stats.recomputed_sites {
            let i = i as usize;
            assert_eq!(cpu.volumes[i].to_bits(), gpu.volumes[i].to_bits(), "{what}: cell {i}");
            assert_eq!(cpu.centroids[i], gpu.centroids[i], "{what}: cell {i}");
        }
        let rel = (gpu.energy - cpu.energy).abs() / cpu.energy;
        assert!(rel < 1e-5, "{what}: energy off by {rel:.2e}");
        for i in 0..CELLS {
            let r = (gpu.volumes[i] - cpu.volumes[i]).abs() / cpu.volumes[i];
            assert!(r < 1e-5, "{what}: cell {i} volume off by {r:.2e}");
        }
    }
}

/// Dispatching in many small chunks (as a device with small buffer limits forces) gives the
/// same cells bit for bit as one dispatch.
#[test]
fn chunked_dispatch_gives_the_same_cells() {
    let Some(ctx) = context() else { return };
    let shape = common::sphere(2);
    let sites = random_sites(&shape, 1000, 5).unwrap();
    let voronoi = VoronoiSettings::default();
    let run = |gpu: &GpuSettings| {
        let mut e = GpuEvaluator::new(ctx.clone(), &shape, &voronoi, gpu).unwrap();
        let mut out = Evaluation::default();
        e.evaluate(&sites, &mut out).unwrap();
        (out, e.stats.clone())
    };
    let (one, s1) = run(&GpuSettings::default());
    let (many, s2) = run(&GpuSettings { chunk_sites: 97, ..Default::default() });
    assert_eq!(s1.chunks, 1);
    assert_eq!(s2.chunks, 1000usize.div_ceil(97));
    assert!(s1.gpu_cells > 150, "{}", summary(&s1));
    assert_eq!(s1.gpu_cells, s2.gpu_cells);
    assert_eq!(one.energy.to_bits(), many.energy.to_bits());
    assert_eq!(one.volumes, many.volumes);
    assert_eq!(one.centroids, many.centroids);
}

/// The GPU evaluator gives the same result bit for bit with 1 and 2 rayon threads, and when
/// reused over moving sites (buffers kept between evaluations).
#[test]
fn gpu_evaluation_is_deterministic() {
    let Some(ctx) = context() else { return };
    let shape = common::cube();
    let sites = random_sites(&shape, 1500, 9).unwrap();
    let voronoi = VoronoiSettings::default();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut e =
                GpuEvaluator::new(ctx.clone(), &shape, &voronoi, &GpuSettings::default()).unwrap();
            let mut out = Evaluation::default();
            e.evaluate(&sites, &mut out).unwrap();
            let first = out.clone();
            // Move every site a little and evaluate again on the same buffers.
            let moved: Vec<DVec3> = sites.iter().map(|&p| p * 0.999 + DVec3::splat(5e-4)).collect();
            e.evaluate(&moved, &mut out).unwrap();
            (first, out)
        })
    };
    let (a1, b1) = run(1);
    let (a2, b2) = run(2);
    assert_eq!(a1.energy.to_bits(), a2.energy.to_bits());
    assert_eq!(a1.volumes, a2.volumes);
    assert_eq!(b1.energy.to_bits(), b2.energy.to_bits());
    assert_eq!(b1.centroids, b2.centroids);
    assert_ne!(a1.energy, b1.energy);
}

/// `Device::Auto` takes only a hardware adapter: without one (as on lavapipe) it is the CPU
/// path, bit for bit.
#[test]
fn auto_falls_back_to_the_cpu_without_a_hardware_adapter() {
    let shape = common::cube();
    let mut settings = CvtSettings { cells: 300, ..Default::default() };
    settings.optimizer.iterations = 2;
    let cpu = tessellate(&shape, &settings).unwrap();
    settings.device = Device::Auto;
    let auto = tessellate(&shape, &settings).unwrap();
    match GpuContext::shared(AdapterChoice::HardwareOnly) {
        Ok(c) => {
            assert!(!c.is_software());
            assert!(auto.evaluator.starts_with("gpu: "), "{}", auto.evaluator);
        }
        Err(e) => {
            assert!(matches!(e, CvtError::GpuUnavailable { .. }), "{e}");
            assert_eq!(auto.evaluator, "cpu");
            assert_eq!(auto.tessellation, cpu.tessellation);
            assert_eq!(auto.energy.to_bits(), cpu.energy.to_bits());
        }
    }
}

/// Capacities out of range are refused with the setting named.
#[test]
fn bad_gpu_settings_are_refused() {
    let Some(ctx) = context() else { return };
    let shape = common::cube();
    let voronoi = VoronoiSettings::default();
    for bad in [
        GpuSettings { neighbors: 0, ..Default::default() },
        GpuSettings { neighbors: 65, ..Default::default() },
        GpuSettings { max_planes: 5, ..Default::default() },
        GpuSettings { max_vertices: 1000, ..Default::default() },
        GpuSettings { sites_per_bucket: f64::NAN, ..Default::default() },
    ] {
        let e = GpuEvaluator::new(ctx.clone(), &shape, &voronoi, &bad).unwrap_err();
        assert!(
            matches!(e, CvtError::InvalidSetting { name, .. } if name.starts_with("gpu.")),
            "{e}"
        );
    }
}

/// Sites clustered in the middle of a large shape: every site is within the GPU's radius of
/// completeness, so the outer cells reach the cube they start from. They must not be taken
/// truncated by it: their volumes still add up to the shape's.
#[test]
fn clustered_sites_are_not_truncated_by_the_gpu_box() {
    let Some(ctx) = context() else { return };
    let shape = common::cube();
    let mut rng = tessera_core::Rng::new(4);
    let sites: Vec<DVec3> =
        (0..60).map(|_| rng.in_box(DVec3::splat(0.45), DVec3::splat(0.55))).collect();
    let (cpu, gpu, stats) = both(ctx, &shape, &sites, &GpuSettings::default());
    eprintln!("{}", summary(&stats));
    assert!(stats.touched_surface > 0, "{}", summary(&stats));
    let total: f64 = gpu.volumes.iter().sum();
    assert!((total - 1.0).abs() < 1e-5, "volumes add up to {total}");
    // Random clustered sites make slivers, whose f32 volumes are less precise than those of
    // the evenly spread cells above (1e-5 at worst here): this test is about truncation.
    for i in 0..sites.len() {
        let r = (gpu.volumes[i] - cpu.volumes[i]).abs() / cpu.volumes[i];
        assert!(r < 1e-4, "cell {i}: volume off by {r:.2e}");
    }
}
