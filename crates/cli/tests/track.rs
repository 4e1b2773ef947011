//! End to end: `tessera capture` a few frames of the runner, `tessera track` them, and
//! `tessera eval-track` scores the track file against the capture's ground truth; bad input
//! exits with code 2 and a message.

// Helpers outside #[test] functions unwrap too: a failure there is the test failing.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

fn tessera(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tessera")).current_dir(dir).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// `tessera track INPUT` at a small size (400 cells, 16 patches), into `out`.
fn small_track(dir: &Path, input: &str, out: &str, more: &[&str]) -> Output {
    let mut args = vec![
        "track",
        input,
        "--cells",
        "400",
        "--patches",
        "16",
        "--template-iterations",
        "10",
        "--cvt-iterations",
        "4",
        "--out",
        out,
    ];
    args.extend_from_slice(more);
    tessera(dir, &args)
}

#[test]
fn capture_track_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &["capture", "--frames", "1-4", "--points", "20000", "--out", "cap/frame.####.ply", "-q"],
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = small_track(d, "cap/frame.####.ply", "run/run.tracks", &["-q"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(d.join("run/run.tracks").exists() && d.join("run/run.template.ply").exists());
    let record = tessera_io::read_tracks(&d.join("run/run.tracks")).unwrap();
    assert_eq!(record.tracks.frame_count(), 4);
    assert_eq!(record.tracks.cell_count, 400);
    assert_eq!(record.frame_status, vec![0, 1, 1, 1]);
    // The template frame's poses are the identity.
    assert!(record.tracks.frame(0).unwrap().iter().all(|p| p.translation.length() < 1e-6));

    let out = tessera(d, &["eval-track", "run/run.tracks", "--json", "--points", "2000"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mean = v["mean_fraction"].as_f64().unwrap();
    let rms = v["rms_fraction"].as_f64().unwrap();
    assert!(mean > 0.0 && mean < 0.01, "mean error {mean} of the diagonal");
    assert!(rms < 0.015, "RMS error {rms} of the diagonal");
    assert_eq!(v["frame_numbers"].as_array().unwrap().len(), 4);
    let (p95, p99, max) =
        (v["p95"].as_f64().unwrap(), v["p99"].as_f64().unwrap(), v["max"].as_f64().unwrap());
    assert!(p95 <= p99 && p99 <= max, "{p95} {p99} {max}");
    // Each frame's worst point lies on the actor (within its 2 m of height), its error the
    // frame's largest.
    let worst = v["frame_worst_at"].as_array().unwrap();
    assert_eq!(worst.len(), 4);
    assert!(worst.iter().all(|p| p[1].as_f64().unwrap().abs() < 2.0), "{worst:?}");
    let frame_max = v["frame_max"].as_array().unwrap();
    let largest = frame_max.iter().map(|x| x.as_f64().unwrap()).fold(0.0, f64::max);
    assert!((largest - max).abs() < 1e-9, "{largest} {max}");

    let out = tessera(d, &["eval-track", "run/run.tracks", "--curve"]);
    assert!(text(&out).contains("drift") && text(&out).contains("stretch"), "{}", text(&out));

    // `tessera info` reads track files.
    let out = tessera(d, &["info", "run/run.tracks"]);
    assert!(out.status.success(), "{}", text(&out));
    let info = text(&out);
    assert!(info.contains("tracks: 400 cells"), "{info}");
    assert!(info.contains("frames: 4 ") && info.contains("fitted 3"), "{info}");
}

#[test]
fn bad_input_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(d, &["track", "nothing/frame.####.ply", "--out", "x.tracks"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    std::fs::write(d.join("bad.tracks"), b"TSRTRACK but cut short").unwrap();
    let out = tessera(d, &["eval-track", "bad.tracks", "--template", "t.ply", "--capture", "."]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("bad.tracks"), "{}", text(&out));
    let out = tessera(d, &["info", "bad.tracks"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("bad.tracks"), "{}", text(&out));
}

/// Issue 16, item 1 (in part): a capture delivered as per-frame meshes (the capture's true
/// surfaces, PLY with faces) and one delivered as clouds without normals both track, each
/// with a warning only where something had to be made up, and score against the ground truth
/// like the oriented clouds.
#[test]
fn meshes_and_clouds_without_normals_track() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &["capture", "--frames", "1-3", "--points", "20000", "--out", "cap/frame.####.ply", "-q"],
    );
    assert!(out.status.success(), "{}", text(&out));
    // The same scans without their normals.
    std::fs::create_dir_all(d.join("bare")).unwrap();
    for f in 1..=3 {
        let name = format!("frame.{f:04}.ply");
        let mut cloud = tessera_io::read_point_cloud(&d.join("cap").join(&name)).unwrap();
        cloud.normals = None;
        let path = d.join("bare").join(&name);
        tessera_io::write_ply_cloud(&path, &cloud, tessera_io::PlyFormat::BinaryLittleEndian)
            .unwrap();
    }
    let track = |input: &str, out: &str| small_track(d, input, out, &[]);
    let meshes = track("cap/truth/frame.####.ply", "mesh/run.tracks");
    assert!(meshes.status.success(), "{}", text(&meshes));
    let bare = track("bare/frame.####.ply", "bare/run.tracks");
    assert!(bare.status.success(), "{}", text(&bare));
    assert!(text(&bare).contains("no normals"), "a warning says so: {}", text(&bare));
    for tracks in ["mesh/run.tracks", "bare/run.tracks"] {
        let record = tessera_io::read_tracks(&d.join(tracks)).unwrap();
        assert_eq!(record.frame_status, vec![0, 1, 1], "{tracks}");
        let out =
            tessera(d, &["eval-track", tracks, "--capture", "cap", "--json", "--points", "2000"]);
        assert!(out.status.success(), "{tracks}: {}", text(&out));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let mean = v["mean_fraction"].as_f64().unwrap();
        eprintln!("{tracks}: mean error {mean} of the diagonal");
        assert!(mean > 0.0 && mean < 0.01, "{tracks}: mean error {mean} of the diagonal");
    }
    // A scene whose `pattern` names the meshes runs through every stage, and its report
    // says once that the frames were sampled or oriented.
    let scene = "[input]\npattern = \"bare/frame.####.ply\"\nframes = \"1-3\"\n[capture]\npoints = 20000\n\
                 [cvt]\ncells = 200\noptimizer = { iterations = 2 }\n[tracking]\ntemplate_iterations = 3\n\
                 template = { patches = 8, surface_points = 800 }\nobserve = { surface_points = 800 }\n\
                 [run]\nextra_time = 0.1\n[outputs]\ndir = \"scene_out\"\nname = \"shot\"\n\
                 usd = false\nvat = false\nmeshes = \"none\"\npoints = false\n";
    std::fs::write(d.join("scene.toml"), scene).unwrap();
    let out = tessera(d, &["run", "scene.toml"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(d.join("scene_out/shot.glb").exists(), "{}", text(&out));
    let said = text(&out).matches("no normals").count();
    assert_eq!(said, 1, "the warning once: {}", text(&out));

    // An empty mesh is bad input, with the file named.
    std::fs::create_dir_all(d.join("empty")).unwrap();
    std::fs::write(d.join("empty/frame.0001.obj"), "# nothing\n").unwrap();
    let out = track("empty/frame.####.obj", "empty/run.tracks");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("frame.0001.obj"), "{}", text(&out));
    // One triangle, and points on a line: they bound no volume, and the message says so.
    std::fs::create_dir_all(d.join("flat")).unwrap();
    std::fs::write(d.join("flat/frame.0001.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let line: String = (0..500).map(|i| format!("v {} 0 0\n", f64::from(i) * 0.01)).collect();
    std::fs::write(d.join("flat/frame.0002.obj"), line).unwrap();
    for (frame, shape) in [("1", "a plane"), ("2", "a line")] {
        let out = small_track(d, "flat/frame.####.obj", "flat/run.tracks", &["--frames", frame]);
        assert_eq!(out.status.code(), Some(2), "{}", text(&out));
        assert!(text(&out).contains(shape) && text(&out).contains("no volume"), "{}", text(&out));
    }
}

/// The mean error (a fraction of the diagonal) that `eval-track TRACKS MORE --json` prints.
fn eval_mean(dir: &Path, tracks: &str, more: &[&str]) -> f64 {
    let mut args = vec!["eval-track", tracks, "--json", "--points", "2000"];
    args.extend_from_slice(more);
    let out = tessera(dir, &args);
    assert!(out.status.success(), "{tracks} {more:?}: {}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["mean_fraction"].as_f64().unwrap()
}

#[test]
fn a_fixed_topology_mesh_sequence_is_a_source_with_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &["capture", "--frames", "1-3", "--points", "20000", "--out", "cap/frame.####.ply", "-q"],
    );
    assert!(out.status.success(), "{}", text(&out));
    // The capture's true surfaces are a fixed-topology sequence (vertex i the same point of
    // the body in every frame), as public captured mesh sequences come.
    let seq = "cap/truth/frame.####.ply";

    // Captured as a source: every frame of the sequence without --frames, its truth the files.
    let out = tessera(
        d,
        &["capture", "--source", seq, "--points", "20000", "--out", "studio/frame.####.ply"],
    );
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("captured 3 frames (1..3)"), "{}", text(&out));
    for f in 1..=3 {
        let name = format!("frame.{f:04}.ply");
        let original = tessera_io::read_mesh(&d.join("cap/truth").join(&name)).unwrap();
        let truth = tessera_io::read_mesh(&d.join("studio/truth").join(&name)).unwrap();
        let counts = |m: &tessera_core::TriMesh| (m.positions.len(), m.triangles.len());
        assert_eq!(counts(&truth), counts(&original), "frame {f}");
        assert!(truth.triangles == original.triangles, "frame {f}: the same triangles");
        assert!(truth.positions == original.positions, "frame {f}: the same positions");
    }
    let out = small_track(d, "studio/frame.####.ply", "studio/run.tracks", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let studio = eval_mean(d, "studio/run.tracks", &[]);
    assert!(studio > 0.0 && studio < 0.01, "mean error {studio} of the diagonal");

    // Tracked directly, the meshes are scored against themselves: no capture.json is needed,
    // and the figures are those of the capture folder's truth (the same surfaces).
    let out = small_track(d, seq, "direct/run.tracks", &[]);
    assert!(out.status.success(), "{}", text(&out));
    let own = eval_mean(d, "direct/run.tracks", &[]);
    let folder = eval_mean(d, "direct/run.tracks", &["--capture", "cap"]);
    let given = eval_mean(d, "direct/run.tracks", &["--truth", seq]);
    eprintln!("mean error: studio {studio}, own truth {own}, folder {folder}, --truth {given}");
    assert!(own > 0.0 && own < 0.01, "mean error {own}");
    assert!((own - folder).abs() <= 1e-6 * folder.max(1e-9) + 1e-12, "{own} vs {folder}");
    assert_eq!(own, given);

    // A scene takes the sequence as its source.
    let scene = format!(
        "[input]\nsource = \"{seq}\"\nframes = \"FRAMES\"\n[capture]\npoints = 20000\n\
         [cvt]\ncells = 200\noptimizer = {{ iterations = 2 }}\n[tracking]\ntemplate_iterations = 3\n\
         template = {{ patches = 8, surface_points = 800 }}\nobserve = {{ surface_points = 800 }}\n\
         [run]\nextra_time = 0.1\n[outputs]\ndir = \"scene_out\"\nname = \"shot\"\n\
         usd = false\nvat = false\nmeshes = \"none\"\npoints = false\n"
    );
    std::fs::write(d.join("scene.toml"), scene.replace("FRAMES", "1-3")).unwrap();
    let out = tessera(d, &["run", "scene.toml", "-q"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(d.join("scene_out/shot.glb").exists(), "{}", text(&out));

    // Bad input, each with exit code 2 and a message naming what is wrong.
    std::fs::write(d.join("long.toml"), scene.replace("FRAMES", "1-5")).unwrap();
    let out = tessera(d, &["run", "long.toml", "-q"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("holds frames 1 to 3"), "{}", text(&out));
    let out = tessera(
        d,
        &["capture", "--source", seq, "--frames", "2-6", "--out", "long/frame.####.ply"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("4, 5, 6"), "{}", text(&out));
    assert!(!d.join("long/frame.0002.ply").exists(), "nothing captured");
    // A frame with another vertex count: the file and the counts are named.
    std::fs::create_dir_all(d.join("bad")).unwrap();
    for f in [1, 3] {
        let name = format!("frame.{f:04}.ply");
        std::fs::copy(d.join("cap/truth").join(&name), d.join("bad").join(&name)).unwrap();
    }
    let mut other = tessera_io::read_mesh(&d.join("cap/truth/frame.0002.ply")).unwrap();
    other.positions.push(other.positions[0]);
    tessera_io::write_ply_mesh(
        &d.join("bad/frame.0002.ply"),
        &other,
        tessera_io::PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    let out = tessera(
        d,
        &["capture", "--source", "bad/frame.####.ply", "--out", "badcap/frame.####.ply", "-q"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("frame.0002.ply") && text(&out).contains("vertices"),
        "{}",
        text(&out)
    );
    let out = tessera(
        d,
        &["eval-track", "direct/run.tracks", "--truth", "bad/frame.####.ply", "--points", "500"],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("frame.0002.ply"), "{}", text(&out));
    // Frames of different actors (the third a smaller body): refused, nothing written.
    std::fs::create_dir_all(d.join("mixed")).unwrap();
    for f in 1..=3 {
        let name = format!("frame.{f:04}.ply");
        let mut mesh = tessera_io::read_mesh(&d.join("cap/truth").join(&name)).unwrap();
        if f == 3 {
            mesh.positions.iter_mut().for_each(|p| *p *= 0.7);
        }
        tessera_io::write_ply_mesh(
            &d.join("mixed").join(&name),
            &mesh,
            tessera_io::PlyFormat::BinaryLittleEndian,
        )
        .unwrap();
    }
    let out = small_track(d, "mixed/frame.####.ply", "mixed/run.tracks", &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("frame 3") && text(&out).contains("actor"), "{}", text(&out));
    assert!(!d.join("mixed/run.tracks").exists());
}

#[test]
fn a_multiview_studio_capture_tracks_through_its_floor_and_strays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &[
            "capture",
            "--studio",
            "multiview",
            "--frames",
            "1-3",
            "--points",
            "30000",
            "--out",
            "mv/frame.####.ply",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = small_track(d, "mv/frame.####.ply", "mv/run.tracks", &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("floor") && text(&out).contains("strays"), "{}", text(&out));
    let mean = eval_mean(d, "mv/run.tracks", &[]);
    eprintln!("multi-view capture: mean error {mean} of the diagonal");
    assert!(mean > 0.0 && mean < 0.01, "mean error {mean} of the diagonal");
    let out =
        tessera(d, &["capture", "--studio", "sideways", "--frames", "1", "--out", "x/f.####.ply"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn the_dancer_tracks_through_her_first_kick() {
    // The built-in dancer (a skirt turning with the hips, twisting limbs) from the multi-view
    // studio, through frame 12, where the first kick is highest.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tessera(
        d,
        &[
            "capture",
            "--source",
            "builtin:dancer",
            "--studio",
            "multiview",
            "--frames",
            "1-12",
            "--points",
            "30000",
            "--out",
            "dance/frame.####.ply",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let out = small_track(d, "dance/frame.####.ply", "dance/run.tracks", &["-q"]);
    assert!(out.status.success(), "{}", text(&out));
    let mean = eval_mean(d, "dance/run.tracks", &[]);
    eprintln!("dancer, frames 1-12: mean error {mean} of the diagonal");
    assert!(mean > 0.0 && mean < 0.012, "mean error {mean} of the diagonal");
}
