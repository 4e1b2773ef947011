//! The virtual capture studio: turns an animated source into a temporally incoherent capture
//! (every frame sampled afresh, with noise, holes and outliers) plus the ground truth needed to
//! score tracking and to drive simulation without it.
//!
//! - Sources ([`AnimatedSource`]): the built-in procedural actor ([`ProceduralActor`], a
//!   runner, a jumper or a still figure, made in code), skinned glTF clips
//!   ([`GltfSource`]) and fixed-topology mesh sequences ([`MeshSequenceSource`],
//!   `seq/mesh_####.obj`), named on the command line by a [`SourceSpec`] (`builtin:runner`,
//!   `FILE.glb#clip`) and built by [`open_source`].
//! - The scanner ([`sample_frame`], [`SurfaceSampler`]): area-uniform oriented points with
//!   Gaussian noise; frame `F` draws from a stream of `(seed, F)` only. Or the multi-view
//!   studio ([`scan_multiview`], `studio.kind = "multiview"`): points where a ring of cameras
//!   sees the body, noisy along the rays, with estimated normals, the floor and clusters of
//!   strays.
//! - The studio ([`capture_frame`], [`capture`]) ties them together under [`CaptureSettings`].
//! - Ground truth: the posed surfaces ([`ground_truth`], an [`AnimatedMesh`]), surface points
//!   followed over time ([`attach_points`], [`follow_points`], [`SurfaceLocator`]) and rigid
//!   cell kinematics ([`cell_tracks`]).
//!
//! The crate touches no file itself (glTF files are read through `tessera-io`) and prints
//! nothing.
//!
//! ```
//! use tessera_capture::{ActorSettings, CaptureSettings, Motion, ProceduralActor, capture_frame};
//!
//! // A coarse actor and a small scan keep the example fast.
//! let settings = CaptureSettings {
//!     frames: vec![1, 2],
//!     points: 2000,
//!     actor: ActorSettings { resolution: 0.03, ..Default::default() },
//!     ..Default::default()
//! };
//! let actor = ProceduralActor::new(Motion::Run, &settings.actor)?;
//! assert!(actor.rest_mesh().topology().is_watertight());
//!
//! let frame = capture_frame(&actor, 2, &settings)?;
//! assert_eq!(frame.cloud.len(), 2000);
//! assert!((frame.stamp.time - 0.02).abs() < 1e-12);
//! // The scan lies within a few noise deviations of the posed surface.
//! let truth = frame.truth[0].expect("no outliers asked for");
//! let on_surface = truth.position(&frame.surface.triangles, &frame.surface.positions).unwrap();
//! assert!(on_surface.distance(frame.cloud.positions[0]) < 0.02);
//! # Ok::<(), tessera_capture::CaptureError>(())
//! ```

#![warn(missing_docs)]

pub mod actor;
pub mod error;
pub mod extract;
pub mod folder;
pub mod gltf;
pub mod multiview;
mod raycast;
pub mod sampler;
pub mod sequence;
pub mod settings;
pub mod source;
pub mod spec;
pub mod studio;
pub mod truth;

pub use actor::motion::Motion;
pub use actor::{ActorSettings, ProceduralActor, SkinWeights};
pub use error::CaptureError;
pub use folder::{CaptureFolder, CaptureInfo, FolderError};
pub use gltf::GltfSource;
pub use multiview::scan_multiview;
pub use sampler::{FrameSample, SurfaceSampler, fixed_hole_centers, sample_frame};
pub use sequence::MeshSequenceSource;
pub use settings::{CaptureSettings, StudioKind, StudioSettings};
pub use source::{AnimatedSource, check_frames, rotation_of, source_frames, surface_point_poses};
pub use spec::{SourceSpec, open_source};
pub use studio::{Capture, FrameCapture, capture, capture_frame, cell_tracks, ground_truth};
pub use tessera_core::{AnimatedMesh, CellTracks, SurfacePoint};
pub use truth::{
    ClosestPoint, SurfaceLocator, attach_points, closest_surface_point, follow_points,
};
