//! What every subcommand is told about the invocation (a module of its own, so that the
//! progress bars and the commands both use it without depending on each other).

/// What every subcommand is told about the invocation.
#[derive(Debug, Clone, Copy)]
pub struct Context {
    /// `--quiet`: no progress, no summary, only errors.
    pub quiet: bool,
}
