//! Acceptance of the clipped Voronoi tessellation and the CVT on shapes made in code.
#![allow(clippy::unwrap_used)] // helpers shared by tests unwrap like the tests do

mod common;

use glam::{DVec3, Vec3};
use tessera_core::{NO_NEIGHBOR, Rng};
use tessera_cvt::metrics::{G_TRUNCATED_OCTAHEDRON, quality};
use tessera_cvt::{
    CpuEvaluator, CvtSettings, Evaluation, Evaluator, Method, Shape, ShapeSettings,
    VoronoiSettings, clipped_voronoi, primitives, random_sites, tessellate,
};

#[test]
fn unit_cube_volumes_adjacency_convexity() {
    let shape = common::cube();
    let mut settings = CvtSettings { cells: 1000, seed: 3, ..Default::default() };
    settings.optimizer.iterations = 5;
    let r = tessellate(&shape, &settings).unwrap();
    let t = &r.tessellation;
    t.validate().unwrap();
    assert_eq!(t.len(), 1000);
    let total = t.total_volume();
    assert!((total - 1.0).abs() < 1e-9, "summed volume {total}");
    assert!(t.adjacency.is_symmetric());
    common::check_convex_and_contains_site(t);
    // Surface faces exist exactly on boundary cells; interior cells have only neighbours.
    for c in 0..t.len() {
        let p = t.polyhedra.cell(c);
        let surface = p.face_neighbor.contains(&NO_NEIGHBOR);
        assert_eq!(surface, t.boundary[c], "cell {c}");
        assert!(t.depth[c] >= 0.0 && t.depth[c] <= 0.5);
    }
    assert_eq!(r.output_stats.degenerate_hulls, 0);
}

#[test]
fn sphere_summed_volume_matches_the_mesh() {
    let shape = common::sphere(3);
    let sites = random_sites(&shape, 800, 5).unwrap();
    let mut ev = CpuEvaluator::new(&shape, &VoronoiSettings::default());
    let mut out = Evaluation::default();
    ev.evaluate(&sites, &mut out).unwrap();
    let exact: f64 = out.volumes.iter().sum();
    assert!(
        (exact - shape.volume()).abs() < 1e-12 * shape.volume(),
        "{exact} vs {}",
        shape.volume()
    );
    // The output polyhedra of a convex shape are the restricted cells.
    let t = clipped_voronoi(&shape, &sites, &VoronoiSettings::default()).unwrap();
    assert!((t.total_volume() - shape.volume()).abs() < 1e-9 * shape.volume());
    assert!(t.adjacency.is_symmetric());
    common::check_convex_and_contains_site(&t);
}

#[test]
fn gradient_matches_central_differences() {
    let shape = common::sphere(2);
    let sites = random_sites(&shape, 300, 9).unwrap();
    let mut ev = CpuEvaluator::new(&shape, &VoronoiSettings::default());
    let mut out = Evaluation::default();
    ev.evaluate(&sites, &mut out).unwrap();
    let h = 1e-6 * (shape.volume() / 300.0).cbrt();
    let mut checked_boundary = 0;
    let mut probe = Evaluation::default();
    for i in (0..300).step_by(15) {
        checked_boundary += out.boundary[i] as usize;
        let mut fd = DVec3::ZERO;
        for a in 0..3 {
            let mut s = sites.clone();
            s[i][a] += h;
            ev.evaluate(&s, &mut probe).unwrap();
            let ep = probe.energy;
            s[i][a] -= 2.0 * h;
            ev.evaluate(&s, &mut probe).unwrap();
            fd[a] = (ep - probe.energy) / (2.0 * h);
        }
        let g = out.gradient[i];
        let rel = (fd - g).length() / g.length().max(1e-300);
        assert!(
            rel < 1e-4,
            "site {i} (boundary {}): analytic {g} vs differences {fd}, relative {rel}",
            out.boundary[i]
        );
    }
    assert!(checked_boundary >= 3, "only {checked_boundary} boundary sites checked");
}

#[test]
fn energy_decreases_with_lbfgs_and_lloyd() {
    let shape =
        Shape::from_mesh(&primitives::torus(1.0, 0.4, 48, 24), &ShapeSettings::default()).unwrap();
    for method in [Method::Lbfgs, Method::Lloyd] {
        let mut settings = CvtSettings { cells: 600, seed: 2, ..Default::default() };
        settings.optimizer.iterations = 8;
        settings.optimizer.method = method;
        let mut seen = 0;
        let r = tessera_cvt::tessellate_with(&shape, &settings, &mut |_| seen += 1).unwrap();
        assert_eq!(seen, 9);
        assert_eq!(r.history.len(), 9);
        for w in r.history.windows(2) {
            assert!(w[1].energy < w[0].energy, "{method:?}: {:?}", r.history);
        }
        assert!(r.history[8].energy < 0.9 * r.history[0].energy, "{method:?}: {:?}", r.history);
        assert!(r.history[8].gradient_norm < r.history[0].gradient_norm);
    }
}

