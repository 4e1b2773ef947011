//! `tessera info FILE`: what a file, a capture folder or a frame sequence holds.

use std::path::Path;

use anyhow::{Context as _, Result};
use serde_json::Value;
use tessera_core::{Aabb, PointCloud, TriMesh};
use tessera_io::{FileFormat, GltfAsset, PlyFile, read_mesh, read_ply, read_point_cloud};

use super::{Context, bad_input};
use tessera_capture::folder::INFO_FILE as METADATA_FILE;
use tessera_capture::{CaptureFolder, FolderError};

/// Arguments of `tessera info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A mesh or point cloud (.ply, .obj, .off), a glTF file (.glb, .gltf), a tessellation
    /// PLY, a track file (.tracks), a capture's capture.json or folder, or a frame pattern
    /// (dir/frame.####.ply).
    pub file: String,
}

/// Runs `tessera info`. Prints even under `--quiet`: the information is the output.
pub fn run(_ctx: &Context, args: Args) -> Result<()> {
    for line in describe(&args.file)? {
        crate::outln!("{line}");
    }
    Ok(())
}

/// The lines `tessera info` prints for `input`.
pub fn describe(input: &str) -> Result<Vec<String>> {
    let path = Path::new(input);
    if path.is_dir() {
        let meta = path.join(METADATA_FILE);
        if meta.is_file() {
            return describe_capture(&meta);
        }
        return describe_sequence(input);
    }
    if path.file_name().is_some_and(|n| n == METADATA_FILE) {
        return describe_capture(path);
    }
    if !path.exists() && (input.contains('#') || input.contains('%') || input.contains('$')) {
        return describe_sequence(input);
    }
    if !path.exists() {
        return Err(bad_input(format!("{input}: no such file or directory")));
    }
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("tracks")) {
        let mut lines = vec![format!("{input}:")];
        lines.extend(describe_tracks(&tessera_io::read_tracks(path)?));
        return Ok(lines);
    }
    let format = FileFormat::of_path(path)?;
    let mut lines = vec![format!("{input}:")];
    match format {
        FileFormat::Gltf => lines.extend(describe_gltf(path)?),
        FileFormat::Ply => lines.extend(describe_ply(path)?),
        FileFormat::Obj | FileFormat::Off => {
            let mesh = read_mesh(path)?;
            if mesh.triangles.is_empty() {
                lines.extend(describe_cloud(&read_point_cloud(path)?));
            } else {
                lines.extend(describe_mesh(&mesh));
            }
        }
    }
    Ok(lines)
}

