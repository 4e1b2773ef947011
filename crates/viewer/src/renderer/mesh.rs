//! CPU-side geometry: every cell's mesh in one vertex buffer, and the unit prop shapes.
//!
//! A cell's vertices are stored once each (shared by the faces that meet there), relative to
//! the cell's rest centroid so that the shrink is a scale in the vertex shader; faces are
//! fanned into triangles. Shading is flat all the same: the fragment shader takes the face
//! normal from derivatives, so no vertex is duplicated per face (a CVT cell has about 24
//! vertices but 72 face corners, and a CPU adapter pays per vertex).

use bytemuck::{Pod, Zeroable};
use tessera_core::Tessellation;
use tessera_core::glam::Vec3;

use crate::ViewerError;

/// One vertex of the cell buffer (16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub(crate) struct CellVertex {
    /// Rest-frame position relative to the cell's centroid, metres.
    pub position: [f32; 3],
    /// The cell index.
    pub cell: u32,
}

/// Every cell's triangles, ready for upload.
#[derive(Debug, Clone, Default)]
pub(crate) struct CellGeometry {
    pub vertices: Vec<CellVertex>,
    pub indices: Vec<u32>,
    /// Cell `c`'s triangles are `indices[index_start[c]..index_start[c + 1]]`.
    pub index_start: Vec<u32>,
    /// Rest centroid of each cell, metres.
    pub centroids: Vec<Vec3>,
    /// Largest distance from a cell's centroid to one of its vertices, metres.
    pub radii: Vec<f32>,
    /// Compressed rows: the cells across the faces of cell `c` are
    /// `enclosure[enclosure_start[c]..enclosure_start[c + 1]]`, empty when a face of `c` has
    /// no neighbour (a surface cell can never be enclosed).
    pub enclosure_start: Vec<u32>,
    /// See `enclosure_start`.
    pub enclosure: Vec<u32>,
    /// Every face's plane and triangles, cell after cell (cell `c`'s are
    /// `faces[face_start[c]..face_start[c + 1]]`), for culling faces turned away from the
    /// camera before the upload.
    pub faces: Vec<FacePlane>,
    /// See `faces`.
    pub face_start: Vec<u32>,
}

/// One face of a cell: its plane in the cell's rest frame (relative to the centroid) and
/// where its triangles are in [`CellGeometry::indices`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FacePlane {
    /// Unit normal following the face's winding (counter-clockwise seen from the side the
    /// pipeline draws), zero for a degenerate face.
    pub normal: Vec3,
    /// The least `normal . p` over the face's corners (the plane's offset for a flat face).
    pub offset: f32,
    /// First index of its triangles.
    pub first: u32,
    /// One past its last index.
    pub end: u32,
}

impl FacePlane {
    /// The plane of triangle `a`, `b`, `c` (counter-clockwise seen from the side it faces),
    /// with no place in the index buffer.
    pub fn of_triangle(a: Vec3, b: Vec3, c: Vec3) -> FacePlane {
        let normal = (b - a).cross(c - a).normalize_or_zero();
        FacePlane { normal, offset: normal.dot(a), first: 0, end: 0 }
    }

    /// Whether the face is turned away from an eye at `eye_local` (the eye in the cell's rest
    /// frame, relative to the centroid, with the cell scaled by `scale` about it): the
    /// rasteriser would cull it. Faces seen edge-on, and degenerate ones, count as facing.
    pub fn faces_away(&self, eye_local: Vec3, scale: f32) -> bool {
        let side = self.normal.dot(eye_local) - scale * self.offset;
        side < -1e-6 * eye_local.length()
    }
}

