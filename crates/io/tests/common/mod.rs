//! Inputs that several test files of this crate build: a row of cube cells (a tessellation
//! with awkward doubles), and small glTF files (JSON with an embedded buffer, and GLB).

// Tests may unwrap: a failure is the report. Not every test file uses every helper.
#![allow(clippy::unwrap_used, dead_code)]

use glam::DVec3;
use serde_json::json;
use tessera_core::{Adjacency, NO_NEIGHBOR, Polyhedra, Tessellation};

/// `k` unit cubes in a row along x, each a cell, with awkward doubles in every field.
pub fn row_of_cubes(k: usize) -> Tessellation {
    let faces: [[u32; 4]; 6] =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut polyhedra = Polyhedra::default();
    let mut pairs = Vec::new();
    let mut t = Tessellation::default();
    for c in 0..k {
        let o = DVec3::new(c as f64 + 0.1 + 0.2, 1.0 / 3.0, -1e-300);
        let v: Vec<DVec3> = (0..8)
            .map(|i| o + DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let mut n = vec![NO_NEIGHBOR; 6];
        if c > 0 {
            n[4] = c as u32 - 1;
            pairs.push((c as u32 - 1, c as u32, 1.0 + c as f64 * 1e-17));
        }
        if c + 1 < k {
            n[5] = c as u32 + 1;
        }
        polyhedra.push(&v, &faces, &n);
        let (vol, cen) = polyhedra.cell(c).volume_centroid();
        t.sites.push(cen + DVec3::splat(f64::EPSILON));
        t.volumes.push(vol);
        t.centroids.push(cen);
        t.boundary.push(c % 2 == 0);
        t.depth.push(0.5 / (c + 1) as f64);
    }
    t.polyhedra = polyhedra;
    t.adjacency = Adjacency::from_pairs(k, &pairs);
    t
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Six vertices and the u16 indices of four triangles over them, in one buffer: positions in
/// bytes 0..72, indices in 72..96. `index_count` is the index accessor's count and
/// `view_length` the length of its buffer view; `uri` the buffer's URI (`None`: embedded).
pub fn gltf_json(index_count: usize, view_length: usize, uri: Option<&str>) -> (Vec<u8>, Vec<u8>) {
    let mut bin = Vec::new();
    let positions = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
    ];
    for p in positions {
        for x in p {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 1, 3, 2, 0, 4, 1, 1, 4, 5] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let uri = match uri {
        Some(u) => u.to_string(),
        None => format!("data:application/octet-stream;base64,{}", base64(&bin)),
    };
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 72},
            {"buffer": 0, "byteOffset": 72, "byteLength": view_length}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]},
            {"bufferView": 1, "componentType": 5123, "count": index_count, "type": "SCALAR"}
        ]
    });
    (serde_json::to_vec(&doc).unwrap(), bin)
}

/// A GLB holding a glTF JSON document and a binary chunk (the JSON's buffer 0, which must
/// have no URI).
pub fn glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let pad = |mut v: Vec<u8>, with: u8| {
        while !v.len().is_multiple_of(4) {
            v.push(with);
        }
        v
    };
    let (json, bin) = (pad(json.to_vec(), b' '), pad(bin.to_vec(), 0));
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = b"glTF".to_vec();
    for word in [2u32, total as u32, json.len() as u32, 0x4E4F_534A] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&bin);
    out
}

/// A skinned, animated GLB: the four-triangle mesh of [`gltf_json`] bound to two joints, a
/// clip of two channels (rotation of joint 1 with linear keys, translation of joint 0 with
/// cubic-spline keys), and inverse bind matrices.
pub fn skinned_glb() -> Vec<u8> {
    let (_, mut bin) = gltf_json(12, 24, None);
    let push_f32 = |bin: &mut Vec<u8>, xs: &[f32]| {
        for x in xs {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    };
    // 96: joints (6 x u8 x 4 = 24 bytes), 120: weights (6 x f32 x 4 = 96 bytes).
    for v in 0..6u8 {
        bin.extend_from_slice(&[0, 1, 0, 0]);
        let _ = v;
    }
    for v in 0..6 {
        let w = v as f32 / 5.0;
        push_f32(&mut bin, &[1.0 - w, w, 0.0, 0.0]);
    }
    // 216: inverse bind matrices (2 x 64 bytes).
    let identity = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let mut shifted = identity;
    shifted[13] = -1.0;
    push_f32(&mut bin, &identity);
    push_f32(&mut bin, &shifted);
    // 344: key times (3 x f32), 356: rotations (3 x vec4), 404: cubic translations (3 x 3 x vec3).
    push_f32(&mut bin, &[0.0, 0.5, 1.0]);
    let (s, c) = (0.5f32.sin(), 0.5f32.cos());
    push_f32(&mut bin, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, c, 0.0, 0.0, 1.0, 0.0]);
    for k in 0..3 {
        let x = k as f32 * 0.25;
        push_f32(&mut bin, &[0.1, 0.0, 0.0, x, 0.0, 0.0, 0.1, 0.0, 0.0]);
    }
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"mesh": 0, "skin": 0},
            {"children": [2], "translation": [0.0, 0.0, 0.0]},
            {"translation": [0.0, 1.0, 0.0]}
        ],
        "skins": [{"joints": [1, 2], "inverseBindMatrices": 4}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": 0, "JOINTS_0": 2, "WEIGHTS_0": 3}, "indices": 1
        }]}],
        "animations": [{"name": "bend", "channels": [
            {"sampler": 0, "target": {"node": 2, "path": "rotation"}},
            {"sampler": 1, "target": {"node": 1, "path": "translation"}}
        ], "samplers": [
            {"input": 5, "output": 6, "interpolation": "LINEAR"},
            {"input": 5, "output": 7, "interpolation": "CUBICSPLINE"}
        ]}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 72},
            {"buffer": 0, "byteOffset": 72, "byteLength": 24},
            {"buffer": 0, "byteOffset": 96, "byteLength": 24},
            {"buffer": 0, "byteOffset": 120, "byteLength": 96},
            {"buffer": 0, "byteOffset": 216, "byteLength": 128},
            {"buffer": 0, "byteOffset": 344, "byteLength": 12},
            {"buffer": 0, "byteOffset": 356, "byteLength": 48},
            {"buffer": 0, "byteOffset": 404, "byteLength": 108}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]},
            {"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5121, "count": 6, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5126, "count": 6, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5126, "count": 2, "type": "MAT4"},
            {"bufferView": 5, "componentType": 5126, "count": 3, "type": "SCALAR",
             "min": [0.0], "max": [1.0]},
            {"bufferView": 6, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 7, "componentType": 5126, "count": 9, "type": "VEC3"}
        ]
    });
    glb(&serde_json::to_vec(&doc).unwrap(), &bin)
}
