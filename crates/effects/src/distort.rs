//! Volumetric distortion: a procedural displacement field applied to the cells' targets (a
//! twist, a travelling wave, an inflation), so the performance plays on, bent.
//!
//! Each cell's target (the acquired pose, or what the effects before this one set) is moved by
//! a rigid transform that the field gives at the cell's centroid. In the rest frame (default)
//! the field is evaluated on the template and rides with the body: a twist about the body's
//! own vertical axis stays a twist of the body as it runs. In the world frame it is fixed in
//! space: a wave the performer runs through.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use tessera_core::RigidPose;
use tessera_core::settings::{SettingVisitor, Walk, choice_of, number_f32, table};
use tessera_sim::SimWorld;

use crate::error::{check, check_nonneg, check_time};
use crate::{Effect, EffectContext, EffectError, Selection};

/// The displacement field.
///
/// Its serde form is the distortion's `field` table, tagged by `kind`:
/// `{ kind = "twist", origin, axis, rate }`, `{ kind = "wave", direction, amplitude,
/// wavelength, speed }` or `{ kind = "inflate", center, factor }`. A missing field takes the
/// value of [`DistortionField::twist_default`], [`DistortionField::wave_default`] or
/// [`DistortionField::inflate_default`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistortionField {
    /// Cells turn about the line through `origin` along `axis` by `rate` radians per metre of
    /// height along the axis (measured from `origin`), turning with it.
    Twist {
        /// A point of the axis, metres (default the origin).
        #[serde(default = "defaults::twist_origin")]
        origin: Vec3,
        /// The axis direction (any length but zero; default `[0, 1, 0]`).
        #[serde(default = "defaults::twist_axis")]
        axis: Vec3,
        /// Twist, radians per metre, finite (default 1).
        #[serde(default = "defaults::twist_rate")]
        rate: f32,
    },
    /// Cells are displaced by `amplitude * sin(2 pi (x . direction - speed t) / wavelength)`.
    Wave {
        /// Direction the wave travels (any length but zero; default `[1, 0, 0]`).
        #[serde(default = "defaults::wave_direction")]
        direction: Vec3,
        /// Displacement at the crest, metres (a vector: across the direction for a shear
        /// wave, along it for a compression wave; default `[0, 0.05, 0]`).
        #[serde(default = "defaults::wave_amplitude")]
        amplitude: Vec3,
        /// Wavelength, metres, `> 0` (default 0.5).
        #[serde(default = "defaults::wave_wavelength")]
        wavelength: f32,
        /// Speed of the crests, metres per second (0: a standing sine; default 1).
        #[serde(default = "defaults::wave_speed")]
        speed: f32,
    },
    /// Each cell moves away from `center` by `factor` times its distance to it, so distances
    /// to the centre grow by the fraction `factor`: gaps open between the cells (negative
    /// factors pull them together, overlapping; -1 collapses them onto the centre).
    Inflate {
        /// The centre, metres (default the origin).
        #[serde(default = "defaults::inflate_center")]
        center: Vec3,
        /// Relative growth of the distances to the centre, dimensionless, finite (default 0.2:
        /// 20% farther; 1 doubles them).
        #[serde(default = "defaults::inflate_factor")]
        factor: f32,
    },
}

/// The defaults of the fields of each [`DistortionField`] kind, in one place: serde, the
/// `*_default` constructors and the walk (which puts a kind's default in place when the user
/// picks it) all read them.
mod defaults {
    use glam::Vec3;

    pub(super) fn twist_origin() -> Vec3 {
        Vec3::ZERO
    }
    pub(super) fn twist_axis() -> Vec3 {
        Vec3::Y
    }
    pub(super) fn twist_rate() -> f32 {
        1.0
    }
    pub(super) fn wave_direction() -> Vec3 {
        Vec3::X
    }
    pub(super) fn wave_amplitude() -> Vec3 {
        Vec3::new(0.0, 0.05, 0.0)
    }
    pub(super) fn wave_wavelength() -> f32 {
        0.5
    }
    pub(super) fn wave_speed() -> f32 {
        1.0
    }
    pub(super) fn inflate_center() -> Vec3 {
        Vec3::ZERO
    }
    pub(super) fn inflate_factor() -> f32 {
        0.2
    }
}

