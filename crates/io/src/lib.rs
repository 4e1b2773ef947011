//! File formats for tessera, both ways: PLY (ASCII and binary, any elements), OBJ, OFF,
//! glTF 2.0 / GLB (static, and skinned meshes posed at any time of any clip), frame
//! sequences (`frame.####.ply`, `frame.%04d.ply`, `$F4`, lists, directories; frame
//! specifications `1-240x2`), and tessellations as PLY.
//!
//! Every reader takes a path (or bytes and a name, for tests and fuzzing) and returns
//! `tessera-core` data or an [`IoError`] that names the file and, where it applies, the line
//! (text) or byte offset (binary) and the element. Nothing here prints or panics on input.
//!
//! ```
//! use tessera_core::{PointCloud, glam::Vec3};
//! use tessera_io::{PlyFormat, read_point_cloud, write_ply_cloud};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = std::env::temp_dir().join(format!("tessera-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let path = dir.join("cloud.ply");
//! let cloud = PointCloud {
//!     positions: vec![Vec3::ZERO, Vec3::new(0.1, 0.2, 0.3)],
//!     normals: Some(vec![Vec3::Y, Vec3::X]),
//!     colors: None,
//! };
//! write_ply_cloud(&path, &cloud, PlyFormat::BinaryLittleEndian)?;
//! assert_eq!(read_point_cloud(&path)?, cloud);
//!
//! // Frame sequences.
//! let pattern = tessera_io::FramePattern::parse("out/frame.####.ply")?;
//! let frames = tessera_io::FrameSpec::parse("1-9x4")?;
//! assert_eq!(pattern.path(frames[1]), std::path::PathBuf::from("out/frame.0005.ply"));
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]

pub mod error;
mod files;
pub mod gltf_asset;
pub mod obj;
pub mod off;
pub mod ply;
pub mod sequence;
pub mod tessellation;
pub mod tracks;

use std::path::Path;

use tessera_core::{FrameGeometry, PointCloud, TriMesh};

pub use error::{IoError, Location};
pub use files::{partial_path, read_text, write_atomic};
pub use gltf_asset::{ClipInfo, GltfAsset, read_gltf_mesh};
pub use obj::{obj_to_string, read_obj_cloud, read_obj_mesh, write_obj};
pub use off::{off_to_string, read_off_cloud, read_off_mesh, write_off};
pub use ply::{
    PlyFile, PlyFormat, PlyHeader, read_ply, read_ply_cloud, read_ply_header, read_ply_mesh,
    write_ply, write_ply_cloud, write_ply_mesh,
};
pub use sequence::{
    FramePattern, FrameSpec, SequenceSource, TokenStyle, detect_pattern, scan_pattern,
    scan_sequence,
};
pub use tessellation::{
    is_tessellation_ply, read_tessellation, read_tessellation_from_bytes, write_tessellation,
};
pub use tracks::{
    TrackRecord, is_tracks_file, read_tracks, read_tracks_from_bytes, tracks_to_bytes, write_tracks,
};

/// The file formats this crate knows, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    /// `.ply`
    Ply,
    /// `.obj`
    Obj,
    /// `.off`
    Off,
    /// `.gltf` or `.glb`
    Gltf,
}

impl FileFormat {
    /// The format of a path, by its extension (case-insensitive).
    pub fn of_path(path: &Path) -> Result<FileFormat, IoError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        Ok(match ext.as_str() {
            "ply" => FileFormat::Ply,
            "obj" => FileFormat::Obj,
            "off" => FileFormat::Off,
            "gltf" | "glb" => FileFormat::Gltf,
            _ => {
                return Err(IoError::UnsupportedFormat {
                    path: path.to_path_buf(),
                    extension: ext,
                    expected: ".ply, .obj, .off, .gltf or .glb",
                });
            }
        })
    }
}

/// Reads a point cloud from a `.ply` (the `vertex` element with optional normals and
/// colours), `.obj` (vertices, with normals when every vertex has one), `.off` (vertices,
/// `NOFF` normals, `COFF` colours) or `.gltf` / `.glb` file (the rest-pose scene's vertices).
pub fn read_point_cloud(path: &Path) -> Result<PointCloud, IoError> {
    match FileFormat::of_path(path)? {
        FileFormat::Ply => read_ply_cloud(path),
        FileFormat::Obj => read_obj_cloud(path),
        FileFormat::Off => read_off_cloud(path),
        FileFormat::Gltf => Ok(PointCloud::from_positions(read_gltf_mesh(path)?.positions)),
    }
}

/// Reads a triangle mesh from a `.ply`, `.obj`, `.off`, `.gltf` or `.glb` file (polygons
/// split into triangle fans; glTF: every primitive of the default scene in its rest pose,
/// unmerged; call [`TriMesh::merge_by_position`] for a closed surface).
pub fn read_mesh(path: &Path) -> Result<TriMesh, IoError> {
    match FileFormat::of_path(path)? {
        FileFormat::Ply => read_ply_mesh(path),
        FileFormat::Obj => read_obj_mesh(path),
        FileFormat::Off => read_off_mesh(path),
        FileFormat::Gltf => read_gltf_mesh(path),
    }
}

/// Reads one captured frame as a capture stage delivers it: a mesh when the file has faces
/// (any glTF; a PLY with a non-empty `face` element; an OBJ or OFF with at least one face),
/// otherwise the point cloud of its vertices (with normals where the file has them).
///
/// A file whose faces are broken is an error, never read as a cloud instead.
pub fn read_frame_geometry(path: &Path) -> Result<FrameGeometry, IoError> {
    match FileFormat::of_path(path)? {
        FileFormat::Ply => {
            let header = read_ply_header(path)?;
            if header.element("face").is_some_and(|faces| faces.count > 0) {
                Ok(FrameGeometry::Mesh(read_ply_mesh(path)?))
            } else {
                Ok(FrameGeometry::Points(read_ply_cloud(path)?))
            }
        }
        FileFormat::Gltf => Ok(FrameGeometry::Mesh(read_gltf_mesh(path)?)),
        FileFormat::Obj | FileFormat::Off => {
            let mesh = read_mesh(path)?;
            if mesh.triangles.is_empty() {
                Ok(FrameGeometry::Points(read_point_cloud(path)?))
            } else {
                Ok(FrameGeometry::Mesh(mesh))
            }
        }
    }
}

/// Writes a triangle mesh as `.ply` (binary little endian), `.obj` or `.off`, by extension.
pub fn write_mesh(path: &Path, mesh: &TriMesh) -> Result<(), IoError> {
    match FileFormat::of_path(path)? {
        FileFormat::Ply => write_ply_mesh(path, mesh, PlyFormat::BinaryLittleEndian),
        FileFormat::Obj => write_obj(path, mesh),
        FileFormat::Off => write_off(path, mesh),
        FileFormat::Gltf => Err(IoError::UnsupportedFormat {
            path: path.to_path_buf(),
            extension: "gltf".into(),
            expected: ".ply, .obj or .off (glTF output is the pipeline's exporter)",
        }),
    }
}
