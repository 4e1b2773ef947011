//! [`GpuEvaluator`]: the CVT energy and gradient with interior cells on the GPU and the rest
//! on the CPU.
//!
//! One evaluation:
//! 1. On the CPU: the sites are checked and bucketed (a uniform grid, counting sort), and
//!    split into two sets. A site whose cell may meet the surface, judged from the voxel
//!    labels of the shape within its expected radius (1.25 times its radius at the last
//!    evaluation), is *predicted boundary*; the others go to the GPU.
//! 2. The GPU runs `knn_main` then `clip_main` (see `cells.wgsl`) over all sites of the
//!    grid in bucket order, skipping predicted boundary sites, while the CPU computes those
//!    with the CPU kernel (clipping and exact restriction to the shape).
//! 3. A GPU cell is taken when its status is OK and its bounds (padded by 1e-4 of its
//!    radius) lie in voxels that are all inside the shape: it is then the whole Voronoi
//!    cell, exactly what the CPU path would integrate. Every other cell (a status other than
//!    OK: capacity overflow, security radius not reached within the neighbours fetched,
//!    inconsistent cut, duplicate site; or bounds meeting the surface) is recomputed on the
//!    CPU. No GPU result is used unchecked.
//! 4. The per-cell integrals are summed in site order, as on the CPU.
//!
//! The GPU computes in f32 relative to each site (positions as two f32 parts), so its
//! volumes and moments agree with the CPU's to about 1e-6 relative; the CPU cells are the
//! CPU path's bit for bit. On one adapter the result does not depend on the thread count.

use std::sync::Arc;
use std::time::Instant;

use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use rayon::prelude::*;

use super::context::GpuContext;
use crate::CvtError;
use crate::evaluate::{CellOut, Context, Evaluation, Evaluator, compute_cell, with_scratch};
use crate::geom::Moments;
use crate::settings::{GpuSettings, VoronoiSettings};
use crate::shape::Shape;

/// Invocations per workgroup (the shader's `WORKGROUP`).
const WORKGROUP: u32 = 64;
/// Bytes per site of a GPU cell record.
const CELL_BYTES: u64 = std::mem::size_of::<GpuCell>() as u64;
/// Relative slack of the security test on the GPU (its f32 rounding is about 1e-7).
const SECURITY_SLACK: f32 = 1e-4;
/// The local box hint is 1.25 times a cell's last radius: dividing by this gives 0.8 of that
/// radius, the half-size of the box whose voxels predict a boundary cell (a cell's bounds
/// are well within the ball of its radius; measured on a cube, a sphere and spot, this
/// sends about 2% of the cells predicted interior back to the CPU, and predicts a third
/// fewer boundary cells than the full radius).
const PREDICT_SHRINK: f64 = 1.5625;
/// Padding of a GPU cell's bounds, relative to its radius, before the voxel test.
const BOUNDS_PAD: f64 = 1e-4;

/// The uniform block of the kernels (the shader's `Params`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct Params {
    n: u32,
    offset: u32,
    count: u32,
    k: u32,
    max_planes: u32,
    max_vertices: u32,
    max_rings: u32,
    dim_x: u32,
    dim_y: u32,
    dim_z: u32,
    bucket: f32,
    inv_bucket: f32,
    box_half: f32,
    margin: f32,
    slack: f32,
    pad: u32,
}

/// One cell as the GPU writes it (the shader's `CellOut`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, Default)]
struct GpuCell {
    m: [f32; 4],
    s: [f32; 4],
    lo: [f32; 4],
    hi: [f32; 4],
}

/// The outcome of a cell on the GPU (the shader's `ST_*` values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CellStatus {
    /// Computed; taken when its bounds are inside the shape.
    Ok,
    /// Not run on the GPU (predicted boundary).
    Skipped,
    /// More planes than the capacity.
    PlaneOverflow,
    /// More vertices (or cut edges in one clip) than the capacity.
    VertexOverflow,
    /// The neighbours fetched ran out before the security radius was reached.
    Security,
    /// Rounding made a cut inconsistent.
    Degenerate,
    /// Another site at the same position.
    Duplicate,
}

