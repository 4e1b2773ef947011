//! The export stage: every output the scene asks for, cached as a manifest of the files
//! written (`SIZE CHECKSUM PATH` per line). The stage counts as cached only while every file
//! of the manifest is still there with the same bytes.

use std::path::{Path, PathBuf};

use tessera_core::{SimRecording, Tessellation};
use tessera_io::{PlyFormat, TrackRecord};

use super::simulate::Simulated;
use super::{Computed, Entry, Found, Run};
use crate::PipelineError;
use crate::cache::{Lookup, write_atomic};
use crate::export::{self, ExportInput, ExportSummary, FrameRange, MorphShapes};
use crate::hash::fnv1a64;
use crate::report::Stage;
use crate::scene::{MeshesOutput, OutputsSection, Scene};

/// Runs (or confirms from the manifest) the export stage; the files go to the report.
///
/// # Errors
/// A failing export, an output folder or cache that cannot be written, or a stop asked by
/// the progress callback.
pub(crate) fn run(
    run: &mut Run<'_, '_>,
    template: &Tessellation,
    record: &TrackRecord,
    simulated: &Simulated,
    target: Option<&Tessellation>,
) -> Result<(), PipelineError> {
    let recording = &simulated.recording;
    let morph = target.map(|t| MorphShapes { target: t, schedules: &simulated.shapes });
    let entry = Entry { folder: "export", key: run.keys.export };
    let skip_existing = run.options.skip_existing;
    let out_dir = run.shot.out_dir.clone();
    let files = run.cached(
        Stage::Export,
        entry,
        // A manifest whose files changed is a miss, not a corrupt entry; with
        // `skip_existing` every per-frame file is looked at again.
        |lookup| match lookup {
            Lookup::Hit(bytes) if !skip_existing => {
                manifest_holds(&bytes).map_or(Found::Miss, Found::Hit)
            }
            _ => Found::Miss,
        },
        |files| (files.len(), format!("{} files in {} unchanged", files.len(), out_dir.display())),
        |run| {
            let written = export_all(run, template, record, recording, morph)?;
            let manifest = manifest_of(&written)?;
            let files: Vec<PathBuf> = written.into_iter().map(|(path, _)| path).collect();
            Ok(Computed {
                payload: manifest.into_bytes(),
                computed: files.len(),
                resumed: 0,
                corrupt: 0,
                detail: format!("{} files in {}", files.len(), out_dir.display()),
                value: files,
            })
        },
    )?;
    run.report.outputs = files;
    Ok(())
}

/// One output of the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Job {
    Gltf,
    Usd,
    Vat,
    Meshes,
    Points,
}

impl Job {
    /// Whether the output is a file per frame.
    fn per_frame(self) -> bool {
        matches!(self, Job::Meshes | Job::Points)
    }

    fn name(self) -> &'static str {
        match self {
            Job::Gltf => "gltf",
            Job::Usd => "usd",
            Job::Vat => "vat",
            Job::Meshes => "meshes",
            Job::Points => "points",
        }
    }

    /// The outputs `o` asks for; the single-file ones only when the run covers every frame.
    fn of(o: &OutputsSection, whole_files: bool) -> Vec<Job> {
        let mut jobs = Vec::new();
        for (wanted, job) in [(o.gltf, Job::Gltf), (o.usd, Job::Usd), (o.vat, Job::Vat)] {
            if wanted && whole_files {
                jobs.push(job);
            }
        }
        if o.meshes != MeshesOutput::None {
            jobs.push(Job::Meshes);
        }
        if o.points {
            jobs.push(Job::Points);
        }
        jobs
    }
}

/// The output frames: the `--frames` chunk of an `--only export` run, else all.
fn output_range(run: &Run<'_, '_>) -> FrameRange {
    match (&run.options.frames, run.shot.export_chunk) {
        (Some(list), true) if !list.is_empty() => {
            let (lo, hi) = (list.iter().min(), list.iter().max());
            FrameRange { first: lo.copied(), last: hi.copied() }
        }
        _ => FrameRange::ALL,
    }
}