/// Builds the cell buffer of a tessellation.
///
/// Centroids come from `tess.centroids` when it has one per cell, else from each
/// polyhedron. Faces with fewer than three corners are skipped.
///
/// # Errors
/// [`ViewerError::BadPolyhedron`] when a face names a vertex the cell lacks or a vertex is
/// not finite.
pub(crate) fn build_cell_geometry(tess: &Tessellation) -> Result<CellGeometry, ViewerError> {
    let polys = &tess.polyhedra;
    let n = polys.len();
    let mut geo = CellGeometry {
        vertices: Vec::with_capacity(polys.vertices.len()),
        indices: Vec::with_capacity(3 * polys.corners.len()),
        centroids: Vec::with_capacity(n),
        radii: Vec::with_capacity(n),
        enclosure_start: Vec::with_capacity(n + 1),
        enclosure: Vec::with_capacity(polys.face_neighbor.len()),
        index_start: Vec::with_capacity(n + 1),
        faces: Vec::with_capacity(polys.corners.len() / 4),
        face_start: Vec::with_capacity(n + 1),
    };
    geo.face_start.push(0);
    geo.enclosure_start.push(0);
    geo.index_start.push(0);
    for c in 0..n {
        let cell = polys.cell(c);
        if let Some(bad) = cell.vertices.iter().position(|v| !v.is_finite()) {
            // Report the first face that uses the bad vertex, or 0 if none does.
            let face = (0..cell.face_count())
                .find(|&f| cell.face(f).iter().any(|&k| k as usize == bad))
                .unwrap_or(0);
            return Err(ViewerError::BadPolyhedron {
                cell: c,
                face,
                reason: "a vertex is not finite",
            });
        }
        let centroid = match tess.centroids.get(c) {
            Some(&p) if tess.centroids.len() == n && p.is_finite() => p,
            _ => cell.volume_centroid().1,
        };
        let base = geo.vertices.len() as u32;
        let mut radius = 0.0f32;
        for v in cell.vertices {
            let p = (*v - centroid).as_vec3();
            radius = radius.max(p.length());
            geo.vertices.push(CellVertex { position: p.to_array(), cell: c as u32 });
        }
        for f in 0..cell.face_count() {
            let face = cell.face(f);
            if face.iter().any(|&k| k as usize >= cell.vertices.len()) {
                return Err(ViewerError::BadPolyhedron {
                    cell: c,
                    face: f,
                    reason: "a corner names a vertex the cell does not have",
                });
            }
            if face.len() < 3 {
                continue;
            }
            let first = geo.indices.len() as u32;
            for k in 1..face.len() - 1 {
                geo.indices.extend_from_slice(&[
                    base + face[0],
                    base + face[k],
                    base + face[k + 1],
                ]);
            }
            // Newell's normal: the winding's orientation, robust for near-planar faces.
            let at = |k: usize| geo.vertices[(base + face[k % face.len()]) as usize].position;
            let mut normal = Vec3::ZERO;
            for k in 0..face.len() {
                let (a, b) = (Vec3::from_array(at(k)), Vec3::from_array(at(k + 1)));
                normal += a.cross(b);
            }
            let normal = normal.normalize_or_zero();
            // The nearest corner along the normal: a face is culled only when every corner
            // (so every triangle of a slightly warped face) is behind the eye's side.
            let offset = (0..face.len())
                .map(|k| normal.dot(Vec3::from_array(at(k))))
                .fold(f32::MAX, f32::min);
            geo.faces.push(FacePlane { normal, offset, first, end: geo.indices.len() as u32 });
        }
        geo.index_start.push(geo.indices.len() as u32);
        geo.face_start.push(geo.faces.len() as u32);
        geo.centroids.push(centroid.as_vec3());
        geo.radii.push(radius);
        // Every face against another (existing) cell: the cell is hidden whenever all those
        // neighbours are in place around it.
        let start = geo.enclosure.len();
        let enclosed = cell.face_count() > 0
            && cell.face_neighbor.iter().all(|&nb| (nb as usize) < n && nb as usize != c);
        if enclosed {
            geo.enclosure.extend_from_slice(cell.face_neighbor);
        }
        debug_assert!(enclosed || geo.enclosure.len() == start);
        geo.enclosure_start.push(geo.enclosure.len() as u32);
    }
    Ok(geo)
}

/// The six sweep directions of [`sweep_order`]: +x, -x, +y, -y, +z, -z.
pub(crate) const SWEEPS: [Vec3; 6] =
    [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];

/// The cells in increasing `centroid . direction`. Drawn in this order with the view
/// direction closest to `direction`, cells arrive front to back and the depth test rejects
/// hidden fragments before they are shaded.
pub(crate) fn sweep_order(centroids: &[Vec3], direction: Vec3) -> Vec<u32> {
    let mut order: Vec<u32> = (0..centroids.len() as u32).collect();
    // Stable, so equal keys keep the cell order: the same input gives the same order.
    order.sort_by(|&a, &b| {
        centroids[a as usize].dot(direction).total_cmp(&centroids[b as usize].dot(direction))
    });
    order
}

/// The sweep of [`SWEEPS`] closest to `forward` (the direction the view or light looks).
pub(crate) fn closest_sweep(forward: Vec3) -> usize {
    (0..SWEEPS.len())
        .max_by(|&a, &b| SWEEPS[a].dot(forward).total_cmp(&SWEEPS[b].dot(forward)))
        .unwrap_or(0)
}

/// One vertex of a prop mesh (24 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub(crate) struct PropVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

/// A unit sphere (radius 1) with smooth normals: an icosahedron subdivided `levels` times
/// (tessera-cvt's [`icosphere`](tessera_cvt::primitives::icosphere)).
pub(crate) fn unit_sphere(levels: u32) -> (Vec<PropVertex>, Vec<u32>) {
    let mesh = tessera_cvt::primitives::icosphere(Vec3::ZERO, 1.0, levels);
    let vertices = mesh
        .positions
        .iter()
        .map(|p| {
            let n = p.normalize_or_zero();
            PropVertex { position: p.to_array(), normal: n.to_array() }
        })
        .collect();
    (vertices, mesh.triangles.into_iter().flatten().collect())
}

