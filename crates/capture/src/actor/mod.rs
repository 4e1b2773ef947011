//! The built-in procedural actor: a human figure (or, trotting, a four-legged animal) made in
//! code, no files needed.
//!
//! The body is a smooth union of tapered capsules and ellipsoids, one or two per bone
//! ([`body`]). Its rest-pose surface is extracted once by marching tetrahedra (a closed,
//! consistently oriented manifold), then animated by linear blend skinning: every vertex takes
//! its four most influential bones, with weights falling off as a Gaussian of how much farther
//! each bone's own primitives are than the nearest ones. The bones follow a periodic motion
//! ([`motion`]), and the whole figure is lifted so that its lowest point touches the ground
//! (y = 0) at every contact. Topology never changes, so every frame is closed.

pub mod body;
pub mod motion;

use glam::{Mat4, Quat, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tessera_core::settings::{SettingVisitor, Walk, number_f32};
use tessera_core::{RigidPose, TriMesh};

use crate::error::check_number;
use crate::extract::{Grid, extract_surface};
use crate::{CaptureError, Motion};
use body::{
    BONE_COUNT, Body, L_FOOT, L_FOREARM, L_HAND, L_SHIN, R_FOOT, R_FOREARM, R_HAND, R_SHIN,
};

/// How the procedural actor is built and how it moves (the `[actor]` table of
/// [`crate::CaptureSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorSettings {
    /// Grid spacing of the surface extraction, metres. Default 0.02, which gives triangles
    /// about 1 cm across (marching tetrahedra cut each grid cube in six), about 36 000 for a
    /// 1.8 m figure; halving it gives four times as many. Must be in \[0.003, 0.04\].
    pub resolution: f32,
    /// Standing height of the figure, metres, above 0 and at most 100 (and at least 45
    /// times the resolution). Default 1.8.
    pub height: f32,
    /// Blend radius of the smooth union between body parts, metres (for a 1.8 m figure; it
    /// scales with the height), at least 0. Default 0.03.
    pub blend_radius: f32,
    /// Width of the skinning weights' fall-off across a joint, metres, above 0. Default 0.025.
    pub skin_falloff: f32,
    /// Forward speed of the runner along +Z, metres per second; 0 runs on a treadmill.
    /// Default 3.0. The other motions stay in place.
    pub speed: f32,
    /// Duration of one motion cycle, seconds, above 0. Default 0.84 (RUNNER: 3 cycles in
    /// 126 frames at 50 fps).
    pub cycle: f32,
}

impl Default for ActorSettings {
    fn default() -> Self {
        ActorSettings {
            resolution: 0.02,
            height: 1.8,
            blend_radius: 0.03,
            skin_falloff: 0.025,
            speed: 3.0,
            cycle: 0.84,
        }
    }
}

impl ActorSettings {
    /// Checks every field, naming the first bad one by its key in
    /// [`crate::CaptureSettings`]' form (`actor.height`).
    ///
    /// # Errors
    /// [`CaptureError::InvalidSetting`].
    pub fn validate(&self) -> Result<(), CaptureError> {
        let r = f64::from(self.resolution);
        if !(0.003..=0.04).contains(&r) {
            return Err(CaptureError::InvalidSetting {
                name: "actor.resolution",
                value: format!("{}", self.resolution),
                reason: "must be between 0.003 and 0.04 m",
            });
        }
        check_number("actor.height", self.height.into(), 0.0, true, "must be a positive length")?;
        if self.height > 100.0 {
            return Err(CaptureError::InvalidSetting {
                name: "actor.height",
                value: format!("{}", self.height),
                reason: "must be at most 100 m",
            });
        }
        if self.resolution > self.height / 45.0 * 1.0001 {
            return Err(CaptureError::InvalidSetting {
                name: "actor.resolution",
                value: format!("{}", self.resolution),
                reason: "must be at most 1/45 of the height, or the limbs are lost",
            });
        }
        check_number("actor.blend_radius", self.blend_radius.into(), 0.0, false, "must be >= 0")?;
        check_number("actor.skin_falloff", self.skin_falloff.into(), 0.0, true, "must be > 0")?;
        check_number("actor.speed", self.speed.into(), f64::NEG_INFINITY, true, "must be finite")?;
        check_number("actor.cycle", self.cycle.into(), 0.0, true, "must be a positive duration")
    }
}

