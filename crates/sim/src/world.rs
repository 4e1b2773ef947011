//! The simulation world: cells as rapier bodies under recall, the ground, props, and the
//! per-body control and read-out arrays that effects work through.
//!
//! Bodies are numbered: body `c` is template cell `c` for every cell of the tessellation
//! (a cell skipped as degenerate keeps its number, has no physics and follows its acquired
//! pose), and copies made with [`SimWorld::spawn_copy`] come after them. Every per-body array
//! ([`BodyControls`], [`BodyStates`]) is indexed by body.

use std::sync::Arc;

use glam::{Quat, Vec3};
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, ContactPair, Group, InteractionGroups, InteractionTestMode,
    NEW_CONTACT_BIT, PhysicsWorld, Pose, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle,
    RigidBodyType, SharedShape,
};
use rayon::prelude::*;
use tessera_core::{CellState, CellTracks, RigidPose, Tessellation};

use crate::acquire::{AcquiredMotion, Sample};
use crate::cells::{CellShape, build_cells};
use crate::ground::{GROUND_CONTACT, GROUND_KEEP, Outline, ground_allowance};
use crate::recall::{Gains, Recall, recall, rotation_between};
use crate::{Prop, PropMotion, PropShape, SimError, SimSettings, SimWarning};

const ATTACHED: Group = Group::GROUP_1;
const RELEASED: Group = Group::GROUP_2;
const GROUND: Group = Group::GROUP_3;
const PROPS: Group = Group::GROUP_4;
const COPY_ATTACHED: Group = Group::GROUP_5;
const COPY_RELEASED: Group = Group::GROUP_6;
/// Collider user data of everything that is not a body of [`SimWorld`]'s numbering.
const NOT_A_BODY: u128 = u128::MAX;

/// What effects set, per body. Read with [`SimWorld::controls`], write through
/// [`SimWorld::controls_mut`]; the world applies changes at the start of the next step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodyControls {
    /// Whether the recall pulls the body toward its target (default true for template cells).
    /// Clearing it releases the cell (rupture, erosion, heat); setting it again reattaches it
    /// (reassembly) and the recall pulls it back from wherever it is.
    pub attached: Vec<bool>,
    /// Strength of the recall, multiplying the stiffness (default 1; 0 = no pull). The damping
    /// ratio is kept, and below 1 the feed-forward and gravity compensation fade out with it,
    /// so a cell with a small scale sags and lags (a soft gravity pull).
    pub recall_scale: Vec<f32>,
    /// Whether the body collides at all (default true). Which bodies it collides with follows
    /// from the attached state: see [`crate::CollisionSettings`].
    pub collides: Vec<bool>,
    /// Whether the body is taken out of the world (default false): it neither moves nor
    /// collides and is recorded as hidden. Copies that have faded out are hidden.
    pub hidden: Vec<bool>,
    /// A target pose overriding the acquired pose (default `None`): the pose, in the tracks'
    /// convention (rest frame to world), that the recall should reach at the end of the next
    /// step, at [`SimWorld::next_time`]. Set it every step for a moving target (morphing,
    /// distortion, ghosts replaying the motion slower); its velocity is taken from the change
    /// between steps, so a jump in the target is a jump in velocity.
    pub target: Vec<Option<RigidPose>>,
    /// An external force at the body's centroid, newtons (default zero), applied at every step
    /// until changed (wind, a gravity pull toward a point).
    pub force: Vec<Vec3>,
    /// Linear and angular velocity damping, 1/s (default 0): a released ghost that slows down.
    pub damping: Vec<f32>,
}

/// Mutable view of [`BodyControls`]: the arrays can be written but not resized.
#[derive(Debug)]
pub struct ControlsMut<'a> {
    /// See [`BodyControls::attached`].
    pub attached: &'a mut [bool],
    /// See [`BodyControls::recall_scale`].
    pub recall_scale: &'a mut [f32],
    /// See [`BodyControls::collides`].
    pub collides: &'a mut [bool],
    /// See [`BodyControls::hidden`].
    pub hidden: &'a mut [bool],
    /// See [`BodyControls::target`].
    pub target: &'a mut [Option<RigidPose>],
    /// See [`BodyControls::force`].
    pub force: &'a mut [Vec3],
    /// See [`BodyControls::damping`].
    pub damping: &'a mut [f32],
}

/// What the world reports after each step, per body.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodyStates {
    /// The template cell whose polyhedron the body has.
    pub cell: Vec<u32>,
    /// Whether the body is in the physics (false for a cell skipped as degenerate).
    pub simulated: Vec<bool>,
    /// Whether the body is a copy made by [`SimWorld::spawn_copy`].
    pub is_copy: Vec<bool>,
    /// Mass, kilograms (0 for a skipped cell).
    pub mass: Vec<f32>,
    /// Pose in the tracks' convention: maps the cell's rest-frame points to the world.
    pub pose: Vec<RigidPose>,
    /// Velocity of the cell's centroid, metres per second.
    pub linvel: Vec<Vec3>,
    /// Angular velocity, radians per second.
    pub angvel: Vec<Vec3>,
    /// The recall's target at the current time: the acquired pose, or the override.
    pub target: Vec<RigidPose>,
    /// Magnitude of the recall force of the last step, newtons: the spring-damper part
    /// `m |k (x_a - x) + c (v_a - v)|` (implicit), without the feed-forward and the gravity
    /// compensation, so it is near zero while the cell follows and rises when it is pushed off
    /// (rupture compares it with a threshold). Zero for a released cell.
    pub recall_force: Vec<f32>,
    /// Magnitude of the recall torque of the last step, newton metres (same convention).
    pub recall_torque: Vec<f32>,
    /// Sum of the magnitudes of the contact forces on the body during the last step, newtons
    /// (resting on the ground, about its weight).
    pub contact_force: Vec<f32>,
}

