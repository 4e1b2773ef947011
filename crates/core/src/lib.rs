//! Plain data shared by every tessera stage.
//!
//! Everything here is data with public fields and small, pure helpers: point clouds, triangle
//! meshes, bounding boxes, rigid poses, capture frames, ground-truth surface references, convex
//! cell polyhedra, the tessellation, per-frame cell tracks and simulation recordings. No I/O,
//! no printing, no threads.
//!
//! Units: lengths in metres, times in seconds, angles in radians, masses in kilograms.
//! Coordinates are right-handed with +Y up (the glTF convention).
//!
//! ```
//! use tessera_core::{glam::Vec3, Aabb, RigidPose, glam::Quat};
//!
//! let bounds = Aabb::from_points(&[Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0)]);
//! assert_eq!(bounds.size(), Vec3::new(1.0, 2.0, 3.0));
//!
//! let pose = RigidPose::new(Vec3::X, Quat::from_rotation_y(std::f32::consts::FRAC_PI_2));
//! let moved = pose.transform_point(Vec3::X);
//! assert!((moved - Vec3::new(1.0, 0.0, -1.0)).length() < 1e-6);
//! ```
#![warn(missing_docs)]

pub mod aabb;
pub mod capture;
pub mod cloud;
pub mod error;
pub mod mesh;
pub mod pose;
pub mod recording;
pub mod rng;
pub mod settings;
pub mod surface;
pub mod tessellation;
pub mod tracks;

pub use glam;

pub use aabb::Aabb;
pub use capture::{CaptureFrame, CaptureSequence, FrameGeometry, FrameStamp};
pub use cloud::PointCloud;
pub use error::GeometryError;
pub use mesh::{MeshTopology, TriMesh};
pub use pose::RigidPose;
pub use recording::{CellState, SimRecording};
pub use rng::Rng;
pub use surface::{AnimatedMesh, SurfacePoint};
pub use tessellation::{Adjacency, NO_NEIGHBOR, Polyhedra, PolyhedronRef, Tessellation};
pub use tracks::CellTracks;
