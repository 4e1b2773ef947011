//! Fixed-topology mesh sequences as animated sources.
//!
//! Public captured mesh sequences (and the output of most tracking and retopology tools)
//! come as one mesh file per frame, `seq/mesh_0001.obj`, `seq/mesh_0002.obj`, ..., with
//! the same vertices and triangles in every file: vertex `i` is the same point of the body
//! in every frame. That makes such a sequence a source with ground truth, as a skinned clip
//! is: the studio samples each frame's surface, and the truth follows the vertices.
//!
//! The files' frame numbers are the capture's frame numbers: source time `t` is frame
//! `origin_frame + t * fps` of the capture settings, so frame `F` of a capture reads
//! `mesh_F`. Times between two files blend their vertices linearly; times before the first
//! file or after the last are refused (a capture longer than its sequence is a mistake, not
//! something to freeze silently). Vertices split along seams (an OBJ's `v` used with two
//! texture coordinates, a glTF's seam copies) are merged where the first file has them at
//! exactly the same position, and each merged vertex follows one of the originals. Unlike a
//! glTF clip's rest pose, nothing merely close is merged: two vertices a micrometre apart in
//! one frame may part in the next.
//!
//! Files are read when a frame is first asked for and a few are kept; every file is checked
//! against the first (the same vertex count and the same triangles), and one that differs is
//! a [`CaptureError::SequenceFrame`] naming it.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use glam::{Mat3, Mat4, Vec3};
use tessera_core::TriMesh;
use tessera_io::{FramePattern, read_mesh, scan_pattern};

use crate::{AnimatedSource, CaptureError, CaptureSettings, rotation_of};

/// How many frames' positions stay in memory (the capture of one frame asks for one or two;
/// ground truth walks the frames in order).
const CACHED_FRAMES: usize = 8;

/// A frame time this close to a file's frame number (in frames) reads that file exactly.
const SNAP: f64 = 1e-3;

/// A sequence of per-frame meshes sharing one topology (`seq/mesh_####.obj`).
#[derive(Debug)]
pub struct MeshSequenceSource {
    name: String,
    /// The files, by frame number, increasing.
    files: Vec<(i64, PathBuf)>,
    fps: f64,
    origin_frame: i64,
    /// The first file's surface, merged by position.
    rest: TriMesh,
    /// For every merged vertex, the original vertex it follows.
    representative: Vec<u32>,
    /// The first file's vertex count and triangles, which every file must repeat.
    original_vertices: usize,
    original_triangles: Vec<[u32; 3]>,
    /// Merged vertices' neighbours (compressed rows: `neighbours[offsets[v]..offsets[v + 1]]`).
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// Recently read frames: frame number and merged positions.
    cache: Mutex<VecDeque<(i64, Arc<Vec<Vec3>>)>>,
}

impl MeshSequenceSource {
    /// Opens the sequence `pattern` (a path with a frame token, `####`, `%04d` or `$F4`),
    /// timed by `settings.fps` and `settings.origin_frame`. Reads the first file.
    ///
    /// # Errors
    /// [`CaptureError::BadSourceSpec`] for a pattern without a token or matching no file;
    /// [`CaptureError::Io`] when the first file cannot be read;
    /// [`CaptureError::EmptySurface`] when it has no triangle.
    pub fn open(pattern: &str, settings: &CaptureSettings) -> Result<Self, CaptureError> {
        let bad = |reason: String| CaptureError::BadSourceSpec { spec: pattern.into(), reason };
        let parsed = FramePattern::parse(pattern).map_err(|e| bad(e.to_string()))?;
        let mut files = scan_pattern(&parsed).map_err(|e| bad(e.to_string()))?;
        if files.is_empty() {
            return Err(bad("no file matches the pattern".into()));
        }
        files.sort_by_key(|(f, _)| *f);
        if !(settings.fps.is_finite() && settings.fps > 0.0) {
            return Err(CaptureError::InvalidSetting {
                name: "fps",
                value: settings.fps.to_string(),
                reason: "must be a positive rate",
            });
        }
        let (first_frame, first_path) = files[0].clone();
        let io = |cause| CaptureError::Io { spec: pattern.into(), cause: Box::new(cause) };
        let first = read_mesh(&first_path).map_err(io)?;
        first.validate().map_err(|cause| CaptureError::Geometry {
            source_name: first_path.display().to_string(),
            time: 0.0,
            cause,
        })?;
        let (rest, remap) = first.merge_by_position(0.0);
        if rest.triangles.is_empty() {
            return Err(CaptureError::EmptySurface {
                source_name: pattern.into(),
                frame: first_frame,
                time: settings.time_of(first_frame),
            });
        }
        let mut representative = vec![u32::MAX; rest.positions.len()];
        for (v, &m) in remap.iter().enumerate() {
            if representative[m as usize] == u32::MAX {
                representative[m as usize] = v as u32;
            }
        }
        let (offsets, neighbours) = vertex_neighbours(&rest);
        Ok(MeshSequenceSource {
            name: pattern.to_string(),
            files,
            fps: settings.fps,
            origin_frame: settings.origin_frame,
            original_vertices: first.positions.len(),
            original_triangles: first.triangles,
            rest,
            representative,
            offsets,
            neighbours,
            cache: Mutex::new(VecDeque::new()),
        })
    }

