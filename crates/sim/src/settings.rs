//! Settings of the simulation: stepping, cells, recall, collisions, world.
//!
//! These types are the one description of every simulation setting: their serde form is the
//! scene file's `[simulation]` table (an empty table is [`SimSettings::default`], an unknown
//! key is an error), [`SimSettings::validate`] names a bad field by its key (dotted inside
//! the nested tables: `recall.stiffness_hz`, `ground.friction`), and their [`Walk`] shows
//! every key to a user interface, with the range its slider spans.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, count_of, number_f32, optional_f32, table};

use crate::SimError;

/// Friction and restitution of a surface.
///
/// Two touching surfaces combine their coefficients with rapier's default rule (the average).
/// The defaults are those of a cell ([`Material::default`]); the ground's are friction 0.8,
/// restitution 0 ([`SimSettings::ground`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Material {
    /// Coulomb friction coefficient, dimensionless, at least 0 (default 0.6).
    pub friction: f32,
    /// Restitution (bounciness), dimensionless, at least 0: 0 = no bounce, 1 = elastic
    /// (default 0).
    pub restitution: f32,
}

impl Material {
    /// A material from its two coefficients.
    pub const fn new(friction: f32, restitution: f32) -> Self {
        Material { friction, restitution }
    }
}

impl Default for Material {
    /// Friction 0.6, restitution 0 (cells that land stay put).
    fn default() -> Self {
        Material { friction: 0.6, restitution: 0.0 }
    }
}

impl Walk for Material {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        number_f32(v, "friction", &mut self.friction, 0.0..=2.0, "");
        number_f32(v, "restitution", &mut self.restitution, 0.0..=1.0, "");
    }
}

/// The kinematic recall: the damped spring that pulls every attached cell to its acquired
/// pose.
///
/// Per unit mass the recall is `a = k (x_a - x) + c (v_a - v)` with `k = (2 pi f)^2` and
/// `c = 2 zeta sqrt(k)`, the same for the rotation per unit of inertia. It is integrated
/// implicitly (backward Euler on the end-of-step state), so it is stable at any stiffness and
/// step; see the crate docs for the verified range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecallSettings {
    /// Natural frequency `f` of the spring, hertz, 0 to 1000 ([`MAX_STIFFNESS_HZ`]; default
    /// 10). `k = (2 pi f)^2`. Verified stable from 0.5 Hz to 1000 Hz at 60 Hz stepping (see
    /// the crate docs), and over 60 s at every extreme of stiffness, damping and step rate
    /// (`tests/soak.rs`).
    pub stiffness_hz: f64,
    /// Damping ratio `zeta`, dimensionless, 0 to 10 ([`MAX_DAMPING_RATIO`]; default 1,
    /// critical damping; 0 = undamped).
    pub damping_ratio: f64,
    /// Whether the recall also feeds the acquired motion forward (default true): the cell is
    /// given the acquired velocity change of the step, so the spring only corrects errors and
    /// a fast limb is followed without lag. Off, the recall is the plain spring of the paper.
    pub feed_forward: bool,
    /// Whether gravity is cancelled on attached cells (default true), so they do not sag by
    /// `g / k` below their acquired poses. A released cell always feels gravity.
    pub gravity_compensation: bool,
    /// Whether the rotation is recalled too (default true). Off, attached cells only follow
    /// the acquired positions and turn freely.
    pub rotation: bool,
}

impl Default for RecallSettings {
    fn default() -> Self {
        RecallSettings {
            stiffness_hz: 10.0,
            damping_ratio: 1.0,
            feed_forward: true,
            gravity_compensation: true,
            rotation: true,
        }
    }
}

impl Walk for RecallSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("stiffness_hz", &mut self.stiffness_hz, 0.5..=60.0, "Hz");
        v.number("damping_ratio", &mut self.damping_ratio, 0.0..=2.0, "");
        v.switch("feed_forward", &mut self.feed_forward);
        v.switch("gravity_compensation", &mut self.gravity_compensation);
        v.switch("rotation", &mut self.rotation);
    }
}

