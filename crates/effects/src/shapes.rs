//! The shapes of a morph: each morphing body's polyhedron changes from its source cell's to
//! its target cell's along the exact Minkowski interpolation of the two convex polyhedra (see
//! [`crate::morph`]'s module docs), on a per-body time curve. A module of its own, below both
//! the effect interface (whose outputs carry a [`ShapeSchedule`]) and the morph effect.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tessera_core::{Tessellation, TriMesh};

use crate::EffectError;
use crate::hull::convex_hull;

/// The time curve of each cell's morph (serde: `"linear"`, `"smooth"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Easing {
    /// Constant speed.
    Linear,
    /// Smoothstep `3 s^2 - 2 s^3`: starts and ends at rest (default).
    #[default]
    Smooth,
}

impl Easing {
    /// The eased progress for a linear progress `p` (clamped to \[0, 1\]).
    pub fn apply(self, p: f64) -> f64 {
        let p = p.clamp(0.0, 1.0);
        match self {
            Easing::Linear => p,
            Easing::Smooth => p * p * (3.0 - 2.0 * p),
        }
    }
}

/// Which bodies change shape, from which cell into which, and when: the per-body output of a
/// morph that exports and the viewer need besides the recorded poses. Structure of arrays, one
/// entry per morphing body, in morph order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShapeSchedule {
    /// The time curve of every entry.
    pub easing: Easing,
    /// The body.
    pub body: Vec<u32>,
    /// Its source cell (the cell whose polyhedron the body has in the simulation).
    pub source_cell: Vec<u32>,
    /// The target cell it becomes (a cell of the target tessellation).
    pub target_cell: Vec<u32>,
    /// When its morph starts, seconds.
    pub start: Vec<f64>,
    /// When it ends, seconds.
    pub end: Vec<f64>,
    /// Whether it shrinks to nothing (and is hidden from its end on).
    pub vanish: Vec<bool>,
}

impl ShapeSchedule {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.body.len()
    }

    /// Whether there is no entry.
    pub fn is_empty(&self) -> bool {
        self.body.is_empty()
    }

    /// The entry of `body`, if it morphs.
    pub fn entry_of(&self, body: u32) -> Option<usize> {
        self.body.iter().position(|&b| b == body)
    }

    /// The shape blend of entry `e` at time `t`: 0 before its start, 1 after its end, eased
    /// in between.
    ///
    /// # Panics
    /// If `e >= self.len()`.
    pub fn progress(&self, e: usize, t: f64) -> f64 {
        let span = self.end[e] - self.start[e];
        let p = if span > 0.0 {
            (t - self.start[e]) / span
        } else if t >= self.start[e] {
            1.0
        } else {
            0.0
        };
        self.easing.apply(p)
    }

    /// The morph shape of entry `e`, from the source cell's polyhedron to the target cell's,
    /// both in the source cell's rest frame (to be placed by the body's recorded pose).
    pub fn shape(
        &self,
        e: usize,
        source: &Tessellation,
        target: &Tessellation,
    ) -> Result<MorphShape, EffectError> {
        if e >= self.len() {
            return Err(EffectError::NoSuchBody { what: "entry", index: e, count: self.len() });
        }
        morph_shape(
            source,
            self.source_cell[e] as usize,
            target,
            self.target_cell[e] as usize,
            self.vanish[e],
        )
    }

    /// The polyhedron of `body` at time `t`, in the source cell's rest frame (the recorded
    /// pose places it), as a triangle mesh: `None` if the body does not morph (it keeps its
    /// cell's polyhedron).
    pub fn polyhedron_at(
        &self,
        body: u32,
        t: f64,
        source: &Tessellation,
        target: &Tessellation,
    ) -> Result<Option<TriMesh>, EffectError> {
        let Some(e) = self.entry_of(body) else { return Ok(None) };
        let shape = self.shape(e, source, target)?;
        Ok(Some(shape.mesh_at(self.progress(e, t))))
    }
}

