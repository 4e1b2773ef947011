//! Any bytes given to the track-file reader give a record or an error, never a panic. The
//! bytes are read twice: as given, and with their last four bytes set to the checksum of the
//! rest, so that mutations reach past the CRC into the body. What reads writes back to bytes
//! that read to the same record.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tessera_io::tracks::crc32;
use tessera_io::{read_tracks_from_bytes, tracks_to_bytes};

fuzz_target!(|data: &[u8]| {
    let _ = read_tracks_from_bytes(data, "fuzz.tracks");
    if data.len() < 4 {
        return;
    }
    let mut fixed = data.to_vec();
    let body = fixed.len() - 4;
    let crc = crc32(&fixed[..body]);
    fixed[body..].copy_from_slice(&crc.to_le_bytes());
    if let Ok(record) = read_tracks_from_bytes(&fixed, "fuzz.tracks") {
        let bytes = tracks_to_bytes(&record).expect("a record that read writes");
        let again = read_tracks_from_bytes(&bytes, "again.tracks").expect("written bytes read");
        assert_eq!(tracks_to_bytes(&again).expect("writes again"), bytes);
    }
});
