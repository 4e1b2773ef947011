//! One description per setting: the walk that every stage's settings type offers, and the
//! serde helpers their scene-file form shares.
//!
//! Each stage crate owns its settings types. A type documents each field (unit and default),
//! implements `Default`, `validate()` (errors name the field) and serde (the scene file is that
//! serde form), and implements [`Walk`] next to its definition: one call per field, with the
//! field's key as in the serde form, the range a user interface's slider spans and the unit.
//! A panel draws a widget per call, and a test checks that the walk visits every key of the
//! serde form, so a panel, a scene file and the library cannot disagree.
//!
//! Nested tables (`glue`, `cells`, `field`) are entered with [`SettingVisitor::enter`] and
//! left with [`SettingVisitor::leave`]; keys inside are relative to them, so the full key of a
//! field is the dotted path of its tables and its own key, as in the scene file.
//!
//! ```
//! use std::ops::RangeInclusive;
//! use tessera_core::glam::Vec3;
//! use tessera_core::settings::{SettingVisitor, Walk, number_f32};
//!
//! struct Ball { radius: f32 }
//! impl Walk for Ball {
//!     fn walk(&mut self, v: &mut dyn SettingVisitor) {
//!         number_f32(v, "radius", &mut self.radius, 0.01..=1.0, "m");
//!     }
//! }
//!
//! /// Collects the keys it is shown.
//! #[derive(Default)]
//! struct Keys(Vec<String>);
//! impl SettingVisitor for Keys {
//!     fn number(&mut self, name: &str, _: &mut f64, _: RangeInclusive<f64>, _: &str) {
//!         self.0.push(name.into());
//!     }
//!     fn switch(&mut self, name: &str, _: &mut bool) { self.0.push(name.into()); }
//!     fn count(&mut self, name: &str, _: &mut u64, _: RangeInclusive<u64>) { self.0.push(name.into()); }
//!     fn choice(&mut self, name: &str, _: &mut usize, _: &[&str]) { self.0.push(name.into()); }
//!     fn vector(&mut self, name: &str, _: &mut Vec3, _: RangeInclusive<f32>) { self.0.push(name.into()); }
//! }
//!
//! let mut keys = Keys::default();
//! Ball { radius: 0.2 }.walk(&mut keys);
//! assert_eq!(keys.0, ["radius"]);
//! ```

use std::ops::RangeInclusive;

use glam::Vec3;

/// What a walk over settings calls for each field. `name` is the field's key in the serde form
/// (relative to the tables entered); `range` is what a slider spans (values outside it are
/// kept: the settings' own `validate()` checks their limits).
pub trait SettingVisitor {
    /// A real number, in `unit` (empty when dimensionless).
    fn number(&mut self, name: &str, value: &mut f64, range: RangeInclusive<f64>, unit: &str);
    /// A switch.
    fn switch(&mut self, name: &str, value: &mut bool);
    /// A whole number.
    fn count(&mut self, name: &str, value: &mut u64, range: RangeInclusive<u64>);
    /// One of `options` (`value` indexes them), written as the option's name.
    fn choice(&mut self, name: &str, value: &mut usize, options: &[&str]);
    /// A vector: a point in metres or a direction.
    fn vector(&mut self, name: &str, value: &mut Vec3, range: RangeInclusive<f32>);
    /// Whether an optional value is set (`name` is the value's own key: the scene file writes
    /// `"off"` there when it is not). The default implementation shows it as a switch
    /// `NAME_on`.
    fn toggle(&mut self, name: &str, on: &mut bool) {
        self.switch(&format!("{name}_on"), on);
    }
    /// The fields that follow, up to the matching [`SettingVisitor::leave`], are inside the
    /// table `name`.
    fn enter(&mut self, name: &str) {
        let _ = name;
    }
    /// Leaves the table last entered.
    fn leave(&mut self) {}
}

/// A settings type that shows each of its fields to a [`SettingVisitor`].
pub trait Walk {
    /// Visits every field, in the order a panel shows them.
    fn walk(&mut self, v: &mut dyn SettingVisitor);
}