impl DistortionField {
    /// The serde names of the kinds, in the order the walk's `kind` choice offers them.
    pub const KINDS: [&'static str; 3] = ["twist", "wave", "inflate"];

    /// A twist about the vertical axis through the origin, 1 radian per metre.
    pub fn twist_default() -> Self {
        DistortionField::Twist {
            origin: defaults::twist_origin(),
            axis: defaults::twist_axis(),
            rate: defaults::twist_rate(),
        }
    }

    /// A shear wave travelling along +X, 5 cm up at the crests, 0.5 m long, 1 m/s.
    pub fn wave_default() -> Self {
        DistortionField::Wave {
            direction: defaults::wave_direction(),
            amplitude: defaults::wave_amplitude(),
            wavelength: defaults::wave_wavelength(),
            speed: defaults::wave_speed(),
        }
    }

    /// An inflation about the origin, distances 20% longer.
    pub fn inflate_default() -> Self {
        DistortionField::Inflate {
            center: defaults::inflate_center(),
            factor: defaults::inflate_factor(),
        }
    }

    /// This field's kind, as in [`DistortionField::KINDS`] and its serde form.
    pub fn kind(&self) -> &'static str {
        match self {
            DistortionField::Twist { .. } => "twist",
            DistortionField::Wave { .. } => "wave",
            DistortionField::Inflate { .. } => "inflate",
        }
    }

    /// The default field of the kind `kind` (`None` for a name not in
    /// [`DistortionField::KINDS`]).
    pub fn default_of(kind: &str) -> Option<Self> {
        match kind {
            "twist" => Some(DistortionField::twist_default()),
            "wave" => Some(DistortionField::wave_default()),
            "inflate" => Some(DistortionField::inflate_default()),
            _ => None,
        }
    }

    /// Checks the field's parameters; errors name them as `field.KEY`.
    pub fn validate(&self, effect: &'static str) -> Result<(), EffectError> {
        let vector = |ok: bool, name: &'static str, v: Vec3, expected: &'static str| {
            check(ok, effect, name, v, expected)
        };
        let direction = |name: &'static str, v: Vec3| {
            vector(v.is_finite() && v.length_squared() > 0.0, name, v, "a non-zero direction")
        };
        match *self {
            DistortionField::Twist { origin, axis, rate } => {
                vector(origin.is_finite(), "field.origin", origin, "finite, metres")?;
                direction("field.axis", axis)?;
                check(rate.is_finite(), effect, "field.rate", rate, "finite, radians per metre")
            }
            DistortionField::Wave { direction: d, amplitude, wavelength, speed } => {
                direction("field.direction", d)?;
                vector(amplitude.is_finite(), "field.amplitude", amplitude, "finite, metres")?;
                check(
                    wavelength.is_finite() && wavelength > 0.0,
                    effect,
                    "field.wavelength",
                    wavelength,
                    "positive and finite, metres",
                )?;
                check(speed.is_finite(), effect, "field.speed", speed, "finite, metres per second")
            }
            DistortionField::Inflate { center, factor } => {
                vector(center.is_finite(), "field.center", center, "finite, metres")?;
                check(factor.is_finite(), effect, "field.factor", factor, "finite")
            }
        }
    }
}

impl Default for DistortionField {
    /// [`DistortionField::twist_default`].
    fn default() -> Self {
        DistortionField::twist_default()
    }
}

/// The kind as a choice over [`DistortionField::KINDS`] (picking another kind puts that kind's
/// default in place), then the kind's fields.
impl Walk for DistortionField {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        let before = DistortionField::KINDS.iter().position(|&k| k == self.kind()).unwrap_or(0);
        let mut kind = before;
        v.choice("kind", &mut kind, &DistortionField::KINDS);
        if kind != before
            && let Some(f) = DistortionField::KINDS.get(kind).and_then(|k| Self::default_of(k))
        {
            *self = f;
        }
        match self {
            DistortionField::Twist { origin, axis, rate } => {
                v.vector("origin", origin, -2.0..=2.0);
                v.vector("axis", axis, -1.0..=1.0);
                number_f32(v, "rate", rate, -10.0..=10.0, "rad/m");
            }
            DistortionField::Wave { direction, amplitude, wavelength, speed } => {
                v.vector("direction", direction, -1.0..=1.0);
                v.vector("amplitude", amplitude, -0.5..=0.5);
                number_f32(v, "wavelength", wavelength, 0.05..=3.0, "m");
                number_f32(v, "speed", speed, -5.0..=5.0, "m/s");
            }
            DistortionField::Inflate { center, factor } => {
                v.vector("center", center, -2.0..=2.0);
                number_f32(v, "factor", factor, -0.5..=2.0, "");
            }
        }
    }
}

/// Where the field is evaluated (serde: `"rest"`, `"world"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistortionSpace {
    /// On the template, riding with the body (default).
    #[default]
    Rest,
    /// Fixed in the world.
    World,
}

/// Settings of [`Distortion`]. The serde form is the scene file's `kind = "distortion"` table;
/// missing keys keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistortionSettings {
    /// The field, the `field` table (default a twist of 1 rad/m about +Y through the origin).
    pub field: DistortionField,
    /// Where it is evaluated (default the rest frame).
    pub space: DistortionSpace,
    /// Multiplies the field, dimensionless, finite (default 1; negative reverses it).
    pub strength: f32,
    /// When it starts, seconds (default 0).
    pub start_time: f64,
    /// It grows from nothing to full strength over this, seconds, `>= 0` (default 0.5; 0 =
    /// at once).
    pub ramp: f64,
    /// The cells distorted (default all, in the rest frame).
    pub cells: Selection,
}

