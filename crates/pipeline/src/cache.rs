//! The on-disk cache of stage results.
//!
//! Every entry is one file `DIR/STAGE/KEY.bin`, KEY being the 16 hex digits of the stable hash
//! of everything the result depends on (see [`crate::hash`]). Layout, little endian:
//!
//! ```text
//! offset  size  field
//! 0       8     magic "TSRCACHE"
//! 8       4     u32 format version (1)
//! 12      4     u32 reserved (0)
//! 16      8     u64 key (the same as the file name)
//! 24      8     u64 payload length L
//! 32      8     u64 FNV-1a 64 of the payload
//! 40      L     payload (the stage's own encoding)
//! ```
//!
//! Reading checks every field; a file that fails any check (truncated, a flipped bit, another
//! key, another version) is reported as [`Lookup::Corrupt`], deleted, and recomputed by the
//! caller: a cache file is never trusted. Writes go to a `.partial` file that is renamed into
//! place, so a killed run leaves either the old entry, the new one or a stray `.partial`
//! (ignored), never half a file under the final name.

use std::path::{Path, PathBuf};

use crate::PipelineError;
use crate::hash::fnv1a64;

const MAGIC: &[u8; 8] = b"TSRCACHE";
const VERSION: u32 = 1;
const HEADER: usize = 40;

/// The cache: a folder of entries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cache {
    /// Its folder.
    pub dir: PathBuf,
}

/// What a lookup found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Lookup {
    /// A valid entry: its payload.
    Hit(Vec<u8>),
    /// No entry.
    Miss,
    /// An entry that failed its checks (it has been deleted): why.
    Corrupt(String),
}

impl Cache {
    /// A cache in `dir` (created on the first write).
    pub fn new(dir: impl Into<PathBuf>) -> Cache {
        Cache { dir: dir.into() }
    }

    /// The file of an entry.
    pub fn path(&self, stage: &str, key: u64) -> PathBuf {
        self.dir.join(stage).join(format!("{key:016x}.bin"))
    }

    /// Whether a file exists for the entry (without checking it).
    pub fn exists(&self, stage: &str, key: u64) -> bool {
        self.path(stage, key).is_file()
    }

    /// Reads and checks an entry.
    pub fn get(&self, stage: &str, key: u64) -> Lookup {
        let path = self.path(stage, key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(_) => return Lookup::Miss,
        };
        match check(&bytes, key) {
            Ok(()) => Lookup::Hit(bytes[HEADER..].to_vec()),
            Err(reason) => {
                // Never trusted again: the caller recomputes and overwrites it.
                let _ = std::fs::remove_file(&path);
                Lookup::Corrupt(format!("{}: {reason}", path.display()))
            }
        }
    }

    /// Writes an entry atomically (a `.partial` file renamed into place).
    pub fn put(&self, stage: &str, key: u64, payload: &[u8]) -> Result<(), PipelineError> {
        let path = self.path(stage, key);
        let mut bytes = Vec::with_capacity(HEADER + payload.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&key.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&fnv1a64(payload).to_le_bytes());
        bytes.extend_from_slice(payload);
        write_atomic(&path, &bytes)
    }
}

fn check(bytes: &[u8], key: u64) -> Result<(), String> {
    if bytes.len() < HEADER {
        return Err(format!("truncated: {} bytes, the header alone takes {HEADER}", bytes.len()));
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().unwrap_or([0; 8]));
    if &bytes[..8] != MAGIC {
        return Err("not a tessera cache file (bad magic)".into());
    }
    if u32_at(8) != VERSION {
        return Err(format!("format version {} (this build reads {VERSION})", u32_at(8)));
    }
    if u64_at(16) != key {
        return Err(format!("holds key {:016x}, not {key:016x}", u64_at(16)));
    }
    let len = u64_at(24);
    if len != (bytes.len() - HEADER) as u64 {
        return Err(format!(
            "truncated: the header announces {len} payload bytes, the file holds {}",
            bytes.len() - HEADER
        ));
    }
    if fnv1a64(&bytes[HEADER..]) != u64_at(32) {
        return Err("bad checksum".into());
    }
    Ok(())
}

/// Writes `bytes` to `path` whole or not at all ([`tessera_io::write_atomic`]: a temporary
/// named for the process and the write, flushed, then renamed), creating the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
    }
    tessera_io::write_atomic(path, bytes).map_err(|e| match e {
        tessera_io::IoError::Write { path, source } => PipelineError::io(&path, source),
        other => PipelineError::from(other),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_kind_of_damage_is_caught() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        assert_eq!(cache.get("cvt", 7), Lookup::Miss);
        cache.put("cvt", 7, b"hello cells").unwrap();
        assert_eq!(cache.get("cvt", 7), Lookup::Hit(b"hello cells".to_vec()));

        let path = cache.path("cvt", 7);
        let good = std::fs::read(&path).unwrap();
        let damage: Vec<(&str, Vec<u8>)> = vec![
            ("truncated", good[..good.len() - 3].to_vec()),
            ("header only", good[..20].to_vec()),
            ("flipped payload bit", {
                let mut b = good.clone();
                b[HEADER + 2] ^= 0x10;
                b
            }),
            ("bad magic", {
                let mut b = good.clone();
                b[0] = b'X';
                b
            }),
        ];
        for (what, bytes) in damage {
            std::fs::write(&path, &bytes).unwrap();
            assert!(matches!(cache.get("cvt", 7), Lookup::Corrupt(_)), "{what} not caught");
            assert!(!path.exists(), "{what}: the corrupt file must be removed");
        }
        // An entry renamed to another key is refused too.
        cache.put("cvt", 7, b"x").unwrap();
        std::fs::rename(cache.path("cvt", 7), cache.path("cvt", 8)).unwrap();
        assert!(matches!(cache.get("cvt", 8), Lookup::Corrupt(_)));
    }
}