impl Walk for ActorSettings {
    fn walk(&mut self, v: &mut dyn SettingVisitor) {
        number_f32(v, "resolution", &mut self.resolution, 0.003..=0.04, "m");
        number_f32(v, "height", &mut self.height, 0.5..=3.0, "m");
        number_f32(v, "blend_radius", &mut self.blend_radius, 0.0..=0.1, "m");
        number_f32(v, "skin_falloff", &mut self.skin_falloff, 0.005..=0.1, "m");
        number_f32(v, "speed", &mut self.speed, 0.0..=10.0, "m/s");
        number_f32(v, "cycle", &mut self.cycle, 0.2..=3.0, "s");
    }
}

/// A bound on how fast the body's distance field changes (its ellipsoids are bounds, not
/// exact distances, so slightly more than 1), for narrow-band sampling.
const SDF_LIPSCHITZ: f32 = 2.0;

/// The most grid points an extraction may use (256 MB of samples).
const MAX_GRID_POINTS: usize = 64 << 20;

/// Four bone influences per vertex (structure of arrays).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkinWeights {
    /// Bone indices ([`body`] constants), most influential first.
    pub bones: Vec<[u8; 4]>,
    /// Their weights, summing to one (unused slots weigh 0).
    pub weights: Vec<[f32; 4]>,
}

/// The procedural actor: a closed rest surface, its skinning and a motion.
#[derive(Debug, Clone)]
pub struct ProceduralActor {
    name: String,
    motion: Motion,
    settings: ActorSettings,
    scale: f32,
    body: Body,
    rest: TriMesh,
    skin: SkinWeights,
    /// Vertices of the feet and lower shins, the only ones that can touch the ground.
    foot_vertices: Vec<u32>,
}

impl ProceduralActor {
    /// Builds the actor for `motion`: extracts and skins the rest surface (tens of
    /// milliseconds at the default resolution).
    pub fn new(motion: Motion, settings: &ActorSettings) -> Result<ProceduralActor, CaptureError> {
        settings.validate()?;
        let scale = settings.height / 1.8;
        // The dancer wears a skirt; the trotter is a four-legged animal.
        let body = match motion {
            Motion::Trot => Body::quadruped(settings.height, settings.blend_radius),
            _ => Body::dressed(settings.height, settings.blend_radius, motion == Motion::Dance),
        };
        let h = settings.resolution;
        let (lo, hi) = body.bounds();
        let margin = body.blend + 3.0 * h;
        let origin = lo - Vec3::splat(margin);
        let extent = hi - lo + Vec3::splat(2.0 * margin);
        let cells = (extent / h).ceil().as_dvec3() + 1.0;
        if cells.x * cells.y * cells.z > MAX_GRID_POINTS as f64 {
            return Err(CaptureError::InvalidSetting {
                name: "actor.resolution",
                value: format!("{h}"),
                reason: "is too fine for this height: the extraction grid would pass 64 million points",
            });
        }
        let dims = [cells.x as usize, cells.y as usize, cells.z as usize];
        let grid = Grid { origin, spacing: h, dims };
        let rest = extract_surface(&grid, |p| body.distance(p), SDF_LIPSCHITZ);
        let topo = rest.topology();
        if !topo.is_watertight() || topo.components != 1 {
            return Err(CaptureError::ActorExtraction {
                resolution: h,
                reason: format!(
                    "the surface is not one closed piece ({} components, {} boundary, {} \
                     non-manifold, {} misoriented edges)",
                    topo.components,
                    topo.boundary_edges,
                    topo.nonmanifold_edges,
                    topo.misoriented_edges
                ),
            });
        }
        let falloff = settings.skin_falloff * scale;
        let (bones, weights): (Vec<[u8; 4]>, Vec<[f32; 4]>) =
            rest.positions.par_iter().map(|&p| skin_at(&body, p, falloff)).unzip();
        let skin = SkinWeights { bones, weights };
        let foot_vertices = (0..rest.positions.len() as u32)
            .filter(|&v| {
                let b = skin.bones[v as usize][0] as usize;
                // The figure's hands never come this low at rest; the animal's forelegs do.
                matches!(
                    b,
                    L_FOOT | R_FOOT | L_SHIN | R_SHIN | L_HAND | R_HAND | L_FOREARM | R_FOREARM
                ) && rest.positions[v as usize].y < 0.15 * scale
            })
            .collect();
        Ok(ProceduralActor {
            name: format!("builtin:{}", motion.name()),
            motion,
            settings: settings.clone(),
            scale,
            body,
            rest,
            skin,
            foot_vertices,
        })
    }

