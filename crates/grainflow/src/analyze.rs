//! `grainflow analyze REC.mcap... --out DIR`: the offline analysis (grainflow-analysis) of one
//! or several recordings: summary table (Parquet, CSV, JSON), time series, C(ℓ), clusters and
//! figures.

use std::path::PathBuf;

use anyhow::Context as _;
use grainflow_analysis::observables::forces::ForceOptions;
use grainflow_analysis::observables::networks::NetworkOptions;
use grainflow_analysis::observables::vcorr::VcorrOptions;
use grainflow_analysis::{AnalysisOptions, NcReference};

/// Arguments of `grainflow analyze`.
#[derive(clap::Args, Debug)]
pub struct AnalyzeArgs {
    /// Recordings to analyse (MCAP files written by `grainflow simulate`).
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Output directory for tables and figures.
    #[arg(long, short, default_value = "analysis")]
    pub out: PathBuf,
    /// Which steps to use.
    #[command(flatten)]
    pub select: crate::selection::SelectionArgs,
    /// Reference run for N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)² (the paper uses e = 0.92 at the lowest density).
    #[arg(long, value_name = "REC.mcap", conflicts_with = "nc_reference_length")]
    pub nc_reference: Option<PathBuf>,
    /// Reference length ⟨ℓ⟩_ref in σ instead of a reference run.
    #[arg(long, value_name = "L")]
    pub nc_reference_length: Option<f64>,
    /// Radius of the velocity-correlation disk, in σ.
    #[arg(long, default_value_t = VcorrOptions::default().radius)]
    pub vcorr_radius: f64,
    /// Compute the velocity correlation every N steps.
    #[arg(long, default_value_t = VcorrOptions::default().stride)]
    pub vcorr_stride: u64,
    /// Bin width of C(ℓ), in σ.
    #[arg(long, default_value_t = ForceOptions::default().corr_bin)]
    pub corr_bin: f64,
    /// Compute C(ℓ) every N steps (O(N²) per sampled step); with --force-window, for every
    /// window that ends at least N steps after the last sampled one.
    #[arg(long, default_value_t = ForceOptions::default().stride)]
    pub force_corr_stride: u64,
    /// C(ℓ) of forces averaged over windows of this strain (time units without shear) instead
    /// of each step's own forces (0, the paper's); see docs/observables.md.
    #[arg(long, default_value_t = ForceOptions::default().window)]
    pub force_window: f64,
    /// Largest ℓ of C(ℓ), in σ (at most half the smaller box side).
    #[arg(long, default_value_t = ForceOptions::default().corr_range)]
    pub corr_range: f64,
    /// Contact-network window (paper Fig. 2) in strain (time units without shear); 0 = one
    /// step.
    #[arg(long, default_value_t = NetworkOptions::default().window)]
    pub network_window: f64,
    /// Separation (σ) that ends a collision episode: the events behind ω, χ, p^kt, Σ^bc, the
    /// velocity-correlation exclusion and the networks.
    #[arg(long, default_value_t = grainflow_analysis::options::EPISODE_THRESHOLD_DEFAULT)]
    pub episode_threshold: f64,
    /// Jackknife blocks for the errors of derived quantities.
    #[arg(long, default_value_t = AnalysisOptions::default().jackknife_blocks)]
    pub jackknife_blocks: usize,
    /// Steps per bin of the binned time series (0 = about 200 bins).
    #[arg(long, default_value_t = AnalysisOptions::default().bin_steps)]
    pub bin_steps: u64,
    /// Do not draw PNG figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Print the summary table as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Run only these observables (comma-separated: stress, temperature, collisions, vcorr,
    /// forces, networks; default all). Derived quantities whose inputs are not computed are
    /// left empty.
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub observables: Vec<String>,
    /// Print on stderr where each run's wall time went: decoding, each observable, the
    /// statistics (to find what a re-analysis costs and which observable to leave out).
    #[arg(long)]
    pub timings: bool,
}

impl AnalyzeArgs {
    /// The library options these arguments select.
    pub fn options(&self) -> anyhow::Result<AnalysisOptions> {
        let selection = self.select.selection()?;
        let nc_reference = match (&self.nc_reference, self.nc_reference_length) {
            (Some(p), _) => Some(NcReference::Recording(p.clone())),
            (None, Some(l)) => Some(NcReference::Length(l)),
            (None, None) => None,
        };
        let opts = AnalysisOptions {
            selection,
            include_warmup: self.select.include_warmup,
            skip_damaged: self.select.skip_damaged,
            vcorr: VcorrOptions {
                radius: self.vcorr_radius,
                stride: self.vcorr_stride,
            },
            forces: ForceOptions {
                corr_bin: self.corr_bin,
                stride: self.force_corr_stride,
                window: self.force_window,
                corr_range: self.corr_range,
            },
            networks: NetworkOptions {
                window: self.network_window,
            },
            episode_threshold: self.episode_threshold,
            nc_reference,
            jackknife_blocks: self.jackknife_blocks,
            bin_steps: self.bin_steps,
            window: 0,
            figures: !self.no_figures,
            observables: self.observables.clone(),
        };
        opts.validate()?;
        Ok(opts)
    }
}

/// Runs `grainflow analyze`.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let opts = args.options()?;
    let report = grainflow_analysis::analyze(&args.recordings, &opts).context("analysis failed")?;
    // Warnings also go to stderr, so that they are seen with --json too.
    for run in &report.runs {
        for w in &run.warnings {
            errln!("warning: {}: {w}", run.name);
        }
    }
    for w in &report.warnings {
        errln!("warning: {w}");
    }
    if args.timings {
        for run in &report.runs {
            print_timings(run);
        }
    }
    let written = report
        .write(&args.out)
        .with_context(|| format!("cannot write the results to {}", args.out.display()))?;
    if args.json {
        let summary = args.out.join("summary.json");
        let text = std::fs::read_to_string(&summary)
            .with_context(|| format!("cannot read back {}", summary.display()))?;
        outln!("{text}");
    } else {
        out!("{}", report.summary_text());
        outln!(
            "wrote {} files to {} (summary.parquet/.csv/.json, columns.csv with units, per-run tables and figures)",
            written.files.len(),
            args.out.display()
        );
    }
    Ok(())
}

/// The `--timings` lines of one run: wall seconds per stage, and per step.
fn print_timings(run: &grainflow_analysis::RunResult) {
    let grainflow_analysis::Timings {
        decode,
        wait,
        pipeline,
        observables,
        statistics,
    } = &run.timings;
    let steps = run.steps_analysed.max(1) as f64;
    let line = |what: &str, s: f64| {
        errln!(
            "timings: {}: {what:<24} {s:>9.4} s  {:>9.2} µs/step",
            run.name,
            1e6 * s / steps
        );
    };
    line("total", run.seconds);
    line("decode (∥ observables)", *decode);
    line("first chunk (waited)", *wait);
    line("pipeline", *pipeline);
    for (name, s) in observables {
        line(name, *s);
    }
    line("statistics and tables", *statistics);
}
