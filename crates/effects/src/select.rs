//! Choosing cells by region: a box, a sphere, one side of a plane, the top part of the shape
//! along an axis, a depth range, an explicit list, and their unions, intersections and
//! complements. Every effect takes a [`Selection`] of the cells it acts on.
//!
//! Regions are tested against cell centroids: in the template's rest frame (the tessellation's
//! own coordinates, the default) or at the acquired poses of a chosen time.

use glam::{DVec3, Vec3};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use tessera_core::Tessellation;
use tessera_core::settings::{SettingVisitor, Walk, number_f32, optional_f64, table};
use tessera_sim::SimWorld;

use crate::EffectError;

/// A region of space or of the cell set.
///
/// Its serde form is a table tagged by `kind`: `{ kind = "all" }` (the default), `"none"`,
/// `{ kind = "box", min, max }`, `{ kind = "sphere", center, radius }`,
/// `{ kind = "half_space", point, normal }`, `{ kind = "top", axis, fraction }` (axis default
/// `[0, 1, 0]`), `{ kind = "depth", min, max }`, `"boundary"`, `{ kind = "cells", list = [..] }`,
/// `{ kind = "union", regions = [..] }`, `"intersection"` likewise and
/// `{ kind = "not", region = {..} }`. Every other field is required.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Region {
    /// Every cell (the default).
    #[default]
    All,
    /// No cell.
    None,
    /// Cells whose centroid lies in the axis-aligned box from `min` to `max`, metres.
    Box {
        /// Lowest corner, metres.
        min: Vec3,
        /// Highest corner, metres.
        max: Vec3,
    },
    /// Cells whose centroid lies within `radius` metres of `center`.
    Sphere {
        /// Centre, metres.
        center: Vec3,
        /// Radius, metres, `>= 0`.
        radius: f32,
    },
    /// Cells whose centroid lies on the side of the plane through `point` that `normal`
    /// points to (the plane itself included).
    HalfSpace {
        /// A point of the plane, metres.
        point: Vec3,
        /// The plane's normal, toward the selected side (any length but zero).
        normal: Vec3,
    },
    /// The top part of the shape along `axis`: cells whose centroid's height along the axis is
    /// within `fraction` of the centroids' extent from the highest (0.1 = the top 10% of the
    /// shape's height, measured on the cell centroids).
    Top {
        /// The "up" direction (any length but zero; default `[0, 1, 0]`: +Y is up in tessera).
        #[serde(default = "Region::up")]
        axis: Vec3,
        /// Fraction of the extent, in \[0, 1\] (dimensionless).
        fraction: f32,
    },
    /// Cells whose depth (distance from the centroid to the template's surface,
    /// [`Tessellation::depth`]) is in `[min, max]`, metres.
    Depth {
        /// Smallest depth, metres.
        min: f64,
        /// Largest depth, metres.
        max: f64,
    },
    /// Cells on the template's surface ([`Tessellation::boundary`]).
    Boundary,
    /// Exactly these cells (indices of the tessellation), written `list = [..]`.
    Cells(#[serde(with = "list_key")] Vec<u32>),
    /// Cells in any of the regions, written `regions = [..]`.
    Union(#[serde(with = "regions_key")] Vec<Region>),
    /// Cells in every one of the regions, written `regions = [..]`.
    Intersection(#[serde(with = "regions_key")] Vec<Region>),
    /// Cells not in the region, written `region = {..}`.
    Not(#[serde(with = "region_key")] Box<Region>),
}

/// serde for the one value of a tuple variant of [`Region`] as a table with one key, so that
/// the tagged form reads `{ kind = "cells", list = [..] }`.
macro_rules! one_key {
    ($module:ident, $key:ident, $ty:ty) => {
        mod $module {
            use super::*;

            #[derive(Serialize)]
            struct Ref<'a> {
                $key: &'a $ty,
            }

            #[derive(Deserialize)]
            #[serde(deny_unknown_fields)]
            struct Owned {
                $key: $ty,
            }

            pub(super) fn serialize<S: Serializer>(value: &$ty, s: S) -> Result<S::Ok, S::Error> {
                Ref { $key: value }.serialize(s)
            }

            pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<$ty, D::Error> {
                Owned::deserialize(d).map(|o| o.$key)
            }
        }
    };
}
one_key!(list_key, list, Vec<u32>);
one_key!(regions_key, regions, Vec<Region>);
one_key!(region_key, region, Box<Region>);

impl Region {
    /// The serde names of the kinds, in the order the walk's `kind` choice offers them.
    pub const KINDS: [&'static str; 12] = [
        "all",
        "none",
        "box",
        "sphere",
        "half_space",
        "top",
        "depth",
        "boundary",
        "cells",
        "union",
        "intersection",
        "not",
    ];

    /// The default `axis` of [`Region::Top`], +Y.
    pub fn up() -> Vec3 {
        Vec3::Y
    }

    /// This region's kind, as in [`Region::KINDS`] and its serde form.
    pub fn kind(&self) -> &'static str {
        match self {
            Region::All => "all",
            Region::None => "none",
            Region::Box { .. } => "box",
            Region::Sphere { .. } => "sphere",
            Region::HalfSpace { .. } => "half_space",
            Region::Top { .. } => "top",
            Region::Depth { .. } => "depth",
            Region::Boundary => "boundary",
            Region::Cells(_) => "cells",
            Region::Union(_) => "union",
            Region::Intersection(_) => "intersection",
            Region::Not(_) => "not",
        }
    }

    /// The region a panel puts in place when the user picks the kind `kind` (`None` for a name
    /// that is not in [`Region::KINDS`]): a box of 0.5 m around the point 1 m up, a sphere of
    /// 0.2 m there, the half-space above it, the top 20%, the outer 5 cm, an empty list, an
    /// empty union or intersection, the complement of every cell.
    pub fn default_of(kind: &str) -> Option<Region> {
        Some(match kind {
            "all" => Region::All,
            "none" => Region::None,
            "box" => {
                Region::Box { min: Vec3::new(-0.25, 0.75, -0.25), max: Vec3::new(0.25, 1.25, 0.25) }
            }
            "sphere" => Region::Sphere { center: Vec3::Y, radius: 0.2 },
            "half_space" => Region::HalfSpace { point: Vec3::Y, normal: Vec3::Y },
            "top" => Region::Top { axis: Region::up(), fraction: 0.2 },
            "depth" => Region::Depth { min: 0.0, max: 0.05 },
            "boundary" => Region::Boundary,
            "cells" => Region::Cells(Vec::new()),
            "union" => Region::Union(Vec::new()),
            "intersection" => Region::Intersection(Vec::new()),
            "not" => Region::Not(Box::new(Region::All)),
            _ => return None,
        })
    }

    /// The key of the part of this region that a walk does not show and that is edited in the
    /// file: `list` for cells, `regions` for unions and intersections, `region` for a
    /// complement.
    pub fn file_only_key(&self) -> Option<&'static str> {
        match self {
            Region::Cells(_) => Some("list"),
            Region::Union(_) | Region::Intersection(_) => Some("regions"),
            Region::Not(_) => Some("region"),
            _ => None,
        }
    }

    /// Checks the region's parameters (not the cell indices of a list, which need the
    /// tessellation: [`Region::mask`] checks those). Errors name the field as
    /// `region.FIELD`; a fault inside a union, intersection or complement names its
    /// `region.regions` or `region.region`.
    pub fn validate(&self, effect: &'static str) -> Result<(), EffectError> {
        match self.fault() {
            None => Ok(()),
            Some((name, value, expected)) => {
                Err(EffectError::BadSetting { effect, name, value, expected })
            }
        }
    }

    /// The first bad parameter: its key, its value printed, and what is expected.
    fn fault(&self) -> Option<(&'static str, String, &'static str)> {
        let finite = "finite, metres";
        let bad = |ok: bool, name: &'static str, value: String, expected: &'static str| {
            (!ok).then_some((name, value, expected))
        };
        match self {
            Region::All | Region::None | Region::Boundary | Region::Cells(_) => None,
            Region::Box { min, max } => bad(min.is_finite(), "region.min", min.to_string(), finite)
                .or_else(|| bad(max.is_finite(), "region.max", max.to_string(), finite)),
            Region::Sphere { center, radius } => {
                bad(center.is_finite(), "region.center", center.to_string(), finite).or_else(|| {
                    bad(
                        radius.is_finite() && *radius >= 0.0,
                        "region.radius",
                        radius.to_string(),
                        "zero or positive, metres",
                    )
                })
            }
            Region::HalfSpace { point, normal } => {
                bad(point.is_finite(), "region.point", point.to_string(), finite).or_else(|| {
                    bad(
                        normal.is_finite() && normal.length_squared() > 0.0,
                        "region.normal",
                        normal.to_string(),
                        "a non-zero direction",
                    )
                })
            }
            Region::Top { axis, fraction } => bad(
                axis.is_finite() && axis.length_squared() > 0.0,
                "region.axis",
                axis.to_string(),
                "a non-zero direction",
            )
            .or_else(|| {
                bad(
                    (0.0..=1.0).contains(fraction),
                    "region.fraction",
                    fraction.to_string(),
                    "in [0, 1]",
                )
            }),
            Region::Depth { min, max } => {
                bad(min.is_finite(), "region.min", min.to_string(), finite)
                    .or_else(|| bad(max.is_finite(), "region.max", max.to_string(), finite))
            }
            Region::Union(parts) | Region::Intersection(parts) => {
                parts.iter().find_map(Region::fault).map(|(_, v, e)| ("region.regions", v, e))
            }
            Region::Not(inner) => inner.fault().map(|(_, v, e)| ("region.region", v, e)),
        }
    }
}

