//! Helpers shared by the analysis crate's integration tests.

use grainflow_analysis::RunResult;

/// The time series `name` of a run, one value per analysed step (`None` = null).
pub fn series(run: &RunResult, name: &str) -> Vec<Option<f64>> {
    run.timeseries
        .column(name)
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .collect()
}
