//! The changing shapes of a morph in the exports that can carry them: which bodies morph, and
//! each one's polyhedron at a recorded frame (tessera-effects' [`MorphShape`], built once per
//! body, in the body's rest frame, placed by its recorded pose like any cell).
//!
//! The per-frame meshes, the USD and the glTF's node layout carry them (a morphing cell is
//! written with its morph shape's triangles: in the USD its points per frame, in the glTF a
//! mesh of its own with morph targets and animated weights); the skinned glTF layout and the
//! VAT, whose cells are rigid joints and rigid pieces, keep each body's source cell. Each
//! exporter builds the shapes it needs (about 0.4 s for 5000 morphing cells on 2 cores).

use rayon::prelude::*;
use tessera_core::Tessellation;
use tessera_core::glam::DVec3;
use tessera_effects::{MorphShape, ShapeSchedule};

use super::ExportError;

/// A morph's shapes as the exports take them: the target performance's template and the
/// schedules the simulation's morphs handed over.
#[derive(Debug, Clone, Copy)]
pub struct MorphShapes<'a> {
    /// The target performance's template tessellation.
    pub target: &'a Tessellation,
    /// One schedule per morph effect.
    pub schedules: &'a [ShapeSchedule],
}

/// One morphing body: its shape and when it changes.
#[derive(Debug, Clone)]
pub(crate) struct BodyMorph {
    pub shape: MorphShape,
    schedule: usize,
    entry: usize,
}

/// Every body's morph (the first schedule that names it), `None` for bodies that keep their
/// cell.
#[derive(Debug, Clone, Default)]
pub(crate) struct BodyShapes {
    per_body: Vec<Option<BodyMorph>>,
    schedules: Vec<ShapeSchedule>,
}

impl BodyShapes {
    /// The shapes of `bodies` bodies of a recording made on `source`; empty without a morph.
    pub(crate) fn new(
        source: &Tessellation,
        morph: Option<&MorphShapes<'_>>,
        bodies: usize,
    ) -> Result<BodyShapes, ExportError> {
        let Some(m) = morph else { return Ok(BodyShapes::default()) };
        let mut which: Vec<Option<(usize, usize)>> = vec![None; bodies];
        for (k, s) in m.schedules.iter().enumerate() {
            for e in 0..s.len() {
                if let Some(slot) = which.get_mut(s.body[e] as usize)
                    && slot.is_none()
                {
                    *slot = Some((k, e));
                }
            }
        }
        let per_body = which
            .par_iter()
            .map(|w| {
                let Some((k, e)) = *w else { return Ok(None) };
                let shape = m.schedules[k]
                    .shape(e, source, m.target)
                    .map_err(|err| ExportError::BadMorph { entry: e, reason: err.to_string() })?;
                Ok(Some(BodyMorph { shape, schedule: k, entry: e }))
            })
            .collect::<Result<Vec<_>, ExportError>>()?;
        Ok(BodyShapes { per_body, schedules: m.schedules.to_vec() })
    }

    /// Body `b`'s morph, if it morphs.
    pub(crate) fn of(&self, b: usize) -> Option<&BodyMorph> {
        self.per_body.get(b).and_then(Option::as_ref)
    }

    /// The blend of body `b`'s shape at time `t`: `None` when it does not morph.
    pub(crate) fn blend(&self, b: usize, t: f64) -> Option<f64> {
        let m = self.of(b)?;
        Some(self.schedules[m.schedule].progress(m.entry, t))
    }

    /// Body `b`'s polyhedron vertices at time `t` (rest frame) when it morphs and its morph
    /// has begun; `None` while it has its own cell's shape.
    pub(crate) fn vertices_at(&self, b: usize, t: f64) -> Option<Vec<DVec3>> {
        let s = self.blend(b, t)?;
        (s > 0.0).then(|| self.per_body[b].as_ref().map(|m| m.shape.vertices_at(s)))?
    }
}
