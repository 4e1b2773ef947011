//! The renderer: draws cells, props, a ground plane and a point overlay with wgpu, into any
//! colour texture (an offscreen target for tests and `tessera render`, or the texture the
//! window shows). It knows nothing of windows.
//!
//! # How it draws
//!
//! - [`Renderer::set_tessellation`] uploads one static vertex buffer holding every cell's
//!   mesh in its rest frame, relative to its centroid, with the cell index per vertex. Each
//!   vertex is stored once; shading is flat all the same, with the face normal taken from
//!   screen-space derivatives in the fragment shader.
//! - Each [`Renderer::render`] writes one *slot* per body into a storage buffer (rotation,
//!   world position of the rest centroid, visibility, linear colour). Bodies that share a
//!   template cell (time-persistence copies: `Frame::body_cell`) go to successive *layers*:
//!   slot = layer * cells + cell, and the instance index of a draw is its layer.
//! - It then gathers, on the CPU, the triangles of the cells that are drawn (not hidden, not
//!   enclosed: [`RenderSettings::cull_enclosed`]) into one index buffer, each layer's cells
//!   front to back along whichever of +-x, +-y, +-z is closest to the view direction, so the
//!   depth test rejects hidden fragments before they are shaded. The faces of drawn cells
//!   turned away from the camera are left out too (a plane test per face with the body's
//!   pose: [`RenderSettings::cull_turned_away`]); the shadow pass, when it runs, gets every
//!   face after them. Skipped cells and faces cost no vertex work at all; the upload is 12
//!   bytes per drawn triangle.
//! - A shadow-map pass (depth only, orthographic from the light, [`RenderSettings::shadow_map_size`])
//!   precedes the main pass; cells, props and the ground receive shadows (one bilinear
//!   comparison tap, one texel of soft edge). A hemisphere ambient term darkens faces turned
//!   to the ground. Without the shadow pass the cells use a pipeline that interpolates
//!   nothing but the world position (the colour flat, no light-space position): on a CPU
//!   adapter each interpolated value is set-up work per triangle.
//! - A *contact map* (64 x 64 texels over the ground around the casters, filled on the CPU
//!   from the bodies within 25 cm of the ground, [`RenderSettings::contact_shadow`]) darkens
//!   the ground under feet and fallen cells like ambient occlusion; it costs a few hundred
//!   microseconds and no pass, so it stays on when the shadow pass is off (CPU adapters).
//! - The ground is a checkered quad at y = 0 that fades into the background; points are
//!   screen-aligned round quads of [`RenderSettings::point_size`] pixels; props are instanced
//!   unit spheres and boxes.
//!
//! Per frame that is 2 passes and 6 draws plus one per extra layer, whatever the cell count.
//!
//! # Example
//!
//! ```no_run
//! use tessera_core::RigidPose;
//! use tessera_viewer::renderer::{AdapterSettings, AdapterPreference, Camera, Frame, GpuContext, Renderer};
//!
//! # fn main() -> Result<(), tessera_viewer::ViewerError> {
//! let gpu = GpuContext::new(&AdapterSettings { preference: AdapterPreference::PreferCpu })?;
//! let mut renderer = Renderer::new(&gpu.device, &gpu.queue, wgpu::TextureFormat::Rgba8UnormSrgb)?;
//! let tess = tessera_viewer::sample::figure_tessellation(500);
//! renderer.set_tessellation(&tess)?;
//! let poses = vec![RigidPose::IDENTITY; tess.len()];
//! let frame = Frame { poses: &poses, ..Frame::default() };
//! let camera = Camera::frame_bounds(&renderer.scene_bounds(&frame)?);
//! let image = renderer.render_to_image(&frame, &camera, 640, 480)?;
//! tessera_viewer::renderer::save_png(&image, std::path::Path::new("figure.png"))?;
//! # Ok(())
//! # }
//! ```

pub mod camera;
pub mod color;
pub mod gpu;
mod mesh;

use bytemuck::{Pod, Zeroable};
use tessera_core::glam::camera::rh::proj::directx::orthographic;
use tessera_core::glam::camera::rh::view::look_at_mat4;
use tessera_core::glam::{Quat, Vec3, Vec3Swizzles};
use tessera_core::{Aabb, CellState, RigidPose, Tessellation};
use wgpu::util::DeviceExt;

pub use camera::Camera;
pub use color::{ColorInputs, ColorMode, ColorSettings, Colormap, Rgba8, body_colors};
pub use gpu::{
    AdapterPreference, AdapterSettings, GpuContext, OffscreenTarget, read_texture_rgba, save_png,
};

use crate::ViewerError;
use mesh::{CellVertex, PropVertex};

/// The WGSL source of every shader the renderer uses (validated by naga in the tests).
pub const SHADER_SOURCE: &str = include_str!("shader.wgsl");

/// Side of the contact map, texels.
const CONTACT_SIZE: u32 = 64;

/// The depth format of the main pass and the shadow map.
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// How the scene looks. Changing a field takes effect at the next [`Renderer::render`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Scale of each cell about its centroid, to see the cells apart: 1 draws them touching.
    /// Default 0.85.
    pub shrink: f32,
    /// Whether to draw shadows (a shadow-map pass). Default true.
    pub shadows: bool,
    /// Side of the square shadow map, texels (the main cost of shadows on a CPU adapter after
    /// the vertex work). Default 1024.
    pub shadow_map_size: u32,
    /// Direction *towards* the light (normalised when used). Default (0.45, 1.0, 0.35).
    pub light_direction: Vec3,
    /// Fraction of light that is ambient (sky), 0 to 1. Default 0.35.
    pub ambient: f32,
    /// Whether to draw the ground plane at y = 0. Default true.
    pub ground: bool,
    /// The two checker colours of the ground (sRGB). Default two light greys.
    pub ground_colors: [Rgba8; 2],
    /// Side of a ground checker square, metres. Default 0.5.
    pub checker_size: f32,
    /// Background colour (sRGB). Default a dark blue-grey `[40, 44, 52, 255]`.
    pub background: Rgba8,
    /// Diameter of overlay points, pixels. Default 3.
    pub point_size: f32,
    /// Colour of overlay points (sRGB). Default yellow `[255, 214, 64, 255]`.
    pub point_color: Rgba8,
    /// Colour of bodies when [`Frame::colors`] is empty (sRGB). Default `[200, 196, 188, 255]`.
    pub default_color: Rgba8,
    /// Skip cells that cannot be seen: attached cells whose every face touches an attached,
    /// visible neighbour of the same layer. They show only through the shrink gaps, where
    /// the inner faces of the cells around them are seen instead; skipping them halves the
    /// triangles of a solid body. Released, hidden or surface neighbours expose a cell again.
    /// Default true.
    pub cull_enclosed: bool,
    /// Leave out of the upload, on the CPU, the faces of drawn cells turned away from the
    /// camera (a plane test per face, with the body's pose and the shrink). The rasteriser
    /// would cull them anyway, so the picture is the same, but only after their vertices
    /// are shaded and their triangles set up: on a CPU adapter that is most of a frame, and
    /// this halves it. Default true (off only to compare).
    pub cull_turned_away: bool,
    /// Darken the ground under bodies close to it (an ambient-occlusion-like contact term,
    /// from a coarse height field of the bodies near the ground, drawn with or without
    /// shadows). Default true.
    pub contact_shadow: bool,
    /// Radius of the ground disc (it fades into the background from 55% of it on), a
    /// multiple of the radius of what casts shadows; at least 1.5 m. Default 6. Ground
    /// pixels are the main per-pixel cost on a CPU adapter: a smaller disc is cheaper.
    pub ground_extent: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            shrink: 0.85,
            shadows: true,
            shadow_map_size: 1024,
            light_direction: Vec3::new(0.45, 1.0, 0.35),
            ambient: 0.35,
            ground: true,
            ground_colors: [[196, 196, 190, 255], [172, 172, 168, 255]],
            checker_size: 0.5,
            background: [40, 44, 52, 255],
            point_size: 3.0,
            point_color: [255, 214, 64, 255],
            default_color: [200, 196, 188, 255],
            cull_enclosed: true,
            cull_turned_away: true,
            contact_shadow: true,
            ground_extent: 6.0,
        }
    }
}

