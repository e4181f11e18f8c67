//! Cross-run tables and figures from per-run summary tables, without the recordings: the last
//! step of a sweep (`grainflow combine`), where each run was analysed on its own and only its
//! `summary.parquet` is kept.
//!
//! The summaries are stacked into one table (they must have the same columns, i.e. come from
//! the same grainflow version and options), N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)² is computed across them
//! against a reference run or length (Eq. 7 and the text of Fig. 5; per-run analyses cannot,
//! having no reference), and Figs. 1, 3, 4 and 5 are drawn from the table.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::figures::{self, RunPoint};
use crate::observables::forces::MEAN_L;
use crate::report::{N_C, f64_column, write_summary};

/// The reference of the cross-run N_c.
#[derive(Debug, Clone, PartialEq)]
pub enum CombineReference {
    /// The run of this name (the summaries' `run` column).
    Run(String),
    /// A length ⟨ℓ⟩_ref in σ.
    Length(f64),
}

/// Reads and stacks summary tables (`summary.parquet` of `grainflow analyze`), in order.
pub fn stack(paths: &[PathBuf]) -> Result<DataFrame> {
    let Some(first) = paths.first() else {
        return Err(AnalysisError::Option("no summary table given".into()));
    };
    let read = |p: &Path| -> Result<DataFrame> {
        let f = std::fs::File::open(p).map_err(AnalysisError::io(p))?;
        ParquetReader::new(f)
            .finish()
            .map_err(AnalysisError::polars(format!("reading {}", p.display())))
    };
    let mut all = read(first)?;
    for p in &paths[1..] {
        let df = read(p)?;
        if df.get_column_names() != all.get_column_names() {
            return Err(AnalysisError::Option(format!(
                "{} has other columns than {} (summaries of different grainflow versions or \
                 options cannot be combined; re-analyse them with the same command)",
                p.display(),
                first.display()
            )));
        }
        all.vstack_mut(&df)
            .map_err(AnalysisError::polars(format!("stacking {}", p.display())))?;
    }
    all.rechunk_mut();
    Ok(all)
}

/// Recomputes `n_c` and `n_c_err` of a stacked summary against `reference`: N_c = 2
/// (⟨ℓ⟩/⟨ℓ⟩_ref)², its error from those of both lengths (the reference run's own N_c is exactly
/// 2, error 0). Rows without ⟨ℓ⟩ get null.
pub fn with_nc(mut df: DataFrame, reference: &CombineReference) -> Result<DataFrame> {
    let l = f64_column(&df, MEAN_L)?;
    let le = f64_column(&df, &format!("{MEAN_L}_err"))?;
    let (lref, eref, ref_row) = match reference {
        CombineReference::Length(v) => (*v, None, None),
        CombineReference::Run(name) => {
            let runs = df
                .column("run")
                .map_err(AnalysisError::polars("the summary column run"))?
                .str()
                .map_err(AnalysisError::polars("the summary column run"))?
                .clone();
            let row = runs
                .iter()
                .position(|r| r == Some(name.as_str()))
                .ok_or_else(|| {
                    AnalysisError::Reference(format!("no run named {name:?} in the summaries"))
                })?;
            let v = l[row].ok_or_else(|| {
                AnalysisError::Reference(format!(
                    "the reference run {name} has no force-correlation length ⟨ℓ⟩ (its \
                     summary's warnings say why)"
                ))
            })?;
            (v, le[row], Some(row))
        }
    };
    if !(lref.is_finite() && lref > 0.0) {
        return Err(AnalysisError::Reference(format!(
            "the reference length must be > 0, got {lref}"
        )));
    }
    let (mut nc, mut nc_err) = (Vec::with_capacity(l.len()), Vec::with_capacity(l.len()));
    for (k, (l, e)) in l.iter().zip(&le).enumerate() {
        let Some(l) = *l else {
            nc.push(None);
            nc_err.push(None);
            continue;
        };
        let v = 2.0 * (l / lref).powi(2);
        let err = if Some(k) == ref_row {
            0.0
        } else {
            let rel = e.map_or(0.0, |e| 2.0 * e / l);
            let rel_ref = eref.map_or(0.0, |e| 2.0 * e / lref);
            v * rel.hypot(rel_ref)
        };
        nc.push(Some(v).filter(|v| v.is_finite()));
        nc_err.push(Some(err).filter(|e| e.is_finite()));
    }
    for (name, values) in [(N_C.to_owned(), nc), (format!("{N_C}_err"), nc_err)] {
        df.with_column(Column::new(name.as_str().into(), values))
            .map_err(AnalysisError::polars(format!("setting {name}")))?;
    }
    Ok(df)
}

/// The rows of a summary as [`RunPoint`]s for the figures: every `<name>` column that has a
/// `<name>_err` partner is a value with its error.
pub fn points(df: &DataFrame) -> Result<Vec<RunPoint>> {
    let nu = f64_column(df, "packing_fraction")?;
    let e = f64_column(df, "restitution")?;
    let mut runs: Vec<RunPoint> = nu
        .iter()
        .zip(&e)
        .map(|(nu, e)| RunPoint {
            packing_fraction: nu.unwrap_or(f64::NAN),
            restitution: e.unwrap_or(f64::NAN),
            values: Default::default(),
        })
        .collect();
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(ToString::to_string)
        .collect();
    for name in &names {
        let err_name = format!("{name}_err");
        if !names.contains(&err_name) {
            continue;
        }
        let (v, err) = (f64_column(df, name)?, f64_column(df, &err_name)?);
        for (r, (v, err)) in runs.iter_mut().zip(v.into_iter().zip(err)) {
            r.values.insert(name.clone(), (v, err));
        }
    }
    Ok(runs)
}

/// Writes the stacked summary as `summary.parquet`, `.csv` and `.json` (atomically) into
/// `out_dir` and, with `figures`, the cross-run figures; returns the files written.
pub fn write(df: &mut DataFrame, out_dir: &Path, figures: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).map_err(AnalysisError::io(out_dir))?;
    let mut files = write_summary(df, out_dir)?;
    if figures {
        files.extend(figures::figures_of_points(&points(df)?, out_dir)?);
    }
    Ok(files)
}
