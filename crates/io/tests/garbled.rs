//! Truncated and garbled versions of valid files: the readers return an error (or, where the
//! damaged bytes still form a valid file, a valid result), and never panic. A small in-test
//! mutation loop over the same entry points as the cargo-fuzz targets in `fuzz/` (`ply`,
//! `obj`, `off`, `gltf`, `tessellation`, `tracks`), seeded, so that every run tries the same inputs.

// Tests may unwrap: a failure is the report.
#![allow(clippy::unwrap_used)]

mod common;

use glam::Vec3;
use tessera_core::{PointCloud, Rng, TriMesh};
use tessera_io::ply::{ply_to_bytes, point_cloud_to_ply};
use tessera_io::{GltfAsset, PlyFormat};

fn sample_mesh() -> TriMesh {
    let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE];
    TriMesh::new(positions, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 4, 2]])
}

fn sample_files() -> Vec<(&'static str, Vec<u8>)> {
    let mesh = sample_mesh();
    let mut cloud = PointCloud::from_positions(mesh.positions.clone());
    cloud.normals = Some(mesh.vertex_normals());
    cloud.colors = Some(vec![[1, 2, 3, 4]; mesh.positions.len()]);
    let mut files = Vec::new();
    for format in [PlyFormat::Ascii, PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian] {
        let m = tessera_io::ply::mesh_to_ply(&mesh, format);
        files.push(("ply-mesh", ply_to_bytes(&m, "m").unwrap()));
        let c = point_cloud_to_ply(&cloud, format).unwrap();
        files.push(("ply-cloud", ply_to_bytes(&c, "c").unwrap()));
    }
    files.push(("obj", tessera_io::obj_to_string(&mesh).into_bytes()));
    files.push(("off", tessera_io::off_to_string(&mesh).into_bytes()));
    files
}

/// Runs every reader of that kind; returns whether all of them succeeded.
fn read_all(kind: &str, bytes: &[u8]) -> bool {
    match kind {
        "ply-mesh" | "ply-cloud" => {
            let a = tessera_io::ply::read_ply_from_bytes(bytes, "f.ply").is_ok();
            let b = tessera_io::ply::read_ply_cloud_from_bytes(bytes, "f.ply").is_ok();
            let c = tessera_io::ply::read_ply_mesh_from_bytes(bytes, "f.ply").is_ok();
            let _ = tessera_io::ply::parse_ply_header(bytes, "f.ply");
            let _ = tessera_io::read_tessellation_from_bytes(bytes, "f.ply");
            a && b && (c || kind == "ply-cloud")
        }
        "obj" => tessera_io::obj::read_obj_mesh_from_bytes(bytes, "f.obj").is_ok(),
        _ => tessera_io::off::read_off_mesh_from_bytes(bytes, "f.off").is_ok(),
    }
}

#[test]
fn every_strict_prefix_of_a_ply_or_off_file_is_an_error() {
    for (kind, bytes) in sample_files() {
        assert!(read_all(kind, &bytes), "the intact {kind} file reads");
        // A binary PLY may end with a newline, an ASCII one with its last newline; an OBJ
        // cut at a line end is a smaller valid OBJ. Everything shorter must fail.
        let trailing = bytes.iter().rev().take_while(|b| b.is_ascii_whitespace()).count();
        for len in 0..bytes.len() - trailing {
            let ok = read_all(kind, &bytes[..len]);
            if kind != "obj" {
                assert!(!ok, "{kind} prefix of {len} of {} bytes was accepted", bytes.len());
            }
        }
    }
}

