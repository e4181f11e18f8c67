//! `grainflow export REC.mcap --parquet DIR`: the recording's `steps`, `grains` and `contacts`
//! frames as Parquet, for Python polars, DuckDB or pandas.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_analysis::AnalysisOptions;

/// Arguments of `grainflow export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Recording to export.
    pub recording: PathBuf,
    /// Directory for steps.parquet, grains.parquet and contacts.parquet.
    #[arg(long, value_name = "DIR")]
    pub parquet: PathBuf,
    /// Which steps to use.
    #[command(flatten)]
    pub select: crate::selection::SelectionArgs,
}

/// Runs `grainflow export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    let selection = args.select.selection()?;
    let opts = AnalysisOptions {
        selection,
        include_warmup: args.select.include_warmup,
        skip_damaged: args.select.skip_damaged,
        ..AnalysisOptions::default()
    };
    let ex = grainflow_analysis::export::export_parquet(&args.recording, &opts, &args.parquet)
        .with_context(|| format!("cannot export {}", args.recording.display()))?;
    for w in &ex.warnings {
        errln!("warning: {w}");
    }
    outln!(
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
