//! VAT export: decoding the EXR textures the way the Labs rigid-body shader does, through the
//! rest mesh's texture coordinates, gives back the recorded poses within 1e-3 of the bounds.
#![allow(clippy::unwrap_used)]

mod common;
use tessera_test_support::vat as vat_decode;

use common::*;
use tessera_pipeline::export::{self, ExportInput, VatEncoding, VatPrecision, VatSettings};
use vat_decode::Vat;

/// Exports, decodes every vertex of every frame, and returns the largest error relative to
/// the diagonal of the bounds.
fn round_trip(settings: &VatSettings) -> f32 {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let mut steps = 0;
    let mut progress = |_: usize, _: usize| steps += 1;
    let s = export::export_vat(
        &ExportInput::new(&tess, &rec),
        settings,
        dir.path(),
        Some(&mut progress),
    )
    .unwrap();
    assert_eq!(s.files.len(), 4);
    assert_eq!(steps, FRAMES + 4);
    let name = &settings.name;
    let vat = Vat::read(dir.path(), name);
    assert_eq!(vat.labs["Frame Count"], FRAMES);
    assert_eq!(vat.labs["Houdini FPS"], FPS);
    assert_eq!(vat.hdr, settings.encoding == VatEncoding::Hdr);
    let (pos, rot) = (&vat.positions_texture, &vat.rotations_texture);
    assert_eq!(
        (pos.width, pos.height),
        (vat.tessera["texture_width"].as_u64().unwrap() as usize, FRAMES * vat.rows_per_frame)
    );
    assert_eq!((rot.width, rot.height), (pos.width, pos.height));

    let mesh_path = dir.path().join(format!("{name}_mesh.glb"));
    let report = validate_gltf(&mesh_path);
    eprintln!("glTF validator on the VAT rest mesh: {report}");
    assert_eq!(report["numErrors"], 0);
    assert_eq!(report["numWarnings"], 0, "{report:#}");
    assert_eq!(vat.vertices.len(), BODIES * 24, "each body's cube: 6 faces of 4 own vertices");

    let mut worst = 0f32;
    for (i, &p) in vat.vertices.iter().enumerate() {
        let body = i / 24;
        assert_eq!(vat.body_of(i), body, "texel of vertex {i}");
        let pivot = vat.pivot[i];
        assert!((pivot - tess.centroids[rec.body_cell[body] as usize].as_vec3()).length() < 1e-6);
        for k in 0..FRAMES {
            let (played, scale) = vat.play(i, k);
            let hidden = rec.states[k * BODIES + body].contains(tessera_core::CellState::HIDDEN);
            if hidden {
                assert!(scale < 0.01, "hidden body {body} at frame {k} plays at scale {scale}");
                continue;
            }
            assert!((scale - 1.0).abs() < 1e-3, "scale {scale}");
            let want = rec.poses[k * BODIES + body].transform_point(p);
            worst = worst.max((played - want).length() / vat.diagonal);
        }
    }
    worst
}

#[test]
fn hdr_f32_textures_decode_to_the_recorded_poses() {
    let worst = round_trip(&VatSettings::default());
    eprintln!("VAT HDR f32: worst error {worst:e} of the bounds' diagonal");
    assert!(worst < 1e-5, "{worst}");
}

#[test]
fn normalized_half_textures_decode_within_1e3_of_the_bounds() {
    let s = VatSettings {
        encoding: VatEncoding::Normalized,
        precision: VatPrecision::F16,
        ..Default::default()
    };
    let worst = round_trip(&s);
    eprintln!("VAT normalized f16: worst error {worst:e} of the bounds' diagonal");
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn many_pieces_wrap_onto_several_rows_per_frame() {
    let s =
        VatSettings { max_width: 2, name: "wrapped".into(), compress: false, ..Default::default() };
    let worst = round_trip(&s);
    assert!(worst < 1e-5, "{worst}");
}

#[test]
fn bad_vat_settings_are_errors() {
    let tess = cubes();
    let rec = recording(&tess);
    let dir = tempfile::tempdir().unwrap();
    let input = ExportInput::new(&tess, &rec);
    let err = export::export_vat(
        &input,
        &VatSettings { max_width: 0, ..Default::default() },
        dir.path(),
        None,
    )
    .unwrap_err();
    assert!(matches!(err, export::ExportError::BadSetting { name: "max_width", .. }), "{err}");
    let err = export::export_vat(
        &input,
        &VatSettings { name: "a/b".into(), ..Default::default() },
        dir.path(),
        None,
    )
    .unwrap_err();
    assert!(matches!(err, export::ExportError::BadSetting { name: "name", .. }), "{err}");
}