fn bounds(b: &Aabb) -> String {
    if b.is_empty() {
        return "empty".into();
    }
    let s = b.size();
    format!(
        "({:.4}, {:.4}, {:.4}) to ({:.4}, {:.4}, {:.4}), size {:.4} x {:.4} x {:.4} m",
        b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z, s.x, s.y, s.z
    )
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// Lines describing a point cloud.
pub fn describe_cloud(cloud: &PointCloud) -> Vec<String> {
    vec![
        format!("  point cloud: {} points", cloud.len()),
        format!(
            "  normals: {}, colours: {}",
            yes_no(cloud.normals.is_some()),
            yes_no(cloud.colors.is_some())
        ),
        format!("  bounds: {}", bounds(&cloud.aabb())),
    ]
}

/// Lines describing a triangle mesh: counts, bounds, closedness, genus, volume.
pub fn describe_mesh(mesh: &TriMesh) -> Vec<String> {
    let topo = mesh.topology();
    let mut lines = vec![
        format!("  mesh: {} vertices, {} triangles", mesh.positions.len(), mesh.triangles.len()),
        format!("  bounds: {}", bounds(&mesh.aabb())),
        format!("  components: {}, area {:.4} m^2", topo.components, mesh.area()),
    ];
    if topo.is_closed() {
        let genus = topo.genus().map_or("?".to_string(), |g| g.to_string());
        lines.push(format!(
            "  closed: yes ({}), genus {genus}, volume {:.6} m^3",
            if topo.is_watertight() {
                "consistently oriented"
            } else {
                "NOT consistently oriented"
            },
            mesh.signed_volume()
        ));
    } else {
        lines.push(format!(
            "  closed: no ({} boundary edges, {} non-manifold edges, {} misoriented)",
            topo.boundary_edges, topo.nonmanifold_edges, topo.misoriented_edges
        ));
    }
    if topo.degenerate_triangles > 0 {
        lines.push(format!("  degenerate triangles: {}", topo.degenerate_triangles));
    }
    lines
}

fn describe_ply(path: &Path) -> Result<Vec<String>> {
    let file: PlyFile = read_ply(path)?;
    let mut lines = vec![format!(
        "  PLY {}: {}",
        file.format.header_name(),
        file.elements
            .iter()
            .map(|e| format!("{} {}", e.count, e.name))
            .collect::<Vec<_>>()
            .join(", ")
    )];
    if tessera_io::is_tessellation_ply(path)? {
        let t = tessera_io::read_tessellation(path)?;
        let boundary = t.boundary.iter().filter(|&&b| b).count();
        lines.push(format!(
            "  tessellation: {} cells ({boundary} on the boundary), volume {:.6} m^3",
            t.len(),
            t.total_volume()
        ));
        return Ok(lines);
    }
    let has_faces = file.elements.iter().any(|e| e.name == "face" && e.count > 0);
    if has_faces {
        lines.extend(describe_mesh(&read_mesh(path)?));
    } else {
        lines.extend(describe_cloud(&read_point_cloud(path)?));
    }
    Ok(lines)
}

fn describe_gltf(path: &Path) -> Result<Vec<String>> {
    let asset = GltfAsset::open(path)?;
    let mut lines = vec![format!(
        "  glTF: {} primitives, {} vertices, {} triangles, {}",
        asset.primitive_count(),
        asset.vertex_count(),
        asset.triangle_count(),
        if asset.is_skinned() {
            format!("skinned ({} joints)", asset.joint_count())
        } else {
            "not skinned".into()
        }
    )];
    let (merged, _) =
        asset.posed_mesh(None, 0.0)?.merge_by_position(tessera_capture::gltf::MERGE_TOLERANCE);
    lines.push("  rest pose, vertices merged by position:".into());
    lines.extend(describe_mesh(&merged).into_iter().map(|l| format!("  {l}")));
    if asset.clips().is_empty() {
        lines.push("  animations: none".into());
    }
    for c in asset.clips() {
        let name = if c.name.is_empty() { "(unnamed)" } else { c.name.as_str() };
        lines.push(format!(
            "  animation {}: '{name}', {:.3} s, {} keys",
            c.index,
            c.duration,
            c.key_times.len()
        ));
    }
    Ok(lines)
}

/// Lines describing a track file: cells, frames, the template, how the frames were fitted.
pub fn describe_tracks(record: &tessera_io::TrackRecord) -> Vec<String> {
    let t = &record.tracks;
    let frames = t.frame_count();
    let range = match (t.stamps.first(), t.stamps.last()) {
        (Some(a), Some(b)) => {
            format!("{}..{}, {:.3} s to {:.3} s", a.number, b.number, a.time, b.time)
        }
        _ => "none".into(),
    };
    let status = |code: u8| record.frame_status.iter().filter(|&&s| s == code).count();
    let template = t.stamps.get(record.template_index).map_or("?".into(), |s| s.number.to_string());
    let patches = record.cell_patch.iter().copied().max().map_or(0, |p| p as usize + 1);
    let median = |v: &[f32]| {
        let mut v: Vec<f32> = v.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied()
    };
    let mm = |x: Option<f32>| x.map_or("?".into(), |x| format!("{:.2} mm", x * 1000.0));
    let mut lines = vec![
        format!("  tracks: {} cells, {} patches", t.cell_count, patches),
        format!("  frames: {frames} ({range}) at {} fps, template frame {template}", t.fps),
        format!(
            "  fitted {}, skipped {}, pending {} (and the template)",
            status(1),
            status(2),
            status(3)
        ),
        format!(
            "  median surface RMS {}, inner RMS {}, cell fit error {}",
            mm(median(&record.frame_surface_rms)),
            mm(median(&record.frame_inner_rms)),
            mm(median(&record.cell_error))
        ),
    ];
    // The info is JSON by convention (settings, source, template): its main entries, or the
    // free text as written.
    match serde_json::from_str::<Value>(&record.info) {
        Ok(Value::Object(info)) => {
            let text = |k: &str| info.get(k).and_then(Value::as_str);
            if let Some(writer) = text("writer").or(text("format")) {
                lines.push(format!("  written by {writer}"));
            }
            let input = info.get("input").and_then(|i| i.get("source").or(i.get("pattern")));
            let capture = input.and_then(Value::as_str).or(text("capture"));
            if let Some(c) = capture {
                lines.push(format!("  capture: {c}"));
            }
            if let Some(t) = text("template") {
                lines.push(format!("  template: {t}"));
            }
        }
        _ => {
            for line in record.info.lines().filter(|l| !l.trim().is_empty()) {
                lines.push(format!("  {line}"));
            }
        }
    }
    lines
}

fn describe_capture(meta: &Path) -> Result<Vec<String>> {
    let dir = meta.parent().unwrap_or(Path::new(""));
    let folder = CaptureFolder::open(dir).map_err(|e| match e {
        FolderError::NotACapture { .. } => bad_input(e.to_string()),
        other => anyhow::Error::new(other),
    })?;
    let info = &folder.info;
    let frames = &info.frames;
    let range = match (frames.first(), frames.last()) {
        (Some(a), Some(b)) => format!("{a}..{b}"),
        _ => "none".into(),
    };
    // Floats as JSON writes them (50.0, 0.002).
    let mut lines = vec![
        format!("{}:", meta.display()),
        format!("  capture of {} ({})", info.source, info.source_name),
        format!(
            "  frames: {} ({range}) at {:?} fps, origin frame {}",
            frames.len(),
            info.fps,
            info.origin_frame
        ),
        format!(
            "  points per frame: {}, noise {:?} m, outliers {:?}, holes {} (radius {:?} m), seed {}",
            info.points, info.noise, info.outliers, info.holes, info.hole_radius, info.seed
        ),
    ];
    if let Ok(clouds) = folder.clouds() {
        let present = frames.iter().filter(|&&f| clouds.path(f).is_file()).count();
        lines.push(format!(
            "  clouds: {} ({present} of {} present)",
            dir.join(&info.clouds).display(),
            frames.len()
        ));
    }
    if let Some(truth) = &info.truth {
        lines.push(format!(
            "  ground truth: {} ({} vertices, {} triangles per frame)",
            dir.join(truth).display(),
            info.truth_vertices,
            info.truth_triangles
        ));
    }
    Ok(lines)
}

fn describe_sequence(input: &str) -> Result<Vec<String>> {
    let frames = tessera_io::scan_sequence(input)
        .with_context(|| format!("{input}: not a file, folder or frame sequence"))?;
    let mut lines = vec![format!("{input}:"), format!("  sequence of {} frames", frames.len())];
    if let (Some(first), Some(last)) = (frames.first(), frames.last()) {
        lines.push(format!(
            "  frames {}..{}: {} .. {}",
            first.0,
            last.0,
            first.1.display(),
            last.1.display()
        ));
        lines.push(format!("  first frame ({}):", first.1.display()));
        let first_lines = describe(&first.1.to_string_lossy())?;
        lines.extend(first_lines.into_iter().skip(1).map(|l| format!("  {l}")));
    }
    Ok(lines)
}