impl CellStatus {
    fn from_code(code: u32) -> CellStatus {
        match code {
            0 => CellStatus::Ok,
            1 => CellStatus::Skipped,
            2 => CellStatus::PlaneOverflow,
            3 => CellStatus::VertexOverflow,
            4 => CellStatus::Security,
            6 => CellStatus::Duplicate,
            _ => CellStatus::Degenerate,
        }
    }
}

/// What the last GPU evaluation did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GpuStats {
    /// Cells whose integrals came from the GPU.
    pub gpu_cells: usize,
    /// Cells predicted to meet the surface, computed on the CPU while the GPU ran.
    pub predicted_boundary: usize,
    /// GPU cells whose bounds met voxels not inside the shape, recomputed on the CPU.
    pub touched_surface: usize,
    /// GPU cells that overflowed the plane capacity, recomputed on the CPU.
    pub plane_overflow: usize,
    /// GPU cells that overflowed the vertex capacity, recomputed on the CPU.
    pub vertex_overflow: usize,
    /// GPU cells whose security radius was not reached within the neighbours fetched,
    /// recomputed on the CPU.
    pub security: usize,
    /// GPU cells with an inconsistent cut or a duplicate site, recomputed on the CPU.
    pub degenerate: usize,
    /// Most planes and vertices a taken GPU cell held.
    pub peak_planes: usize,
    /// Most vertices a taken GPU cell held.
    pub peak_vertices: usize,
    /// Mean neighbours clipped per taken GPU cell.
    pub mean_neighbors: f64,
    /// Chunks the sites were dispatched in (to stay within the device's buffer limits).
    pub chunks: usize,
    /// Seconds to check and bucket the sites and upload them.
    pub prepare_seconds: f64,
    /// Seconds of CPU work done while the GPU ran (predicted boundary cells).
    pub overlap_seconds: f64,
    /// Seconds waited for the GPU after that work.
    pub wait_seconds: f64,
    /// Seconds recomputing flagged cells on the CPU and summing.
    pub fallback_seconds: f64,
    /// The sites whose GPU cell was flagged or met the surface, recomputed on the CPU, in
    /// bucket order (predicted boundary sites are not listed).
    pub recomputed_sites: Vec<u32>,
}

impl GpuStats {
    /// Cells recomputed on the CPU after the GPU ran (flagged or meeting the surface).
    pub fn recomputed(&self) -> usize {
        self.touched_surface
            + self.plane_overflow
            + self.vertex_overflow
            + self.security
            + self.degenerate
    }
}

/// The GPU evaluator: interior cells on the GPU, boundary and flagged cells on the CPU.
#[derive(Debug)]
pub struct GpuEvaluator<'a> {
    context: Arc<GpuContext>,
    shape: &'a Shape,
    voronoi: VoronoiSettings,
    settings: GpuSettings,
    hints: Vec<f64>,
    buffers: Option<Buffers>,
    /// What the last evaluation did.
    pub stats: GpuStats,
}

/// The device buffers, kept between evaluations and grown when needed.
#[derive(Debug)]
struct Buffers {
    sites: usize,
    buckets: usize,
    chunk: usize,
    k: usize,
    chunks: usize,
    pos_hi: wgpu::Buffer,
    pos_lo: wgpu::Buffer,
    start: wgpu::Buffer,
    knn: wgpu::Buffer,
    info: wgpu::Buffer,
    cells: wgpu::Buffer,
    readback: wgpu::Buffer,
    params: wgpu::Buffer,
    params_stride: u64,
}

/// The CPU-built neighbour grid: sites in bucket order.
struct Grid {
    origin: DVec3,
    bucket: f64,
    dims: [u32; 3],
    start: Vec<u32>,
    order: Vec<u32>,
    extent: f64,
}

impl<'a> GpuEvaluator<'a> {
    /// An evaluator for `shape` on `context`'s device.
    ///
    /// # Errors
    /// [`CvtError::InvalidSetting`] when a capacity in `gpu` is out of its range.
    pub fn new(
        context: Arc<GpuContext>,
        shape: &'a Shape,
        voronoi: &VoronoiSettings,
        gpu: &GpuSettings,
    ) -> Result<Self, CvtError> {
        gpu.validate()?;
        Ok(GpuEvaluator {
            context,
            shape,
            voronoi: voronoi.clone(),
            settings: gpu.clone(),
            hints: Vec::new(),
            buffers: None,
            stats: GpuStats::default(),
        })
    }

