//! Volumetric tracking of a template tessellation through a capture (Allain, Franco, Boyer
//! 2015, "An efficient volumetric framework for shape tracking"; section 5 of Allain et al.
//! 2016).
//!
//! Every captured frame is decomposed into cells independently (tessera-cvt); nothing
//! connects the cells of two frames. This crate turns one frame's tessellation, the
//! *template*, into the moving shape of the whole sequence: a rigid pose per template cell per
//! frame, the kinematics that the simulation follows.
//!
//! - [`build_template`]: the template frame's tessellation and oriented surface points, its
//!   cells grouped into patches by k-medoids (geodesic over the cell adjacency), and the patch
//!   graph ([`Template`]).
//! - [`observe()`]: one frame's observations from that frame's own data only: its CVT sites
//!   with their depth (inner points) and a subsample of its oriented points
//!   ([`Observations`]); [`observe_points`] takes the sites and depths alone, as the pipeline's
//!   CVT stage computes them without the cells' polyhedra.
//! - [`Tracker`] (or [`track`] for a whole sequence): a rigid transform per patch per frame,
//!   by soft ICP / EM with compatibility tests and an outlier class, a local rigidity prior
//!   against a mean pose over a sliding window, and Gauss-Newton on the block-sparse normal
//!   equations ([`sparse`]); the energy is written out in [`fit`]. Output: a
//!   [`TrackResult`] holding [`CellTracks`](tessera_core::CellTracks), per-frame reports and
//!   a per-cell fit error.
//! - [`evaluate`]: errors against ground truth (mean, RMS, 95th percentile, max, drift curve,
//!   patch-border stretch) as [`TrackingMetrics`].
//!
//! The crate takes tessellations and clouds as `tessera-core` data and never tessellates
//! itself: the caller (the CLI, the pipeline) runs the per-frame CVT. It prints nothing and
//! touches no file. Same input, same poses, bit for bit, whatever the number of threads.
//!
//! ```
//! use tessera_capture::{CaptureSettings, sample_frame};
//! use tessera_core::glam::Vec3;
//! use tessera_core::{FrameStamp, TriMesh};
//! use tessera_cvt::{CvtSettings, Shape, ShapeSettings, primitives, tessellate};
//! use tessera_track::{
//!     ObserveSettings, TemplateSettings, TrackSettings, Tracker, build_template, observe,
//! };
//!
//! // A box moving 2 cm along x between two frames, each tessellated on its own.
//! let frame_mesh = |dx: f32| -> TriMesh {
//!     primitives::cuboid(Vec3::new(dx, 0.0, 0.0), Vec3::new(0.3 + dx, 0.2, 0.1))
//! };
//! let scan = CaptureSettings { points: 4000, noise: 0.0005, ..Default::default() };
//! let mut cvt = CvtSettings { cells: 120, ..Default::default() };
//! cvt.optimizer.iterations = 5;
//! let mut frames = Vec::new();
//! for (f, dx) in [(1, 0.0), (2, 0.02)] {
//!     let mesh = frame_mesh(dx);
//!     let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
//!     cvt.seed = f as u64; // independent sites per frame
//!     let cells = tessellate(&shape, &cvt)?.tessellation;
//!     let cloud = sample_frame(&mesh, f, &scan, None)?.cloud;
//!     frames.push((cells, cloud));
//! }
//! let template = build_template(
//!     &frames[0].0,
//!     &frames[0].1,
//!     &TemplateSettings { patches: 6, ..Default::default() },
//! )?;
//! let stamps = [FrameStamp { number: 1, time: 0.0 }, FrameStamp { number: 2, time: 0.02 }];
//! let mut tracker = Tracker::new(&template, &stamps, 0, &TrackSettings::default())?;
//! while let Some(i) = tracker.next_frame() {
//!     let (cells, cloud) = &frames[i];
//!     let obs = observe(Some(cells), cloud, i as i64 + 1, &ObserveSettings::default())?;
//!     tracker.fit_frame(i, &obs)?;
//! }
//! let result = tracker.finish();
//! // Every cell followed the box: on average its centroid lies within a sixth of a cell
//! // (the cell size is 3.7 cm here) of where the 2 cm motion took it.
//! let poses = result.tracks.frame(1).ok_or("no frame 1")?;
//! let errors: Vec<f32> = template
//!     .tessellation
//!     .centroids
//!     .iter()
//!     .zip(poses)
//!     .map(|(c, pose)| {
//!         let c = c.as_vec3();
//!         pose.transform_point(c).distance(c + Vec3::new(0.02, 0.0, 0.0))
//!     })
//!     .collect();
//! let mean = errors.iter().sum::<f32>() / errors.len() as f32;
//! assert!(mean < template.cell_size as f32 / 6.0, "cells are {mean} m off on average");
//! assert!(errors.iter().all(|&e| e < 0.012), "a cell is more than 12 mm off");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod codec;
pub mod error;
pub mod fit;
pub mod geometry;
pub mod metrics;
pub mod observe;
pub mod patches;
pub mod settings;
pub mod sparse;
pub mod template;

pub use error::TrackError;
pub use fit::{FrameReport, FrameStatus, TrackResult, Tracker, TrackerState, track};
pub use metrics::{EvalSettings, TrackingMetrics, evaluate, sample_surface_points};
pub use observe::{Observations, observe, observe_points};
pub use patches::{Patches, cluster};
pub use settings::{
    CellBlend, ObserveSettings, PatchDistance, SURFACE_POINTS, TemplateSettings, TrackSettings,
};
pub use template::{Template, build_template};