/// Which bodies touch which. Cells still attached never collide with each other (they are
/// neighbours in one solid); released cells collide with everything.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionSettings {
    /// Whether attached cells touch the ground (default false). The acquired motion already
    /// puts the feet on the ground; letting attached feet collide would turn every small
    /// tracking error below the ground into a recall force (and a false rupture).
    pub attached_vs_ground: bool,
    /// Whether attached cells touch props (default true): the pendulum and projectiles hit
    /// the performer, which is what rupture detects.
    pub attached_vs_props: bool,
    /// Whether copies of cells ([`crate::SimWorld::spawn_copy`]) touch template cells
    /// (default false): a ghost spawned on top of the performer would otherwise explode out
    /// of it. Copies always touch the ground, props and each other (when released).
    pub copies_vs_cells: bool,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        CollisionSettings {
            attached_vs_ground: false,
            attached_vs_props: true,
            copies_vs_cells: false,
        }
    }
}

impl Walk for CollisionSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.switch("attached_vs_ground", &mut self.attached_vs_ground);
        v.switch("attached_vs_props", &mut self.attached_vs_props);
        v.switch("copies_vs_cells", &mut self.copies_vs_cells);
    }
}

/// Everything that shapes a simulation run.
///
/// Its serde form is the scene file's `[simulation]` table; the optional settings read `"off"`
/// (or `false`) as `None`, so `ground = "off"` removes the ground and `length_unit = 0.05`
/// sets the length unit:
///
/// ```toml
/// step_hz = 120.0
/// gravity = [0.0, -9.81, 0.0]
/// ground = { friction = 0.5, restitution = 0.0 }
/// length_unit = "off"
///
/// [recall]
/// stiffness_hz = 4.0
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// Simulation rate, steps per second, 30 to 1000 (default 60). Slower rates would not
    /// resolve the recall's spring or a capture's frames, and a resting pile never settles:
    /// over 60 s of the soak test (`tessera-effects` `tests/soak.rs`) cells on the ground
    /// still rocked at 0.4 m/s at 10 Hz and 0.06 J of motion stayed at 20 Hz, where at 30 Hz
    /// the pile comes to rest. Faster rates only make a shot take longer (every second of
    /// animation costs `step_hz` steps).
    pub step_hz: f64,
    /// Solver substeps per step, 1 to 64 (rapier's `num_solver_iterations`, default 4). More
    /// substeps give stiffer piles and joints; the cost of the contact solve grows with them, but a pile
    /// can get cheaper: on the benchmark's 5000-cell pile (with a contact reuse of 0.05), 8
    /// substeps made the step 10 to 25% cheaper than 4, with the colliders overlapping half as deep (1.1 mm median, 5.5 mm at
    /// the 99th percentile, against 1.8 and 7.3), since shallower overlaps make fewer and
    /// shorter EPA runs; 2 or 3 substeps made it slower. But the attached scene got 10 to 20%
    /// dearer, and in the effects' pendulum scenes a released cell ended with its centre
    /// 1.5 cm below the ground and rupture released a cell the ball had not reached, hence
    /// not the default (`TESSERA_BENCH_SUBSTEPS=k` runs the benchmark with `k`).
    pub substeps: usize,
    /// Gravity, metres per second squared (default `[0, -9.81, 0]`).
    pub gravity: Vec3,
    /// Worker threads of the world's own rayon pool, at most 1024 (default 0 = one per
    /// available core).
    /// The result is the same bit for bit whatever the count.
    pub threads: usize,
    /// Density of the cells, kilograms per cubic metre (default 1000, about that of a body).
    pub density: f64,
    /// Scale of each cell's collider toward its centroid, dimensionless, in (0, 1] (default
    /// 0.95; 1 = the polyhedron
    /// itself). A small gap keeps released cells from starting in contact with neighbours.
    /// Mass and inertia always come from the full polyhedron.
    pub shrink: f64,
    /// Most vertices of a cell's collider (default 0 = every vertex of the polyhedron): an
    /// evenly spread subset (farthest-point sampling), its hull scaled toward the full hull's
    /// volume (never so much that it leaves the gap of [`SimSettings::shrink`]). Mass and
    /// inertia always come from the polyhedron. Contact tests scan the vertices, so a simpler
    /// hull is cheaper. On a pile of 5000 synthetic cells (24 vertices each, 25 mm, after
    /// 3 s) the drawn polyhedra overlap their neighbours by 3.6 mm median and 8.3 mm at the
    /// 99th percentile with full hulls (contacts give under the pile's weight); with 20
    /// vertices by 3.5 / 9.0 mm for a step about a fifth cheaper, with 12 by 5.1 / 12.0 mm for
    /// a third cheaper. But a lone cell resting on the ground then shows the corners its
    /// collider cut: with 20 of 24 vertices a 4 cm cell poked 5 mm into the ground, where the
    /// full hull rests within 0.2 mm. The clipped boundary cells of a CVT have 40 to 75
    /// vertices, many of them nearly coplanar.
    pub collider_vertices: usize,
    /// A cell whose volume is below this fraction of the mean cell volume is degenerate and
    /// skipped with a warning (dimensionless, default 1e-6).
    pub degenerate_volume: f64,
    /// The kinematic recall (`[recall]`; defaults in [`RecallSettings`]).
    pub recall: RecallSettings,
    /// Which bodies collide (`[collisions]`; defaults in [`CollisionSettings`]).
    pub collisions: CollisionSettings,
    /// Surface of the cells (default friction 0.6, restitution 0).
    pub cell_material: Material,
    /// The ground plane at height [`SimSettings::ground_height`], or `None` (written `"off"`)
    /// for no ground (default: friction 0.8, restitution 0).
    #[serde(with = "tessera_core::settings::off_or")]
    pub ground: Option<Material>,
    /// Height of the ground plane, metres (default 0).
    pub ground_height: f32,
    /// rapier's length unit, metres, above 0 (default `None`, written `"off"`: the
    /// tessellation's mean cell size). Contact
    /// margins and sleep thresholds scale with it; the default of rapier (1 m) makes them as
    /// large as a cell.
    #[serde(with = "tessera_core::settings::off_or")]
    pub length_unit: Option<f32>,
    /// Speed cap of any body, metres per second, above 0 (default 100).
    pub max_speed: f32,
    /// Fastest speed at which contacts push overlapping bodies apart, metres per second
    /// (above 0; default `None`, written `"off"`: rapier's own, 3 length units per second,
    /// 0.15 m/s for 5 cm cells).
    /// That is slow under a pile: CVT cells pressed into the ground by the cells above them
    /// stayed a whole cell below it, where 1 m/s pushes them back out within a second
    /// (`tests/dense_hulls.rs`); the ground itself no longer depends on it, since the world
    /// lifts released cells out of it after every step ([`crate::ground`]). Faster correction
    /// keeps some released cells from coming to rest on soft-recalled (0.5 Hz) attached cells,
    /// hence not the default.
    #[serde(with = "tessera_core::settings::off_or")]
    pub max_correction_speed: Option<f32>,
    /// rapier's CCD substeps, 0 to 64 (default 0: off). Projectiles never tunnel either way:
    /// they always get a soft-CCD prediction distance of the length they travel in a step. With 1 or more,
    /// projectiles also get full (swept) CCD, but rapier then sweeps *every* fast body against
    /// the fixed colliders, fast attached limbs included, which tripled the step time of the
    /// 5000-cell benchmark.
    pub ccd_substeps: usize,
    /// How far, as a fraction of [`SimSettings::length_unit`], two touching colliders may
    /// move against each other before their contacts are computed again (rapier's
    /// `normalized_contact_recycle_distance`; dimensionless, 0 to 1, default 0.15, rapier's own
    /// is 0.05; 0 computes every pair at every step). Between two computations a pair keeps its contact points
    /// on both bodies and its normal, and the solver measures the separation at the current
    /// poses; pairs without contact are recomputed once they may have closed the contact
    /// prediction gap, so no new contact is missed. A pile is where this pays: on the
    /// benchmark's 5000-cell pile, 0.15 made the step about 30% cheaper than 0.05 (52 against
    /// 74 ms in one set, CPU 105 against 141 ms per step), with the colliders overlapping less
    /// (0.4 mm median, 5.5 mm at the 99th percentile, against 1.8 and 7.2); 0.2 and beyond
    /// failed `tests/energy.rs` (its released cells were still moving after a minute).
    pub contact_reuse: f32,
    /// Whether released cells at rest may sleep (default true; sleeping bodies cost nothing).
    pub sleeping: bool,
    /// Whether cells feel gyroscopic forces when spinning (default true).
    pub gyroscopic: bool,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            step_hz: 60.0,
            substeps: 4,
            gravity: Vec3::new(0.0, -9.81, 0.0),
            threads: 0,
            density: 1000.0,
            shrink: 0.95,
            collider_vertices: 0,
            degenerate_volume: 1e-6,
            recall: RecallSettings::default(),
            collisions: CollisionSettings::default(),
            cell_material: Material::default(),
            ground: Some(Material::new(0.8, 0.0)),
            ground_height: 0.0,
            length_unit: None,
            max_speed: 100.0,
            max_correction_speed: None,
            ccd_substeps: 0,
            contact_reuse: 0.15,
            sleeping: true,
            gyroscopic: true,
        }
    }
}

