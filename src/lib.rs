//! tessera: volumetric cell animation from performance captures, mixed with physics.
//!
//! This facade re-exports every library crate under one name for embedders (a game engine, a
//! DCC tool's plug-in) who want a single dependency. Each stage also stands alone as its own
//! crate (`tessera-core`, ...); see ARCHITECTURE.md for what each owns.
//!
//! | path | crate | what it owns |
//! |---|---|---|
//! | [`tessera::core`](mod@core) | `tessera-core` | the plain data every stage shares |
//! | [`tessera::io`](mod@io) | `tessera-io` | file formats (PLY, OBJ, OFF, glTF, sequences) |
//! | [`tessera::surface`](mod@surface) | `tessera-surface` | surfaces from points (Poisson) |
//! | [`tessera::capture`](mod@capture) | `tessera-capture` | the virtual capture studio |
//! | [`tessera::cvt`](mod@cvt) | `tessera-cvt` | the clipped centroidal Voronoi tessellation |
//! | [`tessera::track`](mod@track) | `tessera-track` | tracking a template through a capture |
//! | [`tessera::sim`](mod@sim) | `tessera-sim` | the rigid-cell simulation |
//! | [`tessera::effects`](mod@effects) | `tessera-effects` | the effects that drive the simulation |
//! | [`tessera::pipeline`](mod@pipeline) | `tessera-pipeline` | scene files, cached stages, exports |
//! | `tessera::viewer` | `tessera-viewer` | the viewer and its renderer (feature `viewer`) |
//!
//! The viewer pulls wgpu, egui and eframe, so it is behind the `viewer` cargo feature, off by
//! default. `embed/` in the repository is a small program outside the workspace that drives
//! the stages through these paths alone.
//!
//! ```
//! use tessera::core::glam::Vec3;
//! use tessera::cvt::{CvtSettings, Shape, ShapeSettings, primitives, tessellate};
//!
//! let mesh = primitives::cuboid(Vec3::ZERO, Vec3::new(0.4, 0.2, 0.1));
//! let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
//! let mut settings = CvtSettings { cells: 50, ..Default::default() };
//! settings.optimizer.iterations = 2;
//! let cells = tessellate(&shape, &settings)?.tessellation;
//! assert_eq!(cells.len(), 50);
//! assert!((cells.total_volume() - 0.4 * 0.2 * 0.1).abs() < 1e-9);
//! # Ok::<(), tessera::cvt::CvtError>(())
//! ```
#![warn(missing_docs)]

pub use tessera_capture as capture;
pub use tessera_core as core;
pub use tessera_cvt as cvt;
pub use tessera_effects as effects;
pub use tessera_io as io;
pub use tessera_pipeline as pipeline;
pub use tessera_sim as sim;
pub use tessera_surface as surface;
pub use tessera_track as track;
#[cfg(feature = "viewer")]
pub use tessera_viewer as viewer;
