//! Time series logged beside the picture, one value per recorded step.
//!
//! The stresses and the temperature are the analysis crate's own per-step series (its
//! [`Stress`] and [`Temperature`] observables run on the same polars batches as
//! `grainflow analyze`), so a replay plots exactly the numbers of the analysis' time-series
//! table; the solver statistics are the simulator's, as recorded.
//!
//! | name | meaning | source | units |
//! |---|---|---|---|
//! | `p_s` | static pressure ½ tr Σ^s (paper Eq. 3) | analysis `stress` → `p_s` | stress |
//! | `p_bc` | collisional pressure ½ tr Σ^bc (Eq. 4) | analysis `stress` → `p_bc` | stress |
//! | `p_k` | kinetic pressure Σ m \|δv\|² / (2A) | analysis `stress` → `p_k` | stress |
//! | `temperature` | granular temperature δv² = ⟨\|δv\|²⟩ per grain | analysis `temperature` → `dv2` | velocity² |
//! | `sweeps` | Gauss–Seidel sweeps of the step | recorded solver stats | count |
//! | `max_overlap` | largest overlap at the end of the step | recorded solver stats | σ |
//!
//! A value the analysis leaves empty (not finite) is logged as NaN.

use grainflow_analysis::frames::Batch;
use grainflow_analysis::observable::{BatchValues, Observable};
use grainflow_analysis::observables::stress::{self, Stress};
use grainflow_analysis::observables::temperature::{self, Temperature};
use grainflow_analysis::{AnalysisError, RunContext};
use grainflow_format::proto;

/// Names of the series, in logging order.
pub const NAMES: [&str; 6] = ["p_s", "p_bc", "p_k", "temperature", "sweeps", "max_overlap"];

/// Collected series: step index, strain, and one column per name.
#[derive(Debug, Default, Clone)]
pub struct Series {
    /// Step index of each row.
    pub step: Vec<i64>,
    /// Strain of each row.
    pub strain: Vec<f64>,
    /// Values, `values[k]` is the column of `NAMES[k]`.
    pub values: [Vec<f64>; 6],
}

impl Series {
    /// The column of series `name` (one of [`NAMES`]).
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        NAMES
            .iter()
            .position(|n| *n == name)
            .map(|k| self.values[k].as_slice())
    }

    /// Appends one row.
    pub fn push(&mut self, step: u64, strain: f64, row: [f64; 6]) {
        self.step.push(i64::try_from(step).unwrap_or(i64::MAX));
        self.strain.push(strain);
        for (col, v) in self.values.iter_mut().zip(row) {
            col.push(v);
        }
    }
}

/// Evaluates the analysis crate's stress and temperature observables on a batch and returns,
/// per step of the batch, the first four series of [`NAMES`] (the solver statistics are
/// added by the caller from the recorded steps). The series are read through the observables'
/// handles, so a renamed or reordered series is a compile error here, not a wrong column.
#[derive(Default)]
pub struct Evaluator {
    stress: Stress,
    temperature: Temperature,
}

impl Evaluator {
    /// `[p_s, p_bc, p_k, temperature]` of every step of `batch`, in order.
    pub fn evaluate(
        &mut self,
        batch: &Batch,
        ctx: &RunContext,
    ) -> Result<Vec<[f64; 4]>, AnalysisError> {
        let st = self.stress.process(batch, ctx)?;
        let te = self.temperature.process(batch, ctx)?;
        let get = |v: &BatchValues, s, k| v.get(s, k).unwrap_or(f64::NAN);
        Ok((0..batch.len())
            .map(|k| {
                [
                    get(&st, stress::P_S, k),
                    get(&st, stress::P_BC, k),
                    get(&st, stress::P_K, k),
                    get(&te, temperature::DV2, k),
                ]
            })
            .collect())
    }
}

/// The recorded solver statistics of a step: `[sweeps, max_overlap]`.
pub fn solver_row(s: &proto::Step) -> [f64; 2] {
    let solver = s.solver.unwrap_or_default();
    [f64::from(solver.sweeps), solver.max_overlap]
}