    /// The frame numbers of the sequence's files, increasing.
    pub fn frame_numbers(&self) -> Vec<i64> {
        self.files.iter().map(|(f, _)| *f).collect()
    }

    /// The merged positions of the file of frame `frame` (an entry of [`Self::frame_numbers`]).
    ///
    /// # Errors
    /// [`CaptureError::SequenceFrame`] when the file is unreadable, or its vertex count or
    /// triangles differ from the first file's.
    pub fn frame_positions(&self, frame: i64) -> Result<Arc<Vec<Vec3>>, CaptureError> {
        if let Ok(cache) = self.cache.lock()
            && let Some((_, p)) = cache.iter().find(|(f, _)| *f == frame)
        {
            return Ok(Arc::clone(p));
        }
        let Some((_, path)) = self.files.iter().find(|(f, _)| *f == frame) else {
            return Err(self.outside(frame as f64));
        };
        let wrong = |reason: String| CaptureError::SequenceFrame {
            sequence: self.name.clone(),
            file: path.clone(),
            frame,
            reason,
        };
        let mesh = read_mesh(path).map_err(|e| wrong(e.to_string()))?;
        if mesh.positions.len() != self.original_vertices {
            return Err(wrong(format!(
                "it has {} vertices, the first file {} (a fixed-topology sequence keeps its \
                 vertices)",
                mesh.positions.len(),
                self.original_vertices
            )));
        }
        if mesh.triangles != self.original_triangles {
            let differ = mesh
                .triangles
                .iter()
                .zip(&self.original_triangles)
                .position(|(a, b)| a != b)
                .unwrap_or(mesh.triangles.len().min(self.original_triangles.len()));
            return Err(wrong(format!(
                "its triangles differ from the first file's (from triangle {differ}; {} \
                 triangles against {}): not one topology",
                mesh.triangles.len(),
                self.original_triangles.len()
            )));
        }
        if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(wrong(format!("vertex {i} is not finite ({:?})", mesh.positions[i])));
        }
        let merged: Vec<Vec3> =
            self.representative.iter().map(|&v| mesh.positions[v as usize]).collect();
        let merged = Arc::new(merged);
        if let Ok(mut cache) = self.cache.lock() {
            if cache.len() >= CACHED_FRAMES {
                cache.pop_front();
            }
            cache.push_back((frame, Arc::clone(&merged)));
        }
        Ok(merged)
    }

    /// The error of a time outside the sequence (`frame` in the capture's frame numbers).
    fn outside(&self, frame: f64) -> CaptureError {
        let (first, last) = (self.files[0].0, self.files[self.files.len() - 1].0);
        CaptureError::BadSourceSpec {
            spec: self.name.clone(),
            reason: format!(
                "frame {frame} is asked for, but the sequence holds frames {first} to {last} \
                 ({} files); capture only those frames",
                self.files.len()
            ),
        }
    }

    /// The two files around source time `t` and the weight of the second.
    fn bracket(&self, t: f32) -> Result<(i64, i64, f32), CaptureError> {
        if !t.is_finite() {
            return Err(CaptureError::InvalidSetting {
                name: "time",
                value: format!("{t} (source {})", self.name),
                reason: "must be finite",
            });
        }
        let x = self.origin_frame as f64 + f64::from(t) * self.fps;
        let nearest = x.round();
        if (x - nearest).abs() < SNAP
            && let Ok(i) = self.files.binary_search_by_key(&(nearest as i64), |(f, _)| *f)
        {
            return Ok((self.files[i].0, self.files[i].0, 0.0));
        }
        let after = self.files.partition_point(|(f, _)| (*f as f64) < x);
        if after == 0 || after == self.files.len() {
            return Err(self.outside(x));
        }
        let (a, b) = (self.files[after - 1].0, self.files[after].0);
        Ok((a, b, ((x - a as f64) / (b - a) as f64) as f32))
    }
}