#[test]
fn random_mutations_never_panic() {
    let mut rng = Rng::new(2024);
    let files = sample_files();
    let start = std::time::Instant::now();
    let mut runs = 0;
    while runs < 20_000 && start.elapsed().as_secs_f64() < 3.0 {
        let (kind, original) = &files[rng.below(files.len() as u64) as usize];
        let mut bytes = original.clone();
        for _ in 0..1 + rng.below(4) {
            if bytes.is_empty() {
                break;
            }
            let i = rng.below(bytes.len() as u64) as usize;
            match rng.below(5) {
                0 => bytes[i] = rng.below(256) as u8,
                1 => bytes[i] ^= 1 << rng.below(8),
                2 => {
                    bytes.remove(i);
                }
                3 => bytes.insert(i, b"0123456789 -.\n#e"[rng.below(16) as usize]),
                _ => bytes.truncate(i),
            }
        }
        let _ = read_all(kind, &bytes);
        runs += 1;
    }
    assert!(runs > 100, "only {runs} mutations ran");
}

/// What the `gltf` fuzz target does with its bytes: load them as GLB (or glTF JSON), and pose
/// what loads at rest and at a few times of each clip. Returns whether it loaded.
fn read_gltf(bytes: &[u8]) -> bool {
    let Ok(asset) = GltfAsset::from_slice(bytes, "f.glb").inspect_err(|e| {
        assert!(e.to_string().starts_with("f.glb: "), "{e}");
    }) else {
        return false;
    };
    let rest = asset.posed_mesh(None, 0.0).unwrap();
    let n = rest.positions.len();
    assert!(rest.triangles.iter().flatten().all(|&i| (i as usize) < n));
    for (c, clip) in asset.clips().iter().enumerate().take(4) {
        for t in [clip.start, 0.5 * (clip.start + clip.duration), clip.duration, -1.0, f32::NAN] {
            assert_eq!(asset.posed_mesh(Some(c), t).unwrap().positions.len(), n);
            assert_eq!(asset.vertex_transforms(Some(c), t).unwrap().len(), n);
        }
    }
    // The merge takes coordinates of any size (its cell keys saturate).
    let (merged, remap) = asset.posed_mesh_merged(None, 0.0, 1e-6).unwrap();
    assert!(remap.iter().all(|&m| (m as usize) < merged.positions.len().max(1)));
    true
}

/// What the `tessellation` fuzz target does: read a tessellation PLY, and check that what
/// reads is a valid tessellation.
fn read_cells(bytes: &[u8]) -> bool {
    match tessera_io::read_tessellation_from_bytes(bytes, "f.ply") {
        Ok(t) => {
            t.validate().unwrap();
            true
        }
        Err(e) => {
            assert!(e.to_string().starts_with("f.ply: "), "{e}");
            false
        }
    }
}

/// One to four random edits: a byte set, a bit flipped, a byte removed or inserted, a cut; in
/// JSON text, also a number replaced by one of the values that break readers.
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>, json: std::ops::Range<usize>) {
    const NUMBERS: [&str; 9] =
        ["0", "1", "3", "-1", "255", "65536", "4294967295", "18446744073709551615", "1e39"];
    for _ in 0..1 + rng.below(4) {
        if bytes.is_empty() {
            return;
        }
        let i = rng.below(bytes.len() as u64) as usize;
        match rng.below(7) {
            0 => bytes[i] = rng.below(256) as u8,
            1 => bytes[i] ^= 1 << rng.below(8),
            2 => {
                bytes.remove(i);
            }
            3 => bytes.insert(i, b"0123456789 -.\n#e,:[]{}\""[rng.below(23) as usize]),
            4 => bytes.truncate(i),
            _ if !json.is_empty() => {
                // A number of the JSON: its digits replaced (the GLB's chunk lengths then
                // disagree by a few bytes, which is part of the test).
                let at = json.start + rng.below(json.len() as u64) as usize;
                let Some(k) = bytes
                    .get(at..json.end.min(bytes.len()))
                    .and_then(|r| r.iter().position(u8::is_ascii_digit))
                else {
                    continue;
                };
                let start = at + k;
                let end = start
                    + bytes[start..]
                        .iter()
                        .take_while(|b| b.is_ascii_digit() || **b == b'.')
                        .count();
                let with = NUMBERS[rng.below(NUMBERS.len() as u64) as usize].as_bytes();
                bytes.splice(start..end, with.iter().copied());
            }
            _ => bytes[i] = b'0' + rng.below(10) as u8,
        }
    }
}

