//! The procedural actor's body in its rest pose: a bone hierarchy and the primitives
//! (tapered capsules and ellipsoids) that each bone carries, blended by a smooth union.
//!
//! The rest pose stands upright on the ground (y = 0), facing +Z, with the arms hanging 25
//! degrees away from the body so that they do not blend into the torso. Measurements are for a
//! figure 1.8 m tall and scaled to the height asked for.

use glam::Vec3;

/// Index of a bone in [`bones`].
pub type BoneId = usize;

/// The pelvis, root of the hierarchy.
pub const PELVIS: BoneId = 0;
/// The lower back / abdomen.
pub const SPINE: BoneId = 1;
/// The chest and shoulder girdle.
pub const CHEST: BoneId = 2;
/// The neck.
pub const NECK: BoneId = 3;
/// The head.
pub const HEAD: BoneId = 4;
/// Left upper arm (the figure's left, +X).
pub const L_UPPER_ARM: BoneId = 5;
/// Left forearm.
pub const L_FOREARM: BoneId = 6;
/// Left hand.
pub const L_HAND: BoneId = 7;
/// Right upper arm (-X).
pub const R_UPPER_ARM: BoneId = 8;
/// Right forearm.
pub const R_FOREARM: BoneId = 9;
/// Right hand.
pub const R_HAND: BoneId = 10;
/// Left thigh.
pub const L_THIGH: BoneId = 11;
/// Left shin.
pub const L_SHIN: BoneId = 12;
/// Left foot.
pub const L_FOOT: BoneId = 13;
/// Right thigh.
pub const R_THIGH: BoneId = 14;
/// Right shin.
pub const R_SHIN: BoneId = 15;
/// Right foot.
pub const R_FOOT: BoneId = 16;
/// Number of bones.
pub const BONE_COUNT: usize = 17;

/// One bone: its name, its parent and the joint it turns about (rest pose, 1.8 m figure).
#[derive(Debug, Clone, Copy)]
pub struct Bone {
    /// A name for messages and exports.
    pub name: &'static str,
    /// The parent bone, `None` for the root.
    pub parent: Option<BoneId>,
    /// The joint position in the rest pose, metres.
    pub pivot: Vec3,
}

/// Half the shoulder width at the shoulder joints.
const SHOULDER_X: f32 = 0.18;
/// Shoulder joint height.
const SHOULDER_Y: f32 = 1.43;
/// Arm abduction in the rest pose, radians (25 degrees).
pub const REST_ABDUCTION: f32 = 25.0 * std::f32::consts::PI / 180.0;
const UPPER_ARM_LEN: f32 = 0.29;
const FOREARM_LEN: f32 = 0.25;
const HIP_X: f32 = 0.095;
const HIP_Y: f32 = 0.92;
const KNEE: Vec3 = Vec3::new(0.10, 0.50, 0.01);
const ANKLE: Vec3 = Vec3::new(0.10, 0.085, -0.01);

/// The rest direction of an arm (pointing down and away from the body); `side` is +1 for the
/// left arm (+X), -1 for the right.
pub fn arm_direction(side: f32) -> Vec3 {
    Vec3::new(side * REST_ABDUCTION.sin(), -REST_ABDUCTION.cos(), 0.0)
}

fn shoulder(side: f32) -> Vec3 {
    Vec3::new(side * SHOULDER_X, SHOULDER_Y, 0.0)
}

fn elbow(side: f32) -> Vec3 {
    shoulder(side) + arm_direction(side) * UPPER_ARM_LEN
}

fn wrist(side: f32) -> Vec3 {
    elbow(side) + arm_direction(side) * FOREARM_LEN
}

fn mirror(p: Vec3, side: f32) -> Vec3 {
    Vec3::new(p.x * side, p.y, p.z)
}

