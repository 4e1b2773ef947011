//! Screened Poisson reconstruction of shapes with known answers: a sphere and a torus sampled
//! with 2 mm Gaussian noise, at reduced size so the suite stays fast (the benchmark runs the
//! full 100k points).

use std::f64::consts::PI;

use tessera_core::PointCloud;
use tessera_surface::glam::Vec3;
use tessera_surface::metrics::{DistanceSummary, point_mesh_distances};
use tessera_surface::{GridSize, PoissonSettings, reconstruct, shapes};

const NOISE: f32 = 0.002;

struct Figures {
    truth_to_mesh: DistanceSummary,
    volume_error: f64,
}

fn check(cloud: &PointCloud, truth: &[Vec3], exact_volume: f64, genus: i64) -> Figures {
    let rec = reconstruct(cloud, &PoissonSettings::default()).expect("the shape reconstructs");
    let topo = rec.mesh.topology();
    assert!(topo.is_watertight(), "{topo:?}");
    assert_eq!(topo.genus(), Some(genus));
    assert_eq!(topo.components, 1);
    assert!(rec.warnings.is_empty(), "{:?}", rec.warnings);
    let truth_to_mesh = DistanceSummary::of(&point_mesh_distances(truth, &rec.mesh));
    let volume_error = rec.mesh.signed_volume() / exact_volume - 1.0;
    assert!(rec.iso_value > 0.4 && rec.iso_value < 0.6, "{}", rec.iso_value);
    Figures { truth_to_mesh, volume_error }
}

#[test]
fn noisy_sphere_is_reconstructed_within_a_millimetre() {
    let r = 0.3;
    let cloud = shapes::sphere_cloud(r, 40_000, NOISE, 1);
    let truth = shapes::sphere_surface_points(r, 5_000, 2);
    let f = check(&cloud, &truth, 4.0 / 3.0 * PI * (r as f64).powi(3), 0);
    eprintln!("sphere: {:?}, volume error {:.3}%", f.truth_to_mesh, 100.0 * f.volume_error);
    assert!(f.truth_to_mesh.mean < 0.001, "{:?}", f.truth_to_mesh);
    assert!(f.truth_to_mesh.p95 < 0.003, "{:?}", f.truth_to_mesh);
    assert!(f.volume_error.abs() < 0.01);
}

#[test]
fn noisy_torus_is_reconstructed_with_genus_one() {
    let (big, small) = (0.3, 0.1);
    let cloud = shapes::torus_cloud(big, small, 40_000, NOISE, 3);
    let truth = shapes::torus_surface_points(big, small, 5_000, 4);
    let f = check(&cloud, &truth, 2.0 * PI * PI * big as f64 * (small as f64).powi(2), 1);
    eprintln!("torus: {:?}, volume error {:.3}%", f.truth_to_mesh, 100.0 * f.volume_error);
    assert!(f.truth_to_mesh.mean < 0.001, "{:?}", f.truth_to_mesh);
    assert!(f.truth_to_mesh.p95 < 0.003, "{:?}", f.truth_to_mesh);
    assert!(f.volume_error.abs() < 0.01);
}

#[test]
fn inside_test_agrees_with_the_true_shape() {
    let (big, small) = (0.3, 0.1);
    let cloud = shapes::torus_cloud(big, small, 30_000, NOISE, 5);
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    let mut rng = tessera_core::Rng::new(6);
    let mut checked = 0;
    for _ in 0..4000 {
        let p = rng.in_box((-0.45, -0.45, -0.15).into(), (0.45, 0.45, 0.15).into()).as_vec3();
        let d = shapes::torus_distance(big, small, p);
        // Away from the surface by more than the noise, the answer is known.
        if d.abs() > 0.01 {
            assert_eq!(rec.is_inside(p), d < 0.0, "{p:?} at distance {d}");
            checked += 1;
        }
    }
    assert!(checked > 3000);
    assert!(!rec.is_inside(Vec3::splat(10.0)));
}

