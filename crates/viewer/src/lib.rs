//! Interactive viewer and headless renderer for tessera (egui + wgpu).
//!
//! - [`renderer`]: draws a tessellation's cells (posed per body, coloured by a
//!   [`renderer::ColorMode`]), props, a ground plane with shadows and a contact term, and a
//!   point overlay into any wgpu colour texture. Headless use (tests, `tessera render`,
//!   screenshots) opens a [`renderer::GpuContext`], preferring a CPU adapter (Mesa lavapipe)
//!   when asked.
//! - [`live`]: the shot ([`live::Shot`]: tessellation, tracks, props; the built-in runner is
//!   `tessera-sim`'s synthetic runner) simulated with the effects of `tessera-effects` in a
//!   worker thread that streams frames and restarts from any frame when a setting changes.
//! - [`settings`]: every effect and simulation setting walked field by field, for the effect
//!   panel and the TOML settings file alike; [`scene`]: what the viewer opens and saves:
//!   pipeline scene files (`tessera run`'s TOML, e.g. `assets/demo.toml`: captured, tessellated
//!   and tracked through `tessera-pipeline` and its cache, then simulated live with the
//!   scene's simulation and effect settings), the built-in runner, track files, folders
//!   written by the pipeline or `tessera track`, and the viewer's own scene files.
//! - [`pipeline`]: pipeline scenes in the viewer: their settings mapped onto the live
//!   settings and back, "save" into the scene file (its other tables kept, written
//!   atomically), and [`pipeline::PipelineJob`], a pipeline run on a helper thread with the
//!   pipeline's progress events and a cancel (opening a scene, exporting the current
//!   settings through the pipeline's simulation and export).
//! - [`headless`]: simulated frames to renderer input, and [`headless::render_shot`] for
//!   `tessera render`.
//! - [`run_live_viewer`] / [`run_viewer`] / [`ViewerApp`]: the eframe window: scene, effect,
//!   simulation, view and stats panels, a timeline, and the 3D view with an orbit / pan /
//!   zoom camera.
//! - [`sample`]: stand-in tessellations made in code.
//!
//! Colour modes and the camera need no GPU:
//!
//! ```
//! use tessera_core::CellState;
//! use tessera_viewer::renderer::{body_colors, Camera, ColorInputs, ColorMode, ColorSettings};
//! use tessera_viewer::sample::figure_tessellation;
//!
//! let tess = figure_tessellation(300);
//! let states = vec![CellState::ATTACHED; tess.len()];
//! let inputs = ColorInputs { states: &states, depth_of_cell: &tess.depth, ..Default::default() };
//! let colors = body_colors(ColorMode::Depth, tess.len(), &inputs, &ColorSettings::default())?;
//! assert_eq!(colors.len(), tess.len());
//!
//! let bounds = tessera_core::Aabb::from_points(
//!     &tess.polyhedra.vertices.iter().map(|v| v.as_vec3()).collect::<Vec<_>>(),
//! );
//! let camera = Camera::frame_bounds(&bounds);
//! assert!(camera.project(bounds.center(), 640, 480).is_some());
//! # Ok::<(), tessera_viewer::ViewerError>(())
//! ```
#![warn(missing_docs)]

mod app;
mod error;
pub mod headless;
pub mod live;
pub mod pipeline;
pub mod renderer;
pub mod sample;
pub mod scene;
pub mod settings;
mod view_blit;
pub mod window_times;

pub use app::{
    Timeline, ViewerApp, ViewerOptions, ViewerScene, ViewerStats, run_live_viewer, run_viewer,
};
pub use error::ViewerError;
/// The `image` crate the renderer's images come from (`image::RgbaImage`).
pub use image;
