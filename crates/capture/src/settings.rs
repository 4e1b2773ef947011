//! What to capture and how: frames, rate, sampling density, noise, holes, outliers, seed.
//!
//! [`CaptureSettings`] and [`ActorSettings`] are the one description of every capture
//! setting: their serde form is the scene file's `[capture]` table (an empty table is the
//! default, an unknown key an error), `validate()` names a bad field by its key in that form
//! (`points`, `actor.height`), and their [`Walk`] shows every key to a user interface. The
//! frame list, the rate and the origin frame are not part of that form: they describe the
//! shot, which the caller (the scene file's `[input]`) gives.
//!
//! ```
//! let s: tessera_capture::CaptureSettings =
//!     toml::from_str("points = 5000\n[actor]\nheight = 1.6\n")?;
//! assert_eq!((s.points, s.actor.height), (5000, 1.6));
//! s.validate()?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use serde::{Deserialize, Serialize};
use tessera_core::FrameStamp;
use tessera_core::settings::{SettingVisitor, Walk, choice_of, count_of, number_f32, table};

use crate::CaptureError;
use crate::actor::ActorSettings;
use crate::error::check_number;

/// Settings of a virtual capture.
///
/// Frame `F` is captured at time `(F - origin_frame) / fps` seconds of the source's motion, and
/// its points are drawn from a random stream that depends only on `seed` and `F`: the same
/// frame gives the same points whatever range is captured, and two frames never share points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaptureSettings {
    /// Frame numbers to capture, strictly increasing. Default `1..=126` (RUNNER's length).
    /// Not in the serde form (it reads as the default): the caller fills it in from the shot
    /// (the scene file's `input.frames`).
    #[serde(skip)]
    pub frames: Vec<i64>,
    /// Capture rate, frames per second, above 0. Default 50. Not in the serde form: the caller
    /// fills it in from the shot (the scene file's `input.fps`).
    #[serde(skip)]
    pub fps: f64,
    /// The frame number at time 0. Default 1. Not in the serde form: the caller fills it in
    /// from the shot (the scene file's `input.origin_frame`).
    #[serde(skip)]
    pub origin_frame: i64,
    /// Points per frame, outliers included, 1 to 100 000 000. Default 100 000.
    pub points: usize,
    /// Standard deviation of the Gaussian positional noise on each axis, metres, at least 0.
    /// Default 0.002.
    pub noise: f32,
    /// Standard deviation of the noise added to each normal's direction (per axis, before
    /// normalising), radians, at least 0. Default 0.
    pub normal_noise: f32,
    /// Fraction of the points that are outliers, uniform in the surface's bounding box grown
    /// by `outlier_margin`, with random normals; in \[0, 1\]. Default 0.
    pub outliers: f32,
    /// How far outliers reach beyond the surface's bounding box, metres, at least 0. Default
    /// 0.1.
    pub outlier_margin: f32,
    /// Number of holes per frame: surface patches (all surface within `hole_radius` of a
    /// random surface point) that receive no point, at most 10 000. Default 0.
    pub holes: usize,
    /// Radius of each hole, metres (Euclidean, measured on the frame's surface), above 0 when
    /// there are holes. Default 0.05.
    pub hole_radius: f32,
    /// Whether the holes stay at the same place on the body in every frame (a region no
    /// camera sees) instead of moving at random from frame to frame (occlusions). Default
    /// false.
    pub holes_follow_surface: bool,
    /// Seed of every random draw. Default 1.
    pub seed: u64,
    /// Whether glTF clips repeat past their end (most clips are cycles); false holds the last
    /// pose. Default true.
    pub loop_clips: bool,
    /// How the built-in actor is built when the source is `builtin:*` (`[actor]`; defaults
    /// in [`ActorSettings`]).
    pub actor: ActorSettings,
    /// Which scanner: the ideal one (points evenly over the whole surface) or the multi-view
    /// studio's cameras (`[studio]`; see [`crate::multiview`]). Default the ideal one.
    pub studio: StudioSettings,
}

impl Default for CaptureSettings {
    fn default() -> Self {
        CaptureSettings {
            frames: (1..=126).collect(),
            fps: 50.0,
            origin_frame: 1,
            points: 100_000,
            noise: 0.002,
            normal_noise: 0.0,
            outliers: 0.0,
            outlier_margin: 0.1,
            holes: 0,
            hole_radius: 0.05,
            holes_follow_surface: false,
            seed: 1,
            loop_clips: true,
            actor: ActorSettings::default(),
            studio: StudioSettings::default(),
        }
    }
}