/// The pose and visibility of each prop, in the order the props were added.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PropStates {
    /// The props as described.
    pub props: Vec<Prop>,
    /// Current pose of each prop.
    pub pose: Vec<RigidPose>,
    /// Whether each prop is in the world yet (a projectile appears at its launch time).
    pub active: Vec<bool>,
}

/// A copy of a cell to add to the world (time persistence, duplication).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopySpec {
    /// The template cell to copy.
    pub cell: usize,
    /// Where the copy starts, in the tracks' convention.
    pub pose: RigidPose,
    /// Its initial velocity (of the centroid), metres per second.
    pub linvel: Vec3,
    /// Its initial angular velocity, radians per second.
    pub angvel: Vec3,
    /// Whether it starts attached. An attached copy follows its cell's acquired pose unless
    /// given a target override; set the override before the next step.
    pub attached: bool,
}

/// Where the recall's target is and how it moved over the last step (body origin = centroid).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TargetState {
    position: Vec3,
    rotation: Quat,
    linvel: Vec3,
    angvel: Vec3,
}

/// The controls as last handed to rapier, to apply only what changed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Applied {
    attached: bool,
    recall_scale: f32,
    groups: InteractionGroups,
    hidden: bool,
    damping: f32,
    external_force: Vec3,
    gravity_scale: f32,
    /// Total force and torque handed to rapier (recall plus external).
    force: Vec3,
    torque: Vec3,
}

/// The result of one body's recall for one step, computed in parallel.
#[derive(Debug, Clone, Copy)]
struct RecallUpdate {
    /// Velocity change at the start of the step (feed-forward).
    impulse: Vec3,
    angular_impulse: Vec3,
    /// Spring-damper force and torque through the step.
    force: Vec3,
    torque: Vec3,
}

/// Where the time of the last step went (milliseconds), and how many contacts it had.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// Applying controls and prop events, and the recall of every body (parallel).
    pub recall_ms: f64,
    /// rapier's step (collision detection, solver, integration).
    pub physics_ms: f64,
    /// Reading poses, velocities and contact forces back.
    pub readback_ms: f64,
    /// Collider pairs close enough to be tested (broad-phase pairs kept by the groups).
    pub pairs: usize,
    /// Pairs that were touching.
    pub touching: usize,
    /// Where rapier's step went, by phase (rapier's own timers).
    pub rapier: RapierPhases,
}

/// rapier's step by phase, milliseconds, as rapier's counters measure it (its `profiler`
/// feature). The phases add up to most of [`StepReport::physics_ms`]; the rest is rapier's
/// bookkeeping between them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RapierPhases {
    /// Finding the pairs of colliders whose boxes overlap (the BVH), refitting it after the
    /// bodies moved included.
    pub broad_phase_ms: f64,
    /// Contact manifolds of the overlapping pairs (the convex-convex tests).
    pub narrow_phase_ms: f64,
    /// Building the islands of touching bodies and collecting their constraints.
    pub islands_ms: f64,
    /// Solving the contact and joint constraints (every substep).
    pub solver_ms: f64,
    /// Integrating velocities and positions and moving the colliders.
    pub integrate_ms: f64,
    /// Continuous collision detection.
    pub ccd_ms: f64,
}

#[derive(Debug, Clone, Copy)]
struct PropBody {
    body: RigidBodyHandle,
    launched: bool,
}

/// A world of cells following captured motion, with physics.
///
/// ```
/// use tessera_sim::{SimSettings, SimWorld, synthetic};
///
/// let (tess, tracks) = synthetic::runner(&synthetic::RunnerSettings { cells: 60, ..Default::default() });
/// let mut world = SimWorld::new(&tess, &tracks, &SimSettings { threads: 1, ..Default::default() })?;
/// // The highest cell's centroid, then every cell let go: the figure collapses.
/// let top = (0..tess.len()).max_by(|&a, &b| tess.centroids[a].y.total_cmp(&tess.centroids[b].y));
/// let top = top.unwrap_or(0);
/// let height = |world: &SimWorld| world.bodies().pose[top].transform_point(tess.centroids[top].as_vec3()).y;
/// let before = height(&world);
/// world.controls_mut().attached.fill(false);
/// for _ in 0..30 {
///     world.step()?;
/// }
/// assert!(height(&world) < before - 0.3);
/// # Ok::<(), tessera_sim::SimError>(())
/// ```
pub struct SimWorld {
    physics: PhysicsWorld,
    pool: Arc<rayon::ThreadPool>,
    settings: SimSettings,
    motion: AcquiredMotion,
    shapes: Vec<Option<CellShape>>,
    warnings: Vec<SimWarning>,
    handles: Vec<Option<(RigidBodyHandle, ColliderHandle)>>,
    controls: BodyControls,
    applied: Vec<Applied>,
    /// Per body: released and pressed into the ground (see [`SimWorld::update_sunk`]).
    sunk: Vec<bool>,
    /// Per template cell: its drawn polyhedron about its centroid (see
    /// [`SimWorld::keep_above_ground`]).
    outlines: Vec<Outline>,
    states: BodyStates,
    targets: Vec<TargetState>,
    props: Vec<PropBody>,
    prop_states: PropStates,
    steps: u64,
    length_unit: f32,
    timings: StepReport,
}

impl std::fmt::Debug for SimWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimWorld")
            .field("bodies", &self.handles.len())
            .field("props", &self.props.len())
            .field("steps", &self.steps)
            .field("time", &self.time())
            .finish_non_exhaustive()
    }
}

