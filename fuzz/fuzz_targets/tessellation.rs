//! Any bytes given to the tessellation PLY reader give a tessellation or an error, never a
//! panic; what reads is a valid tessellation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = tessera_io::read_tessellation_from_bytes(data, "fuzz.ply") {
        assert!(t.validate().is_ok(), "the reader checks what it returns");
    }
});
