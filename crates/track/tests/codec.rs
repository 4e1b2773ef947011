//! The encodings of `Observations` and `TrackerState`: round trips, the exact byte layout
//! (the pipeline's cache entries hold these bytes, so the layout must not drift), and damaged
//! bytes of every kind refused with an error, never a panic.

#![allow(clippy::unwrap_used)]

use tessera_core::FrameStamp;
use tessera_core::glam::{DVec3, Vec3};
use tessera_track::codec::CodecError;
use tessera_track::{FrameReport, FrameStatus, Observations, TrackerState};

fn observations() -> Observations {
    Observations {
        inner_positions: vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-1.0, 0.5, 1e-9)],
        inner_depths: vec![0.1, 0.2],
        surface_positions: vec![Vec3::new(0.5, 0.25, 1.0)],
        surface_normals: vec![Vec3::Y],
    }
}

fn report(i: usize, status: FrameStatus) -> FrameReport {
    FrameReport {
        index: i,
        stamp: FrameStamp { number: i as i64 + 1, time: i as f64 * 0.02 },
        status,
        iterations: 3 * i,
        surface_observations: 100 + i,
        inner_observations: 7,
        surface_rms: 0.1 / (i as f64 + 1.0),
        inner_rms: 1.5,
        outlier_fraction: 0.25,
        rigidity_rms: f64::NAN,
        surface_sigma: 2.0,
        inner_sigma: 3.0,
        last_update: 1e-9,
        seconds: 0.5,
        association_seconds: 0.1,
        assembly_seconds: 0.2,
        solve_seconds: 0.3,
    }
}

fn pose(x: f64) -> [f64; 7] {
    [x, -x, 0.5, 0.0, 0.6, 0.0, 0.8]
}

fn state() -> TrackerState {
    TrackerState {
        cursor: 2,
        poses: vec![Some(vec![pose(0.0), pose(1.0)]), Some(vec![pose(2.0), pose(3.0)]), None],
        reports: vec![
            report(0, FrameStatus::Template),
            report(1, FrameStatus::Fitted),
            report(2, FrameStatus::Pending),
        ],
        history: vec![0, 1],
        mean: vec![pose(0.1), pose(0.2)],
        cell_error_sum: vec![1.0, 2.0, 3.0],
        cell_error_weight: vec![0.5, 0.0, 4.0],
    }
}

/// Little-endian writers for the expected layouts, written from the format's description
/// rather than from the encoder.
fn u64s(b: &mut Vec<u8>, xs: &[u64]) {
    xs.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
}
fn f64s(b: &mut Vec<u8>, xs: &[f64]) {
    xs.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
}
fn f32s(b: &mut Vec<u8>, xs: &[f32]) {
    xs.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
}

#[test]
fn observations_have_the_documented_layout() {
    let mut want = b"TSROBS01".to_vec();
    u64s(&mut want, &[2]);
    f64s(&mut want, &[1.0, 2.0, 3.0, -1.0, 0.5, 1e-9, 0.1, 0.2]);
    u64s(&mut want, &[1]);
    f32s(&mut want, &[0.5, 0.25, 1.0, 0.0, 1.0, 0.0]);
    assert_eq!(observations().to_bytes(), want);
}

#[test]
fn tracker_states_have_the_documented_layout() {
    let s = state();
    let mut want = b"TSRTRK01".to_vec();
    u64s(&mut want, &[3, 2, 3, 2]);
    for p in &s.poses {
        want.push(u8::from(p.is_some()));
        p.iter().flatten().for_each(|a| f64s(&mut want, a));
    }
    for r in &s.reports {
        u64s(&mut want, &[r.index as u64, r.stamp.number as u64]);
        f64s(&mut want, &[r.stamp.time]);
        want.push(match r.status {
            FrameStatus::Template => 0,
            FrameStatus::Fitted => 1,
            FrameStatus::Skipped => 2,
            FrameStatus::Pending => 3,
        });
        u64s(
            &mut want,
            &[r.iterations as u64, r.surface_observations as u64, r.inner_observations as u64],
        );
        f64s(
            &mut want,
            &[
                r.surface_rms,
                r.inner_rms,
                r.outlier_fraction,
                r.rigidity_rms,
                r.surface_sigma,
                r.inner_sigma,
                r.last_update,
                r.seconds,
                r.association_seconds,
                r.assembly_seconds,
                r.solve_seconds,
            ],
        );
    }
    u64s(&mut want, &[2, 0, 1]);
    s.mean.iter().for_each(|a| f64s(&mut want, a));
    f64s(&mut want, &[1.0, 2.0, 3.0, 0.5, 0.0, 4.0]);
    assert_eq!(s.to_bytes(), want);
}