#[test]
fn unevenly_sampled_sphere_keeps_its_volume() {
    // The upper half sampled eight times more densely than the lower half: the area weights
    // must keep the dense half from dominating the normal field.
    let r = 0.3f32;
    let dense = shapes::sphere_cloud(r, 48_000, NOISE, 7);
    let sparse = shapes::sphere_cloud(r, 12_000, NOISE, 8);
    let mut cloud = PointCloud::default();
    let mut normals = Vec::new();
    for c in [&dense, &sparse] {
        let keep_upper = std::ptr::eq(c, &dense);
        for (p, n) in c.positions.iter().zip(c.normals.as_ref().unwrap()) {
            if (n.z > 0.0) == keep_upper {
                cloud.positions.push(*p);
                normals.push(*n);
            }
        }
    }
    cloud.normals = Some(normals);
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    assert!(rec.mesh.topology().is_watertight());
    let exact = 4.0 / 3.0 * PI * (r as f64).powi(3);
    let err = rec.mesh.signed_volume() / exact - 1.0;
    let truth = shapes::sphere_surface_points(r, 4_000, 9);
    let d = DistanceSummary::of(&point_mesh_distances(&truth, &rec.mesh));
    eprintln!("uneven: volume error {err}, {d:?}");
    // Uniform weights give -0.42% and a mean of 0.73 mm here.
    assert!(err.abs() < 0.002, "{err}");
    assert!(d.mean < 0.00065 && d.p95 < 0.0018, "{d:?}");
}

#[test]
fn inward_normals_are_flipped_with_a_warning() {
    let mut cloud = shapes::sphere_cloud(0.3, 20_000, NOISE, 10);
    for n in cloud.normals.as_mut().unwrap() {
        *n = -*n;
    }
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    assert!(rec.warnings.iter().any(|w| w.contains("inward")), "{:?}", rec.warnings);
    assert!(rec.mesh.topology().is_watertight());
    let exact = 4.0 / 3.0 * PI * 0.027;
    assert!((rec.mesh.signed_volume() / exact - 1.0).abs() < 0.01);
}

#[test]
fn a_cloud_without_normals_gets_them_estimated_with_a_warning() {
    let with = shapes::torus_cloud(0.3, 0.1, 30_000, 0.0005, 11);
    let cloud = PointCloud::from_positions(with.positions.clone());
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    assert!(rec.warnings[0].contains("estimated"), "{:?}", rec.warnings);
    let est = rec.estimated_normals.as_ref().unwrap();
    assert_eq!(est.len(), cloud.len());
    let truth = with.normals.as_ref().unwrap();
    let outward = est.iter().zip(truth).filter(|(a, b)| a.dot(**b) > 0.0).count();
    assert_eq!(outward, est.len());
    let topo = rec.mesh.topology();
    assert!(topo.is_watertight());
    assert_eq!(topo.genus(), Some(1));
    let exact = 2.0 * PI * PI * 0.3 * 0.01;
    assert!((rec.mesh.signed_volume() / exact - 1.0).abs() < 0.02);
}

#[test]
fn grid_size_settings_are_honoured() {
    let cloud = shapes::sphere_cloud(0.3, 20_000, 0.0, 12);
    let rec = reconstruct(
        &cloud,
        &PoissonSettings { grid: GridSize::Resolution(40), ..Default::default() },
    )
    .unwrap();
    let h = rec.stats.voxel_size;
    assert!((h - 0.6 / 40.0).abs() < 1e-3 * h, "{h}");
    let rec = reconstruct(
        &cloud,
        &PoissonSettings { grid: GridSize::VoxelSize(0.02), ..Default::default() },
    )
    .unwrap();
    assert_eq!(rec.stats.voxel_size, 0.02);
    // 0.6 m plus 2 x 4 voxels of padding, rounded up to the coarsening step.
    assert!(rec.stats.dims.iter().all(|&d| d > 38 && d < 50), "{:?}", rec.stats.dims);
    assert!(rec.mesh.topology().is_watertight());
    // The default: about 2.5 point spacings.
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    let ratio = rec.stats.voxel_size / rec.stats.point_spacing;
    assert!((ratio - 2.5).abs() < 1e-3, "{ratio}");
    let exact_spacing = (4.0 * PI * 0.09 / 20_000.0).sqrt() as f32;
    assert!((rec.stats.point_spacing / exact_spacing - 1.0).abs() < 0.1);
}

