//! Scene files, cached stages and exports for tessera.
//!
//! - [`scene`]: the scene file (TOML): input, capture, CVT, tracking, simulation, props,
//!   effects, outputs, cache. [`Scene::parse`] names the key and line of every error.
//! - [`run`]: the stages (capture -> per-frame CVT -> template and tracking -> simulation
//!   with effects -> export), each result cached on disk under a stable hash of its inputs
//!   and settings ([`run_scene`], progress through a callback, [`RunReport`] per stage); each
//!   stage is a module of the private `stages` folder, all going through one cached-stage
//!   helper.
//! - [`cache`]: the cache's checked, atomically written entries; [`hash`]: the stable hash.
//! - [`export`]: glTF 2.0 binary, USD text, SideFX Labs rigid vertex animation textures,
//!   per-frame PLY/OBJ mesh sequences and per-frame Houdini points.
//!
//! The crate prints nothing; it writes only the cache and the outputs.
//!
//! ```
//! use tessera_pipeline::export::{self, ExportInput, GltfSettings};
//!
//! // Two cells of a synthetic tessellation, ten frames of a synthetic recording (the
//! // export benchmark's workload, from the dev-only `tessera-bench`).
//! let tess = tessera_bench::export::synthetic_cells(2, 0.04);
//! let rec = tessera_bench::export::synthetic_recording(&tess, 10, 30.0);
//! let mut glb = Vec::new();
//! let summary = export::write_gltf(&ExportInput::new(&tess, &rec), &GltfSettings::default(), &mut glb, None)?;
//! assert_eq!((summary.bodies, summary.frames), (2, 10));
//! assert_eq!(&glb[..4], b"glTF");
//! # Ok::<(), export::ExportError>(())
//! ```
//!
//! A scene, checked (running it takes minutes at full size; see `tests/` for reduced runs):
//!
//! ```
//! use tessera_pipeline::Scene;
//!
//! let scene = Scene::parse("[input]\nsource = \"builtin:runner\"\nframes = \"1-20\"\n", "inline")?;
//! assert_eq!(scene.frames()?.len(), 20);
//! let err = Scene::parse("[input]\nsource = \"builtin:runner\"\n[cvt]\ncels = 10\n", "inline").unwrap_err();
//! assert!(err.to_string().starts_with("inline:4: `cvt.cels`: unknown field `cels`, expected one of `cells`"), "{err}");
//! // A key of the scene format before the settings types were shared names its replacement.
//! let err = Scene::parse("[input]\nsource = \"builtin:runner\"\n[cvt]\niterations = 3\n", "inline").unwrap_err();
//! assert_eq!(err.to_string(), "inline:4: `cvt.iterations`: `cvt.iterations` is now `cvt.optimizer.iterations`");
//! # Ok::<(), tessera_pipeline::PipelineError>(())
//! ```
#![warn(missing_docs)]

pub mod cache;
mod error;
pub mod export;
pub mod hash;
mod report;
pub mod run;
pub mod scene;
mod stages;

pub use error::PipelineError;
pub use export::{
    BodyAttributes, ExportError, ExportInput, ExportSummary, FrameRange, GltfLayout, GltfSettings,
    MeshFormat, MeshSequenceSettings, PointsSettings, UsdSettings, VatEncoding, VatEngine,
    VatPrecision, VatSettings, export_gltf, export_mesh_sequence, export_points, export_usd,
    export_vat,
};
pub use run::{
    FarmPlan, Progress, ProgressFn, RunOptions, RunReport, Stage, StageReport, StageStatus,
    TrackedShot, plan_farm, run_scene, track_scene,
};
pub use scene::Scene;
