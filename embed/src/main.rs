//! An embedder of tessera, as a game engine or a DCC tool would be: one dependency on the
//! facade crate, `tessera::...` paths only. It tessellates a shape made in code, tracks a
//! short capture of the built-in runner, simulates the tracked cells, checks each result and
//! prints a short summary. A failed check is an error and a non-zero exit.

use std::error::Error;
use std::time::Instant;

use tessera::capture::{ActorSettings, CaptureSettings, Motion, ProceduralActor};
use tessera::core::glam::Vec3;
use tessera::core::{PointCloud, Tessellation, TriMesh};
use tessera::cvt::{CloudShapeSettings, CvtSettings, Shape, ShapeSettings};
use tessera::sim::{RunSettings, SimSettings};
use tessera::track::{ObserveSettings, TemplateSettings, TrackSettings, Tracker};

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// Fails with `message` unless `ok`.
fn check(ok: bool, message: String) -> Result<()> {
    if ok { Ok(()) } else { Err(message.into()) }
}

/// A regular octahedron of circumradius `r` at the origin, outward: one triangle per octant,
/// wound so that its normal points away from the centre.
fn octahedron(r: f32) -> TriMesh {
    let positions = vec![
        Vec3::new(r, 0.0, 0.0),
        Vec3::new(-r, 0.0, 0.0),
        Vec3::new(0.0, r, 0.0),
        Vec3::new(0.0, -r, 0.0),
        Vec3::new(0.0, 0.0, r),
        Vec3::new(0.0, 0.0, -r),
    ];
    let mut triangles = Vec::new();
    for (x, sx) in [(0, 1), (1, -1)] {
        for (y, sy) in [(2, 1), (3, -1)] {
            for (z, sz) in [(4, 1), (5, -1)] {
                triangles.push(if sx * sy * sz > 0 { [x, y, z] } else { [x, z, y] });
            }
        }
    }
    TriMesh { positions, triangles }
}

/// The tessellation of a shape made in code: its cells fill it exactly.
fn tessellate_octahedron() -> Result<()> {
    let r = 0.25;
    let mesh = octahedron(r);
    let exact = 4.0 / 3.0 * f64::from(r).powi(3);
    check(
        (mesh.signed_volume() - exact).abs() < 1e-9,
        format!("the octahedron encloses {} m^3, not {exact}", mesh.signed_volume()),
    )?;
    let shape = Shape::from_mesh(&mesh, &ShapeSettings::default())?;
    let mut settings = CvtSettings { cells: 200, ..Default::default() };
    settings.optimizer.iterations = 10;
    let result = tessera::cvt::tessellate(&shape, &settings)?;
    let cells = &result.tessellation;
    check(cells.len() == 200, format!("{} cells, asked for 200", cells.len()))?;
    check(
        (cells.total_volume() - exact).abs() < 1e-9,
        format!("the cells' volumes sum to {}, the octahedron's is {exact}", cells.total_volume()),
    )?;
    check(cells.adjacency.is_symmetric(), "the cell adjacency is not symmetric".into())?;
    let (first, last) = match (result.history.first(), result.history.last()) {
        (Some(f), Some(l)) => (f.energy, l.energy),
        _ => return Err("the CVT made no iteration".into()),
    };
    check(last < first, format!("the CVT energy went from {first} to {last}"))?;
    println!(
        "cvt      octahedron: {} cells, volume {:.6} m^3 (exact {exact:.6}), energy {first:.3e} -> {last:.3e}",
        cells.len(),
        cells.total_volume(),
    );
    Ok(())
}

/// The mean distance between cell centroids moved by two sets of poses of the same frame.
fn mean_gap(
    centroids: &[Vec3],
    a: &[tessera::core::RigidPose],
    b: &[tessera::core::RigidPose],
) -> f32 {
    let sum: f32 = centroids
        .iter()
        .zip(a.iter().zip(b))
        .map(|(&c, (pa, pb))| pa.transform_point(c).distance(pb.transform_point(c)))
        .sum();
    sum / centroids.len().max(1) as f32
}