/// Above this many points per frame the studio refuses (the arrays would not fit in memory).
pub const MAX_POINTS: usize = 100_000_000;

impl CaptureSettings {
    /// Checks the sampling settings (everything but the frame list and the actor), naming the
    /// first bad field by its key (`fps` is the one field outside the serde form).
    ///
    /// # Errors
    /// [`CaptureError::InvalidSetting`].
    pub fn validate_sampling(&self) -> Result<(), CaptureError> {
        check_number("fps", self.fps, 0.0, true, "must be a positive rate")?;
        if self.points == 0 || self.points > MAX_POINTS {
            return Err(CaptureError::InvalidSetting {
                name: "points",
                value: self.points.to_string(),
                reason: "must be between 1 and 100 000 000",
            });
        }
        check_number("noise", self.noise.into(), 0.0, false, "must be a length >= 0")?;
        check_number("normal_noise", self.normal_noise.into(), 0.0, false, "must be >= 0")?;
        let f = f64::from(self.outliers);
        if !(0.0..=1.0).contains(&f) {
            return Err(CaptureError::InvalidSetting {
                name: "outliers",
                value: format!("{}", self.outliers),
                reason: "must be a fraction between 0 and 1",
            });
        }
        check_number("outlier_margin", self.outlier_margin.into(), 0.0, false, "must be >= 0")?;
        if self.holes > 0 {
            check_number("hole_radius", self.hole_radius.into(), 0.0, true, "must be > 0")?;
        }
        if self.holes > 10_000 {
            return Err(CaptureError::InvalidSetting {
                name: "holes",
                value: self.holes.to_string(),
                reason: "must be at most 10 000",
            });
        }
        self.studio.validate()
    }

    /// Checks every setting, the frame list included (the actor's errors are named
    /// `actor.KEY`).
    ///
    /// # Errors
    /// [`CaptureError::EmptyFrameList`], or [`CaptureError::InvalidSetting`] naming the field.
    pub fn validate(&self) -> Result<(), CaptureError> {
        if self.frames.is_empty() {
            return Err(CaptureError::EmptyFrameList);
        }
        if let Some(i) = self.frames.windows(2).position(|w| w[1] <= w[0]) {
            return Err(CaptureError::InvalidSetting {
                name: "frames",
                value: format!("... {}, {} ...", self.frames[i], self.frames[i + 1]),
                reason: "frame numbers must be strictly increasing",
            });
        }
        self.validate_sampling()?;
        self.actor.validate()
    }

    /// The time of frame number `frame`, seconds.
    pub fn time_of(&self, frame: i64) -> f64 {
        // In floating point, so that extreme frame numbers cannot overflow.
        (frame as f64 - self.origin_frame as f64) / self.fps
    }

    /// Number and time of frame number `frame`.
    pub fn stamp(&self, frame: i64) -> FrameStamp {
        FrameStamp { number: frame, time: self.time_of(frame) }
    }

    /// Number and time of every frame to capture.
    pub fn stamps(&self) -> Vec<FrameStamp> {
        self.frames.iter().map(|&f| self.stamp(f)).collect()
    }
}

impl Walk for CaptureSettings {
    /// The fields of the serde form (the frame list, rate and origin come from the shot).
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        count_of(v, "points", &mut self.points, 1000..=1_000_000);
        number_f32(v, "noise", &mut self.noise, 0.0..=0.02, "m");
        number_f32(v, "normal_noise", &mut self.normal_noise, 0.0..=0.5, "rad");
        number_f32(v, "outliers", &mut self.outliers, 0.0..=1.0, "");
        number_f32(v, "outlier_margin", &mut self.outlier_margin, 0.0..=1.0, "m");
        count_of(v, "holes", &mut self.holes, 0..=50);
        number_f32(v, "hole_radius", &mut self.hole_radius, 0.005..=0.3, "m");
        v.switch("holes_follow_surface", &mut self.holes_follow_surface);
        count_of(v, "seed", &mut self.seed, 0..=1000);
        v.switch("loop_clips", &mut self.loop_clips);
        table(v, "actor", &mut self.actor);
        table(v, "studio", &mut self.studio);
    }
}

