//! Turning simulated frames into what the renderer draws, and rendering a shot's frames to
//! images without a window (`tessera render`), through the same [`Renderer`] as the window.
//!
//! [`FrameScratch`] holds the per-frame arrays (colours for a [`ColorMode`], props at their
//! poses) that the window and [`render_shot`] both build from a [`LiveFrame`];
//! [`FollowCamera`] keeps a running performer in view.

use tessera_core::glam::Vec3;
use tessera_core::{Aabb, RigidPose};

use crate::ViewerError;
use crate::live::{LiveFrame, LiveSettings, Shot, frame_count, run_to_end};
use crate::renderer::{
    AdapterPreference, AdapterSettings, Camera, ColorInputs, ColorMode, ColorSettings, Frame,
    GpuContext, Prop, PropShape, RenderSettings, Renderer, body_colors,
};

/// Reused per-frame arrays: body colours and props.
#[derive(Debug, Clone, Default)]
pub struct FrameScratch {
    /// Colour of every body (empty when the last [`FrameScratch::prepare`] failed).
    pub colors: Vec<[u8; 4]>,
    /// The shot's props at the frame's poses.
    pub props: Vec<Prop>,
    temperature: Vec<f32>,
}

/// The renderer's prop for a simulation prop at `pose`.
pub fn render_prop(prop: &tessera_sim::Prop, pose: RigidPose) -> Prop {
    let shape = match prop.shape {
        tessera_sim::PropShape::Sphere { radius } => PropShape::Sphere { radius },
        tessera_sim::PropShape::Cuboid { half_extents } => PropShape::Box { half_extents },
    };
    Prop { shape, pose, color: [92, 94, 104, 255] }
}

impl FrameScratch {
    /// Fills the colours of `frame` in `mode` and its props.
    ///
    /// # Errors
    /// [`ViewerError::MissingColorData`] when the mode needs data the shot or frame lacks
    /// (temperature without heat diffusion, tracking error without tracking);
    /// [`ViewerError::LengthMismatch`] for an inconsistent frame. The props are filled
    /// either way.
    pub fn prepare(
        &mut self,
        shot: &Shot,
        frame: &LiveFrame,
        mode: ColorMode,
        settings: &ColorSettings,
    ) -> Result<(), ViewerError> {
        self.props.clear();
        self.props.extend(
            shot.props.iter().zip(&frame.prop_poses).map(|(p, &pose)| render_prop(p, pose)),
        );
        self.temperature.clear();
        if !frame.temperature.is_empty() {
            self.temperature.extend(
                frame
                    .body_cell
                    .iter()
                    .map(|&c| frame.temperature.get(c as usize).copied().unwrap_or(f32::NAN)),
            );
        }
        let inputs = ColorInputs {
            body_cell: &frame.body_cell,
            states: &frame.states,
            patch_of_cell: &shot.patch_of_cell,
            depth_of_cell: &shot.tessellation.depth,
            temperature: &self.temperature,
            tracking_error: &shot.tracking_error,
        };
        match body_colors(mode, frame.poses.len(), &inputs, settings) {
            Ok(c) => {
                self.colors = c;
                Ok(())
            }
            Err(e) => {
                self.colors.clear();
                Err(e)
            }
        }
    }

    /// The renderer's frame for `frame` with these colours and props.
    pub fn frame<'a>(&'a self, frame: &'a LiveFrame) -> Frame<'a> {
        Frame {
            poses: &frame.poses,
            body_cell: &frame.body_cell,
            states: &frame.states,
            colors: if self.colors.len() == frame.poses.len() { &self.colors } else { &[] },
            points: &[],
            props: &self.props,
            shapes: &frame.shapes,
        }
    }
}

/// Centre of the attached, visible template cells of `frame` (where the performer is), or
/// `None` when there are none.
pub fn performer_centre(shot: &Shot, frame: &LiveFrame) -> Option<Vec3> {
    let mut sum = Vec3::ZERO;
    let mut n = 0usize;
    let cells = shot.tessellation.len();
    for (b, pose) in frame.poses.iter().enumerate() {
        let c = frame.body_cell.get(b).map_or(b, |&c| c as usize);
        let attached =
            frame.states.get(b).is_none_or(|s| s.contains(tessera_core::CellState::ATTACHED));
        if c < cells && b < cells && attached && pose.is_finite() {
            sum += pose.transform_point(shot.tessellation.centroids[c].as_vec3());
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f32)
}

/// A camera that keeps its framing relative to the performer: each frame it moves its target
/// by how far the performer's centre moved over the ground (x and z).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FollowCamera {
    last: Option<Vec3>,
}

