//! The built-in motions: joint rotations of the procedural actor as periodic functions of the
//! cycle phase.
//!
//! Angles are written in degrees with the sagittal conventions of gait analysis: hip flexion
//! moves the thigh forward (+Z), knee flexion moves the shin backward, ankle dorsiflexion lifts
//! the toes. Every rotation is about the bone's joint, in its parent's rest frame.

use std::f32::consts::{PI, TAU};

use glam::{Quat, Vec3};

use super::body::{
    BONE_COUNT, CHEST, HEAD, L_FOOT, L_FOREARM, L_HAND, L_SHIN, L_THIGH, L_UPPER_ARM, NECK, PELVIS,
    R_FOOT, R_FOREARM, R_HAND, R_SHIN, R_THIGH, R_UPPER_ARM, SPINE, arm_direction,
};

/// A built-in motion of the procedural actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Motion {
    /// A run cycle in a straight line along +Z (RUNNER-like: a cycle of 0.84 s, 3 m/s).
    Run,
    /// Jumping in place: crouch, arm swing, take-off, flight and landing, once per cycle.
    Jump,
    /// Standing still in the rest pose (arms 25 degrees away from the body).
    Rest,
    /// Dancing in place in a loose skirt: the hips turn 35 degrees each way and the chest
    /// against them, the arms are raised and twist about their own length (the forearms 70
    /// degrees each way), the thighs turn about theirs, and one leg kicks out per cycle. The
    /// twists and the skirt, which turns with the hips, are surfaces moving along themselves:
    /// the hard case for tracking (the shape barely changes while its points slide).
    Dance,
    /// A four-legged animal trotting in place ([`super::body::quadruped_primitives`]): its
    /// legs, about two cells thick at 5000 cells, swing in diagonal pairs and fold as they
    /// swing forward, the back rolls and pitches, the neck nods. Thin parts in fast motion:
    /// the hard case for keeping cells together.
    Trot,
}

impl Motion {
    /// Every built-in motion.
    pub const ALL: [Motion; 5] =
        [Motion::Run, Motion::Jump, Motion::Rest, Motion::Dance, Motion::Trot];

    /// The name used in `builtin:NAME` source specifications.
    pub fn name(self) -> &'static str {
        match self {
            Motion::Run => "runner",
            Motion::Jump => "jumper",
            Motion::Rest => "rest",
            Motion::Dance => "dancer",
            Motion::Trot => "trotter",
        }
    }

    /// The motion called `name` (`runner`, `jumper`, `rest`, `dancer`, `trotter`), if there is
    /// one.
    pub fn from_name(name: &str) -> Option<Motion> {
        Motion::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether the root travels forward at the actor's speed.
    pub fn travels(self) -> bool {
        matches!(self, Motion::Run)
    }
}

/// Joint rotations and root lift at one phase of a motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPose {
    /// Rotation of each bone about its joint, in its parent's rest frame.
    pub rotations: [Quat; BONE_COUNT],
    /// Height of the lowest point above the ground, metres (positive during flight).
    pub lift: f32,
}

fn deg(d: f32) -> f32 {
    d * PI / 180.0
}

/// `x` wrapped into \[-0.5, 0.5\].
fn wrap(x: f32) -> f32 {
    x - x.round()
}

/// A periodic bump of unit height centred at phase `c`, of width `w` (phase units).
fn bump(phase: f32, c: f32, w: f32) -> f32 {
    let x = wrap(phase - c) / w;
    (-x * x).exp()
}

/// `cos(2 pi (phase - c))`.
fn cosp(phase: f32, c: f32) -> f32 {
    (TAU * (phase - c)).cos()
}

fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// Phase in \[0, 1).
fn fract(x: f32) -> f32 {
    let f = x - x.floor();
    if f >= 1.0 { 0.0 } else { f }
}

/// Rotation of a leg joint about the lateral axis. Positive `hip` flexion swings the thigh
/// forward, positive `knee` flexion swings the shin back, positive `ankle` lifts the toes.
fn hip(flexion: f32) -> Quat {
    Quat::from_rotation_x(-deg(flexion))
}
fn knee(flexion: f32) -> Quat {
    Quat::from_rotation_x(deg(flexion))
}
fn ankle(dorsiflexion: f32) -> Quat {
    Quat::from_rotation_x(-deg(dorsiflexion))
}