impl Default for DistortionSettings {
    fn default() -> Self {
        DistortionSettings {
            field: DistortionField::default(),
            space: DistortionSpace::Rest,
            strength: 1.0,
            start_time: 0.0,
            ramp: 0.5,
            cells: Selection::default(),
        }
    }
}

impl DistortionSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), EffectError> {
        check(self.strength.is_finite(), "distortion", "strength", self.strength, "finite")?;
        check_time("distortion", "start_time", self.start_time)?;
        check_nonneg("distortion", "ramp", self.ramp, false)?;
        self.field.validate("distortion")?;
        self.cells.validate_in("distortion", "cells")
    }

    /// The field's weight at time `t` (strength times the ramp).
    pub fn weight_at(&self, t: f64) -> f32 {
        if t < self.start_time {
            return 0.0;
        }
        let ramp = if self.ramp > 0.0 { ((t - self.start_time) / self.ramp).min(1.0) } else { 1.0 };
        self.strength * ramp as f32
    }

    /// The rigid motion the field gives a cell whose centroid is at `p` at time `t`, with
    /// weight `w`: it maps the point `p` to its displaced position.
    pub fn motion(&self, p: Vec3, t: f64, w: f32) -> RigidPose {
        match self.field {
            DistortionField::Twist { origin, axis, rate } => {
                let a = axis.normalize();
                let angle = rate * w * (p - origin).dot(a);
                let q = Quat::from_axis_angle(a, angle);
                RigidPose::new(origin - q * origin, q)
            }
            DistortionField::Wave { direction, amplitude, wavelength, speed } => {
                let d = direction.normalize();
                let phase = std::f64::consts::TAU * (f64::from(p.dot(d)) - f64::from(speed) * t)
                    / f64::from(wavelength);
                RigidPose::from_translation(amplitude * (w * phase.sin() as f32))
            }
            DistortionField::Inflate { center, factor } => {
                RigidPose::from_translation((p - center) * (factor * w))
            }
        }
    }
}

impl Walk for DistortionSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        table(v, "field", &mut self.field);
        choice_of(
            v,
            "space",
            &mut self.space,
            &[("rest", DistortionSpace::Rest), ("world", DistortionSpace::World)],
        );
        number_f32(v, "strength", &mut self.strength, -5.0..=5.0, "");
        v.number("start_time", &mut self.start_time, 0.0..=5.0, "s");
        v.number("ramp", &mut self.ramp, 0.0..=5.0, "s");
        table(v, "cells", &mut self.cells);
    }
}

/// Moves the targets of the selected cells by a displacement field; see [`DistortionSettings`].
#[derive(Debug, Clone)]
pub struct Distortion {
    settings: DistortionSettings,
    cells: Vec<u32>,
}

impl Distortion {
    /// The effect, with its settings checked.
    pub fn new(settings: DistortionSettings) -> Result<Self, EffectError> {
        settings.validate()?;
        Ok(Distortion { settings, cells: Vec::new() })
    }

    /// The settings.
    pub fn settings(&self) -> &DistortionSettings {
        &self.settings
    }
}

impl Effect for Distortion {
    fn name(&self) -> &str {
        "distortion"
    }

    fn begin(&mut self, ctx: &EffectContext<'_>, world: &mut SimWorld) -> Result<(), EffectError> {
        let mask = self.settings.cells.mask("distortion", ctx.tessellation, Some(world))?;
        self.cells = (0..mask.len() as u32).filter(|&c| mask[c as usize]).collect();
        Ok(())
    }

    fn before_step(
        &mut self,
        ctx: &EffectContext<'_>,
        world: &mut SimWorld,
    ) -> Result<(), EffectError> {
        let t = ctx.next_time;
        let w = self.settings.weight_at(t);
        if w == 0.0 {
            return Ok(());
        }
        let tess = ctx.tessellation;
        let mut targets = Vec::with_capacity(self.cells.len());
        for &c in &self.cells {
            let c = c as usize;
            let base = match world.controls().target[c] {
                Some(p) => p,
                None => world.acquired_pose(c, t)?,
            };
            let rest = tess.centroids[c].as_vec3();
            let moved = match self.settings.space {
                DistortionSpace::Rest => base.compose(&self.settings.motion(rest, t, w)),
                DistortionSpace::World => {
                    self.settings.motion(base.transform_point(rest), t, w).compose(&base)
                }
            };
            targets.push(moved);
        }
        let controls = world.controls_mut();
        for (&c, p) in self.cells.iter().zip(targets) {
            controls.target[c as usize] = Some(p);
        }
        Ok(())
    }
}
