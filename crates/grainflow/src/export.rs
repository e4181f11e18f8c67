//! `grainflow export REC.mcap --parquet DIR`: the recording's `steps`, `grains` and `contacts`
//! frames as Parquet, for Python polars, DuckDB or pandas.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_analysis::{AnalysisOptions, Selection};

/// Arguments of `grainflow export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Recording to export.
    pub recording: PathBuf,
    /// Directory for steps.parquet, grains.parquet and contacts.parquet.
    #[arg(long, value_name = "DIR")]
    pub parquet: PathBuf,
    /// Steps to export, `A..B` (half-open).
    #[arg(long, conflicts_with_all = ["time", "strain"])]
    pub steps: Option<String>,
    /// Time range to export, `T0..T1`.
    #[arg(long, conflicts_with = "strain")]
    pub time: Option<String>,
    /// Strain range to export, `G0..G1`.
    #[arg(long)]
    pub strain: Option<String>,
    /// Also export the warm-up steps (skipped by default, as in the analysis).
    #[arg(long)]
    pub include_warmup: bool,
}

/// Runs `grainflow export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let selection = match (&args.steps, &args.time, &args.strain) {
        (Some(s), _, _) => Selection::parse("steps", s)?,
        (_, Some(t), _) => Selection::parse("time", t)?,
        (_, _, Some(g)) => Selection::parse("strain", g)?,
        _ => Selection::All,
    };
    let opts = AnalysisOptions {
        selection,
        include_warmup: args.include_warmup,
        ..AnalysisOptions::default()
    };
    let ex = grainflow_analysis::export::export_parquet(&args.recording, &opts, &args.parquet)
        .with_context(|| format!("cannot export {}", args.recording.display()))?;
    for w in &ex.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "exported {} steps ({} grain rows, {} contact rows) to {}",
        ex.steps,
        ex.grain_rows,
        ex.contact_rows,
        ex.files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
