//! A fixed export workload for benchmarks: synthetic cells and a synthetic recording at any
//! size, and a function that exports them to every format and returns the times.
//!
//! The cells are the Voronoi cells of a body-centred cubic lattice (truncated octahedra: 14
//! faces, 24 vertices, the shape CVT cells approach), so mesh sizes match real
//! tessellations. The recording rotates and sways the whole shape, releases the cells one
//! after another to fall and tumble, and hides a few of them for a while.

use std::path::Path;
use std::time::Instant;

use tessera_core::glam::{DVec3, Quat, Vec3};
use tessera_core::{
    Adjacency, CellState, FrameStamp, NO_NEIGHBOR, Polyhedra, RigidPose, SimRecording, Tessellation,
};

use tessera_pipeline::export::{
    ExportError, ExportInput, ExportSummary, GltfSettings, MeshFormat, MeshSequenceSettings,
    PointsSettings, UsdSettings, VatSettings, export_gltf, export_mesh_sequence, export_points,
    export_usd, export_vat,
};

/// `count` truncated-octahedron cells of a body-centred cubic lattice with cubic period
/// `spacing` metres (cell volume `spacing³ / 2`), filling a box from the origin.
pub fn synthetic_cells(count: usize, spacing: f64) -> Tessellation {
    let (verts, faces) = truncated_octahedron(spacing);
    let side = ((count as f64 / 2.0).cbrt().ceil() as usize).max(1);
    let mut sites = Vec::with_capacity(count);
    'fill: for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                for offset in [0.0, 0.5] {
                    if sites.len() == count {
                        break 'fill;
                    }
                    sites.push(
                        DVec3::new(i as f64 + offset, j as f64 + offset, k as f64 + offset)
                            * spacing,
                    );
                }
            }
        }
    }
    let mut polyhedra = Polyhedra::default();
    let neighbors = vec![NO_NEIGHBOR; faces.len()];
    for &s in &sites {
        let v: Vec<DVec3> = verts.iter().map(|&p| p + s).collect();
        polyhedra.push(&v, &faces, &neighbors);
    }
    let n = sites.len();
    Tessellation {
        volumes: vec![spacing.powi(3) / 2.0; n],
        centroids: sites.clone(),
        sites,
        boundary: vec![false; n],
        depth: vec![0.0; n],
        polyhedra,
        adjacency: Adjacency::from_pairs(n, &[]),
    }
}

/// The Voronoi cell of a BCC lattice site at the origin: vertices and faces wound
/// counter-clockwise seen from outside.
fn truncated_octahedron(spacing: f64) -> (Vec<DVec3>, Vec<Vec<u32>>) {
    let (a, b) = (spacing / 4.0, spacing / 2.0);
    let mut verts = Vec::new();
    for perm in [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]] {
        for sa in [-1.0, 1.0] {
            for sb in [-1.0, 1.0] {
                let mut p = [0.0; 3];
                p[perm[1]] = sa * a;
                p[perm[2]] = sb * b;
                let v = DVec3::from_array(p);
                if !verts.iter().any(|w: &DVec3| (*w - v).length() < 1e-12 * spacing) {
                    verts.push(v);
                }
            }
        }
    }
    let mut normals: Vec<DVec3> = Vec::new();
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        normals.push(axis);
        normals.push(-axis);
    }
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                normals.push(DVec3::new(sx, sy, sz).normalize());
            }
        }
    }
    let faces = normals
        .iter()
        .map(|&n| {
            let d = verts.iter().map(|v| v.dot(n)).fold(f64::MIN, f64::max);
            let mut on: Vec<u32> = (0..verts.len() as u32)
                .filter(|&i| (verts[i as usize].dot(n) - d).abs() < 1e-9 * spacing)
                .collect();
            let centre = on.iter().map(|&i| verts[i as usize]).sum::<DVec3>() / on.len() as f64;
            let u = (verts[on[0] as usize] - centre).normalize();
            let w = n.cross(u);
            on.sort_by(|&i, &j| {
                let angle = |k: u32| {
                    let r = verts[k as usize] - centre;
                    r.dot(w).atan2(r.dot(u))
                };
                angle(i).total_cmp(&angle(j))
            });
            on
        })
        .collect();
    (verts, faces)
}

