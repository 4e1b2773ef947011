//! Effects described as plain data, for scene files: one enum over every effect's settings,
//! and the stack built from a list of them.

use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk};
use tessera_core::{CellTracks, Tessellation};

use crate::{
    Distortion, DistortionSettings, Effect, EffectError, EffectStack, Erosion, ErosionSettings,
    GravityPull, GravityPullSettings, HeatDiffusion, HeatSettings, Morph, MorphSettings,
    PersistenceSettings, Reassembly, ReassemblySettings, Rupture, RuptureSettings, TimePersistence,
};

/// One effect and its settings.
///
/// Its serde form is a table tagged by `kind` (`erosion`, `rupture`, `heat`, `gravity_pull`,
/// `persistence`, `distortion`, `reassembly`, `morph`) with the effect's settings beside it, as
/// a scene file writes it: `[[effects]]`, `kind = "erosion"`, `speed = 0.05`. Missing keys keep
/// their defaults; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EffectSettings {
    /// [`Rupture`].
    Rupture(RuptureSettings),
    /// [`HeatDiffusion`].
    Heat(HeatSettings),
    /// [`Erosion`].
    Erosion(ErosionSettings),
    /// [`TimePersistence`].
    Persistence(PersistenceSettings),
    /// [`Morph`]; needs a target performance when built.
    Morph(MorphSettings),
    /// [`GravityPull`].
    GravityPull(GravityPullSettings),
    /// [`Distortion`].
    Distortion(DistortionSettings),
    /// [`Reassembly`].
    Reassembly(ReassemblySettings),
}

/// The other performance a morph goes to: its tessellation and its tracks.
#[derive(Debug, Clone, Copy)]
pub struct MorphTarget<'a> {
    /// The target's template tessellation.
    pub tessellation: &'a Tessellation,
    /// The target's tracks (same cell count).
    pub tracks: &'a CellTracks,
}

impl EffectSettings {
    /// The effect's name, as its [`Effect::name`].
    pub fn name(&self) -> &'static str {
        match self {
            EffectSettings::Rupture(_) => "rupture",
            EffectSettings::Heat(_) => "heat",
            EffectSettings::Erosion(_) => "erosion",
            EffectSettings::Persistence(_) => "persistence",
            EffectSettings::Morph(_) => "morph",
            EffectSettings::GravityPull(_) => "gravity_pull",
            EffectSettings::Distortion(_) => "distortion",
            EffectSettings::Reassembly(_) => "reassembly",
        }
    }

    /// Builds the effect. A morph needs `morph_target`; without one it is a
    /// [`EffectError::BadSetting`].
    pub fn build(
        &self,
        morph_target: Option<MorphTarget<'_>>,
    ) -> Result<Box<dyn Effect>, EffectError> {
        Ok(match self {
            EffectSettings::Rupture(s) => Box::new(Rupture::new(s.clone())?),
            EffectSettings::Heat(s) => Box::new(HeatDiffusion::new(s.clone())?),
            EffectSettings::Erosion(s) => Box::new(Erosion::new(s.clone())?),
            EffectSettings::Persistence(s) => Box::new(TimePersistence::new(s.clone())?),
            EffectSettings::Morph(s) => {
                let target = morph_target.ok_or(EffectError::BadSetting {
                    effect: "morph",
                    name: "target",
                    value: "none".into(),
                    expected: "a target performance (tessellation and tracks)",
                })?;
                Box::new(Morph::new(s.clone(), target.tessellation, target.tracks)?)
            }
            EffectSettings::GravityPull(s) => Box::new(GravityPull::new(s.clone())?),
            EffectSettings::Distortion(s) => Box::new(Distortion::new(s.clone())?),
            EffectSettings::Reassembly(s) => Box::new(Reassembly::new(s.clone())?),
        })
    }
}

/// The variant's settings (the effect's `kind` is not a setting of the walk: changing it
/// makes another effect).
impl Walk for EffectSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        match self {
            EffectSettings::Rupture(s) => s.walk(v),
            EffectSettings::Heat(s) => s.walk(v),
            EffectSettings::Erosion(s) => s.walk(v),
            EffectSettings::Persistence(s) => s.walk(v),
            EffectSettings::Morph(s) => s.walk(v),
            EffectSettings::GravityPull(s) => s.walk(v),
            EffectSettings::Distortion(s) => s.walk(v),
            EffectSettings::Reassembly(s) => s.walk(v),
        }
    }
}

impl EffectSettings {
    /// Checks the settings of the variant (`validate()` of its settings type).
    pub fn validate(&self) -> Result<(), EffectError> {
        match self {
            EffectSettings::Rupture(s) => s.validate(),
            EffectSettings::Heat(s) => s.validate(),
            EffectSettings::Erosion(s) => s.validate(),
            EffectSettings::Persistence(s) => s.validate(),
            EffectSettings::Morph(s) => s.validate(),
            EffectSettings::GravityPull(s) => s.validate(),
            EffectSettings::Distortion(s) => s.validate(),
            EffectSettings::Reassembly(s) => s.validate(),
        }
    }
}

impl EffectStack {
    /// A stack of the effects described, in order.
    pub fn from_settings(
        effects: &[EffectSettings],
        morph_target: Option<MorphTarget<'_>>,
    ) -> Result<EffectStack, EffectError> {
        let built = effects.iter().map(|e| e.build(morph_target)).collect::<Result<Vec<_>, _>>()?;
        Ok(EffectStack::new(built))
    }
}