/// Sites on a body-centred cubic lattice (shifted off the box's axes) in a cube.
fn bcc_sites(a: f64, offset: DVec3) -> Vec<DVec3> {
    let mut sites = Vec::new();
    let k = (1.0 / a).ceil() as i32 + 1;
    for x in -1..=k {
        for y in -1..=k {
            for z in -1..=k {
                for c in [DVec3::ZERO, DVec3::splat(0.5 * a)] {
                    let p = DVec3::new(x as f64, y as f64, z as f64) * a + c + offset;
                    if p.cmpgt(DVec3::ZERO).all() && p.cmplt(DVec3::ONE).all() {
                        sites.push(p);
                    }
                }
            }
        }
    }
    sites
}

#[test]
fn bcc_lattice_gives_truncated_octahedra() {
    let shape = common::cube();
    let sites = bcc_sites(0.1, DVec3::new(0.0123, 0.0371, 0.0259));
    let t = clipped_voronoi(&shape, &sites, &VoronoiSettings::default()).unwrap();
    let q = quality(&t, 1.0);
    assert!(q.interior_cells > 500, "{q:?}");
    let rel = (q.g_interior / G_TRUNCATED_OCTAHEDRON - 1.0).abs();
    assert!(rel < 0.005, "interior G {} ({rel})", q.g_interior);
    assert!((q.total_volume - 1.0).abs() < 1e-9);
    // Cells whose lattice neighbours are all present are truncated octahedra: 14 faces,
    // volume a^3 / 2.
    let mut deep = 0;
    for c in 0..t.len() {
        let s = t.sites[c];
        if s.min_element() < 0.2 || s.max_element() > 0.8 {
            continue;
        }
        deep += 1;
        assert_eq!(t.polyhedra.cell(c).face_count(), 14, "cell {c}");
        assert!((t.volumes[c] - 0.0005).abs() < 1e-15, "{}", t.volumes[c]);
    }
    assert!(deep > 300);
}

#[test]
fn fifty_iterations_from_random_sites_approach_bcc() {
    let shape = common::cube();
    let mut settings = CvtSettings { cells: 2000, seed: 7, ..Default::default() };
    settings.optimizer.iterations = 50;
    let r = tessellate(&shape, &settings).unwrap();
    let q = quality(&r.tessellation, 1.0);
    let rel = q.g_interior / G_TRUNCATED_OCTAHEDRON - 1.0;
    assert!(rel.abs() < 0.03, "interior G {} ({rel:+.4}), {q:?}", q.g_interior);
    assert!(q.g_all > q.g_interior);
}

#[test]
fn same_seed_same_cells_with_one_and_two_threads() {
    let shape = common::sphere(3);
    let mut settings = CvtSettings { cells: 700, seed: 11, ..Default::default() };
    settings.optimizer.iterations = 4;
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| tessellate(&shape, &settings).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.tessellation, b.tessellation);
    assert_eq!(a.energy.to_bits(), b.energy.to_bits());
    for (x, y) in a.history.iter().zip(&b.history) {
        assert_eq!(x.energy.to_bits(), y.energy.to_bits());
    }
}

#[test]
fn sites_outside_the_shape_break_nothing() {
    let shape = common::sphere(2);
    let mut sites = random_sites(&shape, 200, 1).unwrap();
    sites[0] = DVec3::new(3.0, 0.0, 0.0);
    sites[1] = DVec3::new(1.02, 0.0, 0.0);
    sites[2] = sites[3]; // a duplicate
    let mut ev = CpuEvaluator::new(&shape, &VoronoiSettings::default());
    let mut out = Evaluation::default();
    ev.evaluate(&sites, &mut out).unwrap();
    let total: f64 = out.volumes.iter().sum();
    assert!((total - shape.volume()).abs() < 1e-10 * shape.volume());
    assert_eq!(out.volumes[0], 0.0);
    assert!(out.volumes[1] > 0.0);
    assert_eq!(out.volumes[3], 0.0, "the duplicate of higher index gets nothing");
    let t = clipped_voronoi(&shape, &sites, &VoronoiSettings::default()).unwrap();
    t.validate().unwrap();
    let mut rng = Rng::new(0);
    let nan = vec![DVec3::new(f64::NAN, 0.0, rng.f64())];
    assert!(ev.evaluate(&nan, &mut out).is_err());
}

#[test]
fn flipped_mesh_gives_the_same_cells() {
    let mesh = primitives::torus(1.0, 0.45, 40, 20);
    let a = Shape::from_mesh(&mesh, &ShapeSettings::default()).unwrap();
    let b = Shape::from_mesh(&mesh.flipped(), &ShapeSettings::default()).unwrap();
    let mut settings = CvtSettings { cells: 2500, ..Default::default() };
    settings.optimizer.iterations = 2;
    let (ra, rb) = (tessellate(&a, &settings).unwrap(), tessellate(&b, &settings).unwrap());
    assert_eq!(ra.tessellation, rb.tessellation);
    // Hulls bridge the concave side of the tube a little: the polyhedra hold slightly more
    // than the shape, the restricted cells exactly the shape.
    let rel = ra.tessellation.total_volume() / a.volume() - 1.0;
    assert!((0.0..0.01).contains(&rel), "{rel}");
}