/// The bones of a 1.8 m figure, parents before children.
pub fn bones() -> [Bone; BONE_COUNT] {
    let b = |name, parent, pivot| Bone { name, parent, pivot };
    [
        b("pelvis", None, Vec3::new(0.0, 0.97, 0.0)),
        b("spine", Some(PELVIS), Vec3::new(0.0, 1.02, 0.0)),
        b("chest", Some(SPINE), Vec3::new(0.0, 1.20, 0.0)),
        b("neck", Some(CHEST), Vec3::new(0.0, 1.46, -0.01)),
        b("head", Some(NECK), Vec3::new(0.0, 1.58, 0.0)),
        b("upper_arm.L", Some(CHEST), shoulder(1.0)),
        b("forearm.L", Some(L_UPPER_ARM), elbow(1.0)),
        b("hand.L", Some(L_FOREARM), wrist(1.0)),
        b("upper_arm.R", Some(CHEST), shoulder(-1.0)),
        b("forearm.R", Some(R_UPPER_ARM), elbow(-1.0)),
        b("hand.R", Some(R_FOREARM), wrist(-1.0)),
        b("thigh.L", Some(PELVIS), Vec3::new(HIP_X, HIP_Y, 0.0)),
        b("shin.L", Some(L_THIGH), KNEE),
        b("foot.L", Some(L_SHIN), ANKLE),
        b("thigh.R", Some(PELVIS), Vec3::new(-HIP_X, HIP_Y, 0.0)),
        b("shin.R", Some(R_THIGH), mirror(KNEE, -1.0)),
        b("foot.R", Some(R_SHIN), mirror(ANKLE, -1.0)),
    ]
}

/// A solid primitive of the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A capsule from `a` to `b` whose radius goes linearly from `ra` to `rb`.
    Capsule {
        /// First end, metres.
        a: Vec3,
        /// Second end, metres.
        b: Vec3,
        /// Radius at `a`, metres.
        ra: f32,
        /// Radius at `b`, metres.
        rb: f32,
    },
    /// An axis-aligned ellipsoid.
    Ellipsoid {
        /// Centre, metres.
        center: Vec3,
        /// Semi-axes, metres.
        radii: Vec3,
    },
}

impl Shape {
    /// Approximate signed distance (negative inside, metres). Exact for untapered capsules,
    /// a close bound for tapered capsules and ellipsoids.
    pub fn distance(&self, p: Vec3) -> f32 {
        match *self {
            Shape::Capsule { a, b, ra, rb } => {
                let ab = b - a;
                let h = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (p - a - ab * h).length() - (ra + (rb - ra) * h)
            }
            Shape::Ellipsoid { center, radii } => {
                // Inigo Quilez's ellipsoid bound: k0 (k0 - 1) / k1.
                let q = p - center;
                let k0 = (q / radii).length();
                let k1 = (q / (radii * radii)).length();
                if k1 > 0.0 { k0 * (k0 - 1.0) / k1 } else { -radii.min_element() }
            }
        }
    }

    /// The shape scaled about the origin.
    pub fn scaled(&self, s: f32) -> Shape {
        match *self {
            Shape::Capsule { a, b, ra, rb } => {
                Shape::Capsule { a: a * s, b: b * s, ra: ra * s, rb: rb * s }
            }
            Shape::Ellipsoid { center, radii } => {
                Shape::Ellipsoid { center: center * s, radii: radii * s }
            }
        }
    }

    /// A box holding the shape.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Shape::Capsule { a, b, ra, rb } => {
                let (ra, rb) = (Vec3::splat(ra), Vec3::splat(rb));
                ((a - ra).min(b - rb), (a + ra).max(b + rb))
            }
            Shape::Ellipsoid { center, radii } => (center - radii, center + radii),
        }
    }
}

/// A primitive carried by a bone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// The bone that moves it.
    pub bone: BoneId,
    /// Its shape in the rest pose.
    pub shape: Shape,
}

fn capsule(bone: BoneId, a: Vec3, b: Vec3, ra: f32, rb: f32) -> Primitive {
    Primitive { bone, shape: Shape::Capsule { a, b, ra, rb } }
}

fn ellipsoid(bone: BoneId, center: Vec3, radii: Vec3) -> Primitive {
    Primitive { bone, shape: Shape::Ellipsoid { center, radii } }
}

/// A loose skirt for the 1.8 m figure: a bell from the waist to just above the knees,
/// carried by the pelvis (so it turns with the hips; where the thighs reach its hem they carry
/// the hem with them), a little wider across than deep.
pub fn skirt() -> Primitive {
    ellipsoid(PELVIS, Vec3::new(0.0, 0.74, 0.0), Vec3::new(0.25, 0.25, 0.22))
}