    /// The device this evaluator runs on.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.context
    }

    /// The per-site local box sizes learnt so far (for the output pass).
    pub(crate) fn hints(&self) -> &[f64] {
        &self.hints
    }
}

impl Evaluator for GpuEvaluator<'_> {
    fn evaluate(&mut self, sites: &[DVec3], out: &mut Evaluation) -> Result<(), CvtError> {
        let start = Instant::now();
        let n = sites.len();
        let ctx = Context::new(self.shape, sites, &self.voronoi, &mut self.hints)?;
        let mut stats = GpuStats::default();
        let mut cells = vec![CellOut::default(); n];
        if n > 0 {
            let grid = build_grid(sites, self.settings.sites_per_bucket);
            // Predicted boundary: voxels within 0.8 of the expected radius (the radius at the
            // last evaluation, or about 1.3 mean spacings at the first) are not all inside. A cell
            // predicted wrongly either way is still right: a predicted interior cell that
            // meets the surface is recomputed on the CPU.
            let vox = &self.shape.grid;
            let predicted: Vec<bool> = (0..n)
                .into_par_iter()
                .with_min_len(1024)
                .map(|i| {
                    let r = DVec3::splat(ctx.hints[i] / PREDICT_SHRINK);
                    let (lo, hi) = vox.range(sites[i] - r, sites[i] + r);
                    !vox.all_inside(lo, hi)
                })
                .collect();
            let pending = self.dispatch(sites, &grid, &predicted, &mut stats)?;
            stats.prepare_seconds = start.elapsed().as_secs_f64();

            // The predicted boundary cells on the CPU while the GPU works.
            let t = Instant::now();
            let cpu_first: Vec<u32> =
                grid.order.iter().copied().filter(|&i| predicted[i as usize]).collect();
            let first = compute_on_cpu(&ctx, &cpu_first);
            stats.overlap_seconds = t.elapsed().as_secs_f64();
            stats.predicted_boundary = cpu_first.len();

            let t = Instant::now();
            let gpu = self.read_back(pending, n)?;
            stats.wait_seconds = t.elapsed().as_secs_f64();

            let t = Instant::now();
            for (&i, c) in cpu_first.iter().zip(first) {
                cells[i as usize] = c;
            }
            let mut cpu_second = Vec::new();
            let mut neighbors = 0usize;
            for (s, g) in gpu.iter().enumerate() {
                let i = grid.order[s] as usize;
                if predicted[i] {
                    continue;
                }
                match CellStatus::from_code(g.lo[3].to_bits()) {
                    CellStatus::Ok => {}
                    CellStatus::PlaneOverflow => stats.plane_overflow += 1,
                    CellStatus::VertexOverflow => stats.vertex_overflow += 1,
                    CellStatus::Security => stats.security += 1,
                    _ => stats.degenerate += 1,
                }
                if CellStatus::from_code(g.lo[3].to_bits()) != CellStatus::Ok {
                    cpu_second.push(i as u32);
                    continue;
                }
                if !inside_voxels(self.shape, sites[i], g) {
                    stats.touched_surface += 1;
                    cpu_second.push(i as u32);
                    continue;
                }
                let counts = g.s[2].to_bits();
                stats.peak_planes = stats.peak_planes.max((counts & 0xffff) as usize);
                stats.peak_vertices = stats.peak_vertices.max((counts >> 16) as usize);
                neighbors += g.s[3].to_bits() as usize;
                stats.gpu_cells += 1;
                cells[i] = CellOut {
                    m: Moments {
                        volume: g.m[0] as f64,
                        first: DVec3::new(g.m[1] as f64, g.m[2] as f64, g.m[3] as f64),
                        second: g.s[0] as f64,
                    },
                    radius2: g.s[1] as f64,
                    ..Default::default()
                };
            }
            stats.mean_neighbors = neighbors as f64 / stats.gpu_cells.max(1) as f64;
            let second = compute_on_cpu(&ctx, &cpu_second);
            for (&i, c) in cpu_second.iter().zip(second) {
                cells[i as usize] = c;
            }
            stats.recomputed_sites = cpu_second;
            stats.fallback_seconds = t.elapsed().as_secs_f64();
        }

        // Sums in site order, exactly as the CPU evaluator does.
        out.stats = crate::evaluate::gather(&cells, sites, &ctx, &mut self.hints, out);
        out.stats.seconds = start.elapsed().as_secs_f64();
        self.stats = stats;
        Ok(())
    }
}