/// Runs `read` on seeded mutations of `seeds` (bytes and the range of JSON text in them) for
/// up to `runs` inputs or `seconds`; returns how many ran and how many read.
fn fuzz(
    seeds: &[(Vec<u8>, std::ops::Range<usize>)],
    read: fn(&[u8]) -> bool,
    seed: u64,
    runs: usize,
    seconds: f64,
) -> (usize, usize) {
    let mut rng = Rng::new(seed);
    let start = std::time::Instant::now();
    let (mut done, mut ok) = (0, 0);
    while done < runs && start.elapsed().as_secs_f64() < seconds {
        let (original, json) = &seeds[rng.below(seeds.len() as u64) as usize];
        let mut bytes = original.clone();
        mutate(&mut rng, &mut bytes, json.clone());
        ok += read(&bytes) as usize;
        done += 1;
    }
    (done, ok)
}

/// The GLB and glTF inputs: the skinned test asset, the four-triangle mesh as JSON with an
/// embedded buffer and as GLB, and the Khronos samples when the data folder is there.
fn gltf_seeds() -> Vec<(Vec<u8>, std::ops::Range<usize>)> {
    let glb_json = |b: &[u8]| 20..20 + u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    let mut seeds = Vec::new();
    let skinned = common::skinned_glb();
    seeds.push((skinned.clone(), glb_json(&skinned)));
    let (json, _) = common::gltf_json(12, 24, None);
    seeds.push((json.clone(), 0..json.len()));
    let (_, bin) = common::gltf_json(12, 24, None);
    let text = String::from_utf8(json).unwrap();
    let start = text.find("\"uri\"").unwrap();
    let end = start
        + text[start..]
            .find(",\"byteLength\"")
            .map_or_else(|| text[start..].find('}').unwrap(), |e| e + 1);
    let without_uri = format!("{}{}", &text[..start], &text[end..]).replace(",}", "}");
    if GltfAsset::from_slice(&common::glb(without_uri.as_bytes(), &bin), "x.glb").is_ok() {
        let g = common::glb(without_uri.as_bytes(), &bin);
        seeds.push((g.clone(), glb_json(&g)));
    }
    let data =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/animated");
    if let Ok(b) = std::fs::read(data.join("RiggedSimple.glb")) {
        seeds.push((b.clone(), glb_json(&b)));
    }
    seeds
}

#[test]
fn gltf_fuzz_seeds_read_and_pose() {
    let seeds = gltf_seeds();
    assert!(seeds.len() >= 3, "{} seeds", seeds.len());
    for (bytes, _) in &seeds {
        assert!(read_gltf(bytes));
    }
    let asset = GltfAsset::from_slice(&seeds[0].0, "skinned.glb").unwrap();
    assert!(asset.is_skinned());
    assert_eq!(asset.triangle_count(), 4);
    assert_eq!(asset.clips()[0].duration, 1.0);
    // The clip moves the mesh: vertex 5 (weight 1 on the rotated joint) is not at rest.
    let rest = asset.posed_mesh(None, 0.0).unwrap();
    let bent = asset.posed_mesh(Some(0), 1.0).unwrap();
    assert!((bent.positions[5] - rest.positions[5]).length() > 0.1);
}

#[test]
fn gltf_random_mutations_never_panic() {
    let (runs, ok) = fuzz(&gltf_seeds(), read_gltf, 18, 20_000, 4.0);
    assert!(runs > 100, "only {runs} mutations ran");
    // Some mutations leave a valid file (a changed coordinate): the loop reaches the posing.
    assert!(ok > 0, "no mutation of {runs} read");
}

