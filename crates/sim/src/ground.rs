//! How deep released cells go into the ground, and the bound the simulation keeps them to.
//!
//! A released cell's drawn polyhedron (not its shrunk collider: what every client shows) may
//! dip into the ground by at most [`ground_allowance`] of its size: 5% of its diameter (twice
//! the distance from its centroid to its farthest vertex), and never more than 1 cm. The world
//! keeps it there (see [`crate::SimWorld`]); [`released_ground_depth`] measures a recording
//! against it.

use glam::Vec3;
use tessera_core::{CellState, SimRecording, Tessellation};

/// Share of a cell's diameter that its drawn polyhedron may sink into the ground.
pub const GROUND_ALLOWANCE_SHARE: f32 = 0.05;

/// Most any released cell may sink into the ground, metres.
pub const GROUND_ALLOWANCE_MAX: f32 = 0.01;

/// Share of its allowance a released cell is kept to by the world: a cell whose drawn
/// polyhedron is deeper than this is lifted back toward it, so that recorded frames stay
/// within the allowance with a margin.
pub const GROUND_KEEP: f32 = 0.7;

/// Share of its allowance by which a lifted cell's collider stays in the ground, so that it
/// keeps its contact (and friction) with it. Resting on its shrunk collider
/// ([`crate::SimSettings::shrink`]), a cell's drawn polyhedron reaches below its collider by
/// up to `(1 - shrink)` of its radius: at the default 0.95, a fortieth of its diameter, half
/// its allowance. So a lifted cell's drawn depth stays under 0.9 of the allowance; with a
/// smaller `shrink`, or cells over 40 cm across (whose allowance is capped at 1 cm), a cell
/// resting on its collider can show more than its allowance in the ground.
pub const GROUND_CONTACT: f32 = 0.4;

/// How far a released cell of diameter `diameter` (metres) may reach below the ground.
pub fn ground_allowance(diameter: f32) -> f32 {
    (GROUND_ALLOWANCE_SHARE * diameter).min(GROUND_ALLOWANCE_MAX)
}

/// A cell's rest-frame centroid (its body origin), its vertices relative to it, and its
/// diameter.
pub(crate) struct Outline {
    pub centroid: Vec3,
    pub local: Vec<Vec3>,
    pub diameter: f32,
}

impl Outline {
    pub(crate) fn of(tessellation: &Tessellation, c: usize) -> Outline {
        let cell = tessellation.polyhedra.cell(c);
        let (_, centroid) = cell.volume_centroid();
        let local: Vec<Vec3> = cell.vertices.iter().map(|&v| (v - centroid).as_vec3()).collect();
        let radius = local.iter().map(|v| v.length()).fold(0.0f32, f32::max);
        Outline { centroid: centroid.as_vec3(), local, diameter: 2.0 * radius }
    }

    /// The lowest height of the cell turned by `rotation` about its centroid, relative to the
    /// centroid.
    pub(crate) fn lowest(&self, rotation: glam::Quat) -> f32 {
        // The height of `rotation * v` is `v` along the world's up turned back.
        let up = rotation.inverse() * Vec3::Y;
        self.local.iter().map(|&v| v.dot(up)).fold(f32::INFINITY, f32::min)
    }
}

/// The released cells' depth below a ground plane over a recording.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundDepth {
    /// Deepest point of any released cell below the ground in any frame, metres (0 when none
    /// reached below it).
    pub deepest: f32,
    /// The largest depth relative to the cell's [`ground_allowance`] (above 1 breaks the
    /// bound).
    pub worst_share: f32,
    /// Body of the worst share.
    pub worst_body: usize,
    /// Frame index of the worst share.
    pub worst_frame: usize,
    /// Body-frames of released cells deeper than their allowance.
    pub over: usize,
    /// Released body-frames measured.
    pub measured: usize,
}

/// Measures how far released (not attached), shown and colliding cells of `recording` reach
/// below the
/// plane `y = ground_height`, each cell's drawn polyhedron posed as recorded.
pub fn released_ground_depth(
    tessellation: &Tessellation,
    recording: &SimRecording,
    ground_height: f32,
) -> GroundDepth {
    let outlines: Vec<Outline> =
        (0..tessellation.len()).map(|c| Outline::of(tessellation, c)).collect();
    let mut out = GroundDepth::default();
    for f in 0..recording.frame_count() {
        let (Some(poses), Some(states)) = (recording.frame_poses(f), recording.frame_states(f))
        else {
            continue;
        };
        for (b, (pose, state)) in poses.iter().zip(states).enumerate() {
            if state.contains(CellState::ATTACHED)
                || state.contains(CellState::HIDDEN)
                || !state.contains(CellState::COLLIDING)
            {
                continue;
            }
            let Some(outline) = recording.body_cell.get(b).and_then(|&c| outlines.get(c as usize))
            else {
                continue;
            };
            // The recorded pose maps the rest frame to the world.
            let centre = pose.transform_point(outline.centroid).y;
            let depth = (ground_height - centre - outline.lowest(pose.rotation)).max(0.0);
            out.measured += 1;
            out.deepest = out.deepest.max(depth);
            let share = depth / ground_allowance(outline.diameter).max(f32::MIN_POSITIVE);
            if share > 1.0 {
                out.over += 1;
            }
            if share > out.worst_share {
                out.worst_share = share;
                out.worst_body = b;
                out.worst_frame = f;
            }
        }
    }
    out
}