impl RenderSettings {
    /// The defaults for the adapter. On a GPU: shadows with a 2048-texel map. On a CPU
    /// adapter (lavapipe), where every pixel and texel costs CPU time the simulation also
    /// needs: no shadow pass (the contact term still grounds the figure), a 512-texel map
    /// for when shadows are switched on, and a ground disc of 2.5 scene radii. Measured with
    /// the `render` bench at 1280x720 and 5000 cells on 2 cores, that is the difference
    /// between about 20 fps and about 10 fps with the simulation running.
    pub fn for_device_type(device_type: wgpu::DeviceType) -> RenderSettings {
        if device_type == wgpu::DeviceType::Cpu {
            RenderSettings {
                shadows: false,
                shadow_map_size: 512,
                ground_extent: 2.5,
                ..RenderSettings::default()
            }
        } else {
            RenderSettings { shadow_map_size: 2048, ..RenderSettings::default() }
        }
    }
}

/// The shape of a prop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PropShape {
    /// A sphere of this radius, metres.
    Sphere {
        /// Radius, metres.
        radius: f32,
    },
    /// A box with these half extents, metres, in the prop's frame.
    Box {
        /// Half the size along each local axis, metres.
        half_extents: Vec3,
    },
}

/// A rigid prop (pendulum bob, wall, projectile) to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prop {
    /// Its shape, centred on the pose's origin.
    pub shape: PropShape,
    /// Where it is.
    pub pose: RigidPose,
    /// Its colour (sRGB).
    pub color: Rgba8,
}

/// What to draw at one instant. Per-body slices are either empty (the default for every
/// body) or hold one entry per body (`poses.len()` bodies).
#[derive(Debug, Clone, Copy, Default)]
pub struct Frame<'a> {
    /// Pose of each body, mapping its cell's rest frame to the world.
    pub poses: &'a [RigidPose],
    /// Template cell of each body; empty means body `b` is cell `b`.
    pub body_cell: &'a [u32],
    /// State of each body; bodies with [`CellState::HIDDEN`] are not drawn. Empty: all shown.
    pub states: &'a [CellState],
    /// Colour of each body (sRGB, see [`color::body_colors`]). Empty:
    /// [`RenderSettings::default_color`].
    pub colors: &'a [Rgba8],
    /// Overlay points (the input point cloud), world metres.
    pub points: &'a [Vec3],
    /// Props to draw.
    pub props: &'a [Prop],
    /// Bodies drawn with a shape of their own instead of their cell's (a morphing cell):
    /// placed by the body's pose like its cell would be. Empty: every body has its cell's.
    pub shapes: &'a [BodyShape],
}

