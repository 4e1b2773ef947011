//! The io cases of issue 18, each as the issue reports it: a two-vertex OBJ face, `/dev/zero`
//! and other files that are not regular files, the OBJ error without vertices, binary garbage
//! echoed back by the OFF reader, and a megabyte-long bad value echoed whole. The glTF cases
//! are in `issue_18_gltf.rs`.

// Tests may unwrap: a failure is the report.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use tessera_io::{GltfAsset, IoError, Location};

/// The message names the file and the error blames the input.
fn names(err: &IoError, name: &str) {
    let msg = err.to_string();
    assert!(msg.contains(name), "'{msg}' does not name {name}");
    assert!(err.is_bad_input(), "{err:?}");
}

#[test]
fn obj_face_with_two_vertices_is_an_error_naming_file_and_line() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\n# one edge, written as a face\nf 1 2\n";
    let err = tessera_io::obj::read_obj_mesh_from_bytes(text.as_bytes(), "edge.obj").unwrap_err();
    match &err {
        IoError::DegenerateFace { location: Location::Line(5), face: 0, corners: 2, .. } => {}
        other => panic!("{other:?}"),
    }
    names(&err, "edge.obj");
    assert!(err.to_string().contains("line 5"), "{err}");
    // After good faces too, and from a file.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 3 1\n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mixed.obj");
    std::fs::write(&path, text).unwrap();
    match tessera_io::read_mesh(&path).unwrap_err() {
        e @ IoError::DegenerateFace { location: Location::Line(5), face: 1, .. } => {
            names(&e, "mixed.obj")
        }
        other => panic!("{other:?}"),
    }
    // Points and lines written as such are not faces and still read.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\np 3\nf 1 2 3\n";
    let mesh = tessera_io::obj::read_obj_mesh_from_bytes(text.as_bytes(), "lines.obj").unwrap();
    assert_eq!(mesh.triangles.len(), 1);
}

#[test]
fn dev_zero_fifos_devices_and_directories_are_refused_by_every_reader() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("folder.ply")).unwrap();
    let fifo = d.join("pipe.ply");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    let mut cases = vec![(d.join("folder.ply"), "a directory")];
    if made {
        cases.push((fifo, "a FIFO"));
    } else {
        eprintln!("no mkfifo: the FIFO case is skipped");
    }
    cases.push((Path::new("/dev/zero").to_path_buf(), "a character device"));
    for ext in ["ply", "obj", "off", "glb", "gltf"] {
        let link = d.join(format!("zero.{ext}"));
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        cases.push((link, "a character device"));
    }
    for (path, kind) in &cases {
        let name = path.file_name().unwrap().to_str().unwrap();
        let mut errors = vec![
            tessera_io::read_ply(path).map(|_| ()),
            tessera_io::read_ply_cloud(path).map(|_| ()),
            tessera_io::read_ply_mesh(path).map(|_| ()),
            tessera_io::read_ply_header(path).map(|_| ()),
            tessera_io::read_obj_mesh(path).map(|_| ()),
            tessera_io::read_obj_cloud(path).map(|_| ()),
            tessera_io::read_off_mesh(path).map(|_| ()),
            tessera_io::read_off_cloud(path).map(|_| ()),
            GltfAsset::open(path).map(|_| ()),
            tessera_io::read_gltf_mesh(path).map(|_| ()),
            tessera_io::read_tessellation(path).map(|_| ()),
            tessera_io::read_tracks(path).map(|_| ()),
        ];
        if path.extension().is_some() {
            errors.push(tessera_io::read_mesh(path).map(|_| ()));
            errors.push(tessera_io::read_point_cloud(path).map(|_| ()));
        }
        for result in errors {
            let err = result.unwrap_err();
            match &err {
                IoError::NotAFile { kind: k, .. } => assert_eq!(k, kind, "{}", path.display()),
                other => panic!("{}: {other:?}", path.display()),
            }
            names(&err, name);
            assert!(err.to_string().contains("not a regular file"), "{err}");
        }
    }
}

#[test]
fn obj_without_vertices_says_so_in_a_sentence() {
    let err = tessera_io::obj::read_obj_mesh_from_bytes(b"# nothing\n", "empty.obj").unwrap_err();
    assert_eq!(
        err.to_string(),
        "empty.obj: missing vertices ('v x y z' lines): this is not an OBJ file"
    );
}

#[test]
fn garbage_off_gets_a_short_escaped_excerpt() {
    // 100 bytes of binary garbage (no newline), as the file.
    let mut rng = tessera_core::Rng::new(18);
    let garbage: Vec<u8> =
        (0..100).map(|_| rng.below(256) as u8).filter(|b| !b.is_ascii_whitespace()).collect();
    for (k, bytes) in [garbage.clone(), [b"OFF\n".as_slice(), &garbage].concat()].iter().enumerate()
    {
        let err = tessera_io::off::read_off_mesh_from_bytes(bytes, "junk.off").unwrap_err();
        names(&err, "junk.off");
        let msg = err.to_string();
        assert!(msg.chars().count() < 160, "{} characters: {msg}", msg.chars().count());
        assert!(!msg.chars().any(|c| c.is_control() || c == '\u{fffd}'), "{msg:?}");
        if k == 0 {
            assert!(msg.contains("found '") && msg.contains("more bytes)"), "cut: {msg}");
        }
    }
}

#[test]
fn overlong_bad_values_are_cut_in_messages() {
    let long = "9".repeat(1 << 20) + "x";
    let texts = [
        format!("v 1 2 {long}\n"),
        format!("OFF\n1 0 0\n0 0 {long}\n"),
        format!("{long}\n"),
        format!("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n{long}\n"),
        format!("ply\nformat {long} 1.0\nend_header\n"),
    ];
    let errors = [
        tessera_io::obj::read_obj_mesh_from_bytes(texts[0].as_bytes(), "long.obj").unwrap_err(),
        tessera_io::off::read_off_mesh_from_bytes(texts[1].as_bytes(), "long.off").unwrap_err(),
        tessera_io::off::read_off_mesh_from_bytes(texts[2].as_bytes(), "long.off").unwrap_err(),
        tessera_io::ply::read_ply_from_bytes(texts[3].as_bytes(), "long.ply").unwrap_err(),
        tessera_io::ply::read_ply_from_bytes(texts[4].as_bytes(), "long.ply").unwrap_err(),
        tessera_io::FrameSpec::parse(&long).unwrap_err(),
        tessera_io::FramePattern::parse(&long).unwrap_err(),
    ];
    for err in errors {
        let msg = err.to_string();
        assert!(msg.len() < 300, "{} bytes: {}...", msg.len(), &msg[..300]);
        assert!(msg.contains("'999") && msg.contains("more bytes)"), "{msg}");
    }
}
