//! `tessera cvt INPUT`: decomposes a shape's volume into convex cells (clipped centroidal
//! Voronoi tessellation) and writes them as a tessellation PLY.
//!
//! INPUT is a mesh (.obj, .off, .ply with faces, .glb/.gltf; vertices split along UV seams
//! are welded; an open or non-manifold one is sampled and rebuilt by reconstruction, with a
//! warning), an oriented point cloud (.ply without faces: its surface is
//! reconstructed by screened Poisson first), `builtin:runner` (or another built-in actor), or
//! a frame pattern (`dir/frame.####.ply`) with `--frames`. Several frames need an output
//! pattern; each frame is independent, so frame ranges can be split across machines, and
//! `--skip-existing` lets a render-farm retry skip what is done.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, Result};
use tessera_capture::{CaptureSettings, SourceSpec, open_source};
use tessera_core::{FrameGeometry, TriMesh};
use tessera_cvt::metrics::quality;
use tessera_cvt::{
    CloudShapeSettings, CvtSettings, Device, FrameSurface, Method, ShapeSettings,
    tessellate_surface,
};
use tessera_io::{FramePattern, FrameSpec, PlyFormat, read_frame_geometry, write_tessellation};

use tessera_pipeline::run::{is_closed_solid, open_mesh_cloud};

use super::{Context, bad_input};

/// Points sampled on an open or non-manifold mesh for its reconstruction (the virtual
/// capture's default density).
const OPEN_MESH_POINTS: usize = 100_000;
use crate::progress::Progress;

/// Arguments of `tessera cvt`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A mesh (open or non-manifold ones are rebuilt), a point cloud (.ply without faces; normals
    /// estimated when it has none), builtin:runner, or a frame
    /// pattern (dir/frame.####.ply) used with --frames.
    pub input: String,
    /// Number of cells.
    #[arg(long, default_value_t = 5000)]
    pub cells: usize,
    /// Optimisation iterations (0: random sites).
    #[arg(long, default_value_t = 10)]
    pub iterations: usize,
    /// Seed of the random initial sites.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Optimiser: lbfgs or lloyd.
    #[arg(long, default_value = "lbfgs")]
    pub method: String,
    /// Output tessellation PLY, or a pattern with a frame token (####, %04d, $F4) for several
    /// frames.
    #[arg(long, default_value = "cells.ply")]
    pub out: String,
    /// Frames to process: 1-126, 1-240x2, 1,5,9 (with a pattern or builtin input).
    #[arg(long)]
    pub frames: Option<String>,
    /// Skip frames whose output already exists.
    #[arg(long)]
    pub skip_existing: bool,
    /// Merge mesh vertices closer than this, metres (0: no merging).
    #[arg(long, default_value_t = 1e-6)]
    pub weld: f32,
    /// Write ASCII PLY instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// Where the energy and gradient are evaluated: cpu, gpu (a hardware GPU, else a software
    /// adapter such as lavapipe; an error when there is none) or auto (a hardware GPU when
    /// there is one, else the CPU). The default, cpu, gives the same cells on every machine;
    /// the GPU's differ from them by about 1e-6 relative.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