    /// The source name (`builtin:runner`, ...).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The motion it performs.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &ActorSettings {
        &self.settings
    }

    /// The closed rest-pose surface (standing, arms 25 degrees from the body).
    pub fn rest_mesh(&self) -> &TriMesh {
        &self.rest
    }

    /// The skinning weights of the rest surface's vertices.
    pub fn skin(&self) -> &SkinWeights {
        &self.skin
    }

    /// The body (bones and primitives) in the rest pose.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The rest-to-posed rigid transform of every bone at time `t` (seconds), feet on the
    /// ground at contact.
    pub fn bone_poses(&self, t: f32) -> [RigidPose; BONE_COUNT] {
        let phase = if self.motion == Motion::Rest { 0.0 } else { t / self.settings.cycle };
        let local = self.motion.local_pose(phase, self.scale);
        let forward = if self.motion.travels() { self.settings.speed * t } else { 0.0 };
        let mut world = [RigidPose::IDENTITY; BONE_COUNT];
        for (b, bone) in self.body.bones.iter().enumerate() {
            let r = local.rotations[b];
            let joint = RigidPose::new(bone.pivot - r * bone.pivot, r);
            world[b] = match bone.parent {
                Some(p) => world[p].compose(&joint),
                None => RigidPose::from_translation(Vec3::new(0.0, 0.0, forward)).compose(&joint),
            };
        }
        // Lift the figure so that its lowest foot vertex is at the lift above the ground.
        let mut lowest = f32::INFINITY;
        for &v in &self.foot_vertices {
            let p = self.skin_point(v as usize, &world);
            lowest = lowest.min(p.y);
        }
        if lowest.is_finite() {
            let dy = local.lift - lowest;
            for pose in &mut world {
                pose.translation.y += dy;
            }
        }
        world
    }

    fn skin_point(&self, v: usize, world: &[RigidPose; BONE_COUNT]) -> Vec3 {
        let r = self.rest.positions[v];
        let (bones, weights) = (self.skin.bones[v], self.skin.weights[v]);
        let mut p = Vec3::ZERO;
        for k in 0..4 {
            if weights[k] > 0.0 {
                p += world[bones[k] as usize].transform_point(r) * weights[k];
            }
        }
        p
    }

    /// Vertex positions of the surface at time `t` (seconds).
    pub fn skinned_positions(&self, t: f32) -> Vec<Vec3> {
        let mats = self.bone_matrices(t);
        (0..self.rest.positions.len())
            .into_par_iter()
            .map(|v| self.blend(v, &mats).transform_point3(self.rest.positions[v]))
            .collect()
    }

    /// The rest-to-posed transform of every vertex at time `t`: the weighted sum of its bones'
    /// matrices (linear blend skinning).
    pub fn skinned_transforms(&self, t: f32) -> Vec<Mat4> {
        let mats = self.bone_matrices(t);
        (0..self.rest.positions.len()).into_par_iter().map(|v| self.blend(v, &mats)).collect()
    }

    fn bone_matrices(&self, t: f32) -> [Mat4; BONE_COUNT] {
        self.bone_poses(t).map(|p| Mat4::from_rotation_translation(p.rotation, p.translation))
    }

    fn blend(&self, v: usize, mats: &[Mat4; BONE_COUNT]) -> Mat4 {
        let (bones, weights) = (self.skin.bones[v], self.skin.weights[v]);
        let mut m = mats[bones[0] as usize] * weights[0];
        for k in 1..4 {
            if weights[k] > 0.0 {
                m += mats[bones[k] as usize] * weights[k];
            }
        }
        m
    }

    /// Rigid poses that carry each point, given at time `t0`, along the actor's motion to each
    /// of `times` (frame-major: `poses[f * points.len() + i]`).
    ///
    /// Each point is first brought back to the rest pose (solving the skinning equation for
    /// it), its bone weights are evaluated there as for a surface vertex, and at every time its
    /// position is the skinned one and its rotation the normalised blend of its bones'
    /// rotations relative to `t0`. Points on the surface therefore move exactly with it.
    pub fn carry_points(
        &self,
        points: &[Vec3],
        t0: f32,
        times: &[f32],
    ) -> Result<Vec<RigidPose>, CaptureError> {
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(CaptureError::NonFinitePoint {
                what: "cell point",
                index: i,
                value: format!("{:?}", points[i]),
            });
        }
        let world0 = self.bone_poses(t0);
        let worlds: Vec<[RigidPose; BONE_COUNT]> =
            times.iter().map(|&t| self.bone_poses(t)).collect();
        let falloff = self.settings.skin_falloff * self.scale;
        let per_point: Vec<Vec<RigidPose>> = points
            .par_iter()
            .map(|&p0| {
                let (rest, bones, weights) = self.unskin(p0, &world0, falloff);
                worlds
                    .iter()
                    .map(|world| {
                        let mut p = Vec3::ZERO;
                        let mut q = glam::Vec4::ZERO;
                        let reference = world[bones[0] as usize].rotation
                            * world0[bones[0] as usize].rotation.inverse();
                        for k in 0..4 {
                            if weights[k] <= 0.0 {
                                continue;
                            }
                            let b = bones[k] as usize;
                            p += world[b].transform_point(rest) * weights[k];
                            let rel = world[b].rotation * world0[b].rotation.inverse();
                            let v = glam::Vec4::from(rel);
                            let sign =
                                if v.dot(glam::Vec4::from(reference)) < 0.0 { -1.0 } else { 1.0 };
                            q += v * (sign * weights[k]);
                        }
                        let rotation = Quat::from_vec4(q).normalize();
                        RigidPose::new(p - rotation * p0, rotation)
                    })
                    .collect()
            })
            .collect();
        let n = points.len();
        let mut poses = vec![RigidPose::IDENTITY; n * times.len()];
        for (i, track) in per_point.into_iter().enumerate() {
            for (f, pose) in track.into_iter().enumerate() {
                poses[f * n + i] = pose;
            }
        }
        Ok(poses)
    }

    /// The rest position of a point seen at `world` pose, with its skinning there: starts from
    /// the bone whose primitives the unposed point is closest to, then solves the skinning
    /// equation `p = M(r) r` for `r`.
    fn unskin(
        &self,
        p: Vec3,
        world: &[RigidPose; BONE_COUNT],
        falloff: f32,
    ) -> (Vec3, [u8; 4], [f32; 4]) {
        let mut best = (f32::INFINITY, p);
        for (b, pose) in world.iter().enumerate() {
            let r = pose.inverse().transform_point(p);
            let d = self.body.bone_distances(r)[b];
            if d < best.0 {
                best = (d, r);
            }
        }
        let skinned = |r: Vec3| {
            let (bones, weights) = skin_at(&self.body, r, falloff);
            let mut q = Vec3::ZERO;
            for k in 0..4 {
                if weights[k] > 0.0 {
                    q += world[bones[k] as usize].transform_point(r) * weights[k];
                }
            }
            q
        };
        // Newton's method on skinned(r) = p with a finite-difference Jacobian and a halving
        // line search: the plain fixed-point iteration does not contract near bent joints.
        let mut r = best.1;
        let mut residual = skinned(r) - p;
        let step = 1e-4 * self.scale;
        for _ in 0..20 {
            if residual.length() < 1e-6 {
                break;
            }
            let base = skinned(r);
            let jacobian = glam::Mat3::from_cols(
                (skinned(r + Vec3::X * step) - base) / step,
                (skinned(r + Vec3::Y * step) - base) / step,
                (skinned(r + Vec3::Z * step) - base) / step,
            );
            let det = jacobian.determinant();
            if !det.is_finite() || det.abs() <= 1e-9 {
                break;
            }
            let mut delta = -(jacobian.inverse() * residual);
            let max_step = 0.05 * self.scale;
            if delta.length() > max_step {
                delta *= max_step / delta.length();
            }
            let mut improved = false;
            for _ in 0..8 {
                let candidate = r + delta;
                let res = skinned(candidate) - p;
                if res.length() < residual.length() {
                    r = candidate;
                    residual = res;
                    improved = true;
                    break;
                }
                delta *= 0.5;
            }
            if !improved {
                break;
            }
        }
        let (bones, weights) = skin_at(&self.body, r, falloff);
        (r, bones, weights)
    }
}