/// Walks `value` inside the table `name`.
pub fn table(v: &mut dyn SettingVisitor, name: &str, value: &mut dyn Walk) {
    v.enter(name);
    value.walk(v);
    v.leave();
}

/// An `f32` field shown as a number.
pub fn number_f32(
    v: &mut dyn SettingVisitor,
    name: &str,
    x: &mut f32,
    range: RangeInclusive<f64>,
    unit: &str,
) {
    let mut d = f64::from(*x);
    v.number(name, &mut d, range, unit);
    // Only write back a change, so that a walk that edits nothing keeps the value's bits.
    if d != f64::from(*x) {
        *x = d as f32;
    }
}

/// A whole-number field of any unsigned width shown as a count (a value that does not fit is
/// ignored).
pub fn count_of<T: Copy + TryFrom<u64> + TryInto<u64>>(
    v: &mut dyn SettingVisitor,
    name: &str,
    x: &mut T,
    range: RangeInclusive<u64>,
) {
    let mut c: u64 = (*x).try_into().unwrap_or(u64::MAX);
    v.count(name, &mut c, range);
    if let Ok(t) = T::try_from(c) {
        *x = t;
    }
}

/// An optional `f32`: a toggle, then the value while it is set (`default` when it is turned
/// on).
pub fn optional_f32(
    v: &mut dyn SettingVisitor,
    name: &str,
    x: &mut Option<f32>,
    default: f32,
    range: RangeInclusive<f64>,
    unit: &str,
) {
    let mut on = x.is_some();
    v.toggle(name, &mut on);
    let mut value = x.unwrap_or(default);
    if on {
        number_f32(v, name, &mut value, range, unit);
    }
    *x = on.then_some(value);
}

/// An optional `f64`: a toggle, then the value while it is set (`default` when it is turned
/// on).
pub fn optional_f64(
    v: &mut dyn SettingVisitor,
    name: &str,
    x: &mut Option<f64>,
    default: f64,
    range: RangeInclusive<f64>,
    unit: &str,
) {
    let mut on = x.is_some();
    v.toggle(name, &mut on);
    let mut value = x.unwrap_or(default);
    if on {
        v.number(name, &mut value, range, unit);
    }
    *x = on.then_some(value);
}

/// A choice over a small enum of plain variants, given as `(name, value)` pairs whose names
/// are the serde names of the variants.
pub fn choice_of<T: Copy + PartialEq>(
    v: &mut dyn SettingVisitor,
    name: &str,
    x: &mut T,
    options: &[(&str, T)],
) {
    let names: Vec<&str> = options.iter().map(|o| o.0).collect();
    let mut i = options.iter().position(|o| o.1 == *x).unwrap_or(0);
    v.choice(name, &mut i, &names);
    if let Some(o) = options.get(i) {
        *x = o.1;
    }
}

/// A visitor that records every full key it is shown (dotted through the tables entered), for
/// tests that check a walk covers a settings type's serde form.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct KeyList {
    /// The full keys, in walk order (an optional value's toggle and value give its key twice).
    pub keys: Vec<String>,
    path: Vec<String>,
}

impl KeyList {
    /// The keys `settings` shows.
    pub fn of(settings: &mut dyn Walk) -> Vec<String> {
        let mut list = KeyList::default();
        settings.walk(&mut list);
        list.keys
    }

    fn push(&mut self, name: &str) {
        let mut key = self.path.join(".");
        if !key.is_empty() {
            key.push('.');
        }
        key.push_str(name);
        self.keys.push(key);
    }
}

impl SettingVisitor for KeyList {
    fn number(&mut self, name: &str, _: &mut f64, _: RangeInclusive<f64>, _: &str) {
        self.push(name);
    }
    fn switch(&mut self, name: &str, _: &mut bool) {
        self.push(name);
    }
    fn count(&mut self, name: &str, _: &mut u64, _: RangeInclusive<u64>) {
        self.push(name);
    }
    fn choice(&mut self, name: &str, _: &mut usize, _: &[&str]) {
        self.push(name);
    }
    fn vector(&mut self, name: &str, _: &mut Vec3, _: RangeInclusive<f32>) {
        self.push(name);
    }
    fn toggle(&mut self, name: &str, _: &mut bool) {
        self.push(name);
    }
    fn enter(&mut self, name: &str) {
        self.path.push(name.to_string());
    }
    fn leave(&mut self) {
        self.path.pop();
    }
}

