//! The way back from settings to a scene file's sections: what a tool that edits the
//! settings (the viewer) writes into the scene file.

use tessera_core::glam::Vec3;
use tessera_effects::{
    DistortionField, DistortionSpace, EffectSettings, GhostErosion, ReassemblyOrder, Region,
    RegionFrame, Selection,
};

use super::{
    DistortionSection, EffectSection, ErosionSection, GravityPullSection, HeatSection,
    PersistenceSection, ReassemblySection, RegionSection, RuptureSection,
};

impl RegionSection {
    /// The scene-file form of a region: the inverse of [`RegionSection::to_region`].
    pub fn from_region(r: &Region) -> RegionSection {
        let a = |v: Vec3| v.to_array();
        match r {
            Region::All => RegionSection::All,
            Region::None => RegionSection::None,
            Region::Box { min, max } => RegionSection::Box { min: a(*min), max: a(*max) },
            Region::Sphere { center, radius } => {
                RegionSection::Sphere { center: a(*center), radius: *radius }
            }
            Region::HalfSpace { point, normal } => {
                RegionSection::HalfSpace { point: a(*point), normal: a(*normal) }
            }
            Region::Top { axis, fraction } => {
                RegionSection::Top { axis: a(*axis), fraction: *fraction }
            }
            Region::Depth { min, max } => RegionSection::Depth { min: *min, max: *max },
            Region::Boundary => RegionSection::Boundary,
            Region::Cells(list) => RegionSection::Cells { list: list.clone() },
            Region::Union(rs) => RegionSection::Union {
                regions: rs.iter().map(RegionSection::from_region).collect(),
            },
            Region::Intersection(rs) => RegionSection::Intersection {
                regions: rs.iter().map(RegionSection::from_region).collect(),
            },
            Region::Not(r) => {
                RegionSection::Not { region: Box::new(RegionSection::from_region(r)) }
            }
        }
    }
}

/// A selection as a scene file's `cells` and `cells_at_time`.
fn cells_of(s: &Selection) -> (RegionSection, Option<f64>) {
    let at = match s.frame {
        RegionFrame::Rest => None,
        RegionFrame::AcquiredAt(t) => Some(t),
    };
    (RegionSection::from_region(&s.region), at)
}

