//! `grainflow combine SUMMARY.parquet... --out DIR`: the cross-run table and figures of a sweep
//! from the per-run summary tables of `grainflow analyze` (the recordings are not needed), with
//! N_c computed across the runs against a reference, and the seed means of each point.

use std::path::PathBuf;

use grainflow_analysis::combine::{self, CombineReference};

/// Arguments of `grainflow combine`.
#[derive(clap::Args, Debug)]
pub struct CombineArgs {
    /// Summary tables (`summary.parquet` written by `grainflow analyze`), one or more runs each.
    #[arg(required = true)]
    pub summaries: Vec<PathBuf>,
    /// Output directory for the stacked summary (Parquet, CSV, JSON) and the figures.
    #[arg(long, short, default_value = "combined")]
    pub out: PathBuf,
    /// The run (its `run` column) whose ⟨ℓ⟩ is the reference of N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)².
    #[arg(long, value_name = "RUN", conflicts_with = "nc_reference_length")]
    pub nc_reference_run: Option<String>,
    /// Reference length ⟨ℓ⟩_ref in σ instead of a reference run.
    #[arg(long, value_name = "L")]
    pub nc_reference_length: Option<f64>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// Runs `grainflow combine`.
pub fn run(args: &CombineArgs) -> anyhow::Result<()> {
    let combine::Stacked { mut table, missing } = combine::stack(&args.summaries)?;
    // One note per set of columns lacked (a sweep's older summaries all lack the same).
    let mut groups: Vec<(&[String], Vec<&std::path::Path>)> = Vec::new();
    for (path, columns) in &missing {
        match groups.iter_mut().find(|(c, _)| *c == columns.as_slice()) {
            Some((_, paths)) => paths.push(path),
            None => groups.push((columns, vec![path])),
        }
    }
    for (columns, paths) in &groups {
        let more = match paths.len() {
            1 => String::new(),
            n => format!(" and {} more", n - 1),
        };
        errln!(
            "note: {}{more} lack the columns {} (analysed by an older grainflow): null in their \
             rows",
            paths[0].display(),
            columns.join(", ")
        );
    }
    let reference = match (&args.nc_reference_run, args.nc_reference_length) {
        (Some(r), _) => Some(CombineReference::Run(r.clone())),
        (None, Some(l)) => Some(CombineReference::Length(l)),
        (None, None) => None,
    };
    match &reference {
        Some(r) => table = combine::with_nc(table, r)?,
        None => errln!(
            "warning: no N_c reference named (--nc-reference-run RUN or --nc-reference-length L): \
             n_c is kept as the summaries have it"
        ),
    }
    let curves = if args.no_figures {
        Vec::new()
    } else {
        combine::corr_curves(&args.summaries)?
    };
    let files = combine::write(&mut table, &args.out, !args.no_figures, &curves)?;
    let points = combine::point_means(&table)?.height();
    outln!(
        "combined {} run(s) from {} summary table(s) into {points} point(s) (runs of the same \
         scene that differ only in their seed are averaged: points.parquet); wrote {} files to {}",
        table.height(),
        args.summaries.len(),
        files.len(),
        args.out.display()
    );
    Ok(())
}