#[test]
fn same_mesh_bit_for_bit_with_one_and_two_threads() {
    let cloud = shapes::torus_cloud(0.3, 0.1, 20_000, NOISE, 13);
    let bare = PointCloud::from_positions(cloud.positions.clone());
    let run = |k: usize, c: &PointCloud| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(k).build().unwrap();
        pool.install(|| reconstruct(c, &PoissonSettings::default()).unwrap())
    };
    for c in [&cloud, &bare] {
        let (a, b) = (run(1, c), run(2, c));
        assert_eq!(a.mesh, b.mesh);
        assert_eq!(a.indicator, b.indicator);
        assert_eq!(a.iso_value.to_bits(), b.iso_value.to_bits());
        assert_eq!(a.estimated_normals, b.estimated_normals);
    }
}

#[test]
fn default_tolerance_gives_the_converged_surface() {
    let cloud = shapes::torus_cloud(0.3, 0.1, 30_000, NOISE, 14);
    let loose = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    let tight = reconstruct(
        &cloud,
        &PoissonSettings { tolerance: 1e-7, max_iterations: 200, ..Default::default() },
    )
    .unwrap();
    assert!(tight.stats.iterations > loose.stats.iterations);
    let d = DistanceSummary::of(&point_mesh_distances(&loose.mesh.positions, &tight.mesh));
    let h = loose.stats.voxel_size as f64;
    eprintln!(
        "default vs tight solve: {:.4} / {:.4} / {:.4} voxels, {} vs {} iterations",
        d.mean / h,
        d.p95 / h,
        d.max / h,
        loose.stats.iterations,
        tight.stats.iterations
    );
    // Measured: 0.0009 voxels at most.
    assert!(d.max < 0.01 * h, "{d:?}");
}

