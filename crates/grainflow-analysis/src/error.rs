//! Typed errors of the analysis. Every variant says which file or option it is about.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T, E = AnalysisError> = std::result::Result<T, E>;

/// What went wrong while analysing recordings.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// Reading the recording failed (bad file, other schema version, corrupt chunk, ...).
    #[error(transparent)]
    Format(#[from] grainflow_format::FormatError),
    /// The selected step range holds no step to analyse.
    #[error("{path}: {what}")]
    EmptySelection {
        /// The recording.
        path: PathBuf,
        /// Why nothing is left (requested range, warm-up cut, steps held by the file).
        what: String,
    },
    /// The recording's header is unusable for analysis (e.g. no grains, zero time step).
    #[error("{path}: cannot analyse: {what}")]
    BadHeader {
        /// The recording.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A step disagrees with the header (grain count, column lengths, grain index).
    #[error("{path}: step {step}: {what}")]
    BadStep {
        /// The recording.
        path: PathBuf,
        /// The step index.
        step: u64,
        /// What is wrong.
        what: String,
    },
    /// An option value that cannot be used.
    #[error("invalid option: {0}")]
    Option(String),
    /// The reference run for the N_c normalisation does not exist or has no ⟨ℓ⟩.
    #[error("N_c reference: {0}")]
    Reference(String),
    /// A polars operation failed (building frames, writing Parquet/CSV/JSON).
    #[error("{context}: {source}")]
    Polars {
        /// What was being done.
        context: String,
        /// The underlying error.
        #[source]
        source: polars::error::PolarsError,
    },
    /// Writing an output file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Drawing a figure failed.
    #[error("figure {path}: {what}")]
    Figure {
        /// The PNG file.
        path: PathBuf,
        /// What went wrong.
        what: String,
    },
}

impl AnalysisError {
    /// Wraps a polars error with what was being done.
    pub fn polars(context: impl Into<String>) -> impl FnOnce(polars::error::PolarsError) -> Self {
        let context = context.into();
        move |source| Self::Polars { context, source }
    }

    /// Wraps an I/O error with the path it is about.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_owned(),
            source,
        }
    }
}
