//! Shared by the viewer's UI tests: egui's wgpu side on the test adapter.
#![allow(clippy::unwrap_used, dead_code)]

use tessera_viewer::renderer::gpu::no_gpu_allowed;
use tessera_viewer::renderer::{AdapterPreference, AdapterSettings, GpuContext};

/// egui's wgpu side on the test adapter, as eframe would hand it to the app.
pub fn render_state() -> Option<egui_wgpu::RenderState> {
    let gpu = match GpuContext::new(&AdapterSettings { preference: AdapterPreference::PreferCpu }) {
        Ok(gpu) => gpu,
        Err(e) if no_gpu_allowed() => {
            eprintln!(
                "\n!!!!!!!! SKIPPED: no GPU adapter ({e}); TESSERA_ALLOW_NO_GPU=1 is set !!!!!!!!\n"
            );
            return None;
        }
        Err(e) => panic!(
            "\n\n!!!!!!!! NO GPU ADAPTER: {e}\nThe viewer tests need one: install Mesa lavapipe \
             (apt-get install mesa-vulkan-drivers libvulkan1), or set TESSERA_ALLOW_NO_GPU=1. !!!!!!!!\n"
        ),
    };
    let config = egui_wgpu::WgpuConfiguration {
        wgpu_setup: egui_wgpu::WgpuSetup::Existing(egui_wgpu::WgpuSetupExisting {
            instance: gpu.instance.clone(),
            adapter: gpu.adapter.clone(),
            device: gpu.device.clone(),
            queue: gpu.queue.clone(),
        }),
        ..Default::default()
    };
    let options = egui_wgpu::RendererOptions::PREDICTABLE;
    Some(
        pollster::block_on(egui_wgpu::RenderState::create(&config, &gpu.instance, None, options))
            .unwrap(),
    )
}
