//! The one way tessera writes a file: whole, or not at all.
//!
//! [`write_atomic`] writes the bytes to a temporary file beside the target, named for this
//! process and this write (`NAME.PID-N.partial`), flushes it to disk, then renames it over the
//! target. A write killed halfway, or one that fails (a full disk), leaves the target as it
//! was (absent, or the previous complete file) and removes its temporary file where it can;
//! two processes, or two threads, writing the same target never mix their bytes: the last
//! rename wins with one whole file. Every writer of this crate goes through it.

use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::IoError;

/// Writes within this process, so that two threads writing one target use two temporaries.
static WRITES: AtomicU64 = AtomicU64::new(0);

/// The temporary file a write of `path` goes through: beside it, named for this process and
/// this write, so that no other write (of this process or another) uses the same name. For
/// writers that stream into a file of their own and rename it into place.
pub fn partial_path(path: &Path) -> PathBuf {
    let n = WRITES.fetch_add(1, Ordering::Relaxed);
    let mut name = path.as_os_str().to_owned();
    name.push(format!(".{}-{n}.partial", std::process::id()));
    PathBuf::from(name)
}

/// Writes `bytes` to `path` whole or not at all (see the module's documentation). The folder
/// must exist.
///
/// # Errors
/// [`IoError::Write`] naming `path` when the temporary file cannot be created, written,
/// flushed or renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let partial = partial_path(path);
    let result = (|| {
        let mut file = std::fs::File::create(&partial)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&partial, path)
    })();
    result.map_err(|source| {
        let _ = std::fs::remove_file(&partial);
        IoError::Write { path: path.to_path_buf(), source }
    })
}

/// Reads a whole regular file ([`crate::error::open_regular`] refuses directories, FIFOs and
/// devices), naming it in the error.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, IoError> {
    let (mut file, len) = crate::error::open_regular(path)?;
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0).saturating_add(1));
    file.read_to_end(&mut bytes)
        .map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    Ok(bytes)
}

/// Writes a whole file, whole or not at all ([`write_atomic`]), naming it in the error.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, bytes)
}

/// Reads a whole UTF-8 text file, naming it in the error.
///
/// # Errors
/// [`IoError::Read`] when it cannot be read, [`IoError::Inconsistent`] when it is not UTF-8.
pub fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = read_file(path)?;
    String::from_utf8(bytes).map_err(|e| IoError::Inconsistent {
        path: path.to_path_buf(),
        message: format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_file_whole_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second, longer");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 1, "only the target remains");
        assert_eq!(read_text(&path).unwrap(), "second, longer");
        // A folder that does not exist: an error naming the target, nothing left behind.
        let bad = dir.path().join("missing/b.txt");
        let err = write_atomic(&bad, b"x").unwrap_err();
        assert!(err.to_string().contains("missing/b.txt"), "{err}");
        std::fs::write(dir.path().join("bin"), [0xff, 0xfe]).unwrap();
        assert!(read_text(&dir.path().join("bin")).unwrap_err().to_string().contains("UTF-8"));
    }

    #[test]
    fn two_temporaries_never_share_a_name() {
        let p = Path::new("/tmp/x.glb");
        assert_ne!(partial_path(p), partial_path(p));
        assert!(partial_path(p).to_string_lossy().contains(&std::process::id().to_string()));
    }
}
