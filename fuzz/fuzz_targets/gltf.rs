//! Any bytes given to the glTF / GLB reader give an asset or an error, never a panic; an
//! asset poses at rest and at any time of any clip, with its triangles inside its vertices.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tessera_io::GltfAsset;

fuzz_target!(|data: &[u8]| {
    let Ok(asset) = GltfAsset::from_slice(data, "fuzz.glb") else { return };
    let rest = asset.posed_mesh(None, 0.0).expect("the rest pose of a loaded asset");
    let n = rest.positions.len();
    assert!(rest.triangles.iter().flatten().all(|&i| (i as usize) < n));
    for (c, clip) in asset.clips().iter().enumerate().take(4) {
        for t in [clip.start, 0.5 * (clip.start + clip.duration), clip.duration, -1.0, f32::NAN] {
            assert_eq!(asset.posed_mesh(Some(c), t).expect("a clip's pose").positions.len(), n);
            assert_eq!(asset.vertex_transforms(Some(c), t).expect("transforms").len(), n);
        }
    }
    // The merge takes coordinates of any size (its cell keys saturate).
    let _ = asset.posed_mesh_merged(None, 0.0, 1e-6).expect("the merged rest pose");
});