/// Cells `list` (site indices) computed by the CPU kernel, in the list's order.
fn compute_on_cpu(ctx: &Context<'_>, list: &[u32]) -> Vec<CellOut> {
    list.par_iter()
        .with_min_len(64)
        .map(|&i| with_scratch(|s| compute_cell(ctx, i as usize, s, false)))
        .collect()
}

/// Whether a GPU cell's padded bounds lie in voxels that are all inside the shape (so the
/// cell meets no surface triangle and its restriction is the whole cell).
fn inside_voxels(shape: &Shape, site: DVec3, g: &GpuCell) -> bool {
    let vox = &shape.grid;
    let pad = BOUNDS_PAD * (g.s[1] as f64).sqrt();
    let lo = site + DVec3::new(g.lo[0] as f64, g.lo[1] as f64, g.lo[2] as f64) - DVec3::splat(pad);
    let hi = site + DVec3::new(g.hi[0] as f64, g.hi[1] as f64, g.hi[2] as f64) + DVec3::splat(pad);
    let end = vox.origin
        + DVec3::new(vox.dims[0] as f64, vox.dims[1] as f64, vox.dims[2] as f64) * vox.size;
    if !(lo.cmpge(vox.origin).all() && hi.cmple(end).all()) {
        return false;
    }
    let (a, b) = vox.range(lo, hi);
    vox.all_inside(a, b)
}

