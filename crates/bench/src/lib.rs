//! tessera's benchmark workloads, their timing summaries and their tables.
//!
//! Every figure tessera reports comes from here: `cargo bench -p tessera-bench` (the
//! `benches/` targets, run once at a smoke size by the test command with
//! `TESSERA_BENCH_SMOKE=1`) and `tessera bench` print the same workloads. Each module is one
//! workload with its settings, its figures and their table (`Display`):
//!
//! - [`cvt`]: the CVT from a mesh, 5000 and 14455 cells, with quality and the voxel baseline;
//! - [`track`]: per-frame capture, CVT and fit of the built-in runner, and the accuracy;
//! - [`sim`]: simulation steps with the cells attached among props, then all released;
//! - [`effects`]: heat diffusion per step, two whole shots, each effect's cost apart, and
//!   the morph stage;
//! - [`pipeline`]: a scene from nothing, from the warm cache and with one effect changed;
//! - [`long_take`]: a take of thousands of frames through the whole pipeline: memory and
//!   time per frame along it;
//! - [`export`]: every export format on synthetic cells (also the exports' test fixture);
//! - [`poisson`]: screened Poisson reconstruction, time and accuracy;
//! - [`ply`]: PLY reading and writing;
//! - [`runner`]: the runner's cells moved by its true motion, the input of [`sim`].
//!
//! [`stats`] holds the one median (and the minimum and mean beside it), [`clock`] the CPU
//! clock and the core count every table prints. Figures are wall-clock medians, meaningful in
//! a release build on an otherwise idle machine; the tables print the thread and core counts.
//!
//! No production crate depends on this one: only the `tessera` command line (for
//! `tessera bench`) and tests.
#![warn(missing_docs)]

pub mod clock;
pub mod cvt;
pub mod effects;
mod error;
pub mod export;
pub mod long_take;
pub mod pipeline;
pub mod ply;
pub mod poisson;
pub mod runner;
pub mod sim;
pub mod stats;
pub mod track;

pub use error::BenchError;