/// A body's own shape for one frame ([`Frame::shapes`]): a closed triangle mesh in its cell's
/// rest frame, relative to the cell's rest centroid (as the cell buffer stores cells), so that
/// the body's pose and the shrink apply to it as to a cell.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BodyShape {
    /// The body.
    pub body: u32,
    /// Vertices relative to the body's cell's rest centroid, metres.
    pub vertices: Vec<Vec3>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// What one [`Renderer::render`] drew.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Bodies drawn (visible, finite pose, not enclosed).
    pub bodies_drawn: usize,
    /// Visible bodies skipped as enclosed ([`RenderSettings::cull_enclosed`]).
    pub bodies_enclosed: usize,
    /// Layers of the cell draw (the most bodies sharing one template cell).
    pub layers: u32,
    /// Cell triangles of the main pass: those of the drawn cells' faces turned towards the
    /// camera, and of every shape.
    pub cell_triangles: u64,
    /// Triangles of drawn cells left out of the main pass as turned away from the camera
    /// (the shadow pass, when it runs, draws them).
    pub cell_triangles_turned_away: u64,
    /// Overlay points drawn.
    pub points: usize,
    /// Props drawn.
    pub props: usize,
    /// Whether the shadow pass ran.
    pub shadow_pass: bool,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
    params: [f32; 4],
    viewport: [f32; 4],
    ground: [f32; 4],
    ground_color_a: [f32; 4],
    ground_color_b: [f32; 4],
    background: [f32; 4],
    point_color: [f32; 4],
    counts: [u32; 4],
    contact: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Slot {
    rotation: [f32; 4],
    translation_scale: [f32; 4],
    color: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct PropInstance {
    rotation: [f32; 4],
    translation: [f32; 4],
    scale: [f32; 4],
    color: [f32; 4],
}

/// A vertex and index buffer pair.
#[derive(Debug)]
struct MeshBuffers {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

/// A GPU buffer that grows (by doubling) when more is written than it holds.
#[derive(Debug)]
struct GrowBuffer {
    buffer: wgpu::Buffer,
    capacity: u64,
    usage: wgpu::BufferUsages,
    label: &'static str,
}

impl GrowBuffer {
    fn new(
        device: &wgpu::Device,
        label: &'static str,
        usage: wgpu::BufferUsages,
        capacity: u64,
    ) -> Self {
        let capacity = capacity.max(256);
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: capacity,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        GrowBuffer { buffer, capacity, usage, label }
    }

    /// Writes `data` at offset 0; returns true when the buffer was replaced (bind groups that
    /// hold it must be rebuilt).
    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, data: &[u8]) -> bool {
        let mut grew = false;
        if data.len() as u64 > self.capacity {
            *self = GrowBuffer::new(
                device,
                self.label,
                self.usage,
                (data.len() as u64).next_power_of_two(),
            );
            grew = true;
        }
        if !data.is_empty() {
            queue.write_buffer(&self.buffer, 0, data);
        }
        grew
    }
}

#[derive(Debug)]
struct DepthTarget {
    view: wgpu::TextureView,
    width: u32,
    height: u32,
}

/// Draws tessellations, props and points into colour textures. See the [module docs](self).
#[derive(Debug)]
pub struct Renderer {
    /// How the scene looks; read at every render.
    pub settings: RenderSettings,
    device: wgpu::Device,
    queue: wgpu::Queue,
    format: wgpu::TextureFormat,
    globals: wgpu::Buffer,
    layout_scene: wgpu::BindGroupLayout,
    layout_shadow: wgpu::BindGroupLayout,
    bind_scene: wgpu::BindGroup,
    bind_shadow: wgpu::BindGroup,
    slots: GrowBuffer,
    props_buf: GrowBuffer,
    points_buf: GrowBuffer,
    cell_pipeline: wgpu::RenderPipeline,
    /// The cells' pipeline when the shadow pass does not run (fewer interpolated values).
    cell_unshadowed_pipeline: wgpu::RenderPipeline,
    cell_shadow_pipeline: wgpu::RenderPipeline,
    prop_pipeline: wgpu::RenderPipeline,
    prop_shadow_pipeline: wgpu::RenderPipeline,
    ground_pipeline: wgpu::RenderPipeline,
    point_pipeline: wgpu::RenderPipeline,
    /// The static cell vertex buffer (`None` before a tessellation with triangles).
    cell_vertices: Option<wgpu::Buffer>,
    /// Every cell's triangles (CPU copy), cell `c`'s at `cell_index_start[c]..[c + 1]`.
    cell_indices: Vec<u32>,
    cell_index_start: Vec<u32>,
    /// Every cell's faces, cell `c`'s at `face_start[c]..[c + 1]` (see [`mesh::FacePlane`]).
    faces: Vec<mesh::FacePlane>,
    face_start: Vec<u32>,
    /// The cells in front-to-back order for each of [`mesh::SWEEPS`].
    sweep_orders: Vec<Vec<u32>>,
    /// The triangles of the cells drawn this frame, layer after layer.
    frame_indices: GrowBuffer,
    /// The vertices and triangles of this frame's [`Frame::shapes`] (each vertex names its
    /// body's slot as its cell, drawn as layer 0).
    shape_vertices: GrowBuffer,
    shape_indices: GrowBuffer,
    shape_vertex_data: Vec<mesh::CellVertex>,
    shape_index_data: Vec<u32>,
    /// Per slot: whether its body is drawn with its own shape this frame.
    slot_shaped: Vec<bool>,
    centroids: Vec<Vec3>,
    radii: Vec<f32>,
    enclosure_start: Vec<u32>,
    enclosure: Vec<u32>,
    sphere: MeshBuffers,
    cube: MeshBuffers,
    shadow_sampler: wgpu::Sampler,
    shadow_view: wgpu::TextureView,
    shadow_size: u32,
    contact_texture: wgpu::Texture,
    contact_view: wgpu::TextureView,
    contact_sampler: wgpu::Sampler,
    contact_data: Vec<f32>,
    contact_bytes: Vec<u8>,
    depth: Option<DepthTarget>,
    offscreen: Option<OffscreenTarget>,
    // Scratch arrays reused between frames.
    slot_data: Vec<Slot>,
    /// Per slot: 0 empty or hidden, 1 shown, 2 shown and attached (in place).
    slot_state: Vec<u8>,
    /// Per body: its slot, or `u32::MAX` when hidden.
    body_slot: Vec<u32>,
    layer_fill: Vec<u32>,
    prop_data: Vec<PropInstance>,
    point_data: Vec<Vec3>,
    index_data: Vec<u32>,
    /// Each layer's triangles in `index_data` for the main pass (faces turned away from the
    /// camera left out).
    layer_ranges: Vec<std::ops::Range<u32>>,
    /// Each layer's triangles for the shadow pass (every face: it draws those turned away
    /// from the light), empty when it does not run.
    shadow_ranges: Vec<std::ops::Range<u32>>,
    /// Triangles of drawn cells left out of the main pass as turned away from the camera.
    faces_culled_triangles: u64,
}

fn mesh_buffers(
    device: &wgpu::Device,
    label: &str,
    vertices: &[u8],
    indices: &[u32],
) -> MeshBuffers {
    MeshBuffers {
        vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: vertices,
            usage: wgpu::BufferUsages::VERTEX,
        }),
        indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::cast_slice(indices),
            usage: wgpu::BufferUsages::INDEX,
        }),
        index_count: indices.len() as u32,
    }
}

fn shadow_map(device: &wgpu::Device, size: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("tessera shadow map"),
            size: wgpu::Extent3d { width: size, height: size, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        })
        .create_view(&wgpu::TextureViewDescriptor::default())
}

fn linear(c: Rgba8) -> [f32; 4] {
    color::srgb_to_linear(c)
}

const CELL_ATTRIBUTES: [wgpu::VertexAttribute; 2] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Uint32];
const PROP_ATTRIBUTES: [wgpu::VertexAttribute; 2] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
const PROP_INSTANCE_ATTRIBUTES: [wgpu::VertexAttribute; 4] =
    wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4];
const POINT_ATTRIBUTES: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];