#[test]
fn planar_slab_adjacency_matches_spade_delaunay() {
    use spade::{DelaunayTriangulation, Point2, Triangulation};
    let mesh = primitives::cuboid(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.1));
    let shape = Shape::from_mesh(&mesh, &ShapeSettings::default()).unwrap();
    let mut rng = Rng::new(21);
    let sites: Vec<DVec3> =
        (0..150).map(|_| DVec3::new(rng.range(0.05, 0.95), rng.range(0.05, 0.95), 0.05)).collect();
    let t = clipped_voronoi(&shape, &sites, &VoronoiSettings::default()).unwrap();
    assert!((t.total_volume() - shape.volume()).abs() < 1e-10);
    let mut dt: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::new();
    let mut handle_site = Vec::new();
    for s in &sites {
        handle_site.push(dt.insert(Point2::new(s.x, s.y)).unwrap());
    }
    let index_of = |h: spade::handles::FixedVertexHandle| {
        handle_site.iter().position(|&x| x == h).unwrap() as u32
    };
    let mut checked = 0;
    for e in dt.undirected_edges() {
        let [a, b] = e.vertices();
        let (i, j) = (index_of(a.fix()), index_of(b.fix()));
        let (ni, areas) = t.adjacency.of(i as usize);
        let found = ni.iter().position(|&n| n == j);
        // The Voronoi edge dual to this Delaunay edge, clipped to the unit square: when both
        // ends are inside, the facet must be there with area = length * 0.1.
        let d = e.as_directed();
        let (f1, f2) = (d.face(), d.rev().face());
        let (Some(f1), Some(f2)) = (f1.as_inner(), f2.as_inner()) else { continue };
        let (c1, c2) = (f1.circumcenter(), f2.circumcenter());
        let inside = |c: Point2<f64>| c.x > 0.0 && c.x < 1.0 && c.y > 0.0 && c.y < 1.0;
        if inside(c1) && inside(c2) {
            let len = ((c1.x - c2.x).powi(2) + (c1.y - c2.y).powi(2)).sqrt();
            let k = found.unwrap_or_else(|| panic!("Delaunay edge {i}-{j} missing"));
            assert!((areas[k] - 0.1 * len).abs() < 1e-9, "{} vs {}", areas[k], 0.1 * len);
            checked += 1;
        }
    }
    assert!(checked > 200, "{checked}");
    // Conversely every facet is a Delaunay edge.
    for i in 0..sites.len() {
        for &j in t.adjacency.of(i).0 {
            let (a, b) = (handle_site[i], handle_site[j as usize]);
            assert!(dt.get_edge_from_neighbors(a, b).is_some(), "{i}-{j} is not a Delaunay edge");
        }
    }
}

#[test]
fn sites_without_the_output_pass_match_the_tessellation() {
    use tessera_cvt::cvt_sites_with;
    // A torus: concave, so boundary cells' polyhedra (hulls) and restricted cells differ.
    let shape =
        Shape::from_mesh(&primitives::torus(1.0, 0.35, 48, 24), &ShapeSettings::default()).unwrap();
    for iterations in [0, 4] {
        let mut settings = CvtSettings { cells: 600, seed: 5, ..Default::default() };
        settings.optimizer.iterations = iterations;
        let full = tessellate(&shape, &settings).unwrap();
        let light = cvt_sites_with(&shape, &settings, &mut |_| {}).unwrap();
        let t = &full.tessellation;
        assert_eq!(light.len(), t.len());
        assert_eq!(light.sites, t.sites, "the same sites, bit for bit");
        assert_eq!(light.history.len(), full.history.len());
        assert_eq!(light.volumes.len(), t.len());
        assert_eq!(light.depth.len(), t.len());
        // The restricted cells partition the shape.
        let total: f64 = light.volumes.iter().sum();
        assert!((total - shape.volume()).abs() < 1e-9 * shape.volume(), "{total}");
        let size = (shape.volume() / t.len() as f64).cbrt();
        let mut interior = 0;
        for i in 0..t.len() {
            assert!(light.depth[i] >= 0.0 && light.depth[i].is_finite());
            assert_eq!(light.depth[i], shape.distance(light.centroids[i]));
            if !t.boundary[i] {
                interior += 1;
                assert!(!light.boundary[i]);
                let d = (light.centroids[i] - t.centroids[i]).length();
                assert!(d < 1e-9 * size, "cell {i}: centroid {d} m off");
                assert!((light.volumes[i] - t.volumes[i]).abs() < 1e-9 * t.volumes[i]);
                assert!((light.depth[i] - t.depth[i]).abs() < 1e-9 * size);
            } else {
                // A boundary cell's polyhedron bridges the surface's concavities: its centroid
                // stays within the cell.
                let d = (light.centroids[i] - t.centroids[i]).length();
                assert!(d < 0.5 * size, "boundary cell {i}: centroid {d} m off");
            }
        }
        assert!(interior > 100, "{interior} interior cells");
        assert!((light.energy - full.energy).abs() < 1e-6 * full.energy);
    }
}