/// The exact Minkowski interpolation between two convex polyhedra (module docs): vertices that
/// move linearly from `from` (at `s = 0`) to `to` (at `s = 1`) and triangles that stay valid
/// for every `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphShape {
    /// Each vertex at `s = 0`: a vertex of the first polyhedron.
    pub from: Vec<DVec3>,
    /// Each vertex at `s = 1`: a vertex of the second polyhedron.
    pub to: Vec<DVec3>,
    /// Triangles, counter-clockwise seen from outside. At `s = 0` and `s = 1` some collapse
    /// (zero area); in between none does.
    pub triangles: Vec<[u32; 3]>,
    /// The volumes of the two polyhedra (`s = 0`, `s = 1`), cubic metres.
    pub end_volumes: [f64; 2],
    /// The centroids of the two polyhedra (a single point's own position).
    pub end_centroids: [DVec3; 2],
}

impl MorphShape {
    /// The interpolation from polyhedron `a` to polyhedron `b`, given by their vertices (only
    /// their convex hulls matter; `b` may be a single point, which the shape shrinks to).
    /// `None` if the blend spans no volume.
    pub fn new(a: &[DVec3], b: &[DVec3]) -> Option<MorphShape> {
        if a.is_empty() || b.is_empty() {
            return None;
        }
        let nb = b.len();
        let mids: Vec<DVec3> =
            a.iter().flat_map(|&p| b.iter().map(move |&q| (p + q) * 0.5)).collect();
        let hull = convex_hull(&mids)?;
        // Keep only the pairs that are hull vertices, renumbered.
        let mut index = vec![u32::MAX; mids.len()];
        let (mut from, mut to) = (Vec::new(), Vec::new());
        let mut triangles = Vec::with_capacity(hull.triangles.len());
        for t in &hull.triangles {
            let mut out = [0u32; 3];
            for (k, &v) in t.iter().enumerate() {
                let v = v as usize;
                if index[v] == u32::MAX {
                    index[v] = from.len() as u32;
                    from.push(a[v / nb]);
                    to.push(b[v % nb]);
                }
                out[k] = index[v];
            }
            triangles.push(out);
        }
        let mut shape = MorphShape {
            from,
            to,
            triangles,
            end_volumes: [0.0; 2],
            end_centroids: [DVec3::ZERO; 2],
        };
        for (k, s) in [0.0, 1.0].into_iter().enumerate() {
            let v = shape.minkowski_at(s);
            let (volume, centroid) = volume_centroid(&v, &shape.triangles);
            shape.end_volumes[k] = volume;
            shape.end_centroids[k] = centroid;
        }
        Some(shape)
    }

    /// Vertex positions of the exact Minkowski combination `(1 - s) A + s B`. Its volume can
    /// exceed both end volumes (a flat plate blended with an upright one passes through a
    /// box); [`MorphShape::vertices_at`] scales it back.
    pub fn minkowski_at(&self, s: f64) -> Vec<DVec3> {
        self.from.iter().zip(&self.to).map(|(&a, &b)| a * (1.0 - s) + b * s).collect()
    }

    /// The centre [`MorphShape::vertices_at`] scales about at blend `s`: the blend of the two
    /// centroids, a point of the Minkowski combination.
    pub fn centre_at(&self, s: f64) -> DVec3 {
        self.end_centroids[0] * (1.0 - s) + self.end_centroids[1] * s
    }

    /// The volume the shape has at blend `s`: the linear blend of the two end volumes.
    pub fn target_volume_at(&self, s: f64) -> f64 {
        self.end_volumes[0] * (1.0 - s) + self.end_volumes[1] * s
    }

    /// The factor [`MorphShape::vertices_at`] scales the Minkowski combination by at blend
    /// `s` (1 at both ends).
    pub fn scale_at(&self, s: f64) -> f64 {
        if s <= 0.0 || s >= 1.0 {
            return 1.0;
        }
        let (raw, _) = volume_centroid(&self.minkowski_at(s), &self.triangles);
        if raw > 1e-30 { (self.target_volume_at(s) / raw).cbrt() } else { 1.0 }
    }