impl Renderer {
    /// A renderer drawing into textures of `format`. The device and queue are cloned (they
    /// are reference-counted handles).
    ///
    /// # Errors
    /// [`ViewerError::UnsupportedFormat`] for depth, stencil or compressed formats.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        format: wgpu::TextureFormat,
    ) -> Result<Renderer, ViewerError> {
        if format.is_depth_stencil_format() || format.is_compressed() {
            return Err(ViewerError::UnsupportedFormat {
                format: format!("{format:?}"),
                reason: "the colour target must be an uncompressed colour format",
            });
        }
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tessera renderer"),
            source: wgpu::ShaderSource::Wgsl(SHADER_SOURCE.into()),
        });
        let layout_scene = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tessera scene"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(size_of::<Globals>() as u64),
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(size_of::<Slot>() as u64),
                    },
                    count: None,
                },
            ],
        });
        let layout_shadow = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tessera shadow"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 3,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let main_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tessera main"),
            bind_group_layouts: &[Some(&layout_scene), Some(&layout_shadow)],
            immediate_size: 0,
        });
        let shadow_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tessera shadow"),
            bind_group_layouts: &[Some(&layout_scene)],
            immediate_size: 0,
        });

        let cell_layout = wgpu::VertexBufferLayout {
            array_stride: size_of::<CellVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &CELL_ATTRIBUTES,
        };
        let prop_layout = wgpu::VertexBufferLayout {
            array_stride: size_of::<PropVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &PROP_ATTRIBUTES,
        };
        let prop_instance_layout = wgpu::VertexBufferLayout {
            array_stride: size_of::<PropInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &PROP_INSTANCE_ATTRIBUTES,
        };
        let point_layout = wgpu::VertexBufferLayout {
            array_stride: size_of::<Vec3>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &POINT_ATTRIBUTES,
        };

        let pipeline = |label: &str,
                        vs: &str,
                        fs: Option<&str>,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        cull: Option<wgpu::Face>| {
            let shadow = fs.is_none();
            let targets = [Some(wgpu::ColorTargetState {
                format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(if shadow { &shadow_layout } else { &main_layout }),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    // Shadow casters are drawn by their back faces, pushed a little further.
                    bias: if shadow {
                        wgpu::DepthBiasState { constant: 2, slope_scale: 1.5, clamp: 0.0 }
                    } else {
                        Default::default()
                    },
                }),
                multisample: Default::default(),
                fragment: fs.map(|fs| wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let back = Some(wgpu::Face::Back);
        let front = Some(wgpu::Face::Front);
        let cell_pipeline = pipeline(
            "tessera cells",
            "vs_cell",
            Some("fs_cell"),
            &[Some(cell_layout.clone())],
            back,
        );
        let cell_unshadowed_pipeline = pipeline(
            "tessera cells without shadows",
            "vs_cell_unshadowed",
            Some("fs_cell_unshadowed"),
            &[Some(cell_layout.clone())],
            back,
        );
        let cell_shadow_pipeline =
            pipeline("tessera cell shadows", "vs_cell_shadow", None, &[Some(cell_layout)], front);
        let prop_buffers = [Some(prop_layout), Some(prop_instance_layout)];
        let prop_pipeline =
            pipeline("tessera props", "vs_prop", Some("fs_lit"), &prop_buffers, back);
        let prop_shadow_pipeline =
            pipeline("tessera prop shadows", "vs_prop_shadow", None, &prop_buffers, front);
        let ground_pipeline = pipeline("tessera ground", "vs_ground", Some("fs_ground"), &[], None);
        let point_pipeline =
            pipeline("tessera points", "vs_point", Some("fs_point"), &[Some(point_layout)], None);

        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("tessera globals"),
            size: size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let slots =
            GrowBuffer::new(device, "tessera slots", wgpu::BufferUsages::STORAGE, 64 * 1024);
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("tessera shadow sampler"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let shadow_size = RenderSettings::default().shadow_map_size;
        let shadow_view = shadow_map(device, shadow_size);
        let contact_texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("tessera contact map"),
            size: wgpu::Extent3d {
                width: CONTACT_SIZE,
                height: CONTACT_SIZE,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let contact_view = contact_texture.create_view(&wgpu::TextureViewDescriptor::default());
        let contact_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("tessera contact sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let bind_scene = Self::scene_bind_group(device, &layout_scene, &globals, &slots.buffer);
        let bind_shadow = Self::shadow_bind_group(
            device,
            &layout_shadow,
            &shadow_view,
            &shadow_sampler,
            &contact_view,
            &contact_sampler,
        );
        let (sv, si) = mesh::unit_sphere(2);
        let (bv, bi) = mesh::unit_box();
        Ok(Renderer {
            settings: RenderSettings::default(),
            device: device.clone(),
            queue: queue.clone(),
            format,
            globals,
            layout_scene,
            layout_shadow,
            bind_scene,
            bind_shadow,
            slots,
            props_buf: GrowBuffer::new(device, "tessera props", wgpu::BufferUsages::VERTEX, 4096),
            points_buf: GrowBuffer::new(
                device,
                "tessera points",
                wgpu::BufferUsages::VERTEX,
                64 * 1024,
            ),
            cell_pipeline,
            cell_unshadowed_pipeline,
            cell_shadow_pipeline,
            prop_pipeline,
            prop_shadow_pipeline,
            ground_pipeline,
            point_pipeline,
            cell_vertices: None,
            cell_indices: Vec::new(),
            cell_index_start: vec![0],
            faces: Vec::new(),
            face_start: vec![0],
            sweep_orders: Vec::new(),
            frame_indices: GrowBuffer::new(
                device,
                "tessera frame indices",
                wgpu::BufferUsages::INDEX,
                1 << 20,
            ),
            shape_vertices: GrowBuffer::new(
                device,
                "tessera shape vertices",
                wgpu::BufferUsages::VERTEX,
                1 << 16,
            ),
            shape_indices: GrowBuffer::new(
                device,
                "tessera shape indices",
                wgpu::BufferUsages::INDEX,
                1 << 16,
            ),
            shape_vertex_data: Vec::new(),
            shape_index_data: Vec::new(),
            slot_shaped: Vec::new(),
            centroids: Vec::new(),
            radii: Vec::new(),
            enclosure_start: vec![0],
            enclosure: Vec::new(),
            sphere: mesh_buffers(device, "tessera sphere", bytemuck::cast_slice(&sv), &si),
            cube: mesh_buffers(device, "tessera box", bytemuck::cast_slice(&bv), &bi),
            shadow_sampler,
            shadow_view,
            shadow_size,
            contact_texture,
            contact_view,
            contact_sampler,
            contact_data: Vec::new(),
            contact_bytes: Vec::new(),
            depth: None,
            offscreen: None,
            slot_data: Vec::new(),
            slot_state: Vec::new(),
            body_slot: Vec::new(),
            layer_fill: Vec::new(),
            prop_data: Vec::new(),
            point_data: Vec::new(),
            index_data: Vec::new(),
            layer_ranges: Vec::new(),
            shadow_ranges: Vec::new(),
            faces_culled_triangles: 0,
        })
    }

    fn scene_bind_group(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        globals: &wgpu::Buffer,
        slots: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tessera scene"),
            layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: slots.as_entire_binding() },
            ],
        })
    }

    fn shadow_bind_group(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        view: &wgpu::TextureView,
        sampler: &wgpu::Sampler,
        contact_view: &wgpu::TextureView,
        contact_sampler: &wgpu::Sampler,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tessera shadow"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(contact_view),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: wgpu::BindingResource::Sampler(contact_sampler),
                },
            ],
        })
    }

    /// The device it draws with.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue it submits to.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// The colour format this renderer draws into.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Number of template cells uploaded by [`Renderer::set_tessellation`].
    pub fn cell_count(&self) -> usize {
        self.centroids.len()
    }

    /// Triangles in the cell buffer (one layer).
    pub fn cell_triangle_count(&self) -> u64 {
        self.cell_indices.len() as u64 / 3
    }

    /// Uploads the cells of `tess` (their rest-frame polyhedra); bodies of later frames refer
    /// to them by index. Replaces any earlier tessellation.
    ///
    /// # Errors
    /// [`ViewerError::BadPolyhedron`] when a cell cannot be drawn.
    pub fn set_tessellation(&mut self, tess: &Tessellation) -> Result<(), ViewerError> {
        let geo = mesh::build_cell_geometry(tess)?;
        self.cell_vertices = (!geo.indices.is_empty()).then(|| {
            self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("tessera cells"),
                contents: bytemuck::cast_slice(&geo.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        self.sweep_orders =
            mesh::SWEEPS.iter().map(|&dir| mesh::sweep_order(&geo.centroids, dir)).collect();
        self.cell_indices = geo.indices;
        self.cell_index_start = geo.index_start;
        self.faces = geo.faces;
        self.face_start = geo.face_start;
        self.centroids = geo.centroids;
        self.radii = geo.radii;
        self.enclosure_start = geo.enclosure_start;
        self.enclosure = geo.enclosure;
        Ok(())
    }

    fn check_frame(&self, frame: &Frame<'_>) -> Result<(), ViewerError> {
        let n = frame.poses.len();
        for (what, len) in [
            ("frame.body_cell", frame.body_cell.len()),
            ("frame.states", frame.states.len()),
            ("frame.colors", frame.colors.len()),
        ] {
            if len != 0 && len != n {
                return Err(ViewerError::LengthMismatch { what, expected: n, found: len });
            }
        }
        let cells = self.cell_count();
        if frame.body_cell.is_empty() {
            if n > cells {
                return Err(ViewerError::CellOutOfRange {
                    body: cells,
                    cell: cells as u32,
                    cell_count: cells,
                });
            }
        } else if let Some(body) = frame.body_cell.iter().position(|&c| c as usize >= cells) {
            return Err(ViewerError::CellOutOfRange {
                body,
                cell: frame.body_cell[body],
                cell_count: cells,
            });
        }
        Ok(())
    }

    fn body_visible(frame: &Frame<'_>, b: usize) -> bool {
        let shown = frame.states.get(b).is_none_or(|s| !s.contains(CellState::HIDDEN));
        shown && frame.poses[b].is_finite()
    }

    /// Bounds of what `frame` shows (visible cells at the current shrink, props and points),
    /// for framing the camera. Empty when nothing is visible.
    ///
    /// # Errors
    /// As [`Renderer::render`] for an inconsistent frame.
    pub fn scene_bounds(&self, frame: &Frame<'_>) -> Result<Aabb, ViewerError> {
        self.check_frame(frame)?;
        let mut bounds = self.caster_bounds(frame);
        for p in frame.points.iter().filter(|p| p.is_finite()) {
            bounds.extend(*p);
        }
        Ok(bounds)
    }

    /// Bounds of the shadow casters: visible cells and props.
    fn caster_bounds(&self, frame: &Frame<'_>) -> Aabb {
        let shrink = self.settings.shrink.max(0.0);
        let mut bounds = Aabb::EMPTY;
        for b in 0..frame.poses.len() {
            if !Self::body_visible(frame, b) {
                continue;
            }
            let c = frame.body_cell.get(b).map_or(b, |&c| c as usize);
            let centre = frame.poses[b].transform_point(self.centroids[c]);
            let r = self.radii[c] * shrink;
            bounds = bounds.union(&Aabb::new(centre - Vec3::splat(r), centre + Vec3::splat(r)));
        }
        for prop in frame.props {
            if let Some(instance) = prop_instance(prop) {
                let t = Vec3::from_slice(&instance.translation[..3]);
                let r = Vec3::from_slice(&instance.scale[..3]).length();
                bounds = bounds.union(&Aabb::new(t - Vec3::splat(r), t + Vec3::splat(r)));
            }
        }
        bounds
    }

    /// Which bodies of `frame` the renderer draws: visible (not hidden, finite pose) and not
    /// enclosed by their neighbours (see [`RenderSettings::cull_enclosed`]).
    ///
    /// # Errors
    /// As [`Renderer::render`] for an inconsistent frame.
    pub fn drawn_bodies(&mut self, frame: &Frame<'_>) -> Result<Vec<bool>, ViewerError> {
        self.check_frame(frame)?;
        self.build_slots(frame)?;
        Ok(self
            .body_slot
            .iter()
            .map(|&s| s != u32::MAX && self.slot_data[s as usize].translation_scale[3] > 0.0)
            .collect())
    }

    /// Fills the slot array; returns (layers, bodies drawn, bodies enclosed).
    fn build_slots(&mut self, frame: &Frame<'_>) -> Result<(u32, usize, usize), ViewerError> {
        let cells = self.cell_count();
        self.layer_fill.clear();
        self.layer_fill.resize(cells, 0);
        let cell_of = |b: usize| frame.body_cell.get(b).map_or(b, |&c| c as usize);
        for b in 0..frame.poses.len() {
            self.layer_fill[cell_of(b)] += 1;
        }
        let layers = self.layer_fill.iter().copied().max().unwrap_or(0);
        let bytes = layers as u64 * cells as u64 * size_of::<Slot>() as u64;
        let limit = self.device.limits().max_storage_buffer_binding_size;
        if bytes > limit {
            return Err(ViewerError::TooManyLayers { layers, cells, bytes, limit });
        }
        let slots = layers as usize * cells;
        self.slot_data.clear();
        self.slot_data.resize(slots.max(1), Slot::zeroed());
        self.slot_state.clear();
        self.slot_state.resize(slots, 0);
        self.body_slot.clear();
        self.layer_fill.iter_mut().for_each(|f| *f = 0);
        let default_color = linear(self.settings.default_color);
        let mut shown = 0;
        for (b, pose) in frame.poses.iter().enumerate() {
            let c = cell_of(b);
            let layer = self.layer_fill[c] as usize;
            self.layer_fill[c] += 1;
            if !Self::body_visible(frame, b) {
                self.body_slot.push(u32::MAX);
                continue;
            }
            shown += 1;
            let slot = layer * cells + c;
            self.body_slot.push(slot as u32);
            let attached = frame.states.get(b).is_none_or(|s| s.contains(CellState::ATTACHED));
            self.slot_state[slot] = if attached { 2 } else { 1 };
            let t = pose.transform_point(self.centroids[c]);
            let q = pose.rotation.normalize();
            self.slot_data[slot] = Slot {
                rotation: q.to_array(),
                translation_scale: [t.x, t.y, t.z, 1.0],
                color: frame.colors.get(b).map_or(default_color, |&col| linear(col)),
            };
        }
        // A body with its own shape is not in its cell's place (a morphing cell flies to its
        // target): it neither is enclosed nor encloses its neighbours.
        self.slot_shaped.clear();
        self.slot_shaped.resize(slots, false);
        for shape in frame.shapes {
            if let Some(&slot) = self.body_slot.get(shape.body as usize)
                && slot != u32::MAX
            {
                self.slot_shaped[slot as usize] = true;
                self.slot_state[slot as usize] = 1;
            }
        }
        let mut enclosed = 0;
        if self.settings.cull_enclosed {
            for layer in 0..layers as usize {
                let base = layer * cells;
                for c in 0..cells {
                    let row = &self.enclosure
                        [self.enclosure_start[c] as usize..self.enclosure_start[c + 1] as usize];
                    if self.slot_state[base + c] == 2
                        && !row.is_empty()
                        && row.iter().all(|&n| self.slot_state[base + n as usize] == 2)
                    {
                        // Neighbours test `slot_state`, which keeps saying "in place".
                        self.slot_data[base + c].translation_scale[3] = 0.0;
                        enclosed += 1;
                    }
                }
            }
        }
        Ok((layers, shown - enclosed, enclosed))
    }

    /// Draws `frame` seen by `camera` into `target` (a view of a 2D texture in the renderer's
    /// format) and submits the work. The image is complete once the queue has run it (a
    /// read-back waits for that).
    ///
    /// # Errors
    /// [`ViewerError::LengthMismatch`] or [`ViewerError::CellOutOfRange`] for an inconsistent
    /// frame, [`ViewerError::TooManyLayers`] when too many bodies share one cell,
    /// [`ViewerError::FormatMismatch`] for a target of another format.
    pub fn render(
        &mut self,
        frame: &Frame<'_>,
        camera: &Camera,
        target: &wgpu::TextureView,
    ) -> Result<RenderStats, ViewerError> {
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("tessera frame"),
        });
        let stats = self.encode(&mut encoder, frame, camera, target)?;
        self.queue.submit([encoder.finish()]);
        Ok(stats)
    }

    /// As [`Renderer::render`], but records into `encoder` for the caller to submit (buffer
    /// uploads go through the queue at once, so submit before the next `encode`).
    ///
    /// # Errors
    /// As [`Renderer::render`].
    pub fn encode(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        frame: &Frame<'_>,
        camera: &Camera,
        target: &wgpu::TextureView,
    ) -> Result<RenderStats, ViewerError> {
        self.check_frame(frame)?;
        let texture = target.texture();
        if texture.format() != self.format {
            return Err(ViewerError::FormatMismatch {
                expected: format!("{:?}", self.format),
                found: format!("{:?}", texture.format()),
            });
        }
        let (width, height) = (texture.width(), texture.height());
        let s = self.settings;

        // Per-frame data.
        let (layers, bodies_drawn, bodies_enclosed) = self.build_slots(frame)?;
        if self.slots.write(&self.device, &self.queue, bytemuck::cast_slice(&self.slot_data)) {
            self.bind_scene = Self::scene_bind_group(
                &self.device,
                &self.layout_scene,
                &self.globals,
                &self.slots.buffer,
            );
        }
        // Spheres first, then boxes: each shape is one instanced draw over its range.
        self.prop_data.clear();
        let is_sphere = |p: &&Prop| matches!(p.shape, PropShape::Sphere { .. });
        self.prop_data.extend(frame.props.iter().filter(is_sphere).filter_map(prop_instance));
        let sphere_count = self.prop_data.len() as u32;
        self.prop_data
            .extend(frame.props.iter().filter(|p| !is_sphere(p)).filter_map(prop_instance));
        self.props_buf.write(&self.device, &self.queue, bytemuck::cast_slice(&self.prop_data));
        self.point_data.clear();
        self.point_data.extend(frame.points.iter().filter(|p| p.is_finite()));
        self.points_buf.write(&self.device, &self.queue, bytemuck::cast_slice(&self.point_data));

        let shadow_size =
            s.shadow_map_size.clamp(16, self.device.limits().max_texture_dimension_2d);
        if shadow_size != self.shadow_size {
            self.shadow_view = shadow_map(&self.device, shadow_size);
            self.shadow_size = shadow_size;
            self.bind_shadow = Self::shadow_bind_group(
                &self.device,
                &self.layout_shadow,
                &self.shadow_view,
                &self.shadow_sampler,
                &self.contact_view,
                &self.contact_sampler,
            );
        }
        if self.depth.as_ref().is_none_or(|d| d.width != width || d.height != height) {
            let view = self
                .device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some("tessera depth"),
                    size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format: DEPTH_FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                    view_formats: &[],
                })
                .create_view(&wgpu::TextureViewDescriptor::default());
            self.depth = Some(DepthTarget { view, width, height });
        }

        // The light frustum encloses every caster's bounding sphere.
        let casters = self.caster_bounds(frame);
        let shadows_wanted = s.shadows && !casters.is_empty();
        let cells_drawn = self.gather_indices(layers, camera, shadows_wanted);
        let shapes_drawn = self.gather_shapes(frame, camera, shadows_wanted);
        let shadow_pass =
            shadows_wanted && (cells_drawn || shapes_drawn || !self.prop_data.is_empty());
        let light = s.light_direction.try_normalize().unwrap_or(Vec3::Y);
        let (centre, radius) = if casters.is_empty() {
            (camera.target, camera.distance.max(1e-3))
        } else {
            (casters.center(), (casters.diagonal() * 0.5).max(1e-3))
        };
        let up = if light.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
        let light_view = look_at_mat4(centre + light * radius * 2.0, centre, up);
        let light_proj = orthographic(-radius, radius, -radius, radius, 0.0, radius * 4.0);
        let texel = 1.0 / shadow_size as f32;
        let ground_extent = (radius * s.ground_extent.max(0.0)).max(1.5);
        let ground_centre = if casters.is_empty() { camera.target } else { centre };
        let contact = if s.contact_shadow && s.ground && !casters.is_empty() {
            self.contact_map(frame, &casters)
        } else {
            [0.0; 4]
        };
        // A target that is not sRGB gets its encoding from the shader, and its clear colour
        // is given as stored bytes rather than as light.
        let encode_srgb = !self.format.is_srgb();
        let background = linear(s.background);
        let clear = if encode_srgb {
            s.background.map(|u| u as f64 / 255.0)
        } else {
            background.map(f64::from)
        };
        let globals = Globals {
            view_proj: camera.view_projection(width as f32 / height as f32).to_cols_array_2d(),
            light_view_proj: (light_proj * light_view).to_cols_array_2d(),
            light_dir: [light.x, light.y, light.z, s.ambient.clamp(0.0, 1.0)],
            params: [
                s.shrink.max(0.0),
                s.point_size.max(0.0),
                if shadow_pass { 1.0 } else { 0.0 },
                if encode_srgb { 1.0 } else { 0.0 },
            ],
            viewport: [width as f32, height as f32, texel, 1.5 * texel * 2.0 * radius],
            ground: [ground_centre.x, ground_centre.z, ground_extent, s.checker_size.max(1e-3)],
            ground_color_a: linear(s.ground_colors[0]),
            ground_color_b: linear(s.ground_colors[1]),
            background,
            point_color: linear(s.point_color),
            counts: [self.cell_count() as u32, layers, 0, 0],
            contact,
        };
        self.queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));

        let props = self.prop_data.len() as u32;
        let (spheres, boxes) = (0..sphere_count, sphere_count..props);
        let depth_view = &self.depth.as_ref().expect("the depth target was created above").view;
        if shadow_pass {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("tessera shadow pass"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.shadow_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_scene, &[]);
            if let (true, Some(vertices)) = (cells_drawn, &self.cell_vertices) {
                pass.set_pipeline(&self.cell_shadow_pipeline);
                self.draw_cells(&mut pass, vertices, &self.shadow_ranges);
            }
            if shapes_drawn {
                pass.set_pipeline(&self.cell_shadow_pipeline);
                self.draw_shapes(&mut pass);
            }
            if props > 0 {
                pass.set_pipeline(&self.prop_shadow_pipeline);
                self.draw_props(&mut pass, spheres.clone(), boxes.clone());
            }
        }
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("tessera main pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: clear[0],
                            g: clear[1],
                            b: clear[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.bind_scene, &[]);
            pass.set_bind_group(1, &self.bind_shadow, &[]);
            // Cells first: they cover most of the image, so the ground behind them fails the
            // depth test early instead of being shaded and overwritten.
            let cells =
                if shadow_pass { &self.cell_pipeline } else { &self.cell_unshadowed_pipeline };
            if let (true, Some(vertices)) = (cells_drawn, &self.cell_vertices) {
                pass.set_pipeline(cells);
                self.draw_cells(&mut pass, vertices, &self.layer_ranges);
            }
            if shapes_drawn {
                pass.set_pipeline(cells);
                self.draw_shapes(&mut pass);
            }
            if props > 0 {
                pass.set_pipeline(&self.prop_pipeline);
                self.draw_props(&mut pass, spheres, boxes);
            }
            if s.ground {
                pass.set_pipeline(&self.ground_pipeline);
                pass.draw(0..6, 0..1);
            }
            if !self.point_data.is_empty() {
                pass.set_pipeline(&self.point_pipeline);
                pass.set_vertex_buffer(0, self.points_buf.buffer.slice(..));
                pass.draw(0..6, 0..self.point_data.len() as u32);
            }
        }
        Ok(RenderStats {
            bodies_drawn,
            bodies_enclosed,
            layers,
            cell_triangles: self.layer_ranges.iter().map(|r| r.len() as u64 / 3).sum::<u64>()
                + self.shape_index_data.len() as u64 / 3,
            cell_triangles_turned_away: self.faces_culled_triangles,
            points: self.point_data.len(),
            props: props as usize,
            shadow_pass,
        })
    }

    /// Fills and uploads the contact map: a coarse top view of the ground around the casters
    /// where each visible body within [`CONTACT_HEIGHT`] of the ground adds occlusion over
    /// its footprint, more the lower it is; then blurred once. Returns the shader's
    /// `contact` parameters (centre x, z, half extent, strength).
    fn contact_map(&mut self, frame: &Frame<'_>, casters: &Aabb) -> [f32; 4] {
        const CONTACT_HEIGHT: f32 = 0.25;
        let n = CONTACT_SIZE as usize;
        let centre = casters.center();
        let half = (casters.max - casters.min).xz().max_element() * 0.5 + 0.3;
        let texel = 2.0 * half / n as f32;
        self.contact_data.clear();
        self.contact_data.resize(n * n, 0.0);
        let shrink = self.settings.shrink.max(0.0);
        for (b, pose) in frame.poses.iter().enumerate() {
            if !Self::body_visible(frame, b) {
                continue;
            }
            let c = frame.body_cell.get(b).map_or(b, |&c| c as usize);
            let p = pose.transform_point(self.centroids[c]);
            let r = self.radii[c] * shrink;
            let gap = p.y - r;
            if gap > CONTACT_HEIGHT || p.y < -r {
                continue;
            }
            let weight = (1.0 - gap.max(0.0) / CONTACT_HEIGHT).powi(2);
            // The footprint: texels within the body's radius (at least one texel).
            let reach = r.max(texel * 0.5);
            let lo = ((p.xz() - reach - (centre.xz() - half)) / texel).floor();
            let hi = ((p.xz() + reach - (centre.xz() - half)) / texel).ceil();
            let (x0, z0) = (lo.x.max(0.0) as usize, lo.y.max(0.0) as usize);
            let (x1, z1) = ((hi.x.max(0.0) as usize).min(n), (hi.y.max(0.0) as usize).min(n));
            for z in z0..z1 {
                for x in x0..x1 {
                    self.contact_data[z * n + x] += weight;
                }
            }
        }
        // One 3x3 box blur softens the edges to about two texels.
        self.contact_bytes.clear();
        self.contact_bytes.resize(n * n, 0);
        for z in 0..n {
            for x in 0..n {
                let mut sum = 0.0;
                for dz in z.saturating_sub(1)..(z + 2).min(n) {
                    for dx in x.saturating_sub(1)..(x + 2).min(n) {
                        sum += self.contact_data[dz * n + dx];
                    }
                }
                let occlusion = 1.0 - (-sum / 9.0 * 1.5).exp();
                self.contact_bytes[z * n + x] = (occlusion * 255.0).round() as u8;
            }
        }
        self.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.contact_texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            &self.contact_bytes,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(CONTACT_SIZE),
                rows_per_image: Some(CONTACT_SIZE),
            },
            wgpu::Extent3d { width: CONTACT_SIZE, height: CONTACT_SIZE, depth_or_array_layers: 1 },
        );
        [centre.x, centre.z, half, 0.65]
    }

    /// Gathers the triangles of the cells drawn this frame, layer after layer, each layer's
    /// cells front to back along the sweep closest to the view direction, and uploads them.
    /// Cells that are hidden, enclosed or absent from a layer cost nothing, and neither do
    /// the faces of drawn cells turned away from `camera` (the rasteriser would cull them
    /// after shading their vertices: on a CPU adapter the vertex and triangle work is most
    /// of a frame). With `shadows`, every face of the drawn cells follows for the shadow
    /// pass. Returns whether there is anything to draw.
    fn gather_indices(&mut self, layers: u32, camera: &Camera, shadows: bool) -> bool {
        self.index_data.clear();
        self.layer_ranges.clear();
        self.shadow_ranges.clear();
        self.faces_culled_triangles = 0;
        let cells = self.cell_count();
        if self.cell_vertices.is_none() || self.sweep_orders.len() != mesh::SWEEPS.len() {
            return false;
        }
        let eye = camera.eye();
        let order = &self.sweep_orders[mesh::closest_sweep(camera.basis().2)];
        let shrink = self.settings.shrink.max(0.0);
        let cull_turned_away = self.settings.cull_turned_away;
        let drawn = |slot: usize| {
            self.slot_data[slot].translation_scale[3] > 0.0 && !self.slot_shaped[slot]
        };
        let mut culled = 0u64;
        for layer in 0..layers as usize {
            let start = self.index_data.len() as u32;
            for &c in order {
                let c = c as usize;
                let slot = layer * cells + c;
                if !drawn(slot) {
                    continue;
                }
                let data = &self.slot_data[slot];
                let [x, y, z, scale] = data.translation_scale;
                let rotation = Quat::from_array(data.rotation);
                let eye_local = rotation.inverse() * (eye - Vec3::new(x, y, z));
                let scale = scale * shrink;
                let faces =
                    &self.faces[self.face_start[c] as usize..self.face_start[c + 1] as usize];
                for face in faces {
                    let (i0, i1) = (face.first as usize, face.end as usize);
                    if cull_turned_away && face.faces_away(eye_local, scale) {
                        culled += (i1 - i0) as u64 / 3;
                    } else {
                        self.index_data.extend_from_slice(&self.cell_indices[i0..i1]);
                    }
                }
            }
            self.layer_ranges.push(start..self.index_data.len() as u32);
        }
        if shadows {
            for layer in 0..layers as usize {
                let start = self.index_data.len() as u32;
                for &c in order {
                    let slot = layer * cells + c as usize;
                    if drawn(slot) {
                        let (i0, i1) = (
                            self.cell_index_start[c as usize] as usize,
                            self.cell_index_start[c as usize + 1] as usize,
                        );
                        self.index_data.extend_from_slice(&self.cell_indices[i0..i1]);
                    }
                }
                self.shadow_ranges.push(start..self.index_data.len() as u32);
            }
        }
        self.faces_culled_triangles = culled;
        self.frame_indices.write(&self.device, &self.queue, bytemuck::cast_slice(&self.index_data));
        !self.index_data.is_empty()
    }

    /// Gathers and uploads the vertices and triangles of `frame`'s shapes whose bodies are
    /// drawn (each vertex names its body's slot); returns whether there is any.
    fn gather_shapes(&mut self, frame: &Frame<'_>, camera: &Camera, shadows: bool) -> bool {
        self.shape_vertex_data.clear();
        self.shape_index_data.clear();
        // The shadow pass draws the same triangles, so they are all kept when it runs.
        let cull = self.settings.cull_turned_away && !shadows;
        let eye = camera.eye();
        let shrink = self.settings.shrink.max(0.0);
        for shape in frame.shapes {
            let Some(&slot) = self.body_slot.get(shape.body as usize) else { continue };
            if slot == u32::MAX || self.slot_data[slot as usize].translation_scale[3] <= 0.0 {
                continue;
            }
            let n = shape.vertices.len() as u32;
            if shape.vertices.iter().any(|v| !v.is_finite())
                || shape.triangles.iter().flatten().any(|&k| k >= n)
            {
                continue;
            }
            let base = self.shape_vertex_data.len() as u32;
            self.shape_vertex_data.extend(
                shape
                    .vertices
                    .iter()
                    .map(|v| mesh::CellVertex { position: v.to_array(), cell: slot }),
            );
            // As for cells: a triangle turned away from the eye (in the body's frame, with
            // its scale) is culled by the rasteriser anyway.
            let data = &self.slot_data[slot as usize];
            let [x, y, z, scale] = data.translation_scale;
            let eye_local = Quat::from_array(data.rotation).inverse() * (eye - Vec3::new(x, y, z));
            let scale = scale * shrink;
            for &[a, b, c] in &shape.triangles {
                let [pa, pb, pc] = [a, b, c].map(|k| shape.vertices[k as usize]);
                if cull && mesh::FacePlane::of_triangle(pa, pb, pc).faces_away(eye_local, scale) {
                    self.faces_culled_triangles += 1;
                    continue;
                }
                self.shape_index_data.extend_from_slice(&[base + a, base + b, base + c]);
            }
        }
        self.shape_vertices.write(
            &self.device,
            &self.queue,
            bytemuck::cast_slice(&self.shape_vertex_data),
        );
        self.shape_indices.write(
            &self.device,
            &self.queue,
            bytemuck::cast_slice(&self.shape_index_data),
        );
        !self.shape_index_data.is_empty()
    }

    /// Draws the gathered shapes (one draw, instance 0: each vertex's cell is its slot).
    fn draw_shapes(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_vertex_buffer(0, self.shape_vertices.buffer.slice(..));
        pass.set_index_buffer(self.shape_indices.buffer.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.shape_index_data.len() as u32, 0, 0..1);
    }

    /// Draws the gathered cell triangles of `ranges` (the main pass's or the shadow pass's),
    /// one instanced draw per layer (the instance index is the layer, which picks the slot).
    fn draw_cells(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        vertices: &wgpu::Buffer,
        ranges: &[std::ops::Range<u32>],
    ) {
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(self.frame_indices.buffer.slice(..), wgpu::IndexFormat::Uint32);
        for (layer, range) in ranges.iter().enumerate() {
            if !range.is_empty() {
                pass.draw_indexed(range.clone(), 0, layer as u32..layer as u32 + 1);
            }
        }
    }

    /// Draws the sphere instances then the box instances (the instance buffer holds spheres
    /// first).
    fn draw_props(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        spheres: std::ops::Range<u32>,
        boxes: std::ops::Range<u32>,
    ) {
        pass.set_vertex_buffer(1, self.props_buf.buffer.slice(..));
        for (mesh, range) in [(&self.sphere, spheres), (&self.cube, boxes)] {
            if !range.is_empty() {
                pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.index_count, 0, range);
            }
        }
    }

    /// Renders into an offscreen target of `width` x `height` kept by the renderer, and reads
    /// it back as RGBA (sRGB-encoded bytes). Blocks until the image is ready.
    ///
    /// # Errors
    /// As [`Renderer::render`]; also [`ViewerError::BadTargetSize`] and, for a renderer whose
    /// format is not 8-bit RGBA or BGRA, [`ViewerError::UnsupportedFormat`].
    pub fn render_to_image(
        &mut self,
        frame: &Frame<'_>,
        camera: &Camera,
        width: u32,
        height: u32,
    ) -> Result<image::RgbaImage, ViewerError> {
        if self.offscreen.as_ref().is_none_or(|t| t.width != width || t.height != height) {
            self.offscreen = Some(OffscreenTarget::new(&self.device, width, height, self.format)?);
        }
        let target = self.offscreen.take().expect("the offscreen target was created above");
        let result = self
            .render(frame, camera, &target.view)
            .and_then(|_| target.read_rgba(&self.device, &self.queue));
        self.offscreen = Some(target);
        result
    }
}

