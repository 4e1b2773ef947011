//! Rigid-cell simulation with kinematic recall, props and per-cell control, on rapier3d.
//!
//! Every template cell of a [`Tessellation`](tessera_core::Tessellation) becomes a rapier
//! rigid body: the convex hull of its polyhedron (shrunk a little toward its centroid,
//! optionally simplified: [`SimSettings::collider_vertices`]) as collider, mass and inertia
//! from the full polyhedron and a density. The *kinematic recall*, a damped
//! spring, pulls each attached cell toward its *acquired pose*: the tracked poses of
//! [`CellTracks`](tessera_core::CellTracks) resampled at the step rate (linear in position,
//! slerp in rotation). Gravity, a ground plane at `y = 0`, props ([`Prop`]: a pendulum,
//! blocks and walls, projectiles) and collisions act on the cells. Effects drive the bodies
//! through [`SimWorld::controls_mut`] and read [`SimWorld::bodies`]; a [`Recorder`] turns
//! the run into a [`SimRecording`](tessera_core::SimRecording), which [`encode`] writes as
//! bytes. [`simulate`] does a whole run without effects.
//!
//! # Bodies and controls
//!
//! Body `c` is template cell `c`; copies made by [`SimWorld::spawn_copy`] follow. A cell
//! skipped as degenerate keeps its number: it has no physics, follows its acquired pose and
//! is recorded hidden. Per body, effects set ([`BodyControls`]): attached or released,
//! recall strength, collisions on or off, hidden, a target pose overriding the acquired one,
//! an external force and a velocity damping; and read ([`BodyStates`]): pose, velocities,
//! target, recall force and torque magnitudes, contact force, mass.
//!
//! Collision groups: attached cells never collide with each other; released cells collide
//! with everything. Attached cells collide with props (so the pendulum hits the performer)
//! but not with the ground (the capture already puts the feet there: collisions would turn
//! tracking noise into recall forces); both are [`CollisionSettings`]. A released cell whose
//! centroid went below the ground stops meeting attached cells until it is half a cell above
//! it again: attached feet that do not feel the ground could otherwise hold it there. Copies collide with the
//! ground, props and each other, not with template cells. After every step, a released cell
//! whose drawn polyhedron went deeper into the ground than its allowance allows (5% of its
//! diameter, at most 1 cm: [`ground`]) is lifted back out and its fall stopped, so that no
//! recorded frame shows a released cell in the ground.
//!
//! # The recall
//!
//! Per unit mass, `a = k (x_a - x) + c (v_a - v)` with `k = (2 pi f)^2`, `c = 2 zeta sqrt(k)`
//! ([`RecallSettings`]; the same per unit inertia for the rotation, about the rotation vector
//! between the poses). The paper's printed `- lambda d/dt (x_a - x)` has the sign of
//! anti-damping; this is the damping one. The spring is integrated implicitly for rapier's
//! actual substep integrator, so it is **unconditionally stable**: the error map's eigenvalues
//! stay inside the unit circle for every `k, c >= 0` (see the `recall` module). Verified:
//! 0.5 Hz to 1000 Hz at 60 Hz stepping, over 60 s with cells knocked off and released
//! (`tests/energy.rs`); an explicit spring diverges beyond about 9 Hz. The useful range is
//! about 0.5 Hz (soft; cells hit by a prop swing far before coming back) to 60 Hz (beyond, the
//! spring is a position constraint that lands the cell on its target within a step); the
//! default is 10 Hz, critically damped.
//!
//! With feed-forward (default) the recall gives each cell the acquired velocity change of
//! the step as an impulse and leaves only the error to the spring, so cells follow fast limbs
//! without lag; with gravity compensation (default) attached cells do not sag by `g / k`.
//! Together they keep following errors at about 1e-4 of the cell size on a 3 m/s run
//! (`tests/follow.rs`), where the plain spring of the paper lags by about 15%. The spring
//! itself is a force through the step, so a contact (a released cell resting on attached
//! ones, the pendulum pressing on them) reaches a true equilibrium, and the recall force read
//! by rupture is zero while a cell follows and rises only when it is pushed off.
//!
//! # Tuning, threads and determinism
//!
//! rapier's `length_unit` is the mean cell size (contact margins and sleep thresholds scale
//! with it; rapier's default of 1 m makes them as large as a cell), the speed cap is absolute
//! ([`SimSettings::max_speed`]; so can be the speed at which contacts push overlaps apart,
//! [`SimSettings::max_correction_speed`]), and CCD is off except for projectiles, which get a
//! soft-CCD
//! prediction of their step length ([`SimSettings::ccd_substeps`] explains why). The ground is
//! a half-space: a huge box lost precision against 2 cm cells. Touching cells keep their
//! contacts until they have moved 0.15 cell sizes against each other
//! ([`SimSettings::contact_reuse`]; rapier's default of 0.05 made a pile 30% dearer).
//!
//! The world owns a rayon pool of [`SimSettings::threads`] threads, used by rapier's step
//! (its `parallel` feature) and by the per-cell recall. rapier 0.36 makes its parallel step
//! bitwise identical for any pool size (ordered pair transitions and collects, a fixed
//! reference layout for the solver's work split; its `tests/thread_count_determinism.rs`),
//! and the recall is a pure function per cell collected in order: the same input gives the
//! same recording bit for bit with 1, 2 or 3 threads (`tests/determinism.rs`, a busy scene with
//! props, releases and a pile).
//!
//! Allocation: rapier allocates small vectors per contact pair and step from both threads,
//! which with glibc's allocator cost a 5000-cell pile a fifth of its step in lock waits. The
//! `tessera` binary and the benchmarks use mimalloc; an embedder's binary simulating piles
//! should choose a thread-caching allocator too (this library does not choose one).
//!
//! rapier works in `f32`: far from the origin (beyond about 100 m) the resolution of
//! positions limits how closely a soft spring follows (about 0.5 mm at 130 m and 0.5 Hz).
//!
//! ```
//! use tessera_sim::{Prop, Recorder, SimSettings, SimWorld, synthetic};
//! use tessera_sim::glam::Vec3;
//!
//! let (tess, tracks) = synthetic::runner(&synthetic::RunnerSettings { cells: 80, ..Default::default() });
//! let mut world = SimWorld::new(&tess, &tracks, &SimSettings { threads: 1, ..Default::default() })?;
//! world.add_prop(&Prop::block(Vec3::new(0.0, 0.25, 3.0), Vec3::new(1.0, 0.25, 0.05)))?;
//! let mut recorder = Recorder::new(60.0);
//! for step in 0..60 {
//!     if step == 30 {
//!         world.controls_mut().attached.fill(false); // everything falls
//!     }
//!     world.step()?;
//!     recorder.capture(&world);
//! }
//! let out = recorder.finish();
//! assert_eq!(out.recording.frame_count(), 60);
//! let bytes = tessera_sim::encode(&out.recording)?;
//! assert_eq!(tessera_sim::decode(&bytes)?, out.recording);
//! # Ok::<(), tessera_sim::SimError>(())
//! ```
#![warn(missing_docs)]

pub mod acquire;
mod cells;
pub mod error;
pub mod ground;
pub mod props;
pub mod recall;
pub mod record;
pub mod run;
pub mod settings;
pub mod synthetic;
pub mod timing;
pub mod world;

pub use glam;

/// Revision of the simulation's behaviour: bumped whenever the same settings, tessellation
/// and tracks simulate differently (a cache keyed on it then recomputes the simulation and
/// keeps everything before it). 2: released cells are lifted out of the ground.
pub const SIM_REVISION: u32 = 2;

pub use acquire::AcquiredMotion;
pub use error::{SimError, SimWarning};
pub use ground::{GroundDepth, ground_allowance, released_ground_depth};
pub use props::{Prop, PropMotion, PropShape};
pub use record::{Recorder, SimOutput, decode, encode};
pub use run::{RunSettings, simulate};
pub use settings::{CollisionSettings, Material, RecallSettings, SimSettings};
pub use timing::StepStats;
pub use world::{
    BodyControls, BodyStates, ControlsMut, CopySpec, PropStates, RapierPhases, SimWorld, StepReport,
};