#[test]
fn observations_round_trip() {
    let o = observations();
    assert_eq!(Observations::from_bytes(&o.to_bytes()).unwrap(), o);
    let empty = Observations::default();
    assert_eq!(Observations::from_bytes(&empty.to_bytes()).unwrap(), empty);
}

#[test]
fn tracker_states_round_trip() {
    let s = state();
    let bytes = s.to_bytes();
    let back = TrackerState::from_bytes(&bytes).unwrap();
    // NaN != NaN: compare the encodings, then the fields without NaN.
    assert_eq!(back.to_bytes(), bytes);
    assert_eq!(back.poses, s.poses);
    assert_eq!(back.history, s.history);
    assert_eq!(back.mean, s.mean);
    assert_eq!(back.cursor, s.cursor);
    assert_eq!(back.reports[1].surface_rms, s.reports[1].surface_rms);
    assert_eq!(back.reports[2].status, FrameStatus::Pending);
}

/// Every prefix, every single-byte change and some trailing bytes: an error or (for a changed
/// value byte) a different value, never a panic.
fn damage_never_panics<T>(bytes: &[u8], decode: fn(&[u8]) -> Result<T, CodecError>) {
    for len in 0..bytes.len() {
        assert!(decode(&bytes[..len]).is_err(), "a {len}-byte prefix decoded");
    }
    for i in 0..bytes.len() {
        for v in [0u8, 1, 2, 7, 0x80, 0xff] {
            let mut b = bytes.to_vec();
            b[i] = v;
            let _ = decode(&b);
        }
    }
    let mut extra = bytes.to_vec();
    extra.push(0);
    assert!(matches!(decode(&extra), Err(CodecError::Trailing { extra: 1, .. })));
}

#[test]
fn damaged_observations_are_refused() {
    let bytes = observations().to_bytes();
    damage_never_panics(&bytes, Observations::from_bytes);
    assert!(matches!(Observations::from_bytes(&bytes[1..]), Err(CodecError::BadMagic { .. })));
    assert!(matches!(
        Observations::from_bytes(&bytes[..bytes.len() - 1]),
        Err(CodecError::Truncated { .. })
    ));
    // An inner point count no file of this size could hold.
    let mut huge = bytes.clone();
    huge[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(Observations::from_bytes(&huge), Err(CodecError::Invalid { offset: 8, .. })));
}

#[test]
fn damaged_tracker_states_are_refused() {
    let bytes = state().to_bytes();
    damage_never_panics(&bytes, TrackerState::from_bytes);
    // The first frame's pose flag sits after the magic and the four counts.
    let mut bad_flag = bytes.clone();
    bad_flag[40] = 7;
    assert_eq!(
        TrackerState::from_bytes(&bad_flag),
        Err(CodecError::Invalid {
            what: "tracker state",
            field: "pose flag",
            value: 7,
            offset: 40
        })
    );
    // Counts a damaged entry could inflate are refused before anything is allocated.
    for offset in [8, 16, 24] {
        let mut huge = bytes.clone();
        huge[offset..offset + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        assert!(matches!(TrackerState::from_bytes(&huge), Err(CodecError::Invalid { .. })));
    }
    assert!(matches!(
        TrackerState::from_bytes(&observations().to_bytes()),
        Err(CodecError::BadMagic { .. })
    ));
}

#[test]
fn arbitrary_bytes_never_panic() {
    // A fixed xorshift stream: random lengths and contents, with either magic in front.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for round in 0..2000 {
        let len = (next() % 300) as usize;
        let mut b: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        let magic: &[u8] = if round % 2 == 0 { b"TSROBS01" } else { b"TSRTRK01" };
        b.splice(0..0, magic.iter().copied());
        let _ = Observations::from_bytes(&b);
        let _ = TrackerState::from_bytes(&b);
    }
}