/// Captures the built-in runner for a few frames, tessellates each frame's cloud on its own,
/// tracks the first frame's cells through the others and simulates them.
fn track_and_simulate() -> Result<()> {
    let settings = CaptureSettings {
        frames: vec![1, 2, 3, 4],
        points: 8000,
        actor: ActorSettings { resolution: 0.03, ..Default::default() },
        ..Default::default()
    };
    let actor = ProceduralActor::new(Motion::Run, &settings.actor)?;
    let mut frames: Vec<(Tessellation, PointCloud)> = Vec::new();
    let mut stamps = Vec::new();
    let mut cvt = CvtSettings { cells: 300, ..Default::default() };
    cvt.optimizer.iterations = 5;
    for &f in &settings.frames {
        let frame = tessera::capture::capture_frame(&actor, f, &settings)?;
        let (shape, _) = Shape::from_cloud(&frame.cloud, &CloudShapeSettings::default())?;
        cvt.seed = f as u64; // every frame tessellated afresh, as a studio's frames are
        let cells = tessera::cvt::tessellate(&shape, &cvt)?.tessellation;
        stamps.push(frame.stamp);
        frames.push((cells, frame.cloud));
    }
    let template = tessera::track::build_template(
        &frames[0].0,
        &frames[0].1,
        &TemplateSettings { patches: 20, ..Default::default() },
    )?;
    let mut tracker = Tracker::new(&template, &stamps, 0, &TrackSettings::default())?;
    while let Some(i) = tracker.next_frame() {
        let (cells, cloud) = &frames[i];
        let obs = tessera::track::observe(
            Some(cells),
            cloud,
            stamps[i].number,
            &ObserveSettings::default(),
        )?;
        tracker.fit_frame(i, &obs)?;
    }
    let tracked = tracker.finish().tracks;
    check(
        tracked.frame_count() == settings.frames.len() && tracked.first_non_finite().is_none(),
        format!(
            "{} finite frames of tracks, expected {}",
            tracked.frame_count(),
            settings.frames.len()
        ),
    )?;

    // Against the runner's true motion of the same cells: tracking must explain most of it.
    let centroids: Vec<Vec3> =
        template.tessellation.centroids.iter().map(|c| c.as_vec3()).collect();
    let truth = tessera::capture::cell_tracks(&actor, &centroids, stamps[0].time, &settings)?;
    let last = settings.frames.len() - 1;
    let (Some(truth_first), Some(truth_last), Some(tracked_last)) =
        (truth.frame(0), truth.frame(last), tracked.frame(last))
    else {
        return Err("missing frames of tracks".into());
    };
    let moved = mean_gap(&centroids, truth_first, truth_last);
    let error = mean_gap(&centroids, tracked_last, truth_last);
    let cell_size = template.cell_size as f32;
    check(
        error < moved / 2.0 && error < cell_size / 2.0,
        format!(
            "tracked cells are {error:.4} m from the truth at the last frame; the runner moved \
             {moved:.4} m and cells are {cell_size:.4} m"
        ),
    )?;
    println!(
        "track    runner, {} frames, {} cells: mean error {:.1} mm against the truth after {:.1} mm of motion (cells {:.1} mm)",
        tracked.frame_count(),
        template.tessellation.len(),
        error * 1e3,
        moved * 1e3,
        cell_size * 1e3,
    );

    // The simulation: with nothing released, every cell's spring keeps it on its track.
    let sim = SimSettings { threads: 1, ..Default::default() };
    let out = tessera::sim::simulate(
        &template.tessellation,
        &tracked,
        &sim,
        &[],
        &RunSettings::default(),
        |_, _| {},
    )?;
    let recording = &out.recording;
    let span = stamps[last].time - stamps[0].time;
    check(
        recording.frame_count() as f64 >= span * sim.step_hz,
        format!("{} recorded frames for {span} s at {} Hz", recording.frame_count(), sim.step_hz),
    )?;
    let Some(simulated) = recording.frame_poses(recording.frame_count() - 1) else {
        return Err("the recording has no frame".into());
    };
    let body_centroids: Vec<Vec3> =
        recording.body_cell.iter().map(|&c| centroids[c as usize]).collect();
    let expected: Vec<_> = recording.body_cell.iter().map(|&c| tracked_last[c as usize]).collect();
    let follow = mean_gap(&body_centroids, simulated, &expected);
    check(
        follow < cell_size / 10.0,
        format!("simulated cells end {follow:.4} m from their tracks (cells are {cell_size:.4} m)"),
    )?;
    println!(
        "sim      {} bodies, {} frames at {} Hz: cells end {:.3} mm from their tracked poses",
        recording.body_count(),
        recording.frame_count(),
        sim.step_hz,
        follow * 1e3,
    );
    Ok(())
}

fn main() -> Result<()> {
    let start = Instant::now();
    tessellate_octahedron()?;
    track_and_simulate()?;
    println!("embed    done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