fn check(
    ok: bool,
    name: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> Result<(), SimError> {
    if ok { Ok(()) } else { Err(SimError::BadSetting { name, value: value.to_string(), expected }) }
}

/// Slowest simulation rate accepted, steps per second.
pub const MIN_STEP_HZ: f64 = 30.0;
/// Fastest simulation rate accepted, steps per second.
pub const MAX_STEP_HZ: f64 = 1000.0;

/// Stiffest recall, hertz ([`RecallSettings::stiffness_hz`]): the verified range ends there,
/// and a stiffer spring only follows the capture more rigidly than its own noise.
pub const MAX_STIFFNESS_HZ: f64 = 1000.0;

/// Largest recall damping ratio ([`RecallSettings::damping_ratio`]): ten times critical
/// damping already holds a cell on its acquired path like glue.
pub const MAX_DAMPING_RATIO: f64 = 10.0;

impl SimSettings {
    /// Checks every field against its range.
    ///
    /// # Errors
    /// [`SimError::BadSetting`] naming the first bad field by its key in the serde form
    /// (`recall.stiffness_hz`, `ground.friction`).
    pub fn validate(&self) -> Result<(), SimError> {
        check(
            (MIN_STEP_HZ..=MAX_STEP_HZ).contains(&self.step_hz),
            "step_hz",
            self.step_hz,
            "30 to 1000 steps per second",
        )?;
        check((1..=64).contains(&self.substeps), "substeps", self.substeps, "1 to 64")?;
        check(self.gravity.is_finite(), "gravity", self.gravity, "finite")?;
        check(self.threads <= 1024, "threads", self.threads, "0 (all cores) to 1024")?;
        check(self.density.is_finite() && self.density > 0.0, "density", self.density, "positive")?;
        check(
            self.shrink.is_finite() && self.shrink > 0.0 && self.shrink <= 1.0,
            "shrink",
            self.shrink,
            "in (0, 1]",
        )?;
        check(
            self.degenerate_volume.is_finite() && self.degenerate_volume >= 0.0,
            "degenerate_volume",
            self.degenerate_volume,
            "zero or positive",
        )?;
        let r = &self.recall;
        check(
            (0.0..=MAX_STIFFNESS_HZ).contains(&r.stiffness_hz),
            "recall.stiffness_hz",
            r.stiffness_hz,
            "0 to 1000 Hz",
        )?;
        check(
            (0.0..=MAX_DAMPING_RATIO).contains(&r.damping_ratio),
            "recall.damping_ratio",
            r.damping_ratio,
            "0 to 10",
        )?;
        let materials = [
            ("cell_material.friction", "cell_material.restitution", Some(self.cell_material)),
            ("ground.friction", "ground.restitution", self.ground),
        ];
        for (friction, restitution, m) in materials {
            if let Some(m) = m {
                check(m.friction.is_finite() && m.friction >= 0.0, friction, m.friction, ">= 0")?;
                check(
                    m.restitution.is_finite() && m.restitution >= 0.0,
                    restitution,
                    m.restitution,
                    ">= 0",
                )?;
            }
        }
        check(self.ground_height.is_finite(), "ground_height", self.ground_height, "finite")?;
        if let Some(l) = self.length_unit {
            check(l.is_finite() && l > 0.0, "length_unit", l, "positive")?;
        }
        check(
            self.max_speed.is_finite() && self.max_speed > 0.0,
            "max_speed",
            self.max_speed,
            "positive",
        )?;
        if let Some(v) = self.max_correction_speed {
            check(v.is_finite() && v > 0.0, "max_correction_speed", v, "positive")?;
        }
        check(self.ccd_substeps <= 64, "ccd_substeps", self.ccd_substeps, "0 to 64")?;
        check(
            self.contact_reuse.is_finite() && (0.0..=1.0).contains(&self.contact_reuse),
            "contact_reuse",
            self.contact_reuse,
            "0 to 1",
        )?;
        Ok(())
    }

    /// The step length, seconds.
    pub fn dt(&self) -> f64 {
        1.0 / self.step_hz
    }
}

impl Walk for SimSettings {
    /// The slider ranges are those a panel needs, narrower than what [`SimSettings::validate`]
    /// accepts.
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        v.number("step_hz", &mut self.step_hz, MIN_STEP_HZ..=240.0, "Hz");
        count_of(v, "substeps", &mut self.substeps, 1..=16);
        v.vector("gravity", &mut self.gravity, -20.0..=20.0);
        count_of(v, "threads", &mut self.threads, 0..=16);
        v.number("density", &mut self.density, 10.0..=10_000.0, "kg/m³");
        v.number("shrink", &mut self.shrink, 0.5..=1.0, "");
        count_of(v, "collider_vertices", &mut self.collider_vertices, 0..=128);
        v.number("degenerate_volume", &mut self.degenerate_volume, 0.0..=1e-3, "");
        table(v, "recall", &mut self.recall);
        table(v, "collisions", &mut self.collisions);
        table(v, "cell_material", &mut self.cell_material);
        let mut on = self.ground.is_some();
        v.toggle("ground", &mut on);
        // Turned on, the ground starts as the default one.
        let mut ground = self.ground.unwrap_or(Material::new(0.8, 0.0));
        if on {
            table(v, "ground", &mut ground);
        }
        self.ground = on.then_some(ground);
        number_f32(v, "ground_height", &mut self.ground_height, -1.0..=1.0, "m");
        optional_f32(v, "length_unit", &mut self.length_unit, 0.05, 0.005..=1.0, "m");
        number_f32(v, "max_speed", &mut self.max_speed, 1.0..=1000.0, "m/s");
        optional_f32(
            v,
            "max_correction_speed",
            &mut self.max_correction_speed,
            1.0,
            0.05..=10.0,
            "m/s",
        );
        count_of(v, "ccd_substeps", &mut self.ccd_substeps, 0..=8);
        number_f32(v, "contact_reuse", &mut self.contact_reuse, 0.0..=0.5, "");
        v.switch("sleeping", &mut self.sleeping);
        v.switch("gyroscopic", &mut self.gyroscopic);
    }
}