/// The kind as a choice over [`Region::KINDS`] (picking another kind puts that kind's
/// [`Region::default_of`] in place), then the fields of the kinds a panel can edit. The lists
/// of cells, unions, intersections and complements show only their kind: they are edited in
/// the file ([`Region::file_only_key`]).
impl Walk for Region {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        let before = Region::KINDS.iter().position(|&k| k == self.kind()).unwrap_or(0);
        let mut kind = before;
        v.choice("kind", &mut kind, &Region::KINDS);
        if kind != before
            && let Some(r) = Region::KINDS.get(kind).and_then(|k| Region::default_of(k))
        {
            *self = r;
        }
        match self {
            Region::Box { min, max } => {
                v.vector("min", min, -2.0..=2.0);
                v.vector("max", max, -2.0..=2.0);
            }
            Region::Sphere { center, radius } => {
                v.vector("center", center, -2.0..=2.0);
                number_f32(v, "radius", radius, 0.0..=2.0, "m");
            }
            Region::HalfSpace { point, normal } => {
                v.vector("point", point, -2.0..=2.0);
                v.vector("normal", normal, -1.0..=1.0);
            }
            Region::Top { axis, fraction } => {
                v.vector("axis", axis, -1.0..=1.0);
                number_f32(v, "fraction", fraction, 0.0..=1.0, "");
            }
            Region::Depth { min, max } => {
                v.number("min", min, 0.0..=0.3, "m");
                v.number("max", max, 0.0..=0.3, "m");
            }
            Region::All
            | Region::None
            | Region::Boundary
            | Region::Cells(_)
            | Region::Union(_)
            | Region::Intersection(_)
            | Region::Not(_) => {}
        }
    }
}

