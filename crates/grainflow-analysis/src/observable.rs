//! The extension point: an [`Observable`] turns batches of steps into per-step time series,
//! and optionally into tables and scalars at the end; a [`Derived`] quantity is a formula
//! over the steady-state means. Both are registered in [`crate::registry`], the one place to
//! touch when adding one (see `docs/analysis.md`, "Adding an observable").

use polars::prelude::DataFrame;

use crate::error::Result;
use crate::frames::Batch;
use crate::options::RunContext;

/// A per-step time series produced by an observable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeriesSpec {
    /// Column name (snake_case), also the summary column of its steady-state mean.
    pub name: &'static str,
    /// Unit, in the units of `docs/units.md`.
    pub unit: &'static str,
    /// One line: what it is and the paper's equation.
    pub description: &'static str,
    /// Whether its steady-state mean and error go into the summary table.
    pub summary: bool,
}

impl SeriesSpec {
    /// A series whose mean goes into the summary.
    pub const fn new(name: &'static str, unit: &'static str, description: &'static str) -> Self {
        Self {
            name,
            unit,
            description,
            summary: true,
        }
    }

    /// A series kept only in the time-series table.
    pub const fn series_only(self) -> Self {
        Self {
            summary: false,
            ..self
        }
    }
}

/// Values of every series of an observable over one batch: `values[s][k]` is series `s` at the
/// batch's step `k`; `None` where it is undefined (not sampled, no previous step, ...).
pub type BatchValues = Vec<Vec<Option<f64>>>;

/// A scalar an observable computes at the end (e.g. ⟨ℓ⟩ from the accumulated C(ℓ)), with its
/// leave-one-block-out values for the jackknife error.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    /// Summary column name.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// One line description.
    pub description: &'static str,
    /// Value on all steps.
    pub value: Option<f64>,
    /// Value leaving out each jackknife block in turn.
    pub leave_one_out: Vec<Option<f64>>,
}

/// What an observable hands over after the last batch.
#[derive(Default)]
pub struct Finished {
    /// Scalars for the summary.
    pub scalars: Vec<Scalar>,
    /// Named tables, written as `<run>/<name>.parquet` (e.g. `force_corr`, `clusters`).
    pub tables: Vec<(String, DataFrame)>,
    /// Warnings for the report.
    pub warnings: Vec<String>,
}

/// A compute style: consumes the steps of a run batch by batch, in step order.
pub trait Observable: Send {
    /// Short name used in messages.
    fn name(&self) -> &'static str;
    /// The per-step series it produces, in the order of [`Observable::process`]'s output.
    fn series(&self) -> Vec<SeriesSpec>;
    /// Processes one batch (the steps of one MCAP chunk, in order).
    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues>;
    /// Called after the last batch.
    fn finish(&mut self, _ctx: &RunContext) -> Result<Finished> {
        Ok(Finished::default())
    }
}

/// Looks up the steady-state value of a series mean or scalar by name.
pub type Lookup<'a> = &'a dyn Fn(&str) -> Option<f64>;

/// A derived quantity: a formula over steady-state means (and scalars); its error is the
/// jackknife over blocks, evaluating the same formula on leave-one-block-out means.
#[derive(Debug, Clone, Copy)]
pub struct Derived {
    /// Summary column name.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// One line description with the formula.
    pub description: &'static str,
    /// The formula; `None` when undefined (e.g. a zero denominator).
    pub eval: fn(Lookup<'_>, &RunContext) -> Option<f64>,
}

/// Helper for observables: a batch-shaped output with `series` columns.
pub fn empty_values(series: usize, steps: usize) -> BatchValues {
    vec![vec![None; steps]; series]
}

/// `a / b` when both exist and b ≠ 0 and the result is finite.
pub fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    let (a, b) = (a?, b?);
    let r = a / b;
    (b != 0.0 && r.is_finite()).then_some(r)
}

/// Helper for observables: `series` empty columns with room for `steps` values each.
pub fn with_capacity(series: usize, steps: usize) -> BatchValues {
    (0..series).map(|_| Vec::with_capacity(steps)).collect()
}