/// The bones of the four-legged animal ([`quadruped_primitives`]), on the same indices as the
/// figure's: the pelvis is the hindquarters (the root), the spine the back, the chest the
/// withers, the arms the forelegs (upper leg, lower leg, hoof) and the legs the hind legs. It
/// faces +Z and stands on the ground with its legs straight down.
pub fn quadruped_bones() -> [Bone; BONE_COUNT] {
    let b = |name, parent, pivot| Bone { name, parent, pivot };
    let fore = |side: f32, y: f32| Vec3::new(side * Q_LEG_X, y, Q_FORE_Z);
    let hind = |side: f32, y: f32| Vec3::new(side * Q_LEG_X, y, Q_HIND_Z);
    [
        b("hindquarters", None, Vec3::new(0.0, 0.95, -0.30)),
        b("back", Some(PELVIS), Vec3::new(0.0, 0.96, -0.12)),
        b("withers", Some(SPINE), Vec3::new(0.0, 0.97, 0.15)),
        b("neck", Some(CHEST), Vec3::new(0.0, 1.05, 0.45)),
        b("head", Some(NECK), Vec3::new(0.0, 1.36, 0.68)),
        b("foreleg.L", Some(CHEST), fore(1.0, Q_HIP_Y)),
        b("forearm.L", Some(L_UPPER_ARM), fore(1.0, Q_KNEE_Y)),
        b("forehoof.L", Some(L_FOREARM), fore(1.0, Q_FETLOCK_Y)),
        b("foreleg.R", Some(CHEST), fore(-1.0, Q_HIP_Y)),
        b("forearm.R", Some(R_UPPER_ARM), fore(-1.0, Q_KNEE_Y)),
        b("forehoof.R", Some(R_FOREARM), fore(-1.0, Q_FETLOCK_Y)),
        b("thigh.L", Some(PELVIS), hind(1.0, Q_HIP_Y)),
        b("shank.L", Some(L_THIGH), hind(1.0, Q_KNEE_Y)),
        b("hindhoof.L", Some(L_SHIN), hind(1.0, Q_FETLOCK_Y)),
        b("thigh.R", Some(PELVIS), hind(-1.0, Q_HIP_Y)),
        b("shank.R", Some(R_THIGH), hind(-1.0, Q_KNEE_Y)),
        b("hindhoof.R", Some(R_SHIN), hind(-1.0, Q_FETLOCK_Y)),
    ]
}

/// Half the distance between the animal's left and right legs.
const Q_LEG_X: f32 = 0.11;
/// Where the forelegs and the hind legs stand along the body.
const Q_FORE_Z: f32 = 0.40;
const Q_HIND_Z: f32 = -0.40;
/// Heights of the legs' joints: where a leg leaves the body, the knee (or hock) and the
/// fetlock above the hoof.
const Q_HIP_Y: f32 = 0.85;
const Q_KNEE_Y: f32 = 0.47;
const Q_FETLOCK_Y: f32 = 0.07;

/// The primitives of the four-legged animal in its rest pose (1.5 m to the top of its head and
/// 1.7 m from nose to tail at the default 1.8 m "height", which scales it as it scales the
/// figure). Its legs are thin: 5 to 9 cm across, about two cells of a 5000-cell tessellation
/// of its volume, and its tail 4 to 6 cm.
pub fn quadruped_primitives() -> Vec<Primitive> {
    let mut p = vec![
        ellipsoid(PELVIS, Vec3::new(0.0, 0.95, -0.32), Vec3::new(0.17, 0.19, 0.26)),
        ellipsoid(SPINE, Vec3::new(0.0, 0.97, 0.0), Vec3::new(0.16, 0.18, 0.25)),
        ellipsoid(CHEST, Vec3::new(0.0, 0.98, 0.32), Vec3::new(0.17, 0.21, 0.25)),
        capsule(NECK, Vec3::new(0.0, 1.05, 0.48), Vec3::new(0.0, 1.35, 0.68), 0.075, 0.055),
        ellipsoid(HEAD, Vec3::new(0.0, 1.40, 0.80), Vec3::new(0.07, 0.08, 0.15)),
        // The tail hangs from the hindquarters, rigid.
        capsule(PELVIS, Vec3::new(0.0, 1.0, -0.52), Vec3::new(0.0, 0.70, -0.78), 0.03, 0.02),
    ];
    for (side, legs) in [
        (1.0, [(L_UPPER_ARM, L_FOREARM, L_HAND, Q_FORE_Z), (L_THIGH, L_SHIN, L_FOOT, Q_HIND_Z)]),
        (-1.0, [(R_UPPER_ARM, R_FOREARM, R_HAND, Q_FORE_Z), (R_THIGH, R_SHIN, R_FOOT, Q_HIND_Z)]),
    ] {
        for (upper, lower, hoof, z) in legs {
            let at = |y: f32| Vec3::new(side * Q_LEG_X, y, z);
            p.push(capsule(upper, at(Q_HIP_Y), at(Q_KNEE_Y), 0.045, 0.032));
            p.push(capsule(lower, at(Q_KNEE_Y), at(Q_FETLOCK_Y), 0.028, 0.025));
            // The hoof rests on the ground: axis height equals the radius.
            let toe = at(0.03) + Vec3::new(0.0, 0.0, 0.03);
            p.push(capsule(hoof, at(Q_FETLOCK_Y), toe, 0.027, 0.03));
        }
    }
    p
}