/// Where a region is tested.
///
/// Its serde form is the selection's key `at_time`: a time in seconds for
/// [`RegionFrame::AcquiredAt`], `"off"` (or no key) for [`RegionFrame::Rest`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RegionFrame {
    /// The template's rest frame: the tessellation's own centroids (default).
    #[default]
    Rest,
    /// The cells' acquired poses at this time, seconds on the tracks' clock: a box placed
    /// where the performer's head is at 1.2 s, say.
    AcquiredAt(f64),
}

impl RegionFrame {
    /// The time of the acquired poses, `None` for the rest frame.
    pub fn time(self) -> Option<f64> {
        match self {
            RegionFrame::Rest => None,
            RegionFrame::AcquiredAt(t) => Some(t),
        }
    }

    /// The frame of an optional time (`None`: the rest frame).
    pub fn from_time(t: Option<f64>) -> Self {
        t.map_or(RegionFrame::Rest, RegionFrame::AcquiredAt)
    }
}

impl Serialize for RegionFrame {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        tessera_core::settings::off_or::serialize(&self.time(), s)
    }
}

impl<'de> Deserialize<'de> for RegionFrame {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        tessera_core::settings::off_or::deserialize(d).map(RegionFrame::from_time)
    }
}

/// A region and the frame it is tested in: the cells an effect acts on.
///
/// Its serde form is a table `{ region = { kind = "top", fraction = 0.2 }, at_time = 1.2 }`;
/// an empty table is every cell in the rest frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Selection {
    /// The region (default [`Region::All`]).
    pub region: Region,
    /// Where it is tested: key `at_time`, the time of the acquired poses, seconds (default
    /// `"off"`: [`RegionFrame::Rest`]).
    #[serde(rename = "at_time")]
    pub frame: RegionFrame,
}