/// The instance of a prop, or `None` for a non-finite pose or size.
fn prop_instance(prop: &Prop) -> Option<PropInstance> {
    let scale = match prop.shape {
        PropShape::Sphere { radius } => Vec3::splat(radius),
        PropShape::Box { half_extents } => half_extents.abs(),
    };
    if !(prop.pose.is_finite() && scale.is_finite() && scale.min_element() > 0.0) {
        return None;
    }
    let t = prop.pose.translation;
    let q: Quat = prop.pose.rotation.normalize();
    Some(PropInstance {
        rotation: q.to_array(),
        translation: [t.x, t.y, t.z, 1.0],
        scale: [scale.x, scale.y, scale.z, 0.0],
        color: linear(prop.color),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaders_pass_naga_validation() {
        let module = naga::front::wgsl::parse_str(SHADER_SOURCE)
            .unwrap_or_else(|e| panic!("{}", e.emit_to_string(SHADER_SOURCE)));
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(SHADER_SOURCE)));
        let _ = info;
        let entry: Vec<&str> = module.entry_points.iter().map(|e| e.name.as_str()).collect();
        for name in [
            "vs_cell",
            "vs_cell_unshadowed",
            "fs_cell_unshadowed",
            "vs_cell_shadow",
            "vs_prop",
            "vs_prop_shadow",
            "fs_lit",
            "fs_cell",
            "vs_ground",
            "fs_ground",
            "vs_point",
            "fs_point",
        ] {
            assert!(entry.contains(&name), "entry point {name} missing: {entry:?}");
        }
    }

    #[test]
    fn gpu_structs_match_the_shader_layout() {
        // WGSL sizes: Globals 2 mat4 + 8 vec4 + 1 uvec4, Slot 3 vec4; the vertex formats as
        // declared in `CELL_ATTRIBUTES` and friends.
        assert_eq!(size_of::<Globals>(), 2 * 64 + 8 * 16 + 16 + 16);
        assert_eq!(size_of::<Slot>(), 48);
        assert_eq!(size_of::<CellVertex>(), 16);
        assert_eq!(size_of::<PropVertex>(), 24);
        assert_eq!(size_of::<PropInstance>(), 64);
        let module = naga::front::wgsl::parse_str(SHADER_SOURCE).unwrap();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        for (handle, ty) in module.types.iter() {
            let size = layouter[handle].size as usize;
            match ty.name.as_deref() {
                Some("Globals") => assert_eq!(size, size_of::<Globals>()),
                Some("Slot") => assert_eq!(size, size_of::<Slot>()),
                _ => {}
            }
        }
    }
}