impl SimWorld {
    /// Builds the world: one body per template cell at its acquired pose at the tracks' first
    /// frame, moving with the acquired velocity, attached; the ground if the settings have one.
    ///
    /// Degenerate cells are skipped and listed in [`SimWorld::warnings`].
    pub fn new(
        tessellation: &Tessellation,
        tracks: &CellTracks,
        settings: &SimSettings,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        tessellation.validate()?;
        let motion = AcquiredMotion::new(tracks, tessellation.len())?;
        let pool =
            rayon::ThreadPoolBuilder::new().num_threads(settings.threads).build().map_err(|e| {
                SimError::ThreadPool { threads: settings.threads, message: e.to_string() }
            })?;
        let pool = Arc::new(pool);
        let (shapes, warnings) = pool.install(|| build_cells(tessellation, settings));
        if shapes.iter().all(Option::is_none) {
            return Err(SimError::NoCells { cells: shapes.len() });
        }

        let length_unit = settings.length_unit.unwrap_or_else(|| {
            let size = tessellation.mean_cell_size();
            if size.is_finite() && size > 0.0 { size as f32 } else { 1.0 }
        });
        let mut physics = PhysicsWorld::new();
        physics.gravity = settings.gravity;
        let p = &mut physics.integration_parameters;
        p.dt = settings.dt() as f32;
        p.num_solver_iterations = settings.substeps;
        p.length_unit = length_unit;
        p.normalized_max_linear_velocity = settings.max_speed / length_unit;
        p.max_ccd_substeps = settings.ccd_substeps;
        p.contact_recycling = settings.contact_reuse > 0.0;
        if settings.contact_reuse > 0.0 {
            p.normalized_contact_recycle_distance = settings.contact_reuse;
        }
        if let Some(v) = settings.max_correction_speed {
            p.normalized_max_corrective_velocity = v / length_unit;
        }
        physics.physics_pipeline.set_thread_pool(Some(pool.clone()));

        if let Some(m) = settings.ground {
            // A half-space, not a big box: contacts of 2 cm cells against the faces of a
            // 2 km box lose f32 precision and, under a pile, threw cells out at 90 m/s. A
            // half-space also pushes back up a cell that ends up below the surface.
            let ground = physics.bodies.insert(RigidBodyBuilder::fixed().translation(Vec3::new(
                0.0,
                settings.ground_height,
                0.0,
            )));
            let groups = InteractionGroups::new(GROUND, Group::ALL, InteractionTestMode::And);
            physics.colliders.insert_with_parent(
                ColliderBuilder::new(SharedShape::halfspace(Vec3::Y))
                    .friction(m.friction)
                    .restitution(m.restitution)
                    .collision_groups(groups)
                    .solver_groups(groups)
                    .user_data(NOT_A_BODY),
                ground,
                &mut physics.bodies,
            );
        }

        let mut world = SimWorld {
            physics,
            pool,
            settings: settings.clone(),
            motion,
            shapes,
            warnings,
            handles: Vec::new(),
            controls: BodyControls::default(),
            applied: Vec::new(),
            sunk: Vec::new(),
            outlines: (0..tessellation.len()).map(|c| Outline::of(tessellation, c)).collect(),
            states: BodyStates::default(),
            targets: Vec::new(),
            props: Vec::new(),
            prop_states: PropStates::default(),
            steps: 0,
            length_unit,
            timings: StepReport::default(),
        };
        let t0 = world.time();
        let h = world.dt();
        let (now, next) = (world.motion.locate(t0), world.motion.locate(t0 + h));
        for cell in 0..tessellation.len() {
            let here = world.acquired_target(cell, now);
            let ahead = world.acquired_target(cell, next);
            let (linvel, angvel) = step_velocity(&here, &ahead, h as f32);
            let pose = to_cell_pose(world.centroid(cell), here.0, here.1);
            world.push_body(cell, false, pose, linvel, angvel, true);
        }
        Ok(world)
    }

    /// Warnings from building the world (skipped cells).
    pub fn warnings(&self) -> &[SimWarning] {
        &self.warnings
    }

    /// The settings the world was built with.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Step length, seconds.
    pub fn dt(&self) -> f64 {
        self.settings.dt()
    }

    /// Steps taken so far.
    pub fn step_index(&self) -> u64 {
        self.steps
    }

    /// Current time, seconds, on the tracks' clock (the first tracked frame is the start).
    pub fn time(&self) -> f64 {
        self.motion.start_time() + self.steps as f64 * self.dt()
    }

    /// Time at the end of the next step, seconds: when target overrides apply.
    pub fn next_time(&self) -> f64 {
        self.motion.start_time() + (self.steps + 1) as f64 * self.dt()
    }

    /// Time of the first and last tracked frames, seconds.
    pub fn tracked_span(&self) -> (f64, f64) {
        (self.motion.start_time(), self.motion.end_time())
    }

    /// Steps from the start to reach the last tracked frame.
    pub fn steps_to_end(&self) -> u64 {
        steps_over(self.span(), self.dt())
    }

    /// Seconds from the tracks' first frame to their last.
    pub fn span(&self) -> f64 {
        self.motion.end_time() - self.motion.start_time()
    }

    /// Number of bodies (template cells, then copies).
    pub fn body_count(&self) -> usize {
        self.handles.len()
    }

    /// Number of template cells.
    pub fn cell_count(&self) -> usize {
        self.shapes.len()
    }

    /// rapier's length unit in use, metres.
    pub fn length_unit(&self) -> f32 {
        self.length_unit
    }

    /// Worker threads of the world's pool.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The world's thread pool, for effects that want to run per-cell work on the same threads.
    pub fn thread_pool(&self) -> &Arc<rayon::ThreadPool> {
        &self.pool
    }

