//! Per-frame observations: the frame's own CVT sites (inner points with their depth) and a
//! subsample of its oriented surface points. Nothing of another frame is used.

use tessera_core::glam::{DVec3, Vec3};
use tessera_core::{PointCloud, Rng, Tessellation};

use crate::error::geometry;
use crate::{ObserveSettings, TrackError};

/// What the tracker fits the template to at one frame (structure of arrays).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observations {
    /// Inner points: the sites of the frame's own tessellation, metres.
    pub inner_positions: Vec<DVec3>,
    /// Depth of each inner point (its cell's distance to the frame's surface), metres.
    pub inner_depths: Vec<f64>,
    /// Surface points, metres.
    pub surface_positions: Vec<Vec3>,
    /// Their unit outward normals.
    pub surface_normals: Vec<Vec3>,
}

impl Observations {
    /// Number of observations of both kinds.
    pub fn len(&self) -> usize {
        self.inner_positions.len() + self.surface_positions.len()
    }

    /// Whether there is no observation at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks that the arrays pair up and hold finite values.
    pub fn validate(&self) -> Result<(), TrackError> {
        let mismatch = |what: &str, a: usize, b: usize| {
            TrackError::Mismatch(format!("observations: {a} {what} positions but {b} values"))
        };
        if self.inner_positions.len() != self.inner_depths.len() {
            return Err(mismatch("inner", self.inner_positions.len(), self.inner_depths.len()));
        }
        if self.surface_positions.len() != self.surface_normals.len() {
            return Err(mismatch(
                "surface",
                self.surface_positions.len(),
                self.surface_normals.len(),
            ));
        }
        let bad = |what: &'static str, index: usize, value: String| {
            geometry("observations", tessera_core::GeometryError::NonFinite { what, index, value })
        };
        for (i, (p, d)) in self.inner_positions.iter().zip(&self.inner_depths).enumerate() {
            if !p.is_finite() || !d.is_finite() {
                return Err(bad("inner point", i, format!("{p:?}, depth {d}")));
            }
        }
        for (i, (p, n)) in self.surface_positions.iter().zip(&self.surface_normals).enumerate() {
            if !p.is_finite() || !n.is_finite() {
                return Err(bad("surface point", i, format!("{p:?}, normal {n:?}")));
            }
        }
        Ok(())
    }
}

/// The observations of frame number `frame`: the sites and depths of its tessellation (none
/// when `tessellation` is `None`, for example when the frame could not be tessellated) and a
/// seeded subsample of its cloud's oriented points (points with a zero normal are left out).
///
/// # Errors
/// [`TrackError::MissingNormals`] for a non-empty cloud without normals,
/// [`TrackError::Geometry`] for malformed inputs.
pub fn observe(
    tessellation: Option<&Tessellation>,
    cloud: &PointCloud,
    frame: i64,
    settings: &ObserveSettings,
) -> Result<Observations, TrackError> {
    if let Some(t) = tessellation {
        t.validate().map_err(|e| geometry(format!("frame {frame} tessellation"), e))?;
    }
    observe_points(tessellation.map(|t| (&t.sites[..], &t.depth[..])), cloud, frame, settings)
}

/// [`observe`] from the inner points alone: `inner` holds the frame's CVT sites and their
/// cells' depths (as `tessera_cvt::cvt_sites_with` gives them, without the cells'
/// polyhedra), or `None`.
///
/// # Errors
/// [`TrackError::Mismatch`] when `inner`'s two arrays differ in length,
/// [`TrackError::Geometry`] for a value that is not finite, and the errors of [`observe`].
pub fn observe_points(
    inner: Option<(&[DVec3], &[f64])>,
    cloud: &PointCloud,
    frame: i64,
    settings: &ObserveSettings,
) -> Result<Observations, TrackError> {
    settings.validate()?;
    let mut obs = Observations::default();
    if let Some((sites, depths)) = inner {
        obs.inner_positions = sites.to_vec();
        obs.inner_depths = depths.to_vec();
        obs.validate()?;
    }
    if cloud.is_empty() {
        return Ok(obs);
    }
    cloud.validate().map_err(|e| geometry(format!("frame {frame} cloud"), e))?;
    let Some(normals) = &cloud.normals else {
        return Err(TrackError::MissingNormals { what: format!("frame {frame} cloud") });
    };
    let usable: Vec<usize> =
        (0..cloud.len()).filter(|&i| normals[i].length_squared() > 1e-12).collect();
    let seed = Rng::stream(settings.seed, frame as u64).next_u64();
    let picked = crate::template::subsample(&usable, settings.surface_points, seed);
    obs.surface_positions = picked.iter().map(|&i| cloud.positions[i]).collect();
    obs.surface_normals = picked.iter().map(|&i| normals[i].normalize()).collect();
    Ok(obs)
}