impl FollowCamera {
    /// Forgets the last centre (after the camera was framed again).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Moves `camera` with the performer, whose centre is now `centre`.
    pub fn follow(&mut self, camera: &mut Camera, centre: Option<Vec3>) {
        if let Some(c) = centre {
            if let Some(last) = self.last {
                let d = c - last;
                camera.target += Vec3::new(d.x, 0.0, d.z);
            }
            self.last = Some(c);
        }
    }
}

/// How [`render_shot`] renders.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderJob {
    /// Timeline frames to render (0-based indices); out-of-range ones are skipped.
    pub frames: Vec<usize>,
    /// Image width, pixels. Default 1280.
    pub width: u32,
    /// Image height, pixels. Default 720.
    pub height: u32,
    /// Colour mode. Default [`ColorMode::Patch`].
    pub color_mode: ColorMode,
    /// Render settings; `None` takes [`RenderSettings::for_device_type`] of the adapter.
    pub render: Option<RenderSettings>,
    /// Which adapter. Default prefer a CPU adapter (the same images on every machine).
    pub adapter: AdapterPreference,
    /// Whether the camera follows the performer. Default true.
    pub follow: bool,
}

impl Default for RenderJob {
    fn default() -> Self {
        RenderJob {
            frames: vec![0],
            width: 1280,
            height: 720,
            color_mode: ColorMode::Patch,
            render: None,
            adapter: AdapterPreference::PreferCpu,
            follow: true,
        }
    }
}

/// What [`render_shot`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RenderSummary {
    /// The adapter used.
    pub adapter: String,
    /// Frames rendered.
    pub frames: usize,
    /// Seconds spent simulating.
    pub simulate_s: f64,
    /// Seconds spent rendering (read-backs included).
    pub render_s: f64,
}

/// Simulates `shot` with `settings` to its end, then renders the frames of `job` and hands
/// each image to `write(frame index, image)`. The camera frames the first rendered frame
/// (and follows the performer when asked).
///
/// # Errors
/// [`ViewerError::NoAdapter`] without an adapter, the simulation's errors, the renderer's,
/// and whatever `write` returns.
pub fn render_shot(
    shot: &Shot,
    settings: &LiveSettings,
    job: &RenderJob,
    mut progress: impl FnMut(&str, usize, usize),
    mut write: impl FnMut(usize, &image::RgbaImage) -> Result<(), ViewerError>,
) -> Result<RenderSummary, ViewerError> {
    let gpu = GpuContext::new(&AdapterSettings { preference: job.adapter })?;
    let mut renderer = Renderer::new(&gpu.device, &gpu.queue, wgpu::TextureFormat::Rgba8UnormSrgb)?;
    renderer.settings =
        job.render.unwrap_or_else(|| RenderSettings::for_device_type(gpu.info.device_type));
    renderer.set_tessellation(&shot.tessellation)?;
    let total = frame_count(shot, settings);
    let wanted: Vec<usize> = job.frames.iter().copied().filter(|&f| f < total).collect();
    let start = std::time::Instant::now();
    let frames = run_to_end(shot, settings, |k, n| progress("simulate", k, n))?;
    let simulate_s = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let mut scratch = FrameScratch::default();
    let mut camera: Option<Camera> = None;
    let mut follow = FollowCamera::default();
    let colors = ColorSettings::default();
    for (k, &index) in wanted.iter().enumerate() {
        let Some(frame) = frames.get(index) else { continue };
        scratch.prepare(shot, frame, job.color_mode, &colors)?;
        let view = scratch.frame(frame);
        let cam = match &mut camera {
            Some(c) => c,
            None => {
                // The performer, not the props: a pendulum metres away would make it small.
                let bounds: Aabb = renderer.scene_bounds(&Frame { props: &[], ..view })?;
                camera.insert(Camera::frame_bounds(&bounds))
            }
        };
        if job.follow {
            follow.follow(cam, performer_centre(shot, frame));
        }
        let image = renderer.render_to_image(&view, cam, job.width, job.height)?;
        write(index, &image)?;
        progress("render", k + 1, wanted.len());
    }
    Ok(RenderSummary {
        adapter: gpu.describe(),
        frames: wanted.len(),
        simulate_s,
        render_s: start.elapsed().as_secs_f64(),
    })
}
