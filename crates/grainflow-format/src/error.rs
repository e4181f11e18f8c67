//! Typed errors of reading and writing recordings. Every variant names the file it is about.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T, E = FormatError> = std::result::Result<T, E>;

/// What went wrong with a recording.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The operating system refused to read or write the file (the cause is the source).
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file has zero bytes.
    #[error("{path}: the file is empty (0 bytes); expected an MCAP recording")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{path}: not an MCAP file (the first 8 bytes are not the MCAP magic)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A valid MCAP file that is not a grainflow recording.
    #[error("{path}: not a grainflow recording: {what}")]
    NotGrainflow {
        /// The file.
        path: PathBuf,
        /// What is missing, e.g. the topics that were found instead.
        what: String,
    },
    /// A recording written with a schema major version this build cannot read.
    #[error(
        "{path}: recording uses schema {found}, this grainflow reads major versions {supported} \
         (upgrade grainflow to read it)"
    )]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version found, e.g. `grainflow.v2` or `2.0`.
        found: String,
        /// The major versions this build reads, e.g. `1 (full) and 2 (compact)`.
        supported: &'static str,
    },
    /// A record or chunk that cannot be decoded.
    #[error("{path}: corrupt data at byte {offset}: {what}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Byte offset of the record or chunk in the file.
        offset: u64,
        /// What is wrong.
        what: String,
    },
    /// The requested step range holds no step of this recording.
    #[error("{path}: no steps in the requested range {range} (the recording holds {available})")]
    EmptyRange {
        /// The file.
        path: PathBuf,
        /// The requested range.
        range: String,
        /// The steps the recording holds.
        available: String,
    },
    /// A writer-side error from the MCAP library (the cause is the source).
    #[error("{path}: writing MCAP")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },
    /// A step given to the writer whose arrays disagree in length.
    #[error("step {step}: {what}")]
    InvalidStep {
        /// The step index.
        step: u64,
        /// Which arrays disagree.
        what: String,
    },
}
