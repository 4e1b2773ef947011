//! The glTF cases of issue 18: an index accessor overrunning its buffer view was read as
//! two triangles, and a buffer URI `../../../../etc/passwd` was followed.

// Tests may unwrap: a failure is the report.
#![allow(clippy::unwrap_used)]

mod common;

use common::gltf_json;
use tessera_io::{GltfAsset, IoError};

/// The message names the file and the error blames the input.
fn names(err: &IoError, name: &str) {
    let msg = err.to_string();
    assert!(msg.contains(name), "'{msg}' does not name {name}");
    assert!(err.is_bad_input(), "{err:?}");
}

#[test]
fn gltf_index_accessor_overrunning_its_buffer_view_is_an_error_naming_file_and_accessor() {
    let (good, _) = gltf_json(12, 24, None);
    let asset = GltfAsset::from_slice(&good, "good.gltf").unwrap();
    assert_eq!(asset.triangle_count(), 4);
    // The index accessor asks for 36 indices (12 triangles) from a view of 24 bytes: the
    // reader used to find no indices and draw the 6 vertices in order, 2 triangles.
    let (bad, _) = gltf_json(36, 24, None);
    let err = GltfAsset::from_slice(&bad, "overrun.gltf").unwrap_err();
    names(&err, "overrun.gltf");
    let msg = err.to_string();
    assert!(msg.contains("accessor 1") && msg.contains("indices"), "{msg}");
    assert!(msg.contains("overrun") && msg.contains("buffer view 1"), "{msg}");
    // The same from a file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("overrun.gltf");
    std::fs::write(&path, &bad).unwrap();
    names(&tessera_io::read_mesh(&path).unwrap_err(), "overrun.gltf");
    // A view that overruns its buffer, and a count of zero, are errors too.
    let (bad, _) = gltf_json(12, 240, None);
    let msg = GltfAsset::from_slice(&bad, "view.gltf").unwrap_err().to_string();
    assert!(msg.contains("buffer view 1") && msg.contains("overruns buffer 0"), "{msg}");
    let (bad, _) = gltf_json(0, 24, None);
    let msg = GltfAsset::from_slice(&bad, "zero.gltf").unwrap_err().to_string();
    assert!(msg.contains("accessor 1") && msg.contains("count is 0"), "{msg}");
    // Indices that are not a multiple of three for triangles.
    let (bad, _) = gltf_json(11, 24, None);
    let msg = GltfAsset::from_slice(&bad, "eleven.gltf").unwrap_err().to_string();
    assert!(msg.contains("11 indices"), "{msg}");
}

#[test]
fn gltf_buffer_uri_is_confined_to_the_files_folder() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("assets/model");
    std::fs::create_dir_all(folder.join("bufs")).unwrap();
    let secret = dir.path().join("secret.bin");
    let (_, bin) = gltf_json(12, 24, None);
    std::fs::write(&secret, &bin).unwrap();
    std::fs::write(folder.join("bufs/mesh.bin"), &bin).unwrap();
    let open = |uri: &str| {
        let (doc, _) = gltf_json(12, 24, Some(uri));
        let path = folder.join("model.gltf");
        std::fs::write(&path, doc).unwrap();
        GltfAsset::open(&path)
    };
    // Inside the folder: read, also through a `..` that stays inside and an escape.
    for uri in ["bufs/mesh.bin", "./bufs/../bufs/mesh.bin", "bufs/mesh%2Ebin"] {
        assert_eq!(open(uri).unwrap().triangle_count(), 4, "{uri}");
    }
    std::os::unix::fs::symlink(&secret, folder.join("link.bin")).unwrap();
    let secret_str = secret.to_str().unwrap().to_string();
    for uri in [
        "../../../../etc/passwd",
        "../../secret.bin",
        "bufs/../../../secret.bin",
        "%2E%2E/%2E%2E/secret.bin",
        secret_str.as_str(),
        &format!("file://{secret_str}"),
        "link.bin",
    ] {
        let err = open(uri).unwrap_err();
        names(&err, "model.gltf");
        let msg = err.to_string();
        assert!(msg.contains("buffer 0") && msg.contains("leads out"), "{uri}: {msg}");
    }
}

#[test]
fn gltf_buffer_that_is_a_fifo_is_refused_not_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pipe = d.join("buffer.bin");
    let made = std::process::Command::new("mkfifo").arg(&pipe).status().is_ok_and(|s| s.success());
    if !made {
        eprintln!("skipping: no mkfifo");
        return;
    }
    let (doc, _) = gltf_json(12, 24, Some("buffer.bin"));
    std::fs::write(d.join("piped.gltf"), doc).unwrap();
    match GltfAsset::open(&d.join("piped.gltf")).unwrap_err() {
        e @ IoError::NotAFile { kind: "a FIFO", .. } => names(&e, "buffer.bin"),
        other => panic!("{other:?}"),
    }
}

/// Found by the seeded mutations of `tests/garbled.rs` (the `gltf` fuzz target's body): the
/// `gltf` crate's validation indexed the accessors with a primitive's POSITION index, and
/// never checked animation channels' target node and path; each was a panic.
#[test]
fn fuzz_gltf_position_accessor_and_channel_targets_out_of_range() {
    let glb = common::skinned_glb();
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin = &glb[20 + json_len + 8..];
    let broken = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut d = doc.clone();
        edit(&mut d);
        common::glb(&serde_json::to_vec(&d).unwrap(), bin)
    };
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
    let cases: [(Edit<'_>, &str); 3] = [
        (&|d| d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99.into(), "POSITION"),
        (&|d| d["animations"][0]["channels"][1]["target"]["node"] = 7.into(), "node 7"),
        (&|d| d["animations"][0]["channels"][0]["target"]["path"] = "spin".into(), "path"),
    ];
    for (edit, what) in cases {
        let err = GltfAsset::from_slice(&broken(edit), "found.glb").unwrap_err();
        names(&err, "found.glb");
        assert!(err.to_string().contains(what), "{err}");
    }
}

/// Found by `cargo fuzz run gltf`: a GLB header whose length is less than the header's 12
/// bytes made the gltf crate subtract with overflow (a panic with overflow checks on).
#[test]
fn fuzz_glb_header_length_shorter_than_the_header() {
    for length in [0u32, 5, 11] {
        let mut bytes = b"glTF\x02\0\0\0".to_vec();
        bytes.extend_from_slice(&length.to_le_bytes());
        bytes.extend_from_slice(&[0u8; 40]);
        let err = GltfAsset::from_slice(&bytes, "short.glb").unwrap_err();
        names(&err, "short.glb");
    }
}