/// The primitives of a 1.8 m figure in the rest pose.
pub fn primitives() -> Vec<Primitive> {
    let mut p = vec![
        ellipsoid(PELVIS, Vec3::new(0.0, 0.95, -0.005), Vec3::new(0.165, 0.12, 0.115)),
        ellipsoid(SPINE, Vec3::new(0.0, 1.10, 0.0), Vec3::new(0.14, 0.12, 0.10)),
        ellipsoid(CHEST, Vec3::new(0.0, 1.29, -0.005), Vec3::new(0.155, 0.16, 0.105)),
        capsule(CHEST, Vec3::new(-0.16, 1.415, -0.01), Vec3::new(0.16, 1.415, -0.01), 0.055, 0.055),
        capsule(NECK, Vec3::new(0.0, 1.44, -0.01), Vec3::new(0.0, 1.60, 0.0), 0.05, 0.047),
        ellipsoid(HEAD, Vec3::new(0.0, 1.695, 0.015), Vec3::new(0.08, 0.105, 0.095)),
    ];
    for (side, upper, fore, hand, thigh, shin, foot) in [
        (1.0, L_UPPER_ARM, L_FOREARM, L_HAND, L_THIGH, L_SHIN, L_FOOT),
        (-1.0, R_UPPER_ARM, R_FOREARM, R_HAND, R_THIGH, R_SHIN, R_FOOT),
    ] {
        let dir = arm_direction(side);
        p.push(capsule(upper, shoulder(side), elbow(side), 0.048, 0.038));
        p.push(capsule(fore, elbow(side), wrist(side), 0.037, 0.028));
        p.push(capsule(hand, wrist(side) + dir * 0.035, wrist(side) + dir * 0.08, 0.036, 0.034));
        let hip = Vec3::new(side * HIP_X, HIP_Y, 0.0);
        p.push(capsule(thigh, hip, mirror(KNEE, side), 0.08, 0.052));
        p.push(capsule(shin, mirror(KNEE, side), mirror(ANKLE, side), 0.05, 0.034));
        // Heel and toe spheres rest on the ground: axis height equals the radius.
        p.push(capsule(
            foot,
            mirror(Vec3::new(0.10, 0.042, -0.045), side),
            mirror(Vec3::new(0.10, 0.032, 0.16), side),
            0.042,
            0.032,
        ));
    }
    p
}

/// Polynomial smooth minimum with blend radius `k` (metres): equal to `min(a, b)` when the two
/// differ by more than `k`, and rounds the crease between them otherwise.
pub fn smooth_min(a: f32, b: f32, k: f32) -> f32 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// The body's primitives at one scale, with the blend radius, as a signed distance field.
#[derive(Debug, Clone)]
pub struct Body {
    /// The primitives, scaled.
    pub primitives: Vec<Primitive>,
    /// The bones, with scaled pivots.
    pub bones: [Bone; BONE_COUNT],
    /// Blend radius of the smooth union, metres.
    pub blend: f32,
}

impl Body {
    /// The body scaled to `height` (metres; the measurements are for 1.8 m) with a smooth
    /// union of blend radius `blend` (metres).
    pub fn new(height: f32, blend: f32) -> Body {
        Body::dressed(height, blend, false)
    }

    /// [`Body::new`], in a loose skirt when `skirt` is set ([`skirt`]).
    pub fn dressed(height: f32, blend: f32, skirt: bool) -> Body {
        let mut all = primitives();
        if skirt {
            all.push(self::skirt());
        }
        Body::scaled(height, blend, all, bones())
    }

    /// The four-legged animal ([`quadruped_primitives`]) scaled as [`Body::new`] scales the
    /// figure.
    pub fn quadruped(height: f32, blend: f32) -> Body {
        Body::scaled(height, blend, quadruped_primitives(), quadruped_bones())
    }

    fn scaled(height: f32, blend: f32, all: Vec<Primitive>, mut bones: [Bone; BONE_COUNT]) -> Body {
        let s = height / 1.8;
        let primitives =
            all.into_iter().map(|p| Primitive { bone: p.bone, shape: p.shape.scaled(s) }).collect();
        for b in &mut bones {
            b.pivot *= s;
        }
        Body { primitives, bones, blend: blend * s }
    }