    /// The acquired pose of template cell `cell` at time `t` (seconds, held outside the tracked
    /// span), in the tracks' convention.
    pub fn acquired_pose(&self, cell: usize, t: f64) -> Result<RigidPose, SimError> {
        if cell >= self.cell_count() {
            return Err(SimError::NoSuchBody {
                what: "cell",
                index: cell,
                count: self.cell_count(),
            });
        }
        Ok(self.motion.pose_at(cell, t))
    }

    /// The controls, for reading.
    pub fn controls(&self) -> &BodyControls {
        &self.controls
    }

    /// The controls, for writing; applied at the start of the next step.
    pub fn controls_mut(&mut self) -> ControlsMut<'_> {
        let c = &mut self.controls;
        ControlsMut {
            attached: &mut c.attached,
            recall_scale: &mut c.recall_scale,
            collides: &mut c.collides,
            hidden: &mut c.hidden,
            target: &mut c.target,
            force: &mut c.force,
            damping: &mut c.damping,
        }
    }

    /// Every body's state after the last step.
    pub fn bodies(&self) -> &BodyStates {
        &self.states
    }

    /// Every prop's state after the last step.
    pub fn props(&self) -> &PropStates {
        &self.prop_states
    }

    /// The recorded state flags of body `b` (attached, colliding, hidden).
    ///
    /// # Panics
    /// If `b >= self.body_count()`.
    pub fn state_flags(&self, b: usize) -> CellState {
        let c = &self.controls;
        let hidden = c.hidden[b] || !self.states.simulated[b];
        CellState::default()
            .with(CellState::ATTACHED, c.attached[b] && !hidden)
            .with(CellState::COLLIDING, c.collides[b] && !hidden)
            .with(CellState::HIDDEN, hidden)
    }

    /// Adds a prop; it takes part from the next step. Returns its index in [`SimWorld::props`].
    pub fn add_prop(&mut self, prop: &Prop) -> Result<usize, SimError> {
        let index = self.props.len();
        prop.validate(index)?;
        let start = prop.start_pose();
        let pose = Pose::from_parts(start.translation, start.rotation);
        let builder = match prop.motion {
            PropMotion::Fixed => RigidBodyBuilder::fixed(),
            PropMotion::Pendulum { .. } => RigidBodyBuilder::kinematic_position_based(),
            PropMotion::Projectile { velocity, .. } => RigidBodyBuilder::dynamic()
                .ccd_enabled(self.settings.ccd_substeps > 0)
                .soft_ccd_prediction(velocity.length() * self.dt() as f32 * 1.5)
                .enabled(false),
        };
        let body = self.physics.bodies.insert(builder.pose(pose));
        let collider = match prop.shape {
            PropShape::Sphere { radius } => ColliderBuilder::ball(radius),
            PropShape::Cuboid { half_extents: e } => ColliderBuilder::cuboid(e.x, e.y, e.z),
        };
        let groups = InteractionGroups::new(PROPS, Group::ALL, InteractionTestMode::And);
        self.physics.colliders.insert_with_parent(
            collider
                .density(prop.density)
                .friction(prop.material.friction)
                .restitution(prop.material.restitution)
                .collision_groups(groups)
                .solver_groups(groups)
                .user_data(NOT_A_BODY),
            body,
            &mut self.physics.bodies,
        );
        if let PropMotion::Pendulum { pivot, axis, .. } = prop.motion {
            let anchor = self.physics.bodies.insert(RigidBodyBuilder::fixed().translation(pivot));
            let axis = axis.normalize();
            let mut joint = RevoluteJointBuilder::new(axis)
                .local_anchor1(Vec3::ZERO)
                .local_anchor2(start.rotation.inverse() * (pivot - start.translation))
                .contacts_enabled(false)
                .build();
            joint.data.set_local_axis2(start.rotation.inverse() * axis);
            self.physics.impulse_joints.insert(anchor, body, joint, true);
        }
        self.props.push(PropBody { body, launched: false });
        self.prop_states.props.push(*prop);
        self.prop_states.pose.push(start);
        self.prop_states.active.push(!matches!(prop.motion, PropMotion::Projectile { .. }));
        Ok(index)
    }

    /// Adds a copy of template cell `spec.cell` (same polyhedron, mass and material) and
    /// returns its body index. Copies collide with the ground, props and each other, and with
    /// template cells only if [`crate::CollisionSettings::copies_vs_cells`] is set.
    pub fn spawn_copy(&mut self, spec: &CopySpec) -> Result<usize, SimError> {
        let body = self.body_count();
        if spec.cell >= self.cell_count() {
            return Err(SimError::NoSuchBody {
                what: "cell",
                index: spec.cell,
                count: self.cell_count(),
            });
        }
        if self.shapes[spec.cell].is_none() {
            return Err(SimError::SkippedCell { cell: spec.cell });
        }
        if !(spec.pose.is_finite() && spec.linvel.is_finite() && spec.angvel.is_finite()) {
            return Err(SimError::NonFiniteInput { what: "spawn pose or velocity", body });
        }
        self.push_body(spec.cell, true, spec.pose, spec.linvel, spec.angvel, spec.attached);
        Ok(body)
    }

    /// Moves body `b` to `pose` with the given velocities at once (no physics in between), and
    /// restarts its recall target from there.
    pub fn teleport(
        &mut self,
        b: usize,
        pose: RigidPose,
        linvel: Vec3,
        angvel: Vec3,
    ) -> Result<(), SimError> {
        if b >= self.body_count() {
            return Err(SimError::NoSuchBody { what: "body", index: b, count: self.body_count() });
        }
        if !(pose.is_finite() && linvel.is_finite() && angvel.is_finite()) {
            return Err(SimError::NonFiniteInput { what: "teleport pose or velocity", body: b });
        }
        let c = self.states.cell[b] as usize;
        let x = pose.transform_point(self.centroid(c));
        let q = pose.rotation.normalize();
        if let Some((h, _)) = self.handles[b] {
            let rb = &mut self.physics.bodies[h];
            rb.set_position(Pose::from_parts(x, q), true);
            rb.set_linvel(linvel, true);
            rb.set_angvel(angvel, true);
        }
        self.targets[b] = TargetState { position: x, rotation: q, linvel, angvel };
        self.states.pose[b] = RigidPose::new(pose.translation, q);
        self.states.linvel[b] = linvel;
        self.states.angvel[b] = angvel;
        Ok(())
    }

    /// Advances the world by one step: applies the controls, the recall and the props'
    /// events, steps rapier, and refreshes [`SimWorld::bodies`] and [`SimWorld::props`].
    pub fn step(&mut self) -> Result<(), SimError> {
        let start = std::time::Instant::now();
        self.check_controls()?;
        self.apply_controls();
        self.apply_prop_events();

        let h = self.dt() as f32;
        let next = self.motion.locate(self.next_time());
        let pool = self.pool.clone();
        let (new_targets, updates): (Vec<TargetState>, Vec<Option<RecallUpdate>>) =
            pool.install(|| {
                (0..self.body_count()).into_par_iter().map(|b| self.recall_body(b, next, h)).unzip()
            });
        let compensate = self.settings.recall.gravity_compensation;
        let gravity_weight = |scale: f32| if compensate { scale.clamp(0.0, 1.0) } else { 0.0 };
        for (b, update) in updates.iter().enumerate() {
            let Some((handle, _)) = self.handles[b] else { continue };
            let rb = &mut self.physics.bodies[handle];
            let (mut force, mut torque) = (self.controls.force[b], Vec3::ZERO);
            match update {
                Some(u) => {
                    // rapier's setters only wake a body when the value changes; an attached
                    // cell must not sleep through a step in which its target starts to move.
                    if rb.is_sleeping() {
                        rb.wake_up(true);
                    }
                    if u.impulse != Vec3::ZERO {
                        rb.set_linvel(rb.linvel() + u.impulse, true);
                    }
                    if u.angular_impulse != Vec3::ZERO {
                        rb.set_angvel(rb.angvel() + u.angular_impulse, true);
                    }
                    force += u.force;
                    torque += u.torque;
                    self.states.recall_force[b] = u.force.length();
                    self.states.recall_torque[b] = u.torque.length();
                }
                None => {
                    self.states.recall_force[b] = 0.0;
                    self.states.recall_torque[b] = 0.0;
                }
            }
            // rapier keeps forces from step to step: set them only when they change.
            let applied = &mut self.applied[b];
            if applied.force != force || applied.torque != torque {
                rb.reset_forces(false);
                rb.reset_torques(false);
                rb.add_force(force, true);
                rb.add_torque(torque, true);
                applied.force = force;
                applied.torque = torque;
            }
            let scale = if update.is_some() {
                1.0 - gravity_weight(self.controls.recall_scale[b])
            } else {
                1.0
            };
            if applied.gravity_scale != scale {
                rb.set_gravity_scale(scale, true);
                applied.gravity_scale = scale;
            }
        }
        self.targets = new_targets;

        let recalled = std::time::Instant::now();
        self.physics.step();
        self.keep_above_ground();
        self.steps += 1;
        let stepped = std::time::Instant::now();
        let (pairs, touching) = self.read_back();
        self.update_sunk();
        let ms = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64() * 1e3;
        let c = &self.physics.physics_pipeline.counters;
        let detection = c.stages.collision_detection_time.time_ms();
        let narrow = c.cd.narrow_phase_time.time_ms();
        let rapier = RapierPhases {
            broad_phase_ms: (detection - narrow).max(0.0),
            narrow_phase_ms: narrow,
            islands_ms: c.stages.island_construction_time.time_ms()
                + c.stages.island_constraints_collection_time.time_ms(),
            solver_ms: c.stages.solver_time.time_ms(),
            integrate_ms: c.stages.update_time.time_ms(),
            ccd_ms: c.stages.ccd_time.time_ms(),
        };
        self.timings = StepReport {
            recall_ms: ms(start, recalled),
            physics_ms: ms(recalled, stepped),
            readback_ms: ms(stepped, std::time::Instant::now()),
            pairs,
            touching,
            rapier,
        };
        Ok(())
    }

    /// Where the time of the last step went, and how many contacts it had.
    pub fn last_step(&self) -> StepReport {
        self.timings
    }

    fn centroid(&self, cell: usize) -> Vec3 {
        self.shapes[cell].as_ref().map_or(Vec3::ZERO, |s| s.centroid)
    }

    /// The acquired body-origin position and rotation of `cell` at a located time.
    fn acquired_target(&self, cell: usize, at: Sample) -> (Vec3, Quat) {
        let p = self.motion.pose(cell, at);
        (p.transform_point(self.centroid(cell)), p.rotation)
    }

    fn groups(&self, b: usize) -> InteractionGroups {
        let c = &self.controls;
        if !c.collides[b] || c.hidden[b] {
            return InteractionGroups::none();
        }
        let s = &self.settings.collisions;
        let opt = |on: bool, g: Group| if on { g } else { Group::NONE };
        let attached = c.attached[b];
        // A released cell pressed into the ground stops meeting attached cells (they do not
        // feel the ground, and would hold it there) until the ground has pushed it back out.
        let apart = if self.sunk.get(b).copied().unwrap_or(false) {
            ATTACHED | COPY_ATTACHED
        } else {
            Group::NONE
        };
        let (member, filter) = match (self.states.is_copy[b], attached) {
            (false, true) => (
                ATTACHED,
                RELEASED
                    | opt(s.attached_vs_ground, GROUND)
                    | opt(s.attached_vs_props, PROPS)
                    | opt(s.copies_vs_cells, COPY_RELEASED),
            ),
            (false, false) => (
                RELEASED,
                ATTACHED
                    | RELEASED
                    | GROUND
                    | PROPS
                    | opt(s.copies_vs_cells, COPY_ATTACHED | COPY_RELEASED),
            ),
            (true, true) => (
                COPY_ATTACHED,
                COPY_RELEASED
                    | opt(s.attached_vs_ground, GROUND)
                    | opt(s.attached_vs_props, PROPS)
                    | opt(s.copies_vs_cells, RELEASED),
            ),
            (true, false) => (
                COPY_RELEASED,
                COPY_ATTACHED
                    | COPY_RELEASED
                    | GROUND
                    | PROPS
                    | opt(s.copies_vs_cells, ATTACHED | RELEASED),
            ),
        };
        InteractionGroups::new(member, filter & !apart, InteractionTestMode::And)
    }

    /// Lifts every released, colliding cell whose drawn polyhedron reaches deeper into the
    /// ground than [`GROUND_KEEP`] of its allowance ([`crate::ground`]) back toward that depth,
    /// and stops its fall. rapier's contacts alone let cells through: a cell released below
    /// the surface (tracked feet dip into the ground, and attached cells do not feel it) is
    /// pushed out at the solver's correction speed, a few centimetres per second, and cells
    /// pressed by a pile or by attached limbs give way. In the demo, before this, 219 released
    /// cells were more than 5 cm deep at 1.75 s. The lift never takes the collider out of
    /// contact ([`GROUND_CONTACT`] of the allowance stays in the ground): a cell lifted clear
    /// of it would hover, frictionless, and slide. The lift moves the body, so the recorded
    /// frame is already within the bound; contacts with the cells above it then resolve as
    /// usual. The potential energy of the lift comes out of the cell's kinetic energy, so the
    /// lift never adds energy. A sleeping cell is lifted without waking it (it does not sink
    /// while asleep).
    fn keep_above_ground(&mut self) {
        if self.settings.ground.is_none() {
            return;
        }
        let ground = self.settings.ground_height;
        for b in 0..self.handles.len() {
            let Some((handle, _)) = self.handles[b] else { continue };
            let c = &self.controls;
            if c.attached[b] || !c.collides[b] || c.hidden[b] {
                continue;
            }
            let cell = self.states.cell[b] as usize;
            let (Some(outline), Some(Some(shape))) =
                (self.outlines.get(cell), self.shapes.get(cell))
            else {
                continue;
            };
            let allowance = ground_allowance(outline.diameter);
            let keep = GROUND_KEEP * allowance;
            let rb = &mut self.physics.bodies[handle];
            let t = rb.translation();
            // Far above the ground: no vertex can reach it.
            if t.y - 0.5 * outline.diameter > ground - keep {
                continue;
            }
            let rotation = *rb.rotation();
            let drawn = ground - (t.y + outline.lowest(rotation));
            if drawn <= keep {
                continue;
            }
            let collider = shape.shape.as_support_map().map_or(drawn, |m| {
                let lowest = m.local_support_point(rotation.inverse() * Vec3::NEG_Y);
                ground - (t.y + (rotation * lowest).y)
            });
            let lift = (drawn - keep).min(collider - GROUND_CONTACT * allowance);
            if lift <= 0.0 {
                continue;
            }
            rb.set_translation(t + Vec3::Y * lift, false);
            // The lift is paid for by the cell's own motion: its fall into the ground stops,
            // and the potential energy it gains comes out of its kinetic energy, so the
            // ground never adds energy (a cell rocking on it would otherwise be pumped).
            let mut v = rb.linvel();
            v.y = v.y.max(0.0);
            let w = rb.angvel();
            let mass = shape.mass();
            let kinetic =
                0.5 * mass * v.length_squared() + 0.5 * w.dot(shape.world_inertia(rotation) * w);
            let paid = mass * self.settings.gravity.length() * lift;
            let scale = if kinetic > paid { ((kinetic - paid) / kinetic).sqrt() } else { 0.0 };
            rb.set_linvel(v * scale, false);
            rb.set_angvel(w * scale, false);
        }
    }

    /// Marks released cells whose centroid went below the ground as sunk, and clears the mark
    /// once the centroid is half a cell above it. Feet of a capture stand on the ground, and
    /// attached cells, which do not collide with it, can press a released neighbour into it
    /// and wedge it there, a centimetre deep, for seconds.
    fn update_sunk(&mut self) {
        if self.settings.ground.is_none() {
            return;
        }
        let (ground, clear) = (self.settings.ground_height, 0.5 * self.length_unit);
        for b in 0..self.handles.len() {
            let Some((handle, _)) = self.handles[b] else { continue };
            if self.controls.attached.get(b).copied().unwrap_or(true) {
                self.sunk[b] = false;
                continue;
            }
            let y = self.physics.bodies[handle].translation().y;
            if y < ground {
                self.sunk[b] = true;
            } else if y > ground + clear {
                self.sunk[b] = false;
            }
        }
    }

    fn push_body(
        &mut self,
        cell: usize,
        is_copy: bool,
        pose: RigidPose,
        linvel: Vec3,
        angvel: Vec3,
        attached: bool,
    ) {
        let b = self.handles.len();
        let c = &mut self.controls;
        c.attached.push(attached);
        c.recall_scale.push(1.0);
        c.collides.push(true);
        c.hidden.push(false);
        c.target.push(None);
        c.force.push(Vec3::ZERO);
        c.damping.push(0.0);
        let s = &mut self.states;
        s.cell.push(cell as u32);
        s.simulated.push(self.shapes[cell].is_some());
        s.is_copy.push(is_copy);
        s.mass.push(self.shapes[cell].as_ref().map_or(0.0, CellShape::mass));
        s.pose.push(pose);
        s.linvel.push(linvel);
        s.angvel.push(angvel);
        s.target.push(pose);
        s.recall_force.push(0.0);
        s.recall_torque.push(0.0);
        s.contact_force.push(0.0);
        let position = pose.transform_point(self.centroid(cell));
        self.targets.push(TargetState { position, rotation: pose.rotation, linvel, angvel });
        let groups = self.groups(b);
        let handles = self.shapes[cell].as_ref().map(|shape| {
            let rb = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(position, pose.rotation))
                .linvel(linvel)
                .angvel(angvel)
                .can_sleep(self.settings.sleeping)
                .gyroscopic_forces_enabled(self.settings.gyroscopic);
            let handle = self.physics.bodies.insert(rb);
            let m = self.settings.cell_material;
            let collider = ColliderBuilder::new(SharedShape::clone(&shape.shape))
                .mass_properties(shape.mass_props)
                .friction(m.friction)
                .restitution(m.restitution)
                .collision_groups(groups)
                .solver_groups(groups)
                .user_data(b as u128);
            let ch = self.physics.colliders.insert_with_parent(
                collider,
                handle,
                &mut self.physics.bodies,
            );
            (handle, ch)
        });
        self.handles.push(handles);
        self.sunk.push(false);
        self.applied.push(Applied {
            attached,
            recall_scale: 1.0,
            groups,
            hidden: false,
            damping: 0.0,
            external_force: Vec3::ZERO,
            gravity_scale: 1.0,
            force: Vec3::ZERO,
            torque: Vec3::ZERO,
        });
    }

    fn check_controls(&self) -> Result<(), SimError> {
        let c = &self.controls;
        for b in 0..self.body_count() {
            if c.target[b].is_some_and(|p| !p.is_finite()) {
                return Err(SimError::NonFiniteInput { what: "target pose", body: b });
            }
            if !c.force[b].is_finite() {
                return Err(SimError::NonFiniteInput { what: "force", body: b });
            }
            if !(c.recall_scale[b].is_finite() && c.recall_scale[b] >= 0.0) {
                return Err(SimError::NonFiniteInput {
                    what: "recall scale (finite, >= 0)",
                    body: b,
                });
            }
            if !(c.damping[b].is_finite() && c.damping[b] >= 0.0) {
                return Err(SimError::NonFiniteInput { what: "damping (finite, >= 0)", body: b });
            }
        }
        Ok(())
    }

    /// Hands changed controls to rapier: collision groups, hiding, damping (forces are set
    /// with the recall).
    fn apply_controls(&mut self) {
        for b in 0..self.body_count() {
            let Some((handle, collider)) = self.handles[b] else { continue };
            let groups = self.groups(b);
            let c = &self.controls;
            let was = self.applied[b];
            let now = Applied {
                attached: c.attached[b],
                recall_scale: c.recall_scale[b],
                groups,
                hidden: c.hidden[b],
                damping: c.damping[b],
                external_force: c.force[b],
                ..was
            };
            if now == was {
                continue;
            }
            if was.groups != groups {
                let co = &mut self.physics.colliders[collider];
                co.set_collision_groups(groups);
                co.set_solver_groups(groups);
            }
            let rb = &mut self.physics.bodies[handle];
            if was.hidden != now.hidden {
                rb.set_enabled(!now.hidden);
            }
            if was.damping != now.damping {
                rb.set_linear_damping(now.damping);
                rb.set_angular_damping(now.damping);
            }
            // A body at rest may be asleep: whatever changed (a release, a force), it must
            // feel it now.
            rb.wake_up(true);
            self.applied[b] = now;
        }
    }

    fn apply_prop_events(&mut self) {
        let t = self.time();
        for (i, prop) in self.props.iter_mut().enumerate() {
            if prop.launched {
                continue;
            }
            let rb = &mut self.physics.bodies[prop.body];
            match self.prop_states.props[i].motion {
                PropMotion::Fixed => prop.launched = true,
                PropMotion::Pendulum { release_time, .. } if t >= release_time => {
                    rb.set_body_type(RigidBodyType::Dynamic, true);
                    prop.launched = true;
                }
                PropMotion::Projectile { velocity, angular_velocity, launch_time }
                    if t >= launch_time =>
                {
                    rb.set_enabled(true);
                    rb.set_linvel(velocity, true);
                    rb.set_angvel(angular_velocity, true);
                    self.prop_states.active[i] = true;
                    prop.launched = true;
                }
                _ => {}
            }
        }
    }

    /// One body's new target state and, if attached, its recall.
    fn recall_body(&self, b: usize, next: Sample, h: f32) -> (TargetState, Option<RecallUpdate>) {
        let cell = self.states.cell[b] as usize;
        let c = &self.controls;
        let (position, rotation) = match c.target[b] {
            Some(p) => (p.transform_point(self.centroid(cell)), p.rotation.normalize()),
            None => self.acquired_target(cell, next),
        };
        let old = self.targets[b];
        let (linvel, angvel) =
            step_velocity(&(old.position, old.rotation), &(position, rotation), h);
        let target = TargetState { position, rotation, linvel, angvel };
        let Some((handle, _)) = self.handles[b] else { return (target, None) };
        if !c.attached[b] || c.hidden[b] {
            return (target, None);
        }
        let rb = &self.physics.bodies[handle];
        let r = &self.settings.recall;
        let s = &self.settings;
        let gains = Gains::new(
            self.dt(),
            s.substeps,
            r.stiffness_hz,
            r.damping_ratio,
            c.recall_scale[b],
            r.feed_forward,
        );
        let linear =
            recall(rb.translation() - old.position, rb.linvel(), old.linvel, linvel, &gains);
        let shape = self.shapes[cell].as_ref().expect("a body with a handle has a shape");
        let q = *rb.rotation();
        let angular = if r.rotation {
            recall(rotation_between(old.rotation, q), rb.angvel(), old.angvel, angvel, &gains)
        } else {
            Recall { impulse: Vec3::ZERO, accel: Vec3::ZERO }
        };
        let update = RecallUpdate {
            impulse: linear.impulse,
            angular_impulse: angular.impulse,
            force: linear.accel * shape.mass(),
            torque: shape.world_inertia(q) * angular.accel,
        };
        (target, Some(update))
    }

    /// How deep the colliders of touching cells overlap, metres, one figure per pair (0 for a
    /// pair only in predictive contact), measured afresh with parry at the current poses.
    pub fn cell_overlaps(&self) -> Vec<f32> {
        let colliders = &self.physics.colliders;
        let is_body = |h| colliders.get(h).is_some_and(|co| co.user_data != NOT_A_BODY);
        self.physics
            .narrow_phase
            .contact_pairs()
            .filter(|p| p.has_any_active_contact() && is_body(p.collider1) && is_body(p.collider2))
            .filter_map(|p| {
                let (a, b) = (colliders.get(p.collider1)?, colliders.get(p.collider2)?);
                let contact = rapier3d::parry::query::contact(
                    a.position(),
                    a.shape(),
                    b.position(),
                    b.shape(),
                    0.0,
                )
                .ok()
                .flatten();
                Some(contact.map_or(0.0, |c| (-c.dist).max(0.0)))
            })
            .collect()
    }

    /// Copies rapier's state into the read-out arrays and sums contact forces; returns the
    /// number of pairs and of touching pairs.
    fn read_back(&mut self) -> (usize, usize) {
        let inv_h = 1.0 / self.dt() as f32;
        let s = &mut self.states;
        for b in 0..self.handles.len() {
            let cell = s.cell[b] as usize;
            let centroid = self.shapes[cell].as_ref().map_or(Vec3::ZERO, |s| s.centroid);
            let t = &self.targets[b];
            s.target[b] = to_cell_pose(centroid, t.position, t.rotation);
            s.contact_force[b] = 0.0;
            match self.handles[b] {
                Some((handle, _)) => {
                    let rb = &self.physics.bodies[handle];
                    s.pose[b] = to_cell_pose(centroid, rb.translation(), *rb.rotation());
                    s.linvel[b] = rb.linvel();
                    s.angvel[b] = rb.angvel();
                }
                None => {
                    s.pose[b] = s.target[b];
                    s.linvel[b] = t.linvel;
                    s.angvel[b] = t.angvel;
                }
            }
        }
        // Each pair's force in parallel, collected in pair order, then summed per body in that
        // order: the sums do not depend on the thread count.
        let all: Vec<&ContactPair> = self.physics.narrow_phase.contact_pairs().collect();
        let colliders = &self.physics.colliders;
        let body_of = |h| colliders.get(h).map_or(NOT_A_BODY, |co| co.user_data);
        let touching: Vec<(f32, u128, u128)> = self.pool.install(|| {
            all.par_iter()
                .filter(|p| p.has_any_active_contact())
                .map(|p| (solver_impulse(p) * inv_h, body_of(p.collider1), body_of(p.collider2)))
                .collect()
        });
        for &(force, a, b) in &touching {
            for body in [a, b] {
                if body != NOT_A_BODY {
                    s.contact_force[body as usize] += force;
                }
            }
        }
        for (i, prop) in self.props.iter().enumerate() {
            let rb = &self.physics.bodies[prop.body];
            self.prop_states.pose[i] = RigidPose::new(rb.translation(), *rb.rotation());
        }
        (all.len(), touching.len())
    }
}

