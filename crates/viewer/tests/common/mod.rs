//! Shared by the viewer's UI tests: egui's wgpu side on the test adapter.
#![allow(clippy::unwrap_used, dead_code)]

use tessera_test_support::gpu::adapter_or_skip;
use tessera_viewer::renderer::{AdapterPreference, AdapterSettings, GpuContext};

/// egui's wgpu side on the test adapter, as eframe would hand it to the app.
pub fn render_state() -> Option<egui_wgpu::RenderState> {
    let made = GpuContext::new(&AdapterSettings { preference: AdapterPreference::PreferCpu });
    let gpu = adapter_or_skip(made, "The viewer tests")?;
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