    /// Vertex positions at blend `s` (0 = the first polyhedron, 1 = the second): the
    /// Minkowski combination scaled about [`MorphShape::centre_at`] so that its volume is
    /// [`MorphShape::target_volume_at`]. Convex (a scaled convex polyhedron), exact at both
    /// ends, its volume moving linearly between the two; smooth in `s`, with the same
    /// triangles throughout (nothing flickers between frames). Written in terms of fixed
    /// vectors, it is `from + s (to - from) + (k - 1)(1 - s)(from - c0) + (k - 1) s (to - c1)`
    /// with `k` the scale and `c0`, `c1` the end centroids: morph targets with per-frame
    /// weights (the glTF export splits the last two by the sign of `k - 1`, so that no
    /// weight is negative).
    pub fn vertices_at(&self, s: f64) -> Vec<DVec3> {
        let raw = self.minkowski_at(s);
        let k = self.scale_at(s);
        if k == 1.0 {
            return raw;
        }
        let c = self.centre_at(s);
        raw.into_iter().map(|v| c + (v - c) * k).collect()
    }

    /// The shape at blend `s` as a triangle mesh.
    pub fn mesh_at(&self, s: f64) -> TriMesh {
        TriMesh {
            positions: self.vertices_at(s).iter().map(|v| v.as_vec3()).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Volume at blend `s`, cubic metres (of [`MorphShape::vertices_at`]).
    pub fn volume_at(&self, s: f64) -> f64 {
        volume_centroid(&self.vertices_at(s), &self.triangles).0
    }
}

/// Volume and centroid of a closed triangle mesh (the vertices' mean where it has no volume).
fn volume_centroid(v: &[DVec3], triangles: &[[u32; 3]]) -> (f64, DVec3) {
    let Some(&o) = v.first() else { return (0.0, DVec3::ZERO) };
    let (mut volume, mut moment) = (0.0, DVec3::ZERO);
    for t in triangles {
        let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        let tet = (a - o).dot((b - o).cross(c - o)) / 6.0;
        volume += tet;
        moment += (o + a + b + c) * (tet / 4.0);
    }
    let scale = v.iter().fold(0.0f64, |m, p| m.max((*p - o).length()));
    if volume.abs() > 1e-12 * scale.powi(3).max(1e-300) {
        (volume, moment / volume)
    } else {
        (volume, v.iter().sum::<DVec3>() / v.len() as f64)
    }
}

/// The morph shape from source cell `sc` to target cell `tc` in the source cell's rest frame
/// (the target's vertices moved by the difference of the centroids); with `vanish`, to the
/// source centroid alone.
pub fn morph_shape(
    source: &Tessellation,
    sc: usize,
    target: &Tessellation,
    tc: usize,
    vanish: bool,
) -> Result<MorphShape, EffectError> {
    let bad = |which, cell, reason| EffectError::Hull { which, cell, reason };
    if sc >= source.len() {
        return Err(bad("source", sc, "no such cell"));
    }
    if tc >= target.len() {
        return Err(bad("target", tc, "no such cell"));
    }
    let a = source.polyhedra.cell(sc).vertices;
    let cs = source.centroids[sc];
    let b: Vec<DVec3> = if vanish {
        vec![cs]
    } else {
        let ct = target.centroids[tc];
        target.polyhedra.cell(tc).vertices.iter().map(|&v| v - ct + cs).collect()
    };
    if convex_hull(a).is_none() {
        return Err(bad("source", sc, "its vertices span no volume"));
    }
    if !vanish && convex_hull(&b).is_none() {
        return Err(bad("target", tc, "its vertices span no volume"));
    }
    MorphShape::new(a, &b).ok_or(bad("source", sc, "the blend spans no volume"))
}
