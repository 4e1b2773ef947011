//! Standard output that never panics. `println!` panics when stdout is closed (`| head -1`:
//! broken pipe) or full (`> /dev/full`); [`outln!`](crate::outln) writes the same lines but
//! keeps the first failure, stops writing after it, and lets `main` end as Unix tools do:
//! quietly on a broken pipe (the reader has what it wanted), with an error and exit code 1
//! otherwise.

use std::io::Write as _;
use std::sync::Mutex;

/// The first write to stdout that failed.
static FAILED: Mutex<Option<std::io::Error>> = Mutex::new(None);

/// Writes one line to stdout, unless an earlier write failed; a failure is kept for
/// [`finish`].
pub fn write_line(args: std::fmt::Arguments<'_>) {
    let Ok(mut failed) = FAILED.lock() else { return };
    if failed.is_some() {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        *failed = Some(e);
    }
}

/// Flushes stdout and gives the first failure of any write, if there was one.
pub fn finish() -> Option<std::io::Error> {
    let flushed = std::io::stdout().lock().flush();
    let mut failed = FAILED.lock().ok()?;
    failed.take().or(flushed.err())
}

/// `println!` that never panics (see [`crate::output`]).
#[macro_export]
macro_rules! outln {
    () => {
        $crate::output::write_line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::output::write_line(format_args!($($arg)*))
    };
}

/// Writes one line to stderr, ignoring a closed or full stderr (warnings must not fail a run).
pub fn write_error_line(args: std::fmt::Arguments<'_>) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|()| err.write_all(b"\n"));
}

/// `eprintln!` that never panics (see [`crate::output`]).
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::output::write_error_line(format_args!($($arg)*))
    };
}
