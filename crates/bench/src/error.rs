//! The error of the workloads that span several stages.

/// A workload failed: the error of the stage that failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Building or posing the built-in actor, or capturing it.
    #[error(transparent)]
    Capture(#[from] tessera_capture::CaptureError),
    /// Reading an input file.
    #[error(transparent)]
    Io(#[from] tessera_io::IoError),
    /// A shape or a CVT.
    #[error(transparent)]
    Cvt(#[from] tessera_cvt::CvtError),
    /// The template, an observation, the fit or the scoring.
    #[error(transparent)]
    Track(#[from] tessera_track::TrackError),
    /// The simulation.
    #[error(transparent)]
    Sim(#[from] tessera_sim::SimError),
}