#[test]
fn tessellation_random_mutations_never_panic() {
    let t = common::row_of_cubes(3);
    let seeds: Vec<(Vec<u8>, std::ops::Range<usize>)> =
        [PlyFormat::Ascii, PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian]
            .into_iter()
            .map(|f| {
                let ply = tessera_io::tessellation::tessellation_to_ply(&t, f).unwrap();
                let bytes = ply_to_bytes(&ply, "t").unwrap();
                let json = if f == PlyFormat::Ascii { 0..bytes.len() } else { 0..0 };
                (bytes, json)
            })
            .collect();
    for (bytes, _) in &seeds {
        assert!(read_cells(bytes));
    }
    let (runs, ok) = fuzz(&seeds, read_cells, 19, 20_000, 3.0);
    assert!(runs > 100, "only {runs} mutations ran");
    assert!(ok > 0, "no mutation of {runs} read");
}

/// What the `tracks` fuzz target does: read the bytes as given, then with their checksum made
/// right (so that mutations reach the body); what reads writes back to bytes that read the
/// same. Returns whether the fixed bytes read.
fn read_track_file(bytes: &[u8]) -> bool {
    let _ = tessera_io::read_tracks_from_bytes(bytes, "f.tracks");
    if bytes.len() < 4 {
        return false;
    }
    let mut fixed = bytes.to_vec();
    let body = fixed.len() - 4;
    let crc = tessera_io::tracks::crc32(&fixed[..body]);
    fixed[body..].copy_from_slice(&crc.to_le_bytes());
    match tessera_io::read_tracks_from_bytes(&fixed, "f.tracks") {
        Ok(record) => {
            let written = tessera_io::tracks_to_bytes(&record).unwrap();
            let again = tessera_io::read_tracks_from_bytes(&written, "again.tracks").unwrap();
            assert_eq!(tessera_io::tracks_to_bytes(&again).unwrap(), written);
            true
        }
        Err(e) => {
            assert!(e.to_string().starts_with("f.tracks"), "{e}");
            false
        }
    }
}

#[test]
fn track_file_random_mutations_never_panic() {
    use glam::Quat;
    use tessera_core::{CellTracks, FrameStamp, RigidPose};
    let (cells, frames) = (3, 4);
    let poses = (0..cells * frames)
        .map(|i| RigidPose {
            translation: Vec3::new(i as f32 * 0.1, 1.0, -0.5),
            rotation: Quat::from_rotation_y(i as f32 * 0.3),
        })
        .collect();
    let stamps = (0..frames as i64).map(|f| FrameStamp { number: f + 1, time: f as f64 / 50.0 });
    let record = tessera_io::TrackRecord {
        tracks: CellTracks { cell_count: cells, fps: 50.0, stamps: stamps.collect(), poses },
        template_index: 0,
        cell_patch: vec![0, 0, 1],
        cell_error: vec![0.001, f32::NAN, 0.002],
        frame_status: vec![0, 1, 2, 3],
        frame_surface_rms: vec![0.0; frames],
        frame_inner_rms: vec![0.0; frames],
        frame_outlier_fraction: vec![0.0; frames],
        info: "cells 3, seed 1".into(),
    };
    let bytes = tessera_io::tracks_to_bytes(&record).unwrap();
    assert!(read_track_file(&bytes));
    let (runs, ok) = fuzz(&[(bytes, 0..0)], read_track_file, 20, 20_000, 3.0);
    assert!(runs > 100, "only {runs} mutations ran");
    // A changed pose or time still reads once the checksum is made right.
    assert!(ok > 0, "no mutation of {runs} read");
}

#[test]
fn a_track_file_without_frames_has_no_template_frame() {
    // Found by `cargo fuzz run tracks`: no frames, template index 8388608, a valid checksum;
    // it read, and the writer then refused the record it had read.
    let mut bytes = tessera_io::tracks_to_bytes(&tessera_io::TrackRecord::default()).unwrap();
    bytes[32..40].copy_from_slice(&8_388_608u64.to_le_bytes());
    let body = bytes.len() - 4;
    let crc = tessera_io::tracks::crc32(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
    let e = tessera_io::read_tracks_from_bytes(&bytes, "f.tracks").unwrap_err();
    assert!(e.to_string().contains("template index 8388608 of 0 frames"), "{e}");
    assert!(!read_track_file(&bytes));
}
