//! Offline analysis of grainflow recordings: flat decoded columns in the kernels, polars for
//! tables, exports and cross-run work.
//!
//! Everything is computed from recordings alone (through `grainflow-format`), never from the
//! simulator's memory, following Lois, Lemaître & Carlson, "The Breakdown of Kinetic Theory in
//! Granular Shear Flows": the static stress Σ^s (Eq. 3), the collisional stress Σ^bc (Eq. 4),
//! the kinetic stress, the ratios p^s/p^bc and s^s/s^bc, δv², p*, the collision frequency ω,
//! χ (Eq. 6), p^kt (Eq. 5), the pre-collisional velocity correlation, the force–force
//! correlation C(ℓ), ⟨ℓ⟩ and N_c (Eq. 7), and contact networks (Fig. 2).
//!
//! A recording is streamed chunk by chunk ([`frames::Batch`]: the decoded protobuf columns of
//! one MCAP chunk, decoded in parallel, which observables read as slices; `steps`, `grains` and
//! `contacts` polars frames built from them on demand for exports), so memory stays bounded.
//! The per-run and cross-run tables are polars frames (Parquet, CSV, JSON). Observables
//! implement [`observable::Observable`] and are registered in [`registry`]. Formulas, units and
//! conventions: `docs/observables.md`; pipeline and extension recipe: `docs/analysis.md`.
//!
//! ```no_run
//! use grainflow_analysis::{AnalysisOptions, analyze};
//! let report = analyze(&["run.mcap".into()], &AnalysisOptions::default())?;
//! report.write(std::path::Path::new("analysis"))?;
//! print!("{}", report.summary_text());
//! # Ok::<(), grainflow_analysis::AnalysisError>(())
//! ```

pub mod combine;
pub mod episodes;
pub mod error;
pub mod export;
pub mod figures;
pub mod frames;
pub mod geometry;
pub mod observable;
pub mod observables;
pub mod options;
pub mod registry;
pub mod report;
pub mod run;
pub mod stats;
pub mod synthetic;

pub use error::{AnalysisError, Result};
pub use options::{AnalysisOptions, NcReference, RunContext, Selection};
/// The polars version the frames and tables are built with (for reading them back).
pub use polars;
pub use report::{AnalysisReport, Written, analyze};
pub use run::{Estimate, EstimateKind, RunResult, Timings, analyze_run};