/// The `region` table, then `at_time` (an optional time, 0 to 10 s on the slider).
impl Walk for Selection {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        table(v, "region", &mut self.region);
        let mut at = self.frame.time();
        optional_f64(v, "at_time", &mut at, 0.0, 0.0..=10.0, "s");
        if at != self.frame.time() {
            self.frame = RegionFrame::from_time(at);
        }
    }
}

/// `TABLE.KEY` for the selections effects hold (`cells`, `source`), as a static name for
/// [`EffectError::BadSetting`]; `key` itself for any other table.
fn in_table(table: &'static str, key: &'static str) -> &'static str {
    macro_rules! join {
        ($($k:literal),*) => {
            match (table, key) {
                $(("cells", $k) => concat!("cells.", $k), ("source", $k) => concat!("source.", $k),)*
                _ => key,
            }
        };
    }
    join!(
        "at_time",
        "region.min",
        "region.max",
        "region.center",
        "region.radius",
        "region.point",
        "region.normal",
        "region.axis",
        "region.fraction",
        "region.regions",
        "region.region"
    )
}

impl Selection {
    /// Every cell.
    pub fn all() -> Self {
        Selection::default()
    }

    /// A region tested in the rest frame.
    pub fn rest(region: Region) -> Self {
        Selection { region, frame: RegionFrame::Rest }
    }

    /// Checks the region ([`Region::validate`]) and the frame's time. Errors name the field
    /// inside the selection: `region.FIELD` or `at_time`.
    pub fn validate(&self, effect: &'static str) -> Result<(), EffectError> {
        self.region.validate(effect)?;
        match self.frame {
            RegionFrame::AcquiredAt(t) if !t.is_finite() => Err(EffectError::BadSetting {
                effect,
                name: "at_time",
                value: t.to_string(),
                expected: "a finite time, seconds",
            }),
            _ => Ok(()),
        }
    }

    /// [`Selection::validate`] for the selection held under the key `table` (`cells` or
    /// `source`): errors name the field as `TABLE.region.FIELD` or `TABLE.at_time`.
    pub(crate) fn validate_in(
        &self,
        effect: &'static str,
        table: &'static str,
    ) -> Result<(), EffectError> {
        self.validate(effect).map_err(|e| match e {
            EffectError::BadSetting { effect, name, value, expected } => {
                EffectError::BadSetting { effect, name: in_table(table, name), value, expected }
            }
            other => other,
        })
    }