/// A recording of `frames` frames at `fps` for one body per cell of `tess`: the shape sways
/// and turns while attached; body `b` is released at a frame that grows with `b`, then
/// falls under gravity and tumbles; every 17th body is hidden for ten frames after its
/// release.
pub fn synthetic_recording(tess: &Tessellation, frames: usize, fps: f64) -> SimRecording {
    let n = tess.len();
    let mut rec = SimRecording {
        body_cell: (0..n as u32).collect(),
        fps,
        stamps: (0..frames)
            .map(|f| FrameStamp { number: f as i64 + 1, time: f as f64 / fps })
            .collect(),
        poses: Vec::with_capacity(n * frames),
        states: Vec::with_capacity(n * frames),
    };
    let shape = |t: f32| {
        RigidPose::new(Vec3::new(0.3 * t.sin(), 0.0, 0.1 * t), Quat::from_rotation_y(0.4 * t))
    };
    for f in 0..frames {
        let t = f as f32 / fps as f32;
        for b in 0..n {
            let release = (frames / 4 + b * frames / (2 * n.max(1))) as f32 / fps as f32;
            let (pose, attached) = if t < release {
                (shape(t), true)
            } else {
                let held = shape(release);
                let dt = t - release;
                let spin = Quat::from_axis_angle(
                    Vec3::new(1.0, 0.3, (b % 5) as f32).normalize(),
                    2.0 * dt,
                );
                let c = tess.centroids[b].as_vec3();
                // Rotate about the centroid while the centroid falls.
                let drop = Vec3::new(0.0, -4.9 * dt * dt, 0.2 * dt);
                let centred = held.transform_point(c) + drop;
                let rotation = (spin * held.rotation).normalize();
                (RigidPose::new(centred - rotation * c, rotation), false)
            };
            let hidden = b % 17 == 0 && !attached && t < release + 10.0 / fps as f32;
            let state = CellState::COLLIDING
                .with(CellState::ATTACHED, attached)
                .with(CellState::HIDDEN, hidden);
            rec.poses.push(pose);
            rec.states.push(state);
        }
    }
    rec
}

/// One row of [`run`]: the time to export one format.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    /// The format.
    pub format: &'static str,
    /// Wall-clock time, seconds.
    pub seconds: f64,
    /// Bytes written.
    pub bytes: u64,
    /// Files written.
    pub files: usize,
}

/// Exports a synthetic recording of `cells` cells and `frames` frames (4 cm cells at 30 fps)
/// to every format under `dir`, timing each export.
pub fn run(dir: &Path, cells: usize, frames: usize) -> Result<Vec<BenchRow>, ExportError> {
    let tess = synthetic_cells(cells, 0.05);
    let rec = synthetic_recording(&tess, frames, 30.0);
    let input = ExportInput::new(&tess, &rec);
    let mut rows = Vec::new();
    let mut time =
        |format: &'static str, run: &mut dyn FnMut() -> Result<ExportSummary, ExportError>| {
            let start = Instant::now();
            let s = run()?;
            rows.push(BenchRow {
                format,
                seconds: start.elapsed().as_secs_f64(),
                bytes: s.bytes,
                files: s.files.len(),
            });
            Ok::<(), ExportError>(())
        };
    time("glTF (.glb)", &mut || {
        export_gltf(&input, &GltfSettings::default(), &dir.join("cells.glb"), None)
    })?;
    time("USD (.usda)", &mut || {
        export_usd(&input, &UsdSettings::default(), &dir.join("cells.usda"), None)
    })?;
    time("VAT (EXR + GLB + JSON)", &mut || {
        export_vat(&input, &VatSettings::default(), &dir.join("vat"), None)
    })?;
    time("PLY sequence", &mut || {
        export_mesh_sequence(&input, &MeshSequenceSettings::default(), &dir.join("ply"), None)
    })?;
    time("OBJ sequence", &mut || {
        let s = MeshSequenceSettings { format: MeshFormat::Obj, ..Default::default() };
        export_mesh_sequence(&input, &s, &dir.join("obj"), None)
    })?;
    time("Houdini points (.geo)", &mut || {
        export_points(&input, &PointsSettings::default(), &dir.join("geo"), None)
    })?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_octahedra_are_closed_with_the_bcc_volume() {
        let tess = synthetic_cells(3, 0.1);
        assert_eq!(tess.len(), 3);
        for c in 0..3 {
            let poly = tess.polyhedra.cell(c);
            assert_eq!(poly.vertices.len(), 24);
            assert_eq!(poly.face_count(), 14);
            let (vol, cen) = poly.volume_centroid();
            assert!((vol - 0.0005).abs() < 1e-12, "{vol}");
            assert!((cen - tess.centroids[c]).length() < 1e-12);
            let mesh = poly.to_trimesh(DVec3::ZERO);
            assert!(mesh.topology().is_watertight());
        }
    }
}