/// The four most influential bones at rest position `p` and their normalised weights: a
/// Gaussian of how much farther each bone's primitives are than the nearest bone's.
fn skin_at(body: &Body, p: Vec3, falloff: f32) -> ([u8; 4], [f32; 4]) {
    let d = body.bone_distances(p);
    let nearest = d.iter().copied().fold(f32::INFINITY, f32::min);
    let mut w = [0.0f32; BONE_COUNT];
    for b in 0..BONE_COUNT {
        let x = (d[b] - nearest) / falloff;
        w[b] = (-x * x).exp();
    }
    // The four largest, ties to the lower index (deterministic).
    let mut order: [usize; BONE_COUNT] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
    let mut bones = [0u8; 4];
    let mut weights = [0.0f32; 4];
    let mut total = 0.0;
    for k in 0..4 {
        let b = order[k];
        bones[k] = b as u8;
        weights[k] = if w[b] < 1e-4 { 0.0 } else { w[b] };
        total += weights[k];
    }
    // The nearest bone has weight 1 before normalising, so the total is at least 1.
    for wk in &mut weights {
        *wk /= total;
    }
    (bones, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extract::marching_tetrahedra;

    #[test]
    fn narrow_band_sampling_gives_the_same_body_mesh() {
        let body = Body::new(1.8, 0.03);
        let h = ActorSettings::default().resolution;
        let (lo, hi) = body.bounds();
        let origin = lo - Vec3::splat(0.15);
        let dims = ((hi - lo + Vec3::splat(0.3)) / h).ceil().as_uvec3() + 1;
        let grid =
            Grid { origin, spacing: h, dims: [dims.x as usize, dims.y as usize, dims.z as usize] };
        let full = marching_tetrahedra(&grid, &grid.sample(|p| body.distance(p)));
        let band =
            marching_tetrahedra(&grid, &grid.sample_band(|p| body.distance(p), SDF_LIPSCHITZ));
        assert_eq!(full, band);
    }

    #[test]
    fn skin_weights_are_normalised_and_follow_the_nearest_bone() {
        let body = Body::new(1.8, 0.03);
        // Mid-shin: all weight on the shin; the knee: shared between thigh and shin.
        let (b, w) = skin_at(&body, Vec3::new(0.10, 0.30, 0.06), 0.025);
        assert_eq!(b[0] as usize, L_SHIN);
        assert!(w[0] > 0.99, "{w:?}");
        let (b, w) = skin_at(&body, Vec3::new(0.10, 0.50, 0.062), 0.025);
        let thigh = b
            .iter()
            .zip(w)
            .filter(|(b, _)| **b as usize == body::L_THIGH)
            .map(|(_, w)| w)
            .sum::<f32>();
        assert!((0.2..0.8).contains(&thigh), "{b:?} {w:?}");
        for p in [Vec3::new(0.0, 1.7, 0.1), Vec3::new(0.4, 0.9, 0.0), Vec3::ZERO] {
            let (_, w) = skin_at(&body, p, 0.025);
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            assert!(w.windows(2).all(|x| x[0] >= x[1]));
        }
    }
}