/// Upper arm: `swing` forward (degrees) after bringing the arm `adduct` degrees toward the
/// body from its rest abduction. `side` is +1 left, -1 right.
fn shoulder(side: f32, swing: f32, adduct: f32) -> Quat {
    Quat::from_rotation_x(-deg(swing)) * Quat::from_rotation_z(-side * deg(adduct))
}

/// Elbow flexion (degrees) about the hinge perpendicular to the rest forearm, moving the hand
/// forward.
fn elbow(side: f32, flexion: f32) -> Quat {
    let dir = arm_direction(side);
    let axis = dir.cross(Vec3::Z).normalize();
    Quat::from_axis_angle(axis, deg(flexion))
}

/// Rotation about the vertical axis (degrees; positive turns the left side backward).
fn yaw(angle: f32) -> Quat {
    Quat::from_rotation_y(deg(angle))
}

/// Forward lean (degrees; positive tips the upper body toward +Z).
fn lean(angle: f32) -> Quat {
    Quat::from_rotation_x(deg(angle))
}

impl Motion {
    /// The joint rotations at `phase` (cycle fraction, any real: it wraps) for a figure of
    /// `scale` times 1.8 m.
    pub fn local_pose(self, phase: f32, scale: f32) -> LocalPose {
        let phase = fract(phase);
        match self {
            Motion::Run => run(phase, scale),
            Motion::Jump => jump(phase, scale),
            Motion::Rest => LocalPose { rotations: [Quat::IDENTITY; BONE_COUNT], lift: 0.0 },
            Motion::Dance => dance(phase),
            Motion::Trot => trot(phase),
        }
    }
}

/// Sagittal leg angles (hip, knee, ankle; degrees) of the run cycle, contact at phase 0.
fn run_leg(phase: f32) -> (f32, f32, f32) {
    let p = fract(phase);
    let h = 15.0 + 33.0 * cosp(p, 0.83);
    let k = 18.0 + 22.0 * bump(p, 0.14, 0.10) + 82.0 * bump(p, 0.62, 0.17);
    // Foot pitch wanted (toes up positive): heel strike, flat at mid-stance, toe-off, then back.
    let g = if p < 0.12 {
        lerp(10.0, 0.0, p / 0.12)
    } else if p < 0.33 {
        lerp(0.0, -30.0, (p - 0.12) / 0.21)
    } else {
        -30.0 + 40.0 * smoothstep((p - 0.33) / 0.67)
    };
    // The foot's pitch is hip - knee + ankle, so this ankle gives the pitch wanted, within the
    // joint's range.
    let d = (g - h + k).clamp(-25.0, 25.0);
    (h, k, d)
}

fn run(phase: f32, scale: f32) -> LocalPose {
    let mut r = [Quat::IDENTITY; BONE_COUNT];
    let twist = cosp(phase, 0.83);
    r[PELVIS] = yaw(-7.0 * twist);
    r[SPINE] = lean(8.0 + 2.0 * (2.0 * TAU * (phase - 0.1)).cos());
    r[CHEST] = yaw(12.0 * twist);
    r[NECK] = yaw(-3.0 * twist) * lean(-4.0);
    r[HEAD] = yaw(-2.0 * twist) * lean(-4.0);
    for (side, offset, thigh, shin, foot, upper, fore) in [
        (1.0, 0.0, L_THIGH, L_SHIN, L_FOOT, L_UPPER_ARM, L_FOREARM),
        (-1.0, 0.5, R_THIGH, R_SHIN, R_FOOT, R_UPPER_ARM, R_FOREARM),
    ] {
        let p = phase + offset;
        let (h, k, d) = run_leg(p);
        r[thigh] = hip(h);
        r[shin] = knee(k);
        r[foot] = ankle(d);
        r[upper] = shoulder(side, -5.0 - 32.0 * cosp(p, 0.83), 13.0);
        r[fore] = elbow(side, 80.0 + 15.0 * cosp(p, 0.33));
    }
    // Flight phases after each toe-off: a small ballistic bump above foot contact.
    let half = fract(phase * 2.0) * 0.5;
    let lift =
        if half >= 0.33 { 0.04 * scale * (PI * (half - 0.33) / 0.17).sin().max(0.0) } else { 0.0 };
    LocalPose { rotations: r, lift }
}

