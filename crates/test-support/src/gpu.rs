//! Tests that need a GPU adapter: they fail without one (a machine without Mesa lavapipe must
//! not pass them silently), unless `TESSERA_ALLOW_NO_GPU=1` says to skip them knowingly.

/// The environment variable that lets GPU tests skip.
pub const ALLOW_NO_GPU_ENV: &str = "TESSERA_ALLOW_NO_GPU";

/// Whether `TESSERA_ALLOW_NO_GPU=1` is set.
pub fn no_gpu_allowed() -> bool {
    std::env::var(ALLOW_NO_GPU_ENV).is_ok_and(|v| v == "1")
}

/// The adapter (or whatever needs one) when `made` is `Ok`; `None`, after a banner that says
/// the `what` tests were skipped, when it failed and skipping is allowed.
///
/// # Panics
/// When it failed and skipping is not allowed, with how to install an adapter: the test
/// fails.
pub fn adapter_or_skip<T, E: std::fmt::Display>(made: Result<T, E>, what: &str) -> Option<T> {
    match made {
        Ok(value) => Some(value),
        Err(e) if no_gpu_allowed() => {
            eprintln!(
                "\n!!!!!!!! SKIPPED {what}: no GPU adapter ({e}); {ALLOW_NO_GPU_ENV}=1 is set !!!!!!!!\n"
            );
            None
        }
        Err(e) => panic!(
            "\n\n!!!!!!!! NO GPU ADAPTER: {e}\n{what} need one: install Mesa lavapipe (apt-get \
             install mesa-vulkan-drivers libvulkan1), or set {ALLOW_NO_GPU_ENV}=1 to skip them \
             knowingly. !!!!!!!!\n"
        ),
    }
}
