//! The viewer's settings file, from the stage crates' own descriptions of their settings.
//!
//! The panels draw a widget per field by walking each settings type
//! ([`tessera_core::settings::Walk`], implemented next to the type in `tessera-sim` and
//! `tessera-effects`), and the settings file is the serde form of the same types, so a panel,
//! this file, a pipeline scene file and the library cannot disagree.
//!
//! The settings file ([`LiveSettings`] as TOML, [`settings_to_toml`] / [`settings_from_toml`])
//! has `record_every` and `extra_time`, a `[sim]` table (a [`SimSettings`]) and one
//! `[effects.NAME]` table per effect with `enabled` and the effect's own keys (its
//! [`EffectSettings`] variant, `kind` being the table's name); keys left out keep their
//! defaults, unknown keys are errors.
//!
//! ```
//! use tessera_viewer::live::LiveSettings;
//! use tessera_viewer::settings::{settings_from_toml, settings_to_toml};
//!
//! let mut settings = LiveSettings::default();
//! settings.effect_mut("erosion").unwrap().enabled = true;
//! let text = settings_to_toml(&settings);
//! assert!(text.contains("[effects.erosion]"));
//! assert_eq!(settings_from_toml(&text, std::path::Path::new("x.toml"))?, settings);
//! # Ok::<(), tessera_viewer::ViewerError>(())
//! ```

use std::path::Path;

use serde::de::DeserializeOwned;
use tessera_effects::EffectSettings;
use tessera_sim::SimSettings;

use crate::ViewerError;
use crate::live::LiveSettings;

/// The settings file as TOML text: `record_every`, `extra_time`, a `[sim]` table and one
/// `[effects.NAME]` table per effect.
pub fn settings_to_toml(settings: &LiveSettings) -> String {
    toml::Table::to_string(&settings_table(settings))
}

/// The settings as a TOML table (see [`settings_to_toml`]).
pub fn settings_table(settings: &LiveSettings) -> toml::Table {
    let mut root = toml::Table::new();
    root.insert("record_every".into(), toml::Value::Integer(i64::from(settings.record_every)));
    root.insert("extra_time".into(), toml::Value::Float(settings.extra_time));
    // Settings types always have a TOML form (their tests round-trip them); an empty table
    // would only stand for a type that lost it.
    let table_of = |v: Result<toml::Value, toml::ser::Error>| match v {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    };
    root.insert("sim".into(), toml::Value::Table(table_of(toml::Value::try_from(&settings.sim))));
    let mut effects = toml::Table::new();
    for slot in &settings.effects {
        let mut t = table_of(toml::Value::try_from(&slot.settings));
        t.remove("kind");
        t.insert("enabled".into(), toml::Value::Boolean(slot.enabled));
        effects.insert(slot.settings.name().into(), toml::Value::Table(t));
    }
    root.insert("effects".into(), toml::Value::Table(effects));
    root
}

/// Reads one table as `T`; an error names the key at fault (found as the scene file's are,
/// [`tessera_pipeline::scene::failing_key`]).
fn read_section<T: DeserializeOwned>(
    table: &toml::Table,
    section: &str,
    path: &Path,
) -> Result<T, ViewerError> {
    let read = |t: &toml::Table| T::deserialize(toml::Value::Table(t.clone()));
    read(table).map_err(|whole| {
        let fails = |t: &toml::Table| read(t).err().map(|e| e.to_string());
        let reason = match tessera_pipeline::scene::failing_key(table, &fails) {
            Some((key, message)) => format!("[{section}] `{key}`: {message}"),
            None => format!("[{section}]: {whole}"),
        };
        ViewerError::Scene { path: path.into(), reason }
    })
}

/// Reads settings written by [`settings_to_toml`] (keys left out keep their defaults).
///
/// # Errors
/// [`ViewerError::Scene`] naming `path` for bad TOML, a value of the wrong type, an unknown
/// effect or key.
pub fn settings_from_toml(text: &str, path: &Path) -> Result<LiveSettings, ViewerError> {
    let root: toml::Table = text.parse().map_err(|e: toml::de::Error| ViewerError::Scene {
        path: path.into(),
        reason: e.to_string(),
    })?;
    settings_from_table(&root, path)
}