/// Which scanner a capture uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StudioKind {
    /// Points spread evenly over the whole surface by area, with the surface's normals.
    #[default]
    Ideal,
    /// A ring of cameras and one above: the real-stage scan of the module docs.
    Multiview,
}

/// Where the cameras of the multi-view studio are and what they get wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudioSettings {
    /// `"ideal"` or `"multiview"`. Default `"ideal"`.
    pub kind: StudioKind,
    /// Cameras on the ring, 0 to 64. Default 8.
    pub ring_cameras: usize,
    /// Radius of the ring around the actor, metres, above 0. Default 3.
    pub ring_radius: f32,
    /// Height of the ring's cameras above the floor, metres. Default 1.6.
    pub ring_height: f32,
    /// Height of the camera above the centre, metres (0: none). Default 3.5.
    pub top_height: f32,
    /// Error along the viewing ray at 3 m, metres (standard deviation; it grows with the
    /// square of the distance, as stereo depth does), at least 0. Default 0.002.
    pub depth_noise: f32,
    /// Error of the estimated normals facing the camera, radians (standard deviation per
    /// axis; divided by the cosine of the viewing angle, so grazing normals are worse), at
    /// least 0. Default 0.05.
    pub normal_noise: f32,
    /// Fraction of the normals that point the wrong way, as depth-map estimates do at
    /// silhouettes, 0 to 1. Default 0.01.
    pub flipped_normals: f32,
    /// Height of the floor, metres (the actor's frame: +Y up). Default 0.
    pub floor_height: f32,
    /// Radius of the scanned floor around the actor, metres (0: no floor). Default 0.8.
    pub floor_radius: f32,
    /// Density of the floor's points against the body's, 0 to 1 (the floor is seen by
    /// every camera and would otherwise take half the points). Default 0.2.
    pub floor_density: f32,
    /// Clusters of stray points in the air near the actor, per frame, at most 1000. Default 4.
    pub clusters: usize,
    /// Points per cluster, at most 10 000. Default 40.
    pub cluster_points: usize,
    /// Radius of a cluster, metres, above 0. Default 0.02.
    pub cluster_radius: f32,
}

impl Default for StudioSettings {
    fn default() -> Self {
        StudioSettings {
            kind: StudioKind::Ideal,
            ring_cameras: 8,
            ring_radius: 3.0,
            ring_height: 1.6,
            top_height: 3.5,
            depth_noise: 0.002,
            normal_noise: 0.05,
            flipped_normals: 0.01,
            floor_height: 0.0,
            floor_radius: 0.8,
            floor_density: 0.2,
            clusters: 4,
            cluster_points: 40,
            cluster_radius: 0.02,
        }
    }
}

impl StudioSettings {
    /// The multi-view studio ([`crate::multiview`]) with its default cameras.
    pub fn multiview() -> StudioSettings {
        StudioSettings { kind: StudioKind::Multiview, ..Default::default() }
    }

    /// Checks every field, naming a bad one as `studio.KEY`.
    ///
    /// # Errors
    /// [`CaptureError::InvalidSetting`].
    pub fn validate(&self) -> Result<(), CaptureError> {
        let count = |name: &'static str, v: usize, max: usize, reason: &'static str| {
            if v > max {
                Err(CaptureError::InvalidSetting { name, value: v.to_string(), reason })
            } else {
                Ok(())
            }
        };
        count("studio.ring_cameras", self.ring_cameras, 64, "must be at most 64")?;
        count("studio.clusters", self.clusters, 1000, "must be at most 1000")?;
        count("studio.cluster_points", self.cluster_points, 10_000, "must be at most 10 000")?;
        if self.ring_cameras == 0 && self.top_height <= 0.0 {
            return Err(CaptureError::InvalidSetting {
                name: "studio.ring_cameras",
                value: "0".into(),
                reason: "the studio needs a camera: give ring cameras or a top camera",
            });
        }
        check_number("studio.ring_radius", self.ring_radius.into(), 0.0, true, "must be > 0")?;
        let finite = |name: &'static str, v: f32| {
            check_number(name, v.into(), f64::MIN, false, "must be a finite height")
        };
        finite("studio.ring_height", self.ring_height)?;
        finite("studio.floor_height", self.floor_height)?;
        check_number("studio.top_height", self.top_height.into(), 0.0, false, "must be >= 0")?;
        check_number("studio.depth_noise", self.depth_noise.into(), 0.0, false, "must be >= 0")?;
        check_number("studio.normal_noise", self.normal_noise.into(), 0.0, false, "must be >= 0")?;
        if !(0.0..=1.0).contains(&self.flipped_normals) {
            return Err(CaptureError::InvalidSetting {
                name: "studio.flipped_normals",
                value: self.flipped_normals.to_string(),
                reason: "must be a fraction between 0 and 1",
            });
        }
        check_number("studio.floor_radius", self.floor_radius.into(), 0.0, false, "must be >= 0")?;
        if !(0.0..=1.0).contains(&self.floor_density) {
            return Err(CaptureError::InvalidSetting {
                name: "studio.floor_density",
                value: self.floor_density.to_string(),
                reason: "must be a fraction between 0 and 1",
            });
        }
        check_number(
            "studio.cluster_radius",
            self.cluster_radius.into(),
            0.0,
            true,
            "must be > 0",
        )?;
        Ok(())
    }
}