/// A file of the export and, when this run wrote it through an exporter, its checksum.
type Output = (PathBuf, Option<u64>);

/// Writes every output the scene asks for; returns the files. Progress counts items: one
/// for each single-file output, one for each frame of a per-frame output.
fn export_all(
    run: &mut Run<'_, '_>,
    tess: &Tessellation,
    tracks: &TrackRecord,
    rec: &SimRecording,
    morph: Option<MorphShapes<'_>>,
) -> Result<Vec<Output>, PipelineError> {
    let out = run.shot.out_dir.clone();
    let range = output_range(run);
    let whole_files = range == FrameRange::ALL;
    let input = ExportInput { morph, ..ExportInput::new(tess, rec) };
    std::fs::create_dir_all(&out).map_err(|e| PipelineError::io(&out, e))?;
    let (scene, skip_existing) = (run.scene, run.options.skip_existing);
    let jobs = Job::of(&scene.outputs, whole_files);
    let frames = rec.stamps.iter().filter(|s| range.contains(s.number)).count() as u64;
    let items = |job: Job| if job.per_frame() { frames.max(1) } else { 1 };
    let total: u64 = jobs.iter().map(|&j| items(j)).sum();
    let mut files = Vec::new();
    let mut done = 0;
    for &job in &jobs {
        let mut stop = false;
        let mut report = |k: usize, _: usize| {
            let message = format!("{}: frame {k} of {frames}", job.name());
            stop |= run.emit(Stage::Export, done + k as u64, total, message).is_break();
        };
        let progress: export::Progress<'_> = if job.per_frame() { Some(&mut report) } else { None };
        let summary = write_job(job, &input, &scene.outputs, &out, range, skip_existing, progress)?;
        files.extend(summary.files.into_iter().zip(summary.checksums.into_iter().map(Some)));
        files.extend(summary.skipped.into_iter().map(|path| (path, None)));
        done += items(job);
        if stop {
            return Err(super::cancelled(Stage::Export, done, total));
        }
        run.step(Stage::Export, done, total, format!("{} written", job.name()))?;
    }
    if whole_files {
        files.extend(write_kinematics(tess, tracks, &out, run.scene)?.map(|path| (path, None)));
    }
    Ok(files)
}

/// Writes one output into `out`.
fn write_job(
    job: Job,
    input: &ExportInput<'_>,
    o: &OutputsSection,
    out: &Path,
    range: FrameRange,
    skip_existing: bool,
    progress: export::Progress<'_>,
) -> Result<ExportSummary, PipelineError> {
    let name = &o.name;
    Ok(match job {
        Job::Gltf => export::export_gltf(
            input,
            &export::GltfSettings { frames: range, layout: o.gltf_layout, ..Default::default() },
            &out.join(format!("{name}.glb")),
            None,
        )?,
        Job::Usd => export::export_usd(
            input,
            &export::UsdSettings { frames: range, ..Default::default() },
            &out.join(format!("{name}.usda")),
            None,
        )?,
        Job::Vat => export::export_vat(
            input,
            &export::VatSettings {
                frames: range,
                name: name.clone(),
                engine: o.vat_engine,
                max_width: o.vat_width,
                ..Default::default()
            },
            &out.join("vat"),
            None,
        )?,
        Job::Meshes => export::export_mesh_sequence(
            input,
            &export::MeshSequenceSettings {
                frames: range,
                pattern: format!("{name}.####"),
                format: if o.meshes == MeshesOutput::Obj {
                    export::MeshFormat::Obj
                } else {
                    export::MeshFormat::Ply
                },
                skip_existing,
                ..Default::default()
            },
            &out.join("meshes"),
            progress,
        )?,
        Job::Points => export::export_points(
            input,
            &export::PointsSettings {
                frames: range,
                pattern: format!("{name}.####"),
                skip_existing,
            },
            &out.join("points"),
            progress,
        )?,
    })
}

