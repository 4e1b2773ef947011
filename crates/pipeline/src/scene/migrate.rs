//! Keys of the scene format from before the stage crates' settings types became the scene's
//! own (scene files written until December 2026): each is an error that names its
//! replacement, found before deserialisation so that the message says what to write instead of
//! "unknown field".

use super::{Seg, key};

/// Keys of a table that moved: `(old key, replacement)`. The replacement is the full dotted
/// path of what to write instead (or a sentence when there is no one-to-one replacement).
const MOVED: &[(&str, &[(&str, &str)])] = &[
    (
        "cvt",
        &[
            ("iterations", "cvt.optimizer.iterations"),
            ("template_iterations", "tracking.template_iterations"),
            ("template_frame", "tracking.template_frame"),
        ],
    ),
    (
        "tracking",
        &[
            ("patches", "tracking.template.patches"),
            (
                "surface_points",
                "tracking.template.surface_points and tracking.observe.surface_points",
            ),
            ("em_iterations", "tracking.fit.em_iterations"),
            ("rigidity_weight", "tracking.fit.rigidity_weight"),
            ("window", "tracking.fit.window"),
            ("seed", "tracking.template.seed and tracking.observe.seed"),
        ],
    ),
    (
        "simulation",
        &[
            ("ground_friction", "simulation.ground.friction"),
            ("cell_friction", "simulation.cell_material.friction"),
            ("cell_restitution", "simulation.cell_material.restitution"),
            ("record_every", "run.record_every"),
            ("extra_time", "run.extra_time"),
        ],
    ),
];

/// Effect keys that moved, for every effect: `(old key, replacement)`.
const MOVED_IN_EFFECTS: &[(&str, &str)] = &[("cells_at_time", "cells.at_time")];

/// Distortion keys that moved into its `field` table.
const DISTORTION_FIELD_KEYS: &[(&str, &str)] = &[
    ("origin", "field.origin (twist) or field.center (inflate)"),
    ("axis", "field.axis"),
    ("rate", "field.rate"),
    ("direction", "field.direction"),
    ("amplitude", "field.amplitude"),
    ("wavelength", "field.wavelength"),
    ("wave_speed", "field.speed"),
    ("factor", "field.factor (relative growth: 0.2 = 20% farther)"),
];

/// The first key of `doc` that belongs to the old scene format, with a message naming what
/// replaces it.
pub(super) fn old_key(doc: &toml::Table) -> Option<(Vec<Seg>, String)> {
    for (table, keys) in MOVED {
        let Some(t) = doc.get(*table).and_then(|v| v.as_table()) else { continue };
        for (old, new) in *keys {
            if t.contains_key(*old) {
                return Some((
                    vec![key(table), key(old)],
                    format!("`{table}.{old}` is now `{new}`"),
                ));
            }
        }
    }
    if let Some(ground) = doc.get("simulation").and_then(|s| s.get("ground"))
        && ground.is_bool()
    {
        return Some((
            vec![key("simulation"), key("ground")],
            "`simulation.ground` is now a table, `ground = { friction = 0.8, restitution = 0.0 }`, \
             or \"off\" for no ground"
                .into(),
        ));
    }
    let effects = doc.get("effects").and_then(|e| e.as_array())?;
    for (i, effect) in effects.iter().enumerate() {
        let Some(t) = effect.as_table() else { continue };
        let at = |k: &str| vec![key("effects"), Seg::Index(i), key(k)];
        for (old, new) in MOVED_IN_EFFECTS {
            if t.contains_key(*old) {
                return Some((at(old), format!("`{old}` is now `{new}`")));
            }
        }
        for region_key in ["cells", "source"] {
            if let Some(r) = t.get(region_key).and_then(|v| v.as_table())
                && r.contains_key("kind")
            {
                return Some((
                    at(region_key),
                    format!(
                        "a selection is now `{region_key} = {{ region = {{ kind = ... }}, \
                         at_time = ... }}`: move the region into `{region_key}.region`"
                    ),
                ));
            }
        }
        let kind = t.get("kind").and_then(|k| k.as_str()).unwrap_or("");
        if kind == "rupture" {
            if t.get("glue").is_some_and(|g| g.is_bool()) {
                return Some((at("glue"), "`glue = true` is now `glue.enabled = true`".into()));
            }
            for k in ["recall_threshold", "contact_threshold"] {
                let zero = t
                    .get(k)
                    .is_some_and(|v| v.as_float() == Some(0.0) || v.as_integer() == Some(0));
                if zero {
                    return Some((
                        at(k),
                        format!("0 no longer turns `{k}` off: write `{k} = \"off\"`"),
                    ));
                }
            }
        }
        if kind == "distortion" {
            if t.get("field").is_some_and(|f| f.is_str()) {
                return Some((
                    at("field"),
                    "`field` is now a table: `field = { kind = \"twist\", origin = [..], axis = \
                     [..], rate = .. }` (or kind \"wave\" or \"inflate\")"
                        .into(),
                ));
            }
            for (old, new) in DISTORTION_FIELD_KEYS {
                if t.contains_key(*old) {
                    return Some((at(old), format!("`{old}` is now `{new}`")));
                }
            }
        }
    }
    None
}
