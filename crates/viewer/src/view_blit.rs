//! The 3D view's copy into the window.
//!
//! The renderer draws the view into an offscreen texture (also what screenshots read). Handed
//! to egui as an image, that texture is drawn as a filtered, alpha-blended quad, and on a CPU
//! adapter (Mesa lavapipe) that one quad is a large part of the frame: measured with
//! `tessera view --measure` under Xvfb on 2 cores, a 979x775 view spent about 25 ms of a
//! 92 ms frame in it (the frame took 57 to 70 ms with the quad left out). [`ViewBlit`] copies
//! the texture instead from egui's paint callback, inside egui's own render pass: an opaque
//! triangle over the view that loads each texel once, with no filtering and no blending.

use std::sync::Arc;

/// The WGSL of the copy: a triangle covering the viewport egui sets for the callback, and a
/// fragment shader that loads the texel under each pixel (the texture has the view's size in
/// pixels). `fs_gamma` writes the stored bytes as they are (a non-sRGB window format, as egui
/// prefers: the texture already holds sRGB-encoded bytes); `fs_linear` decodes them for an
/// sRGB window format, whose store encodes again.
pub(crate) const BLIT_SHADER: &str = r"
@group(0) @binding(0) var view_texture: texture_2d<f32>;

struct Varying {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_blit(@builtin(vertex_index) i: u32) -> Varying {
    // (0, 0), (2, 0), (0, 2): one triangle whose [0, 1]^2 part covers the viewport.
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: Varying;
    out.position = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

fn load(uv: vec2<f32>) -> vec4<f32> {
    let size = vec2<f32>(textureDimensions(view_texture));
    // Pixel centres fall at (i + 0.5) / size: the floor is texel i.
    let texel = vec2<i32>(clamp(uv * size, vec2<f32>(0.0), size - vec2<f32>(1.0)));
    return textureLoad(view_texture, texel, 0);
}

@fragment
fn fs_gamma(in: Varying) -> @location(0) vec4<f32> {
    return vec4<f32>(load(in.uv).rgb, 1.0);
}

fn linear_from_srgb(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

@fragment
fn fs_linear(in: Varying) -> @location(0) vec4<f32> {
    return vec4<f32>(linear_from_srgb(load(in.uv).rgb), 1.0);
}
";

/// The copy's pipeline for one window format, and the bind group of the current texture.
pub(crate) struct ViewBlit {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    bind_group: Option<Arc<wgpu::BindGroup>>,
}

impl ViewBlit {
    /// Makes the pipeline for egui's render pass: `target_format` (the window's), one sample,
    /// no depth (eframe's defaults, which the viewer keeps).
    pub(crate) fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> ViewBlit {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("tessera view blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT_SHADER.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("tessera view blit"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("tessera view blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let fragment = if target_format.is_srgb() { "fs_linear" } else { "fs_gamma" };
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("tessera view blit"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_blit"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(fragment),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        ViewBlit { pipeline, layout, bind_group: None }
    }

    /// Points the copy at `view` (the offscreen target, after it is made or resized).
    pub(crate) fn set_texture(&mut self, device: &wgpu::Device, view: &wgpu::TextureView) {
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("tessera view blit"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(view),
            }],
        });
        self.bind_group = Some(Arc::new(bind_group));
    }

    /// The paint callback that copies the texture into `rect` of the window, or `None` before
    /// [`ViewBlit::set_texture`].
    pub(crate) fn callback(&self, rect: egui::Rect) -> Option<egui::PaintCallback> {
        let bind_group = self.bind_group.clone()?;
        Some(egui_wgpu::Callback::new_paint_callback(
            rect,
            BlitCallback { pipeline: self.pipeline.clone(), bind_group },
        ))
    }
}

/// One frame's copy, as egui keeps it until its render pass.
struct BlitCallback {
    pipeline: wgpu::RenderPipeline,
    bind_group: Arc<wgpu::BindGroup>,
}

impl egui_wgpu::CallbackTrait for BlitCallback {
    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        _resources: &egui_wgpu::CallbackResources,
    ) {
        // egui has set the viewport to the callback's rect and the scissor to its clip.
        render_pass.set_pipeline(&self.pipeline);
        render_pass.set_bind_group(0, self.bind_group.as_ref(), &[]);
        render_pass.draw(0..3, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::BLIT_SHADER;

    #[test]
    fn blit_shader_passes_naga_validation() {
        let module = naga::front::wgsl::parse_str(BLIT_SHADER).expect("the blit WGSL parses");
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .expect("the blit shader validates");
        for entry in ["vs_blit", "fs_gamma", "fs_linear"] {
            assert!(module.entry_points.iter().any(|e| e.name == entry), "{entry} is missing");
        }
    }
}