fn jump(phase: f32, scale: f32) -> LocalPose {
    const TAKE_OFF: f32 = 0.45;
    const LANDING: f32 = 0.8;
    let mut r = [Quat::IDENTITY; BONE_COUNT];
    let in_flight = (TAKE_OFF..LANDING).contains(&phase);
    let (crouch, tuck, flight) = if in_flight {
        let v = (phase - TAKE_OFF) / (LANDING - TAKE_OFF);
        (0.0, (PI * v).sin(), v)
    } else {
        let u = fract(phase - LANDING) / (1.0 - LANDING + TAKE_OFF);
        ((PI * u).sin().powi(2), 0.0, 0.0)
    };
    let h = 55.0 * crouch + 25.0 * tuck;
    let k = 90.0 * crouch + 45.0 * tuck;
    // Feet flat on the ground while standing and crouching (the heel lifts past 30 degrees),
    // toes pointed in the air.
    let d = if in_flight { -20.0 * tuck } else { (k - h).min(30.0) };
    let swing = -35.0 * crouch + 90.0 * bump(phase, 0.55, 0.15);
    for (side, thigh, shin, foot, upper, fore) in [
        (1.0, L_THIGH, L_SHIN, L_FOOT, L_UPPER_ARM, L_FOREARM),
        (-1.0, R_THIGH, R_SHIN, R_FOOT, R_UPPER_ARM, R_FOREARM),
    ] {
        r[thigh] = hip(h);
        r[shin] = knee(k);
        r[foot] = ankle(d);
        r[upper] = shoulder(side, swing, 8.0);
        r[fore] = elbow(side, 20.0 + 30.0 * crouch);
    }
    r[SPINE] = lean(22.0 * crouch);
    r[NECK] = lean(-10.0 * crouch);
    r[HEAD] = lean(-8.0 * crouch);
    // A ballistic flight 15 cm high for a 1.8 m figure.
    let lift = if in_flight { 0.15 * scale * 4.0 * flight * (1.0 - flight) } else { 0.0 };
    LocalPose { rotations: r, lift }
}

/// Rotation about a limb's own length: `axis` is the limb's rest direction (degrees).
fn twist(axis: Vec3, angle: f32) -> Quat {
    Quat::from_axis_angle(axis.normalize(), deg(angle))
}

fn dance(phase: f32) -> LocalPose {
    let mut r = [Quat::IDENTITY; BONE_COUNT];
    let turn = (TAU * phase).sin();
    r[PELVIS] = yaw(35.0 * turn);
    r[SPINE] = yaw(-15.0 * turn) * lean(4.0 * (2.0 * TAU * phase).cos());
    r[CHEST] = yaw(-25.0 * turn);
    r[NECK] = yaw(10.0 * turn);
    r[HEAD] = yaw(12.0 * turn) * lean(-3.0);
    // A little bounce at twice the cycle's rate.
    let bounce = 0.5 - 0.5 * (2.0 * TAU * phase).cos();
    for (side, offset, thigh, shin, foot, upper, fore) in [
        (1.0, 0.0, L_THIGH, L_SHIN, L_FOOT, L_UPPER_ARM, L_FOREARM),
        (-1.0, 0.5, R_THIGH, R_SHIN, R_FOOT, R_UPPER_ARM, R_FOREARM),
    ] {
        let p = phase + offset;
        let wave = (TAU * p).sin();
        let arm = arm_direction(side);
        // Raised to the side and swinging forward and back, twisting along the arm.
        r[upper] = shoulder(side, 25.0 * wave, -40.0 - 15.0 * wave) * twist(arm, 40.0 * wave);
        r[fore] = elbow(side, 35.0 + 20.0 * (TAU * (p - 0.2)).cos())
            * twist(arm, 70.0 * (TAU * (p + 0.1)).sin());
        // The thigh turns about its length; one kick forward per cycle on each leg in turn.
        let kick = bump(p, 0.25, 0.08);
        let leg = Vec3::new(0.0, -1.0, 0.0);
        r[thigh] = hip(10.0 * bounce + 55.0 * kick) * twist(leg, 25.0 * side * wave);
        r[shin] = knee(20.0 * bounce + 25.0 * kick);
        r[foot] = ankle(-20.0 * kick);
    }
    LocalPose { rotations: r, lift: 0.0 }
}

