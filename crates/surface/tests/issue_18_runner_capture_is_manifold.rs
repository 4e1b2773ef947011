//! Issue 18: `tessera capture --frames 6 --points 200000`, then `tessera cvt` on that frame,
//! failed with "the mesh is not manifold: 1 edge(s) are shared by three or more triangles".
//!
//! The reconstruction of that frame is a closed 2-manifold, checked here edge by edge and
//! vertex by vertex, for that frame and its neighbours. The non-manifold edge was made after
//! it: `tessera cvt` welds the mesh of a cloud's surface with `--weld` (1e-6 m by default) as
//! it welds a file's mesh split along UV seams. Where the surface passes within a ten-thousandth
//! of a voxel of a grid node, marching tetrahedra puts the vertices on the node's edges that
//! close together (by design: none coincide); welding them collapses the tiny triangles
//! between them, and at frame 6 two sheets then share an edge. The reconstruction's mesh is
//! indexed already and must not be welded (see `Reconstruction::mesh`): welding frame 6's
//! mesh at 1e-6 m (`merge_by_position(1e-6)`) merges 17 vertices and gives the one edge.

use std::collections::HashMap;

use tessera_capture::{ActorSettings, CaptureSettings, Motion, ProceduralActor, capture_frame};
use tessera_core::TriMesh;
use tessera_surface::{PoissonSettings, reconstruct};

/// Closed, consistently oriented, every edge in two triangles, every vertex one disc of
/// triangles, no degenerate triangle, no two vertices at one position, enclosing volume.
fn assert_closed_manifold(mesh: &TriMesh, what: &str) {
    let topo = mesh.topology();
    assert!(topo.is_watertight(), "{what}: {topo:?}");
    assert_eq!(topo.nonmanifold_edges, 0, "{what}");
    assert_eq!(topo.degenerate_triangles, 0, "{what}");
    assert_eq!(topo.used_vertices, mesh.positions.len(), "{what}: unused vertices");
    assert!(mesh.signed_volume() > 0.0, "{what}: not outward");
    // Around each vertex, the triangles' opposite edges (b, c) chain into one closed loop.
    let mut next: Vec<Vec<(u32, u32)>> = vec![Vec::new(); mesh.positions.len()];
    for &[a, b, c] in &mesh.triangles {
        next[a as usize].push((b, c));
        next[b as usize].push((c, a));
        next[c as usize].push((a, b));
    }
    for (v, fan) in next.iter().enumerate() {
        let link: HashMap<u32, u32> = fan.iter().copied().collect();
        assert_eq!(link.len(), fan.len(), "{what}: vertex {v} repeats a corner");
        let (start, mut at, mut steps) = (fan[0].0, fan[0].1, 1);
        while at != start {
            at = *link.get(&at).unwrap_or_else(|| panic!("{what}: vertex {v}: open fan"));
            steps += 1;
            assert!(steps <= fan.len(), "{what}: vertex {v}: fan does not close");
        }
        assert_eq!(steps, fan.len(), "{what}: vertex {v} has several fans (a pinch)");
    }
    let mut bits: Vec<[u32; 3]> =
        mesh.positions.iter().map(|p| p.to_array().map(f32::to_bits)).collect();
    bits.sort_unstable();
    assert!(bits.windows(2).all(|w| w[0] != w[1]), "{what}: two vertices coincide");
}

#[test]
fn reconstruction_of_capture_frame_6_at_200k_points_is_a_closed_manifold() {
    let actor = ProceduralActor::new(Motion::Run, &ActorSettings::default()).unwrap();
    // What `tessera capture --points 200000` samples: the default studio otherwise.
    let scan = CaptureSettings { points: 200_000, ..Default::default() };
    for frame in [5, 6, 7] {
        let capture = capture_frame(&actor, frame, &scan).unwrap();
        let rec = reconstruct(&capture.cloud, &PoissonSettings::default()).unwrap();
        let what = format!("frame {frame}");
        assert_closed_manifold(&rec.mesh, &what);
        assert_eq!(rec.mesh.topology().components, 1, "{what}");
        assert_eq!(rec.mesh.topology().genus(), capture.surface.topology().genus(), "{what}");
    }
}