    /// The centroids the region is tested on.
    fn positions(
        &self,
        tess: &Tessellation,
        world: Option<&SimWorld>,
    ) -> Result<Vec<DVec3>, EffectError> {
        match (self.frame, world) {
            (RegionFrame::Rest, _) | (RegionFrame::AcquiredAt(_), None) => {
                Ok(tess.centroids.clone())
            }
            (RegionFrame::AcquiredAt(t), Some(w)) => {
                if !t.is_finite() {
                    return Err(EffectError::BadSetting {
                        effect: "selection",
                        name: "at_time",
                        value: t.to_string(),
                        expected: "a finite time, seconds",
                    });
                }
                (0..tess.len())
                    .map(|c| {
                        let p = w.acquired_pose(c, t)?;
                        Ok(p.transform_point(tess.centroids[c].as_vec3()).as_dvec3())
                    })
                    .collect()
            }
        }
    }

    /// One flag per cell of `tess`: whether the cell is selected. A selection in
    /// [`RegionFrame::AcquiredAt`] needs the world (for the acquired poses); without one it is
    /// tested in the rest frame.
    pub fn mask(
        &self,
        effect: &'static str,
        tess: &Tessellation,
        world: Option<&SimWorld>,
    ) -> Result<Vec<bool>, EffectError> {
        let positions = self.positions(tess, world)?;
        self.region.mask(effect, tess, &positions)
    }

    /// Number of selected cells (see [`Selection::mask`]).
    pub fn count(
        &self,
        tess: &Tessellation,
        world: Option<&SimWorld>,
    ) -> Result<usize, EffectError> {
        Ok(self.mask("selection", tess, world)?.iter().filter(|&&m| m).count())
    }
}

impl Region {
    /// One flag per cell: whether the cell's position (`positions[c]`, a centroid in whichever
    /// frame the caller chose) is in the region. `effect` names the caller in errors.
    pub fn mask(
        &self,
        effect: &'static str,
        tess: &Tessellation,
        positions: &[DVec3],
    ) -> Result<Vec<bool>, EffectError> {
        self.validate(effect)?;
        self.mask_checked(effect, tess, positions)
    }

