//! `grainflow run [SCENE.toml]`: the main job. Simulates the scene (the embedded default if
//! none is given) into a recording, analyses the recording, prints the summary table with
//! units and says where the recording, the tables and the figures are.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_analysis::AnalysisOptions;

use crate::simulate::{self, SimulateArgs};

/// Arguments of `grainflow run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML); without it the embedded default scene runs.
    pub scene: Option<PathBuf>,
    /// Directory for the recording (`<scene>.mcap`) and the analysis (`analysis/`).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// No progress display on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Replace an existing recording `<out>/<scene>.mcap` (refused without it).
    #[arg(long)]
    pub overwrite: bool,
    /// Start even if the recording's estimated size exceeds the free space.
    #[arg(long)]
    pub force: bool,
    /// Override a field of the scene, `KEY=VALUE` (as `simulate --set`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Solver threads (as `simulate --threads`): the same recording whatever the count.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub threads: u32,
}

/// Runs `grainflow run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let name = args.scene.as_ref().and_then(|p| p.file_stem()).map_or_else(
        || "default".to_owned(),
        |s| s.to_string_lossy().into_owned(),
    );
    let recording = args.out.join(format!("{name}.mcap"));
    outln!("== simulate");
    simulate::run(&SimulateArgs {
        scene: args.scene.clone(),
        out: Some(recording.clone()),
        quiet: args.quiet,
        resume: None,
        overwrite: args.overwrite,
        force: args.force,
        skip_damaged: false,
        sets: args.sets.clone(),
        threads: args.threads,
    })?;
    outln!("\n== analyse");
    let analysis = args.out.join("analysis");
    let report = grainflow_analysis::analyze(
        std::slice::from_ref(&recording),
        &AnalysisOptions::default(),
    )
    .with_context(|| format!("analysing {}", recording.display()))?;
    let written = report
        .write(&analysis)
        .with_context(|| format!("cannot write the results to {}", analysis.display()))?;
    out!("{}", report.summary_text());
    outln!("\n== outputs");
    outln!(
        "recording  {}  (inspect: grainflow inspect {0}; watch: grainflow replay {0})",
        recording.display()
    );
    outln!(
        "tables     {}  (summary.parquet/.csv/.json, per-run time series and C(ℓ))",
        analysis.display()
    );
    let figures: Vec<String> = written
        .files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| f.display().to_string())
        .collect();
    outln!(
        "figures    {}",
        if figures.is_empty() {
            "none".to_owned()
        } else {
            figures.join(", ")
        }
    );
    outln!("units      docs/units.md and docs/observables.md");
    Ok(())
}