/// Reads settings from a parsed table (see [`settings_from_toml`]); keys other than
/// `record_every`, `extra_time`, `sim` and `effects` are left to the caller.
///
/// # Errors
/// As [`settings_from_toml`].
pub fn settings_from_table(root: &toml::Table, path: &Path) -> Result<LiveSettings, ViewerError> {
    let mut settings = LiveSettings::default();
    let bad = |reason: String| ViewerError::Scene { path: path.into(), reason };
    if let Some(v) = root.get("record_every") {
        settings.record_every = v
            .as_integer()
            .and_then(|i| u32::try_from(i).ok())
            .filter(|&i| i >= 1)
            .ok_or_else(|| bad(format!("record_every = {v}: expected a whole number >= 1")))?;
    }
    if let Some(v) = root.get("extra_time") {
        settings.extra_time = v
            .as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .filter(|t| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| bad(format!("extra_time = {v}: expected seconds >= 0")))?;
    }
    if let Some(v) = root.get("sim") {
        let t = v.as_table().ok_or_else(|| bad("sim must be a table".into()))?;
        // The viewer keeps its own thread count unless the file gives one.
        let threads = settings.sim.threads;
        let mut sim: SimSettings = read_section(t, "sim", path)?;
        if !t.contains_key("threads") {
            sim.threads = threads;
        }
        settings.sim = sim;
    }
    if let Some(v) = root.get("effects") {
        let t = v.as_table().ok_or_else(|| bad("effects must be a table".into()))?;
        for (name, value) in t {
            let slot = settings.effect_mut(name).ok_or_else(|| {
                bad(format!(
                    "unknown effect `{name}` (known: rupture, heat, erosion, persistence, morph, \
                     gravity_pull, distortion, reassembly)"
                ))
            })?;
            let mut table = value
                .as_table()
                .cloned()
                .ok_or_else(|| bad(format!("effects.{name} must be a table")))?;
            if let Some(e) = table.remove("enabled") {
                slot.enabled =
                    e.as_bool().ok_or_else(|| bad(format!("effects.{name}.enabled = {e}")))?;
            }
            if table.contains_key("kind") {
                return Err(bad(format!(
                    "effects.{name}: `kind` is the table's name, leave it out"
                )));
            }
            table.insert("kind".into(), toml::Value::String(name.clone()));
            slot.settings =
                read_section::<EffectSettings>(&table, &format!("effects.{name}"), path)?;
        }
    }
    Ok(settings)
}

/// Writes `settings` to `path` as TOML.
///
/// # Errors
/// [`ViewerError::Write`] when the file cannot be written.
pub fn save_settings(settings: &LiveSettings, path: &Path) -> Result<(), ViewerError> {
    std::fs::write(path, settings_to_toml(settings))
        .map_err(|source| ViewerError::Write { path: path.into(), source })
}

#[cfg(test)]
mod tests {
    use tessera_core::glam::Vec3;
    use tessera_core::settings::{KeyList, Walk};
    use tessera_effects::{DistortionField, ErosionSettings, Region, Selection};
    use tessera_test_support::{toml_keys, walk_keys};

    use super::*;

    #[test]
    fn the_panels_cover_every_field_of_the_settings_file() {
        let mut settings = LiveSettings::default();
        let table = |v: toml::Value| v.as_table().cloned().unwrap_or_default();
        let file = toml_keys(&table(toml::Value::try_from(&settings.sim).unwrap()));
        assert_eq!(walk_keys(&mut settings.sim), file, "sim");
        for slot in &mut settings.effects {
            let mut file = toml_keys(&table(toml::Value::try_from(&slot.settings).unwrap()));
            file.remove("kind");
            let walked = walk_keys(&mut slot.settings);
            assert!(walked.len() >= 3, "{} shows {} fields", slot.settings.name(), walked.len());
            assert_eq!(walked, file, "{}", slot.settings.name());
        }
    }

    #[test]
    fn every_effect_survives_a_round_trip() {
        let mut settings = LiveSettings::default();
        for slot in &mut settings.effects {
            slot.enabled = true;
        }
        // Non-default values of every kind, and variants with fields of their own.
        if let Some(EffectSettings::Erosion(e)) =
            settings.effect_mut("erosion").map(|s| &mut s.settings)
        {
            *e = ErosionSettings {
                speed: 0.37,
                reverse: true,
                seed: 9,
                cells: Selection::rest(Region::Depth { min: 0.01, max: 0.2 }),
                ..ErosionSettings::default()
            };
        }
        if let Some(EffectSettings::Distortion(d)) =
            settings.effect_mut("distortion").map(|s| &mut s.settings)
        {
            d.field = DistortionField::Inflate { center: Vec3::new(0.5, 1.0, -0.25), factor: 0.75 };
        }
        settings.sim.recall.stiffness_hz = 4.5;
        settings.sim.ground = None;
        settings.record_every = 3;
        let text = settings_to_toml(&settings);
        let back = settings_from_toml(&text, Path::new("t.toml")).unwrap();
        assert_eq!(back, settings, "{text}");
        // The walk of every effect edits nothing by itself.
        for slot in &mut settings.effects {
            let before = slot.settings.clone();
            slot.settings.walk(&mut KeyList::default());
            assert_eq!(slot.settings, before);
        }
    }

    #[test]
    fn bad_files_name_the_key() {
        let path = Path::new("scene.toml");
        let err = settings_from_toml("[effects.erosion]\nspeed = \"fast\"\n", path).unwrap_err();
        assert!(err.to_string().contains("speed"), "{err}");
        let err = settings_from_toml("[effects.erosion]\nsped = 0.2\n", path).unwrap_err();
        assert!(err.to_string().contains("sped"), "{err}");
        let err = settings_from_toml("[effects.lava]\nenabled = true\n", path).unwrap_err();
        assert!(err.to_string().contains("lava"), "{err}");
        let err = settings_from_toml("record_every = 0\n", path).unwrap_err();
        assert!(err.to_string().contains("record_every"), "{err}");
        let err = settings_from_toml("[sim.recall]\nstiffness_hz = true\n", path).unwrap_err();
        assert!(err.to_string().contains("stiffness_hz"), "{err}");
        let ok =
            settings_from_toml("[effects.erosion]\nenabled = true\nspeed = 0.5\n", path).unwrap();
        let slot = ok.effect("erosion").unwrap();
        assert!(slot.enabled);
        assert!(matches!(&slot.settings, EffectSettings::Erosion(e) if e.speed == 0.5));
    }
}
