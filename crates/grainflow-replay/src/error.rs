//! Typed errors of the replay.

/// What went wrong while replaying.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording could not be read.
    #[error(transparent)]
    Format(#[from] grainflow_format::FormatError),
    /// The analysis crate refused the recording (unusable header, a step inconsistent with
    /// it) while computing the series.
    #[error(transparent)]
    Analysis(#[from] grainflow_analysis::AnalysisError),
    /// The rerun SDK refused to create the stream (bad URL, no viewer binary, file not writable).
    #[error("rerun: {0}")]
    Rerun(String),
    /// The requested step range holds no step.
    #[error("{path}: the requested range {range} holds no step (the recording holds {available})")]
    EmptyRange {
        /// The recording.
        path: String,
        /// The requested range.
        range: String,
        /// What the recording holds.
        available: String,
    },
    /// No `rerun` executable on PATH when asked to spawn a viewer.
    #[error(
        "no `rerun` viewer found on PATH; install it with tests/setup-python.sh (it provides \
         .venv/bin/rerun) or write a file instead with --save OUT.rrd and open it elsewhere"
    )]
    NoViewer,
    /// The replay file could not be put in place.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A stride of zero.
    #[error("--stride must be at least 1 (got 0)")]
    ZeroStride,
    /// A negative or non-finite network window.
    #[error("--network-window must be a finite strain ≥ 0 (got {0})")]
    NetworkWindow(f64),
}

impl From<rerun::RecordingStreamError> for ReplayError {
    fn from(e: rerun::RecordingStreamError) -> Self {
        ReplayError::Rerun(e.to_string())
    }
}

impl From<rerun::SerializationError> for ReplayError {
    fn from(e: rerun::SerializationError) -> Self {
        ReplayError::Rerun(e.to_string())
    }
}