/// Runs `tessera cvt`.
pub fn run(ctx: &Context, args: Args) -> Result<()> {
    let method = match args.method.as_str() {
        "lbfgs" | "l-bfgs" => Method::Lbfgs,
        "lloyd" => Method::Lloyd,
        other => return Err(bad_input(format!("--method {other}: use lbfgs or lloyd"))),
    };
    let Some(device) = Device::from_name(&args.device) else {
        return Err(bad_input(format!("--device {}: use cpu, gpu or auto", args.device)));
    };
    let mut settings =
        CvtSettings { cells: args.cells, seed: args.seed, device, ..Default::default() };
    settings.optimizer.iterations = args.iterations;
    settings.optimizer.method = method;
    let shape_settings = CloudShapeSettings {
        shape: ShapeSettings { weld_tolerance: args.weld, ..Default::default() },
        ..Default::default()
    };

    let builtin = args.input.starts_with("builtin:");
    let pattern_in =
        !builtin && !Path::new(&args.input).exists() && FramePattern::parse(&args.input).is_ok();
    let frames: Vec<i64> = match &args.frames {
        Some(spec) => FrameSpec::parse(spec)?,
        None if pattern_in => {
            tessera_io::scan_sequence(&args.input)?.into_iter().map(|(f, _)| f).collect()
        }
        None => vec![1],
    };
    if frames.is_empty() {
        return Err(bad_input("no frames to process"));
    }
    let many = frames.len() > 1;
    let out_pattern = if many || pattern_in {
        Some(FramePattern::parse(&args.out).map_err(|_| {
            bad_input(format!(
                "--out {}: several frames need a pattern with a frame token (####)",
                args.out
            ))
        })?)
    } else {
        None
    };
    let source = if builtin {
        let spec = SourceSpec::parse(&args.input)?;
        Some(open_source(&spec, &CaptureSettings::default())?)
    } else {
        None
    };
    let capture = CaptureSettings::default();
    let out_path = |frame: i64| -> PathBuf {
        match &out_pattern {
            Some(p) => p.path(frame),
            None => PathBuf::from(&args.out),
        }
    };
    let in_pattern = if pattern_in { Some(FramePattern::parse(&args.input)?) } else { None };
    let in_path = |frame: i64| -> Option<PathBuf> {
        if builtin {
            None
        } else {
            Some(in_pattern.as_ref().map_or_else(|| PathBuf::from(&args.input), |p| p.path(frame)))
        }
    };
    // Before anything is written: no output may replace an input.
    for &frame in &frames {
        if let Some(input) = in_path(frame)
            && super::same_file(&input, &out_path(frame))
        {
            return Err(bad_input(format!(
                "--out {} would overwrite the input {}: choose another output",
                args.out,
                input.display()
            )));
        }
    }
    let progress = Progress::new(ctx, "cvt", frames.len() as u64, "frames");
    for &frame in &frames {
        let out = out_path(frame);
        if args.skip_existing && out.exists() {
            progress.inc(1);
            continue;
        }
        let started = Instant::now();
        let (name, geometry) = match &source {
            Some(src) => {
                let t = capture.time_of(frame) as f32;
                let positions = src
                    .positions(t)
                    .with_context(|| format!("posing {} at frame {frame}", src.name()))?;
                (
                    format!("{} frame {frame}", src.name()),
                    FrameGeometry::Mesh(TriMesh::new(positions, src.triangles().to_vec())),
                )
            }
            None => {
                let path = in_path(frame).unwrap_or_else(|| PathBuf::from(&args.input));
                if !path.exists() {
                    return Err(bad_input(format!("{}: no such file", path.display())));
                }
                let geometry = match read_frame_geometry(&path)? {
                    // An open or non-manifold mesh is made whole by reconstruction.
                    FrameGeometry::Mesh(mesh) => {
                        let (welded, _) = mesh.merge_by_position(args.weld);
                        if welded.triangles.is_empty() || is_closed_solid(&welded) {
                            FrameGeometry::Mesh(mesh)
                        } else {
                            let seed = args.seed.wrapping_add(frame as u64);
                            let cloud = open_mesh_cloud(&welded, OPEN_MESH_POINTS, seed)
                                .map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
                            if !ctx.quiet {
                                crate::errln!(
                                    "warning: {}: the mesh is open or not manifold; \
                                     {OPEN_MESH_POINTS} points sampled on it, their normals \
                                     estimated, and the surface rebuilt from them",
                                    path.display()
                                );
                            }
                            FrameGeometry::Points(cloud)
                        }
                    }
                    other => other,
                };
                (path.display().to_string(), geometry)
            }
        };
        let frame_cells = tessellate_surface(
            FrameSurface::from(&geometry),
            &shape_settings,
            &settings,
            &mut |r| {
                progress.message(format!(
                    "frame {frame}: iteration {} energy {:.4e}",
                    r.iteration, r.energy
                ));
            },
        )
        .with_context(|| format!("tessellating {name}"))?;
        let result = &frame_cells.result;
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let format = if args.ascii { PlyFormat::Ascii } else { PlyFormat::BinaryLittleEndian };
        write_tessellation(&out, &result.tessellation, format)?;
        progress.inc(1);
        if !ctx.quiet {
            for w in &frame_cells.warnings {
                crate::errln!("warning: {name}: {w}");
            }
            let q = quality(&result.tessellation, frame_cells.shape_volume);
            crate::outln!(
                "{name}: {} cells ({} on the boundary), {} iterations, energy {:.4e}, G interior {:.5} all {:.5}, volume ratio {:.5}, {:.2} s on {} -> {}",
                result.tessellation.len(),
                result.eval_stats.boundary_cells,
                result.history.len().saturating_sub(1),
                result.energy,
                q.g_interior,
                q.g_all,
                q.volume_ratio,
                started.elapsed().as_secs_f64(),
                result.evaluator,
                out.display()
            );
        }
    }
    progress.finish();
    Ok(())
}
