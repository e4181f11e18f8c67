//! The step-range flags shared by `analyze` and `export`.

use grainflow_analysis::Selection;

/// Which steps of a recording to use.
#[derive(clap::Args, Debug)]
pub struct SelectionArgs {
    /// Steps to use, `A..B` (half-open; either side may be empty).
    #[arg(long, conflicts_with_all = ["time", "strain"])]
    pub steps: Option<String>,
    /// Time range to use, `T0..T1` in scene time units.
    #[arg(long, conflicts_with = "strain")]
    pub time: Option<String>,
    /// Strain range to use, `G0..G1` (sheared runs).
    #[arg(long)]
    pub strain: Option<String>,
    /// Also use the warm-up steps flagged by the simulator (skipped by default).
    #[arg(long)]
    pub include_warmup: bool,
    /// Skip chunks that cannot be read (see `grainflow inspect --verify`), with a warning naming
    /// the steps lost, instead of failing.
    #[arg(long)]
    pub skip_damaged: bool,
}

impl SelectionArgs {
    /// The library selection these flags name.
    pub fn selection(&self) -> anyhow::Result<Selection> {
        Ok(match (&self.steps, &self.time, &self.strain) {
            (Some(s), _, _) => Selection::parse("steps", s)?,
            (_, Some(t), _) => Selection::parse("time", t)?,
            (_, _, Some(g)) => Selection::parse("strain", g)?,
            _ => Selection::All,
        })
    }
}