impl EffectSection {
    /// The scene-file section of one effect's settings: the inverse of
    /// [`Scene::effect_settings`] for every key a section has (settings without a key, such
    /// as the heat weighting, take the section's defaults). `None` for an effect that scene
    /// files cannot hold (morph: it needs a second tracked performance).
    pub fn from_settings(e: &EffectSettings) -> Option<EffectSection> {
        let v = |x: Vec3| x.to_array();
        Some(match e {
            EffectSettings::Erosion(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::Erosion(ErosionSection {
                    start_time: s.start_time,
                    speed: s.speed,
                    reverse: s.reverse,
                    jitter: s.jitter,
                    seed: s.seed,
                    cells,
                    cells_at_time,
                })
            }
            EffectSettings::Rupture(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::Rupture(RuptureSection {
                    // The file's 0 means "off".
                    recall_threshold: s.recall_threshold.unwrap_or(0.0),
                    contact_threshold: s.contact_threshold.unwrap_or(0.0),
                    start_time: s.start_time,
                    glue: s.glue.enabled,
                    cells,
                    cells_at_time,
                })
            }
            EffectSettings::Heat(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::Heat(HeatSection {
                    source: RegionSection::from_region(&s.source.region),
                    source_temperature: s.source_temperature,
                    hold_source: s.hold_source,
                    threshold: s.threshold,
                    diffusivity: s.diffusivity,
                    start_time: s.start_time,
                    cells,
                    cells_at_time,
                })
            }
            EffectSettings::GravityPull(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::GravityPull(GravityPullSection {
                    start_time: s.start_time,
                    duration: s.duration,
                    final_scale: s.final_scale,
                    cells,
                    cells_at_time,
                })
            }
            EffectSettings::Persistence(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::Persistence(PersistenceSection {
                    start_time: s.start_time,
                    interval: s.interval,
                    end_time: s.end_time,
                    lifetime: s.lifetime,
                    deceleration: s.deceleration,
                    erosion_start: s.erosion_start,
                    erosion: match s.erosion {
                        GhostErosion::Vanish => "vanish".into(),
                        GhostErosion::Fall => "fall".into(),
                    },
                    max_copies: s.max_copies,
                    cells,
                    cells_at_time,
                })
            }
            EffectSettings::Distortion(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                let mut d = DistortionSection {
                    space: match s.space {
                        DistortionSpace::Rest => "rest".into(),
                        DistortionSpace::World => "world".into(),
                    },
                    strength: s.strength,
                    start_time: s.start_time,
                    ramp: s.ramp,
                    cells,
                    cells_at_time,
                    ..DistortionSection::default()
                };
                match s.field {
                    DistortionField::Twist { origin, axis, rate } => {
                        d.field = "twist".into();
                        d.origin = v(origin);
                        d.axis = v(axis);
                        d.rate = rate;
                    }
                    DistortionField::Wave { direction, amplitude, wavelength, speed } => {
                        d.field = "wave".into();
                        d.direction = v(direction);
                        d.amplitude = v(amplitude);
                        d.wavelength = wavelength;
                        d.wave_speed = speed;
                    }
                    DistortionField::Inflate { center, factor } => {
                        d.field = "inflate".into();
                        d.origin = v(center);
                        d.factor = factor;
                    }
                }
                EffectSection::Distortion(d)
            }
            EffectSettings::Reassembly(s) => {
                let (cells, cells_at_time) = cells_of(&s.cells);
                EffectSection::Reassembly(ReassemblySection {
                    start_time: s.start_time,
                    spread: s.spread,
                    ramp: s.ramp,
                    initial_scale: s.initial_scale,
                    pass_through: s.pass_through,
                    order: match s.order {
                        ReassemblyOrder::InsideOut => "inside_out",
                        ReassemblyOrder::OutsideIn => "outside_in",
                        ReassemblyOrder::LastReleasedFirst => "last_released_first",
                        ReassemblyOrder::FirstReleasedFirst => "first_released_first",
                        ReassemblyOrder::Nearest => "nearest",
                    }
                    .into(),
                    cells,
                    cells_at_time,
                })
            }
            // Morph, and any effect added later without a section.
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scene;
    use crate::scene::EffectSection as S;

    /// Every kind of section, with non-default regions, goes to settings and back unchanged.
    #[test]
    fn sections_survive_settings_and_back() {
        let region = RegionSection::Union {
            regions: vec![
                RegionSection::Top { axis: [0.0, 1.0, 0.0], fraction: 0.3 },
                RegionSection::Not {
                    region: Box::new(RegionSection::Sphere {
                        center: [0.5, 1.0, 0.0],
                        radius: 0.2,
                    }),
                },
            ],
        };
        let erosion = ErosionSection {
            cells: region.clone(),
            cells_at_time: Some(0.5),
            ..Default::default()
        };
        let sections = vec![
            S::Erosion(erosion),
            S::Rupture(RuptureSection::default()),
            S::Heat(HeatSection { cells: region.clone(), ..Default::default() }),
            S::GravityPull(GravityPullSection::default()),
            S::Persistence(PersistenceSection::default()),
            S::Distortion(DistortionSection::default()),
            S::Reassembly(ReassemblySection::default()),
        ];
        let scene = Scene { effects: sections, ..Scene::default() };
        let settings = scene.effect_settings().unwrap();
        assert_eq!(settings.len(), 7);
        let back: Vec<EffectSection> =
            settings.iter().map(|e| EffectSection::from_settings(e).unwrap()).collect();
        let again = Scene { effects: back, ..Scene::default() }.effect_settings().unwrap();
        assert_eq!(again, settings);
    }

    #[test]
    fn morph_has_no_section() {
        let morph = EffectSettings::Morph(Default::default());
        assert!(EffectSection::from_settings(&morph).is_none());
    }
}