    /// Signed distance of the blended body (negative inside), metres.
    pub fn distance(&self, p: Vec3) -> f32 {
        let mut d = f32::INFINITY;
        for prim in &self.primitives {
            let di = prim.shape.distance(p);
            d = if d.is_finite() { smooth_min(d, di, self.blend) } else { di };
        }
        d
    }

    /// Distance from `p` to each bone's own primitives (plain minimum over that bone's shapes).
    pub fn bone_distances(&self, p: Vec3) -> [f32; BONE_COUNT] {
        let mut d = [f32::INFINITY; BONE_COUNT];
        for prim in &self.primitives {
            let di = prim.shape.distance(p);
            if di < d[prim.bone] {
                d[prim.bone] = di;
            }
        }
        d
    }

    /// A box holding the whole body (the union of the primitives' boxes).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for prim in &self.primitives {
            let (a, b) = prim.shape.bounds();
            lo = lo.min(a);
            hi = hi.max(b);
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parents_come_first_and_every_bone_has_a_primitive() {
        let bones = bones();
        for (i, b) in bones.iter().enumerate() {
            if let Some(p) = b.parent {
                assert!(p < i, "{}", b.name);
            } else {
                assert_eq!(i, PELVIS);
            }
        }
        let prims = primitives();
        for (i, bone) in bones.iter().enumerate() {
            assert!(prims.iter().any(|p| p.bone == i), "{}", bone.name);
        }
    }

    #[test]
    fn the_quadruped_stands_on_four_thin_legs() {
        let bones = quadruped_bones();
        for (i, b) in bones.iter().enumerate() {
            assert!(b.parent.is_none_or(|p| p < i), "{}", b.name);
        }
        let body = Body::quadruped(1.8, 0.03);
        let (lo, hi) = body.bounds();
        assert!(lo.y.abs() < 1e-4, "{lo}");
        assert!((1.4..1.6).contains(&hi.y) && (1.6..1.8).contains(&(hi.z - lo.z)), "{lo} {hi}");
        // Halfway down each leg the body is under 6 cm across, and there is nothing between
        // the legs.
        for (x, z) in [(0.11, 0.40), (-0.11, 0.40), (0.11, -0.40), (-0.11, -0.40)] {
            let mid = Vec3::new(x, 0.3, z);
            assert!(body.distance(mid) < -0.02, "{mid}");
            for d in [Vec3::X, Vec3::Z] {
                assert!(body.distance(mid + 0.03 * d) > 0.0 && body.distance(mid - 0.03 * d) > 0.0);
            }
        }
        assert!(body.distance(Vec3::new(0.0, 0.3, 0.0)) > 0.1);
    }

    #[test]
    fn distances_have_the_right_sign_and_scale() {
        let c = Shape::Capsule { a: Vec3::ZERO, b: Vec3::Y, ra: 0.1, rb: 0.1 };
        assert!((c.distance(Vec3::new(0.5, 0.5, 0.0)) - 0.4).abs() < 1e-6);
        assert!((c.distance(Vec3::new(0.0, 1.3, 0.0)) - 0.2).abs() < 1e-6);
        assert!(c.distance(Vec3::new(0.0, 0.5, 0.0)) < 0.0);
        let e = Shape::Ellipsoid { center: Vec3::ZERO, radii: Vec3::new(0.2, 0.1, 0.3) };
        assert!(e.distance(Vec3::new(0.2, 0.0, 0.0)).abs() < 1e-6);
        assert!(e.distance(Vec3::new(0.0, 0.1, 0.0)).abs() < 1e-6);
        assert!(e.distance(Vec3::ZERO) < 0.0);
        assert!((e.distance(Vec3::new(0.0, 0.0, 0.5)) - 0.2).abs() < 1e-6);
        assert_eq!(smooth_min(0.0, 1.0, 0.1), 0.0);
        assert!(smooth_min(0.0, 0.0, 0.1) < 0.0);
    }

    #[test]
    fn the_body_stands_on_the_ground_and_is_about_the_height_asked() {
        for height in [1.8, 1.5] {
            let body = Body::new(height, 0.03);
            let (lo, hi) = body.bounds();
            assert!(lo.y.abs() < 1e-4, "{lo}");
            assert!((hi.y - height).abs() < 0.01 * height, "{hi}");
            let belly = Vec3::new(0.0, 1.1, 0.0) * height / 1.8;
            assert!(body.distance(belly) < -0.05);
            assert!(body.distance(Vec3::new(0.0, 1.1, 0.5)) > 0.3);
        }
    }
}