#[test]
fn stray_points_and_their_clusters_leave_no_trace() {
    // A scan as real stages deliver it: 2% of the points stray in the room around the body
    // (random normals), and one tight cluster of them (a reflection) in the air.
    let radius = 0.3;
    let clean = shapes::sphere_cloud(radius, 20_000, NOISE, 11);
    let mut cloud = clean.clone();
    let mut rng = tessera_core::Rng::new(12);
    let normals = cloud.normals.as_mut().unwrap();
    let mut strays = Vec::new();
    for _ in 0..400 {
        strays.push(rng.in_box(glam_d(-1.0), glam_d(1.0)).as_vec3());
    }
    for _ in 0..60 {
        strays.push(Vec3::new(0.7, 0.2, 0.0) + rng.unit_vec3() * 0.01);
    }
    for p in strays {
        cloud.positions.push(p);
        normals.push(rng.unit_vec3());
    }
    let reference = reconstruct(&clean, &PoissonSettings::default()).unwrap();
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    let topo = rec.mesh.topology();
    assert!(topo.is_watertight(), "{topo:?}");
    assert_eq!(topo.components, 1, "{:?}", rec.warnings);
    assert!(rec.stats.stray_points > 300, "{:?}", rec.stats);
    assert!(rec.warnings.iter().any(|w| w.contains("strays")), "{:?}", rec.warnings);
    let exact = 4.0 / 3.0 * PI * f64::from(radius).powi(3);
    let (with, without) =
        (rec.mesh.signed_volume() / exact - 1.0, reference.mesh.signed_volume() / exact - 1.0);
    eprintln!(
        "strays left out {}, pieces dropped {}, volume error {with:.4} (clean {without:.4}), voxel {:.4} (clean {:.4})",
        rec.stats.stray_points,
        rec.stats.dropped_pieces,
        rec.stats.voxel_size,
        reference.stats.voxel_size
    );
    assert!(with.abs() < 0.02, "{with}");
    // The voxel follows the spacing of the surface's points, not the room's (1% of strays
    // kept in made it 16% coarser on the runner); the estimate's own steps are a few percent.
    assert!((rec.stats.voxel_size / reference.stats.voxel_size - 1.0).abs() < 0.06);
    let truth = shapes::sphere_surface_points(radius, 2000, 13);
    let d = DistanceSummary::of(&point_mesh_distances(&truth, &rec.mesh));
    assert!(d.max < 0.01, "{d:?}");
    // Keeping everything (the settings say so) brings the bubbles back.
    let kept = reconstruct(
        &cloud,
        &PoissonSettings {
            outliers: tessera_surface::OutlierSettings::keep_all(),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(kept.mesh.topology().components > 1);
}

fn glam_d(v: f64) -> tessera_surface::glam::DVec3 {
    tessera_surface::glam::DVec3::splat(v)
}

#[test]
fn a_floor_under_the_subject_is_left_out_and_the_soles_are_not_a_floor() {
    // A ball resting on a scanned floor: a disc of 1 m around it, as densely sampled.
    let radius = 0.3;
    let mut cloud = shapes::sphere_cloud(radius, 20_000, NOISE, 21);
    cloud.positions.iter_mut().for_each(|p| p.y += radius);
    let mut rng = tessera_core::Rng::new(22);
    let normals = cloud.normals.as_mut().unwrap();
    let area_ratio = 1.0 / (4.0 * radius * radius); // disc of 1 m over the sphere's area
    let floor = (20_000.0 * area_ratio) as usize;
    let mut added = 0;
    while added < floor {
        let (x, z) = (rng.f32() * 2.0 - 1.0, rng.f32() * 2.0 - 1.0);
        if x * x + z * z > 1.0 || x * x + z * z < 0.01 {
            continue;
        }
        cloud.positions.push(Vec3::new(x, rng.normal() as f32 * NOISE, z));
        normals.push(Vec3::Y);
        added += 1;
    }
    let found = tessera_surface::clutter(&cloud.positions, &Default::default());
    let (height, points) = found.floor.expect("a floor is found");
    eprintln!("floor at {height:.4} m, {points} points of {floor}, strays {}", found.strays);
    assert!(height.abs() < 0.005, "{height}");
    // Besides the floor, only the ball's cap within the floor's tolerance (1.5 cm: 2.5% of
    // its area).
    assert!(points >= floor && points < floor + 800, "{points} of {floor}");
    let rec = reconstruct(&cloud, &PoissonSettings::default()).unwrap();
    let topo = rec.mesh.topology();
    assert!(topo.is_watertight() && topo.components == 1, "{topo:?}");
    let exact = 4.0 / 3.0 * PI * f64::from(radius).powi(3);
    let error = rec.mesh.signed_volume() / exact - 1.0;
    assert!(error.abs() < 0.02, "volume off by {error}");
    assert!(rec.warnings.iter().any(|w| w.contains("floor")), "{:?}", rec.warnings);

    // The built-in runner's own scan has no floor: its soles are not one.
    let actor = tessera_capture::ProceduralActor::new(
        tessera_capture::Motion::Run,
        &tessera_capture::ActorSettings::default(),
    )
    .unwrap();
    let settings = tessera_capture::CaptureSettings { points: 50_000, ..Default::default() };
    for frame in [1, 20, 40] {
        let scan = tessera_capture::capture_frame(&actor, frame, &settings).unwrap().cloud;
        let found = tessera_surface::clutter(&scan.positions, &Default::default());
        assert_eq!((found.floor, found.strays), (None, 0), "frame {frame}");
    }

    // The dancer holds her arms out as wide as the multi-view studio's floor: the floor is
    // still found under her (its points spread wider than her feet and legs, which is what
    // stands on it), and her ideal scan, without a floor, has none.
    let dancer = tessera_capture::ProceduralActor::new(
        tessera_capture::Motion::Dance,
        &tessera_capture::ActorSettings::default(),
    )
    .unwrap();
    let mut studio = tessera_capture::CaptureSettings { points: 30_000, ..Default::default() };
    studio.studio.kind = tessera_capture::StudioKind::Multiview;
    for frame in [1, 2] {
        let scan = tessera_capture::capture_frame(&dancer, frame, &studio).unwrap().cloud;
        let found = tessera_surface::clutter(&scan.positions, &Default::default());
        let (height, _) = found.floor.unwrap_or_else(|| panic!("frame {frame}: no floor found"));
        assert!(height.abs() < 0.01, "frame {frame}: floor at {height}");
        let ideal = tessera_capture::capture_frame(&dancer, frame, &settings).unwrap().cloud;
        let found = tessera_surface::clutter(&ideal.positions, &Default::default());
        assert_eq!(found.floor, None, "frame {frame}");
    }
}