impl Walk for StudioSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        let kinds = [("ideal", StudioKind::Ideal), ("multiview", StudioKind::Multiview)];
        choice_of(v, "kind", &mut self.kind, &kinds);
        count_of(v, "ring_cameras", &mut self.ring_cameras, 0..=16);
        number_f32(v, "ring_radius", &mut self.ring_radius, 1.0..=10.0, "m");
        number_f32(v, "ring_height", &mut self.ring_height, 0.0..=4.0, "m");
        number_f32(v, "top_height", &mut self.top_height, 0.0..=8.0, "m");
        number_f32(v, "depth_noise", &mut self.depth_noise, 0.0..=0.02, "m");
        number_f32(v, "normal_noise", &mut self.normal_noise, 0.0..=0.5, "rad");
        number_f32(v, "flipped_normals", &mut self.flipped_normals, 0.0..=0.2, "");
        number_f32(v, "floor_height", &mut self.floor_height, -2.0..=2.0, "m");
        number_f32(v, "floor_radius", &mut self.floor_radius, 0.0..=3.0, "m");
        number_f32(v, "floor_density", &mut self.floor_density, 0.0..=1.0, "");
        count_of(v, "clusters", &mut self.clusters, 0..=50);
        count_of(v, "cluster_points", &mut self.cluster_points, 1..=500);
        number_f32(v, "cluster_radius", &mut self.cluster_radius, 0.001..=0.2, "m");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_times_start_at_the_origin() {
        let s = CaptureSettings::default();
        s.validate().unwrap();
        assert_eq!(s.frames.len(), 126);
        assert_eq!(s.time_of(1), 0.0);
        assert!((s.time_of(126) - 2.5).abs() < 1e-12);
        let far = CaptureSettings { origin_frame: i64::MIN, ..Default::default() };
        assert!(far.time_of(i64::MAX).is_finite());
    }

    #[test]
    fn bad_settings_name_the_field() {
        let cases: Vec<(CaptureSettings, &str)> = vec![
            (CaptureSettings { points: 0, ..Default::default() }, "points"),
            (CaptureSettings { noise: -0.1, ..Default::default() }, "noise"),
            (CaptureSettings { noise: f32::NAN, ..Default::default() }, "noise"),
            (CaptureSettings { fps: 0.0, ..Default::default() }, "fps"),
            (CaptureSettings { fps: f64::NAN, ..Default::default() }, "fps"),
            (CaptureSettings { outliers: 1.5, ..Default::default() }, "outliers"),
            (CaptureSettings { holes: 3, hole_radius: 0.0, ..Default::default() }, "hole_radius"),
            (CaptureSettings { frames: vec![3, 2], ..Default::default() }, "frames"),
            (
                CaptureSettings {
                    actor: ActorSettings { resolution: 0.5, ..Default::default() },
                    ..Default::default()
                },
                "actor.resolution",
            ),
            (
                CaptureSettings {
                    actor: ActorSettings { cycle: f32::INFINITY, ..Default::default() },
                    ..Default::default()
                },
                "actor.cycle",
            ),
        ];
        for (s, field) in cases {
            match s.validate() {
                Err(CaptureError::InvalidSetting { name, .. }) => assert_eq!(name, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        let empty = CaptureSettings { frames: vec![], ..Default::default() };
        assert!(matches!(empty.validate(), Err(CaptureError::EmptyFrameList)));
        assert!(empty.validate().unwrap_err().to_string().contains("empty"));
    }
}
