//! Effects that release, recall and reshape cells over time: rupture, heat diffusion,
//! erosion, time persistence, morphing, gravity pull, distortion and reassembly (Allain et al.
//! 2016, section 7), composable on one shot and driving a [`tessera_sim::SimWorld`].
//!
//! An [`Effect`] sees the tessellation, the clock, the releases so far and the world before
//! (and after) every step, and sets per-cell controls: attached or released, recall strength,
//! target pose, forces, damping, visibility. An [`EffectStack`] runs several in order, makes
//! releases sticky (a cell released by any effect stays released unless a reassembly, morph or
//! ghost effect recalls it, so two releasing effects release a cell at the first of their two
//! times), composes the per-step controls and times every effect; [`run_shot`] steps a world
//! to the end of the tracks with a stack and records it. The [`effect`] module documents the
//! rules.
//!
//! | effect | what it does | paper |
//! |---|---|---|
//! | [`Rupture`] | releases cells knocked off their trajectory (recall or contact force), optional glue | 7.1.1 |
//! | [`HeatDiffusion`] | heat spreads on the cell graph, `exp(-tL)`, hot cells are released | 7.1.2 |
//! | [`Erosion`] | releases cells after a delay proportional to their depth (or reversed) | 7.1.3 |
//! | [`TimePersistence`] | ghosts: slowing, eroding copies of the shape at regular intervals | 7.2 |
//! | [`Morph`] | cells move one by one onto another performance's cells and take their shapes | 7.3 |
//! | [`GravityPull`] | the recall weakens so the shape sags | |
//! | [`Distortion`] | a twist, wave or inflation of the targets | |
//! | [`Reassembly`] | released cells fly back, one after another | |
//!
//! `tessera-bench`'s `effects` workload measures the effects on the built-in runner (heat
//! diffusion per step, whole shots with each effect's cost per step beside the physics');
//! `cargo bench -p tessera-bench --bench effects` prints its table.
//!
//! Every effect takes its cells as a [`Selection`] ([`Region`]: box, sphere, half-space, top
//! of the shape, depth range, boundary, list, and their combinations). Settings are plain data
//! and the one description of each setting: every field's doc gives its unit and default, and
//! each settings type has `Default`, a `validate()` whose errors name the field by its key, a
//! serde form that is the scene file's, and a [`Walk`](tessera_core::settings::Walk) that shows
//! every key of that form to a panel. [`EffectSettings`] lists them all, tagged by `kind`.
//!
//! ```
//! use tessera_effects::{
//!     EffectStack, Erosion, ErosionSettings, GravityPull, GravityPullSettings, run_shot,
//! };
//! use tessera_sim::{RunSettings, SimSettings, synthetic};
//!
//! let (tess, tracks) = synthetic::runner(&synthetic::RunnerSettings {
//!     cells: 100,
//!     duration: 0.5,
//!     ..Default::default()
//! });
//! let mut stack = EffectStack::new(vec![
//!     Box::new(Erosion::new(ErosionSettings { speed: 0.3, ..Default::default() })?),
//!     Box::new(GravityPull::new(GravityPullSettings::default())?),
//! ]);
//! let sim = SimSettings { threads: 1, ..Default::default() };
//! let shot = run_shot(&tess, &tracks, &sim, &[], &mut stack, &RunSettings::default(), |_, _| {})?;
//! // The shallowest cell goes first, at the first step at or after its depth / speed.
//! let first = shot.releases.first_release.iter().flatten().fold(f64::MAX, |a, &b| a.min(b));
//! let due = tess.depth.iter().fold(f64::MAX, |a, &b| a.min(b)) / 0.3;
//! assert!(first >= due - 1e-9 && first < due + 1.0 / 60.0 + 1e-9);
//! assert_eq!(shot.releases.cause_name(shot.releases.first_cause.iter().position(|c| c.is_some()).unwrap()), Some("erosion"));
//! // The cost of each effect per step is reported beside the physics'.
//! assert_eq!(shot.timings.effects.len(), 2);
//! assert!(shot.timings.physics.median > 0.0);
//! # Ok::<(), tessera_effects::EffectError>(())
//! ```
#![warn(missing_docs)]

pub mod distort;
pub mod effect;
pub mod erosion;
pub mod error;
pub mod gravity;
pub mod heat;
mod hull;
pub mod morph;
pub mod persistence;
pub mod reassemble;
pub mod rupture;
pub mod select;
pub mod shapes;
pub mod shot;
pub mod spec;

pub use distort::{Distortion, DistortionField, DistortionSettings, DistortionSpace};
pub use effect::{
    Effect, EffectContext, EffectOutputs, EffectStack, EffectTiming, ReleaseEvent, ReleaseLog,
};
pub use erosion::{Erosion, ErosionSettings};
pub use error::EffectError;
pub use gravity::{GravityPull, GravityPullSettings};
pub use heat::{HeatDiffusion, HeatKernel, HeatSettings, HeatWeighting};
pub use morph::{
    Deficit, Easing, MatchPair, Matching, Morph, MorphSettings, MorphShape, ShapeSchedule, Surplus,
    match_cells, morph_shape,
};
pub use persistence::{GhostErosion, GhostRecord, PersistenceSettings, TimePersistence};
pub use reassemble::{Reassembly, ReassemblyOrder, ReassemblySettings};
pub use rupture::{GlueSettings, Rupture, RuptureSettings};
pub use select::{Region, RegionFrame, Selection};
pub use shot::{ShotOutput, ShotTimings, run_shot};
pub use spec::{EffectSettings, MorphTarget};