/// The normal impulse the solver applied to a contact pair over the last step.
///
/// Summed over the solver contacts only: `ContactPair::total_impulse_magnitude` also counts
/// the manifold points the solver did not use, whose impulses are stale when the pair was
/// recycled (rapier 0.36 reports 1.3 to 2 times the weight of a hull resting on the ground).
fn solver_impulse(pair: &ContactPair) -> f32 {
    let mut sum = 0.0;
    for m in pair.solver_manifolds() {
        for sc in &m.data.solver_contacts {
            let id = (sc.contact_id[0] & !NEW_CONTACT_BIT) as usize;
            sum += m.points.get(id).map_or(0.0, |p| p.data.impulse);
        }
    }
    sum
}

/// Velocity over one step from one pose to the next (body origin and rotation).
fn step_velocity(from: &(Vec3, Quat), to: &(Vec3, Quat), h: f32) -> (Vec3, Vec3) {
    ((to.0 - from.0) / h, rotation_between(from.1, to.1) / h)
}

/// The tracks' convention (rest frame to world) from a body's origin and rotation.
fn to_cell_pose(centroid: Vec3, position: Vec3, rotation: Quat) -> RigidPose {
    RigidPose::new(position - rotation * centroid, rotation)
}

/// The steps that cover `span` seconds at `dt` seconds per step (the last one may pass it).
pub(crate) fn steps_over(span: f64, dt: f64) -> u64 {
    (span / dt - 1e-9).ceil().max(0.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_can_move_to_another_thread() {
        // The pipeline steps a world from a worker thread; this fails to compile otherwise.
        fn assert_send<T: Send>() {}
        assert_send::<SimWorld>();
    }
}