/// Buckets the sites: a uniform grid over their bounds with about `per_bucket` sites per
/// bucket, at most 1024 buckets per axis, sorted by a counting sort.
fn build_grid(sites: &[DVec3], per_bucket: f64) -> Grid {
    let n = sites.len();
    let (mut lo, mut hi) = (sites[0], sites[0]);
    for &p in sites {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let ext0 = (hi - lo).max_element().max(1e-30);
    let pad = 1e-3 * ext0;
    let origin = lo - DVec3::splat(pad);
    let ext = (hi - lo) + DVec3::splat(2.0 * pad);
    let volume = ext.x * ext.y * ext.z;
    let mut bucket = (volume * per_bucket / n as f64).cbrt().max(ext.max_element() / 1024.0);
    let dims_for =
        |b: f64| -> [u32; 3] { [0, 1, 2].map(|a| ((ext[a] / b).ceil() as u32).clamp(1, 1024)) };
    let mut dims = dims_for(bucket);
    // Flat sets of sites would make many empty buckets: keep their number near the sites'.
    while dims.iter().map(|&d| d as u64).product::<u64>() > 8 * n as u64 + 64 {
        bucket *= 1.25;
        dims = dims_for(bucket);
    }
    let inv = 1.0 / bucket;
    let index = |p: DVec3| -> usize {
        let q = (p - origin) * inv;
        let c = |a: usize| (q[a].max(0.0) as u32).min(dims[a] - 1) as usize;
        (c(2) * dims[1] as usize + c(1)) * dims[0] as usize + c(0)
    };
    let buckets = dims.iter().map(|&d| d as usize).product::<usize>();
    let keys: Vec<u32> = sites.par_iter().with_min_len(4096).map(|&p| index(p) as u32).collect();
    let mut start = vec![0u32; buckets + 1];
    for &k in &keys {
        start[k as usize + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut fill = start.clone();
    let mut order = vec![0u32; n];
    for (i, &k) in keys.iter().enumerate() {
        order[fill[k as usize] as usize] = i as u32;
        fill[k as usize] += 1;
    }
    Grid { origin, bucket, dims, start, order, extent: ext.max_element() }
}

/// Work submitted to the GPU, read back by [`GpuEvaluator::read_back`].
struct Pending {
    receiver: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

impl GpuEvaluator<'_> {
    /// Uploads the sites and grid, and submits both passes over all chunks and the copy of
    /// the results to the read-back buffer (which is then being mapped).
    fn dispatch(
        &mut self,
        sites: &[DVec3],
        grid: &Grid,
        predicted: &[bool],
        stats: &mut GpuStats,
    ) -> Result<Pending, CvtError> {
        let n = sites.len();
        let k = self.settings.neighbors;
        let gpu = self.context.clone();
        let limits = &gpu.limits;
        let max_binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let too_big = |what: &str, bytes: u64| CvtError::Gpu {
            stage: "sizing buffers",
            reason: format!(
                "{what} for {n} sites needs {bytes} bytes, above the device's limit of {max_binding} bytes per storage buffer"
            ),
        };
        let per_site = [("the site positions", 16u64), ("the cell records", CELL_BYTES)];
        for (what, bytes) in per_site {
            if n as u64 * bytes > max_binding {
                return Err(too_big(what, n as u64 * bytes));
            }
        }
        if (grid.start.len() as u64) * 4 > max_binding {
            return Err(too_big("the neighbour grid", grid.start.len() as u64 * 4));
        }
        // Chunks keep the neighbour lists within one binding and the dispatch within the
        // workgroup count limit.
        let chunk = n
            .min((max_binding / (k as u64 * 4)) as usize)
            .min(limits.max_compute_workgroups_per_dimension as usize * WORKGROUP as usize)
            .min(if self.settings.chunk_sites > 0 { self.settings.chunk_sites } else { usize::MAX })
            .max(1);
        let chunks = n.div_ceil(chunk);
        stats.chunks = chunks;

        let mut hi = Vec::with_capacity(n);
        let mut lo = Vec::with_capacity(n);
        for &i in &grid.order {
            let rel = sites[i as usize] - grid.origin;
            let h = rel.as_vec3();
            let l = (rel - h.as_dvec3()).as_vec3();
            let skip = if predicted[i as usize] { 1.0 } else { 0.0 };
            hi.push([h.x, h.y, h.z, skip]);
            lo.push([l.x, l.y, l.z, 0.0f32]);
        }

        let device = &gpu.device;
        let reuse = self.buffers.as_ref().is_some_and(|b| {
            b.sites >= n
                && b.buckets >= grid.start.len()
                && b.chunk >= chunk
                && b.k == k
                && b.chunks >= chunks
        });
        if !reuse {
            self.buffers =
                Some(Buffers::new(device, limits, n, grid.start.len(), chunk, k, chunks));
        }
        let Some(buf) = self.buffers.as_ref() else {
            return Err(CvtError::Gpu { stage: "allocating buffers", reason: "none".to_owned() });
        };
        let queue = &gpu.queue;
        queue.write_buffer(&buf.pos_hi, 0, bytemuck::cast_slice(&hi));
        queue.write_buffer(&buf.pos_lo, 0, bytemuck::cast_slice(&lo));
        queue.write_buffer(&buf.start, 0, bytemuck::cast_slice(&grid.start));
        // The cube a cell starts from, when every site is within the radius of completeness
        // (few sites): twice the extent of the shape and sites together, so that a cell
        // reaching its faces leaves the shape's voxels and goes to the CPU rather than being
        // taken truncated by the cube.
        let (slo, shi) = self.shape.bounds();
        let box_half = 2.0
            * (shi.max(grid.origin + DVec3::splat(grid.extent)) - slo.min(grid.origin))
                .max_element();
        let mut params = vec![0u8; (buf.params_stride * chunks as u64) as usize];
        for c in 0..chunks {
            let offset = c * chunk;
            let p = Params {
                n: n as u32,
                offset: offset as u32,
                count: chunk.min(n - offset) as u32,
                k: k as u32,
                max_planes: self.settings.max_planes as u32,
                max_vertices: self.settings.max_vertices as u32,
                max_rings: self.settings.max_rings as u32,
                dim_x: grid.dims[0],
                dim_y: grid.dims[1],
                dim_z: grid.dims[2],
                bucket: grid.bucket as f32,
                inv_bucket: (1.0 / grid.bucket) as f32,
                box_half: box_half as f32,
                margin: (1e-3 * grid.bucket) as f32,
                slack: SECURITY_SLACK,
                pad: 0,
            };
            let at = (buf.params_stride * c as u64) as usize;
            params[at..at + std::mem::size_of::<Params>()].copy_from_slice(bytemuck::bytes_of(&p));
        }
        queue.write_buffer(&buf.params, 0, &params);

        let kernels = &gpu.kernels;
        let mut encoder = device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("tessera-cvt") });
        for c in 0..chunks {
            let count = chunk.min(n - c * chunk) as u32;
            fn whole(b: &wgpu::Buffer, binding: u32) -> wgpu::BindGroupEntry<'_> {
                wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
            }
            let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("tessera-cvt cells"),
                layout: &kernels.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                            buffer: &buf.params,
                            offset: buf.params_stride * c as u64,
                            size: wgpu::BufferSize::new(std::mem::size_of::<Params>() as u64),
                        }),
                    },
                    whole(&buf.pos_hi, 1),
                    whole(&buf.pos_lo, 2),
                    whole(&buf.start, 3),
                    whole(&buf.knn, 4),
                    whole(&buf.info, 5),
                    whole(&buf.cells, 6),
                ],
            });
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("tessera-cvt cells"),
                timestamp_writes: None,
            });
            pass.set_bind_group(0, &bind, &[]);
            pass.set_pipeline(&kernels.knn);
            pass.dispatch_workgroups(count.div_ceil(WORKGROUP), 1, 1);
            pass.set_pipeline(&kernels.clip);
            pass.dispatch_workgroups(count.div_ceil(WORKGROUP), 1, 1);
        }
        let bytes = n as u64 * CELL_BYTES;
        encoder.copy_buffer_to_buffer(&buf.cells, 0, &buf.readback, 0, bytes);
        queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        buf.readback.slice(..bytes).map_async(wgpu::MapMode::Read, move |r| {
            // The receiver waits in `read_back`; if it is gone nobody needs the result.
            let _ = tx.send(r);
        });
        gpu.take_errors("submitting the kernels")?;
        Ok(Pending { receiver: rx })
    }

    /// Waits for the GPU and copies the cell records out of the read-back buffer.
    fn read_back(&self, pending: Pending, n: usize) -> Result<Vec<GpuCell>, CvtError> {
        let gpu = &self.context;
        let fail = |e: String| CvtError::Gpu { stage: "reading back", reason: e };
        gpu.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| fail(e.to_string()))?;
        pending
            .receiver
            .recv()
            .map_err(|e| fail(e.to_string()))?
            .map_err(|e| fail(e.to_string()))?;
        gpu.take_errors("running the kernels")?;
        let Some(buf) = self.buffers.as_ref() else {
            return Err(fail("the buffers are gone".to_owned()));
        };
        let bytes = n as u64 * CELL_BYTES;
        let mut cells = vec![GpuCell::default(); n];
        {
            let data =
                buf.readback.slice(..bytes).get_mapped_range().map_err(|e| fail(e.to_string()))?;
            bytemuck::cast_slice_mut::<GpuCell, u8>(&mut cells).copy_from_slice(&data);
        }
        buf.readback.unmap();
        Ok(cells)
    }
}