/// A unit box (half extents 1) with a flat normal per face.
pub(crate) fn unit_box() -> (Vec<PropVertex>, Vec<u32>) {
    let mut vertices = Vec::with_capacity(24);
    let mut indices = Vec::with_capacity(36);
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two tangents with u x v = n, so the corners below run counter-clockwise.
            let u =
                Vec3::from_array(std::array::from_fn(
                    |k| if k == (axis + 1) % 3 { 1.0 } else { 0.0 },
                ));
            let v = n.cross(u);
            let base = vertices.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                vertices.push(PropVertex {
                    position: (n + u * a + v * b).to_array(),
                    normal: n.to_array(),
                });
            }
            indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    (vertices, indices)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample;

    /// Signed volume of an indexed mesh given its positions.
    fn volume(positions: &[Vec3], indices: &[u32]) -> f64 {
        indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| positions[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn cell_buffer_keeps_volume_and_faces_point_out() {
        let tess = sample::figure_tessellation(300);
        let geo = build_cell_geometry(&tess).unwrap();
        assert_eq!(geo.centroids.len(), tess.len());
        // Each vertex once; 14 faces (6 squares, 8 hexagons) fan into 44 triangles.
        assert_eq!(geo.vertices.len(), 24 * tess.len());
        assert_eq!(geo.indices.len(), 3 * 44 * tess.len());
        let positions: Vec<Vec3> =
            geo.vertices.iter().map(|v| Vec3::from_array(v.position)).collect();
        // Per cell: the triangles enclose the cell's volume, and every triangle faces away
        // from the centroid (the cells are convex), so culling keeps the outside.
        for c in 0..tess.len() {
            let tris: Vec<u32> = geo
                .indices
                .chunks_exact(3)
                .filter(|t| geo.vertices[t[0] as usize].cell == c as u32)
                .flatten()
                .copied()
                .collect();
            let v = volume(&positions, &tris);
            assert!(
                (v - tess.volumes[c]).abs() < 1e-6 * tess.volumes[c].max(1e-9) + 1e-9,
                "cell {c}: {v} vs {}",
                tess.volumes[c]
            );
        }
        for t in geo.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| positions[i as usize]);
            assert!((b - a).cross(c - a).dot(a + b + c) > 0.0);
        }
        assert!(geo.radii.iter().all(|&r| r > 0.0 && r < 0.1));
        // Exactly the cells with a neighbour across every face can be enclosed.
        assert!(tess.boundary.iter().any(|b| !b));
        for c in 0..tess.len() {
            let row = &geo.enclosure
                [geo.enclosure_start[c] as usize..geo.enclosure_start[c + 1] as usize];
            if tess.boundary[c] {
                assert!(row.is_empty());
            } else {
                assert_eq!(row, tess.polyhedra.cell(c).face_neighbor);
            }
        }
    }

    #[test]
    fn sweeps_order_every_cell_front_to_back() {
        let tess = sample::figure_tessellation(200);
        let geo = build_cell_geometry(&tess).unwrap();
        let n = geo.centroids.len() as u32;
        for (k, &dir) in SWEEPS.iter().enumerate() {
            let order = sweep_order(&geo.centroids, dir);
            let mut same = order.clone();
            same.sort_unstable();
            assert_eq!(same, (0..n).collect::<Vec<_>>(), "sweep {k} lost or repeated cells");
            let depth: Vec<f32> =
                order.iter().map(|&c| geo.centroids[c as usize].dot(dir)).collect();
            assert!(depth.windows(2).all(|w| w[0] <= w[1]), "sweep {k} is not front to back");
            assert_eq!(closest_sweep(dir * 2.0 + Vec3::splat(0.1)), k);
        }
        // Cell c's triangles are its own.
        for c in 0..n as usize {
            let range = geo.index_start[c] as usize..geo.index_start[c + 1] as usize;
            assert!(geo.indices[range].iter().all(|&i| geo.vertices[i as usize].cell == c as u32));
        }
    }

    #[test]
    fn bad_corner_is_an_error_not_a_panic() {
        let mut tess = sample::block_tessellation(Vec3::splat(0.1), 0.05);
        tess.polyhedra.corners[3] = 99;
        let err = build_cell_geometry(&tess).unwrap_err();
        assert!(matches!(err, ViewerError::BadPolyhedron { cell: 0, face: 0, .. }), "{err}");
        let mut tess = sample::block_tessellation(Vec3::splat(0.1), 0.05);
        tess.polyhedra.vertices[2].y = f64::NAN;
        assert!(matches!(
            build_cell_geometry(&tess),
            Err(ViewerError::BadPolyhedron { cell: 0, .. })
        ));
    }

    #[test]
    fn unit_shapes_are_closed_and_outward() {
        let (v, i) = unit_sphere(2);
        let p: Vec<Vec3> = v.iter().map(|v| Vec3::from_array(v.position)).collect();
        assert_eq!(i.len(), 20 * 16 * 3);
        let sphere = 4.0 / 3.0 * std::f64::consts::PI;
        let vol = volume(&p, &i);
        assert!(vol > 0.9 * sphere && vol < sphere, "{vol}");
        let (v, i) = unit_box();
        let p: Vec<Vec3> = v.iter().map(|v| Vec3::from_array(v.position)).collect();
        assert!((volume(&p, &i) - 8.0).abs() < 1e-5);
    }
}