    /// [`Region::mask`] of a region whose parameters are checked.
    fn mask_checked(
        &self,
        effect: &'static str,
        tess: &Tessellation,
        positions: &[DVec3],
    ) -> Result<Vec<bool>, EffectError> {
        let n = tess.len();
        Ok(match self {
            Region::All => vec![true; n],
            Region::None => vec![false; n],
            Region::Box { min, max } => {
                let (lo, hi) = (min.as_dvec3(), max.as_dvec3());
                positions.iter().map(|p| p.cmpge(lo).all() && p.cmple(hi).all()).collect()
            }
            Region::Sphere { center, radius } => {
                let (c, r) = (center.as_dvec3(), f64::from(*radius));
                positions.iter().map(|p| p.distance_squared(c) <= r * r).collect()
            }
            Region::HalfSpace { point, normal } => {
                let (o, nrm) = (point.as_dvec3(), normal.as_dvec3());
                positions.iter().map(|p| (*p - o).dot(nrm) >= 0.0).collect()
            }
            Region::Top { axis, fraction } => {
                let a = axis.as_dvec3().normalize();
                let h: Vec<f64> = positions.iter().map(|p| p.dot(a)).collect();
                let top = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let bottom = h.iter().copied().fold(f64::INFINITY, f64::min);
                let cut = top - f64::from(*fraction) * (top - bottom);
                h.iter().map(|&x| x >= cut).collect()
            }
            Region::Depth { min, max } => {
                tess.depth.iter().map(|d| (*min..=*max).contains(d)).collect()
            }
            Region::Boundary => tess.boundary.clone(),
            Region::Cells(list) => {
                let mut m = vec![false; n];
                for &c in list {
                    let slot = m.get_mut(c as usize).ok_or(EffectError::NoSuchCell {
                        effect,
                        what: "region",
                        index: c as usize,
                        count: n,
                    })?;
                    *slot = true;
                }
                m
            }
            Region::Union(parts) => {
                let mut m = vec![false; n];
                for part in parts {
                    for (a, b) in m.iter_mut().zip(part.mask_checked(effect, tess, positions)?) {
                        *a |= b;
                    }
                }
                m
            }
            Region::Intersection(parts) => {
                let mut m = vec![true; n];
                for part in parts {
                    for (a, b) in m.iter_mut().zip(part.mask_checked(effect, tess, positions)?) {
                        *a &= b;
                    }
                }
                m
            }
            Region::Not(inner) => {
                inner.mask_checked(effect, tess, positions)?.into_iter().map(|b| !b).collect()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_sim::synthetic;

    fn block() -> Tessellation {
        synthetic::block(DVec3::ZERO, DVec3::new(0.4, 0.4, 0.4), 0.05, 0.0, 1)
    }

    #[test]
    fn regions_pick_the_cells_they_describe() {
        let t = block();
        let p = &t.centroids;
        let count = |r: Region| r.mask("test", &t, p).unwrap().iter().filter(|&&b| b).count();
        let n = t.len();
        assert_eq!(count(Region::All), n);
        assert_eq!(count(Region::None), 0);
        let below = p.iter().filter(|c| c.y <= 0.2).count();
        let above = n - below;
        // The half-space above y = 0.2 (boundary included) and the box below are complements
        // up to cells exactly on the plane.
        let on_plane = p.iter().filter(|c| c.y == 0.2).count();
        assert_eq!(
            count(Region::HalfSpace { point: Vec3::new(0.0, 0.2, 0.0), normal: Vec3::Y }),
            above + on_plane
        );
        let boxed = Region::Box { min: Vec3::splat(-1.0), max: Vec3::new(1.0, 0.2, 1.0) };
        assert_eq!(count(boxed.clone()), below);
        assert_eq!(count(Region::Not(Box::new(boxed.clone()))), above);
        assert_eq!(
            count(Region::Union(vec![boxed.clone(), Region::Not(Box::new(boxed.clone()))])),
            n
        );
        assert_eq!(count(Region::Intersection(vec![boxed.clone(), Region::None])), 0);
        // The top 100% is everything; the top 0% is the highest layer only.
        let top = |f| count(Region::Top { axis: Vec3::Y, fraction: f });
        let highest = p.iter().map(|c| c.y).fold(f64::MIN, f64::max);
        assert_eq!(top(1.0), n);
        assert_eq!(top(0.0), p.iter().filter(|c| c.y == highest).count());
        let sphere = Region::Sphere { center: Vec3::splat(0.2), radius: 0.1 };
        let inside = p.iter().filter(|c| c.distance(DVec3::splat(0.2)) <= 0.1).count();
        assert!(inside > 0);
        assert_eq!(count(sphere), inside);
        assert_eq!(count(Region::Cells(vec![0, 3, 3])), 2);
        assert_eq!(count(Region::Boundary), t.boundary.iter().filter(|&&b| b).count());
        let deep = t.depth.iter().filter(|&&d| d >= 0.1).count();
        assert_eq!(count(Region::Depth { min: 0.1, max: 10.0 }), deep);
    }

    #[test]
    fn bad_regions_are_errors() {
        let t = block();
        let p = &t.centroids;
        assert!(matches!(
            Region::Cells(vec![1_000_000]).mask("test", &t, p),
            Err(EffectError::NoSuchCell { index: 1_000_000, .. })
        ));
        assert!(Region::Top { axis: Vec3::ZERO, fraction: 0.1 }.mask("test", &t, p).is_err());
        assert!(Region::Top { axis: Vec3::Y, fraction: 1.5 }.mask("test", &t, p).is_err());
        assert!(Region::Sphere { center: Vec3::NAN, radius: 1.0 }.mask("test", &t, p).is_err());
    }
}