impl Buffers {
    fn new(
        device: &wgpu::Device,
        limits: &wgpu::Limits,
        sites: usize,
        buckets: usize,
        chunk: usize,
        k: usize,
        chunks: usize,
    ) -> Buffers {
        use wgpu::BufferUsages as U;
        let make = |label: &str, size: u64, usage: U| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                // Zero-sized bindings are not allowed; 16 bytes is the smallest useful size.
                size: size.max(16).next_multiple_of(16),
                usage,
                mapped_at_creation: false,
            })
        };
        let align = (limits.min_uniform_buffer_offset_alignment as u64).max(16);
        let params_stride = (std::mem::size_of::<Params>() as u64).next_multiple_of(align);
        let n = sites as u64;
        Buffers {
            sites,
            buckets,
            chunk,
            k,
            chunks,
            pos_hi: make("tessera-cvt pos_hi", n * 16, U::STORAGE | U::COPY_DST),
            pos_lo: make("tessera-cvt pos_lo", n * 16, U::STORAGE | U::COPY_DST),
            start: make("tessera-cvt buckets", buckets as u64 * 4, U::STORAGE | U::COPY_DST),
            knn: make("tessera-cvt knn", chunk as u64 * k as u64 * 4, U::STORAGE),
            info: make("tessera-cvt knn info", chunk as u64 * 8, U::STORAGE),
            cells: make("tessera-cvt cells", n * CELL_BYTES, U::STORAGE | U::COPY_SRC),
            readback: make("tessera-cvt read-back", n * CELL_BYTES, U::MAP_READ | U::COPY_DST),
            params: make(
                "tessera-cvt params",
                params_stride * chunks as u64,
                U::UNIFORM | U::COPY_DST,
            ),
            params_stride,
        }
    }
}