/// The tracked performance and its template beside the shot, as `tessera track` writes
/// them, so that `tessera view OUTPUT_DIR` and other tools can open the kinematics. The track
/// file's info also names the template beside it and records the shot's input and capture
/// settings, so that `tessera eval-track OUTPUT_DIR/NAME.tracks` can score it against the
/// ground truth (see [`crate::run::recorded_truth`]).
fn write_kinematics(
    tess: &Tessellation,
    tracks: &TrackRecord,
    out: &Path,
    scene: &Scene,
) -> Result<[PathBuf; 2], PipelineError> {
    let name = &scene.outputs.name;
    let template_name = format!("{name}.template.ply");
    let record =
        TrackRecord { info: shot_info(&tracks.info, scene, &template_name), ..tracks.clone() };
    let tracks_path = out.join(format!("{name}.tracks"));
    write_atomic(&tracks_path, &tessera_io::tracks_to_bytes(&record)?)?;
    let template_path = out.join(template_name);
    let ply = tessera_io::tessellation::tessellation_to_ply(tess, PlyFormat::BinaryLittleEndian)?;
    let bytes = tessera_io::ply::ply_to_bytes(&ply, &template_path.display().to_string())?;
    write_atomic(&template_path, &bytes)?;
    Ok([tracks_path, template_path])
}

/// The track file's info as a shot writes it: the tracking stage's own (settings), the
/// template's file name, the scene's input and capture settings, and for clouds read from a
/// pattern the folder that holds them (and the capture's `capture.json` when there is one).
fn shot_info(tracking_info: &str, scene: &Scene, template_name: &str) -> String {
    let mut info: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(tracking_info).unwrap_or_default();
    let value = |v: serde_json::Result<serde_json::Value>| v.unwrap_or(serde_json::Value::Null);
    info.insert("template".into(), template_name.into());
    info.insert("input".into(), value(serde_json::to_value(&scene.input)));
    info.insert("capture".into(), value(serde_json::to_value(&scene.capture)));
    if let Some(pattern) = scene.input.as_ref().and_then(|i| i.pattern.as_deref()) {
        let dir = Path::new(pattern).parent().map(Path::to_path_buf).unwrap_or_default();
        info.insert("capture_dir".into(), dir.to_string_lossy().into_owned().into());
    }
    serde_json::Value::Object(info).to_string()
}

/// The export manifest: one line per file, `SIZE CHECKSUM PATH`. A file whose checksum the
/// exporter computed while writing it is not read again (the exporters drop what they wrote
/// from the page cache, so reading it back would read the disk).
fn manifest_of(files: &[Output]) -> Result<String, PipelineError> {
    let mut text = String::new();
    for (f, checksum) in files {
        let (size, sum) = match checksum {
            Some(sum) => (std::fs::metadata(f).map_err(|e| PipelineError::io(f, e))?.len(), *sum),
            None => {
                let bytes = std::fs::read(f).map_err(|e| PipelineError::io(f, e))?;
                (bytes.len() as u64, fnv1a64(&bytes))
            }
        };
        text.push_str(&format!("{size} {sum:016x} {}\n", f.display()));
    }
    Ok(text)
}

/// The files of a manifest when every one of them is still there with the same bytes.
fn manifest_holds(bytes: &[u8]) -> Option<Vec<PathBuf>> {
    let text = std::str::from_utf8(bytes).ok()?;
    let mut files = Vec::new();
    for line in text.lines() {
        let mut parts = line.splitn(3, ' ');
        let size: u64 = parts.next()?.parse().ok()?;
        let sum = u64::from_str_radix(parts.next()?, 16).ok()?;
        let path = PathBuf::from(parts.next()?);
        let meta = std::fs::metadata(&path).ok()?;
        if meta.len() != size {
            return None;
        }
        let content = std::fs::read(&path).ok()?;
        if fnv1a64(&content) != sum {
            return None;
        }
        files.push(path);
    }
    Some(files)
}