/// The trot: diagonal pairs of legs (left fore with right hind, then right fore with left
/// hind) swing 25 degrees each way about their hips and shoulders; each leg folds at the knee
/// and at the fetlock while it swings forward off the ground (the swing is centred on phase
/// 0.25 of the leg's own cycle).
fn trot(phase: f32) -> LocalPose {
    let mut r = [Quat::IDENTITY; BONE_COUNT];
    // Twice per cycle (once per diagonal pair) the back dips and rolls toward the legs in
    // the air.
    r[PELVIS] = lean(2.0 * (2.0 * TAU * phase).cos())
        * Quat::from_rotation_z(deg(3.0) * (TAU * phase).sin());
    r[SPINE] = yaw(4.0 * (TAU * phase).sin());
    r[CHEST] = Quat::from_rotation_z(-deg(3.0) * (TAU * phase).sin());
    r[NECK] = lean(6.0 * (2.0 * TAU * phase).cos());
    r[HEAD] = lean(-4.0 * (2.0 * TAU * phase).cos());
    for (offset, upper, lower, hoof) in [
        (0.0, L_UPPER_ARM, L_FOREARM, L_HAND),
        (0.0, R_THIGH, R_SHIN, R_FOOT),
        (0.5, R_UPPER_ARM, R_FOREARM, R_HAND),
        (0.5, L_THIGH, L_SHIN, L_FOOT),
    ] {
        let p = phase + offset;
        // Forward-most at phase 0.5, so the leg swings forward over (0, 0.5), in the air
        // around 0.25.
        let swing = bump(p, 0.25, 0.11);
        r[upper] = hip(25.0 * cosp(p, 0.5));
        r[lower] = knee(8.0 + 55.0 * swing);
        r[hoof] = knee(-5.0 - 30.0 * swing);
    }
    LocalPose { rotations: r, lift: 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for m in Motion::ALL {
            assert_eq!(Motion::from_name(m.name()), Some(m));
        }
        assert_eq!(Motion::from_name("walker"), None);
    }

    #[test]
    fn poses_are_periodic_and_continuous() {
        for m in Motion::ALL {
            let a = m.local_pose(0.0, 1.0);
            let b = m.local_pose(1.0, 1.0);
            let c = m.local_pose(-2.0, 1.0);
            for i in 0..BONE_COUNT {
                // f32 acos near 1 resolves about 5e-4 rad.
                let (ab, ac) = (
                    a.rotations[i].angle_between(b.rotations[i]),
                    a.rotations[i].angle_between(c.rotations[i]),
                );
                assert!(ab < 2e-3 && ac < 2e-3, "{m:?} bone {i}: {ab} {ac}");
            }
            // No joint jumps by more than 4 degrees between phases 1/500 apart.
            for s in 0..500 {
                let p = m.local_pose(s as f32 / 500.0, 1.0);
                let q = m.local_pose((s + 1) as f32 / 500.0, 1.0);
                for i in 0..BONE_COUNT {
                    let jump = p.rotations[i].angle_between(q.rotations[i]);
                    assert!(jump < deg(4.0), "{m:?} bone {i} at step {s}: {jump}");
                }
                assert!((p.lift - q.lift).abs() < 0.01);
                assert!(p.lift >= 0.0);
            }
        }
    }

    #[test]
    fn the_runner_swings_opposite_limbs_together() {
        // Left hip most flexed near phase 0.83, while the left arm is back and the right
        // arm forward.
        let (h, _, _) = run_leg(0.83);
        assert!(h > 45.0);
        let (h_toe_off, _, _) = run_leg(0.33);
        assert!(h_toe_off < -15.0);
        let (_, k_swing, _) = run_leg(0.62);
        assert!(k_swing > 90.0);
        let pose = run(0.83, 1.0);
        let forward = |q: Quat| (q * Vec3::NEG_Y).z;
        assert!(forward(pose.rotations[L_UPPER_ARM]) < -0.3);
        assert!(forward(pose.rotations[R_UPPER_ARM]) > 0.3);
        assert!(forward(pose.rotations[L_THIGH]) > 0.6);
    }
}