/// The neighbours of every vertex through the triangles' edges, sorted, without repeats.
fn vertex_neighbours(mesh: &TriMesh) -> (Vec<u32>, Vec<u32>) {
    let mut lists: Vec<Vec<u32>> = vec![Vec::new(); mesh.positions.len()];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            lists[a as usize].push(b);
            lists[b as usize].push(a);
        }
    }
    let mut offsets = Vec::with_capacity(lists.len() + 1);
    let mut neighbours = Vec::new();
    offsets.push(0);
    for mut l in lists {
        l.sort_unstable();
        l.dedup();
        neighbours.extend(l);
        offsets.push(neighbours.len() as u32);
    }
    (offsets, neighbours)
}

impl AnimatedSource for MeshSequenceSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn duration(&self) -> f32 {
        let (first, last) = (self.files[0].0, self.files[self.files.len() - 1].0);
        ((last - first) as f64 / self.fps) as f32
    }

    fn is_periodic(&self) -> bool {
        false
    }

    fn time_range(&self) -> Option<(f32, f32)> {
        let time = |f: i64| ((f - self.origin_frame) as f64 / self.fps) as f32;
        Some((time(self.files[0].0), time(self.files[self.files.len() - 1].0)))
    }

    fn rest_mesh(&self) -> &TriMesh {
        &self.rest
    }

    fn positions(&self, t: f32) -> Result<Vec<Vec3>, CaptureError> {
        let (a, b, w) = self.bracket(t)?;
        let pa = self.frame_positions(a)?;
        if a == b {
            return Ok(pa.as_ref().clone());
        }
        let pb = self.frame_positions(b)?;
        Ok(pa.iter().zip(pb.iter()).map(|(p, q)| p.lerp(*q, w)).collect())
    }

    /// Each vertex's rigid motion from the first file: the rotation that best carries its
    /// one-ring (its edges and its normal, by polar decomposition), about the vertex.
    fn vertex_transforms(&self, t: f32) -> Result<Vec<Mat4>, CaptureError> {
        let posed = TriMesh::new(self.positions(t)?, self.rest.triangles.clone());
        let (n_rest, n_posed) = (self.rest.vertex_normals(), posed.vertex_normals());
        let (rest, posed) = (&self.rest.positions, &posed.positions);
        let transforms = (0..rest.len())
            .map(|v| {
                let ring = &self.neighbours[self.offsets[v] as usize..self.offsets[v + 1] as usize];
                let (p, q) = (rest[v], posed[v]);
                let mut cov = Mat3::ZERO;
                let mut scale = 0.0f32;
                for &u in ring {
                    let (e, f) = (rest[u as usize] - p, posed[u as usize] - q);
                    cov += Mat3::from_cols(f * e.x, f * e.y, f * e.z);
                    scale += e.length_squared();
                }
                // The normal term keeps the map full rank on a flat one-ring.
                // Scaled by the ring's size, so that the polar decomposition sees a map of
                // order one whatever the units.
                let s = scale.max(f32::MIN_POSITIVE);
                let (n0, n1) = (n_rest[v], n_posed[v]);
                cov = cov * (1.0 / s) + Mat3::from_cols(n1 * n0.x, n1 * n0.y, n1 * n0.z);
                let r = Mat3::from_quat(rotation_of(cov));
                Mat4::from_translation(q) * Mat4::from_mat3(r) * Mat4::from_translation(-p)
            })
            .collect();
        Ok(transforms)
    }
}