/// serde for an `Option<T>` whose `None` is written `"off"` (and read from `"off"`, `"none"` or
/// `false`): for optional settings whose default is on, which a missing key cannot turn off.
/// Use it as `#[serde(with = "tessera_core::settings::off_or")]`.
pub mod off_or {
    use std::fmt;
    use std::marker::PhantomData;

    use serde::de::{self, IntoDeserializer};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes `"off"` for `None`, the value otherwise.
    pub fn serialize<T: Serialize, S: Serializer>(
        value: &Option<T>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        match value {
            None => serializer.serialize_str("off"),
            Some(v) => v.serialize(serializer),
        }
    }

    /// Reads `"off"`, `"none"` or `false` as `None`, anything else as the value.
    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Option<T>, D::Error> {
        deserializer.deserialize_any(OffOr(PhantomData))
    }

    struct OffOr<T>(PhantomData<T>);

    impl<'de, T: Deserialize<'de>> de::Visitor<'de> for OffOr<T> {
        type Value = Option<T>;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a value or \"off\"")
        }

        fn visit_bool<E: de::Error>(self, v: bool) -> Result<Self::Value, E> {
            if v { T::deserialize(v.into_deserializer()).map(Some) } else { Ok(None) }
        }

        fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
            if v == "off" || v == "none" {
                Ok(None)
            } else {
                T::deserialize(v.into_deserializer())
                    .map(Some)
                    .map_err(|_: E| E::invalid_value(de::Unexpected::Str(v), &"a value or \"off\""))
            }
        }

        fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
            T::deserialize(v.into_deserializer()).map(Some)
        }

        fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
            T::deserialize(v.into_deserializer()).map(Some)
        }

        fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
            T::deserialize(v.into_deserializer()).map(Some)
        }

        fn visit_seq<A: de::SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
            T::deserialize(de::value::SeqAccessDeserializer::new(seq)).map(Some)
        }

        fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
            T::deserialize(de::value::MapAccessDeserializer::new(map)).map(Some)
        }
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Holder {
        #[serde(with = "off_or")]
        threshold: Option<f32>,
    }

    #[test]
    fn off_or_reads_numbers_and_off() {
        let read = |s: &str| serde_json::from_str::<Holder>(s).map(|h| h.threshold);
        assert_eq!(read(r#"{"threshold": 40}"#).ok(), Some(Some(40.0)));
        assert_eq!(read(r#"{"threshold": 2.5}"#).ok(), Some(Some(2.5)));
        assert_eq!(read(r#"{"threshold": "off"}"#).ok(), Some(None));
        assert_eq!(read(r#"{"threshold": false}"#).ok(), Some(None));
        assert!(read(r#"{"threshold": "loud"}"#).is_err());
        assert!(read(r#"{"threshold": true}"#).is_err());
        let text = serde_json::to_string(&Holder { threshold: None }).ok();
        assert_eq!(text.as_deref(), Some(r#"{"threshold":"off"}"#));
    }

    struct Two {
        a: f32,
        b: Option<f64>,
    }
    impl Walk for Two {
        fn walk(&mut self, v: &mut dyn SettingVisitor) {
            number_f32(v, "a", &mut self.a, 0.0..=1.0, "");
            v.enter("inner");
            optional_f64(v, "b", &mut self.b, 1.0, 0.0..=2.0, "s");
            v.leave();
        }
    }

    #[test]
    fn key_list_dots_through_tables() {
        let keys = KeyList::of(&mut Two { a: 0.5, b: Some(1.0) });
        assert_eq!(keys, ["a", "inner.b", "inner.b"]);
        let keys = KeyList::of(&mut Two { a: 0.5, b: None });
        assert_eq!(keys, ["a", "inner.b"]);
    }
}
