//! Several runs at once: the N_c normalisation across runs, the summary table, output files
//! and the human-readable summary.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use grainflow_format::PartialFile;

use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::observables::forces;
use crate::options::{AnalysisOptions, NcReference};
use crate::run::{Estimate, EstimateKind, RunResult, analyze_run};

/// Summary name of the cross-run cluster size N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)².
pub const N_C: &str = "n_c";

/// The analysis of a set of recordings.
#[derive(Debug, Clone)]
pub struct AnalysisReport {
    /// One result per input recording, in input order.
    pub runs: Vec<RunResult>,
    /// The N_c reference: (description, ⟨ℓ⟩_ref, its error).
    pub reference: Option<(String, f64, Option<f64>)>,
    /// Report-level warnings (e.g. no N_c reference).
    pub warnings: Vec<String>,
    /// The options used.
    pub options: AnalysisOptions,
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Analyses every recording (each streamed in bounded memory) and forms the cross-run
/// quantities (N_c).
pub fn analyze(paths: &[PathBuf], opts: &AnalysisOptions) -> Result<AnalysisReport> {
    opts.validate()?;
    if paths.is_empty() {
        return Err(AnalysisError::Option("no recording given".into()));
    }
    if let Some(NcReference::Recording(r)) = &opts.nc_reference
        && !r.exists()
    {
        return Err(AnalysisError::Reference(format!(
            "the reference run {} does not exist",
            r.display()
        )));
    }
    let mut runs = Vec::with_capacity(paths.len());
    for p in paths {
        runs.push(analyze_run(p, opts)?);
    }
    // Unique names for output folders.
    for k in 0..runs.len() {
        let dup = runs[..k].iter().filter(|r| r.name == runs[k].name).count();
        if dup > 0 || runs[k + 1..].iter().any(|r| r.name == runs[k].name) {
            runs[k].name = format!("{}_{}", runs[k].name, k + 1);
        }
    }
    let mut warnings = Vec::new();
    let reference = match &opts.nc_reference {
        None => {
            warnings.push(
                "no N_c reference named (--nc-reference RUN.mcap or --nc-reference-length L): n_c is left empty"
                    .to_owned(),
            );
            None
        }
        Some(NcReference::Length(l)) => Some((format!("⟨ℓ⟩_ref = {l} σ (given)"), *l, None)),
        Some(NcReference::Recording(r)) => {
            let own;
            let run = match runs.iter().find(|x| same_file(&x.path, r)) {
                Some(x) => x,
                None => {
                    own = analyze_run(r, opts)?;
                    &own
                }
            };
            let e = run.estimate(forces::MEAN_L);
            let l = e.and_then(|e| e.value).ok_or_else(|| {
                let why = run
                    .warnings
                    .iter()
                    .find(|w| w.starts_with("force correlation:"))
                    .map_or(String::new(), |w| format!(" ({w})"));
                AnalysisError::Reference(format!(
                    "the reference run {} has no force-correlation length ⟨ℓ⟩{why}",
                    r.display()
                ))
            })?;
            Some((r.display().to_string(), l, e.and_then(|e| e.error)))
        }
    };
    for run in &mut runs {
        let own = run.estimate(forces::MEAN_L).cloned();
        let (value, error) = match (&reference, own) {
            (
                Some((_, lref, eref)),
                Some(Estimate {
                    value: Some(l),
                    error,
                    ..
                }),
            ) => {
                let nc = 2.0 * (l / lref).powi(2);
                let is_ref = matches!(&opts.nc_reference, Some(NcReference::Recording(r)) if same_file(&run.path, r));
                let err = if is_ref {
                    Some(0.0)
                } else {
                    let rel_own = error.map_or(0.0, |e| 2.0 * e / l);
                    let rel_ref = eref.map_or(0.0, |e| 2.0 * e / lref);
                    Some(nc * rel_own.hypot(rel_ref))
                };
                (
                    Some(nc).filter(|v| v.is_finite()),
                    err.filter(|v| v.is_finite()),
                )
            }
            _ => (None, None),
        };
        run.estimates.push(Estimate {
            name: N_C.into(),
            unit: "grains".into(),
            description: format!(
                "cluster size N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)², 2 on the reference run, of forces resolved \
                 over {}: N_c depends on that time window (docs/observables.md)",
                if opts.forces.window > 0.0 {
                    format!("windows of W = {} strain", opts.forces.window)
                } else {
                    "one step (W = Δt)".to_owned()
                }
            ),
            value,
            error,
            kind: EstimateKind::CrossRun,
        });
    }
    Ok(AnalysisReport {
        runs,
        reference,
        warnings,
        options: opts.clone(),
    })
}

/// Scene columns of the summary, with units.
pub const SCENE_COLUMNS: &[(&str, &str, &str)] = &[
    ("run", "", "run name (file stem)"),
    ("path", "", "recording"),
    ("grain_count", "1", "N"),
    ("packing_fraction", "1", "ν"),
    ("restitution", "1", "e"),
    ("shear_rate", "1/t", "γ̇"),
    ("dt", "t", "Δt"),
    ("box_x", "σ", "L_x"),
    ("box_y", "σ", "L_y"),
    ("first_step", "1", "first analysed step"),
    ("last_step", "1", "last analysed step"),
    ("steps_analysed", "1", "number of analysed steps"),
    ("truncated", "", "recording not closed cleanly"),
    ("warnings", "", "warnings joined by ' | '"),
];

/// What the unit symbols of the summary mean (docs/units.md): printed once at the top of the
/// summary text.
pub const UNITS_LEGEND: &str = "units: σ = mean grain diameter, m = mass unit (areal density × σ²), \
     t = the scene's time unit (1/γ̇ for γ̇ = 1); so m/t² is a 2D stress, not metres per second squared";

/// The unit symbols of the summary's columns: (symbol, quantity, meaning), the last rows of
/// `columns.csv`.
pub const UNIT_SYMBOLS: [(&str, &str, &str); 3] = [
    ("σ", "length", "the number-weighted mean grain diameter"),
    (
        "m",
        "mass",
        "areal density × σ² (a grain's mass is ρ π D²/4)",
    ),
    (
        "t",
        "time",
        "the scene's time unit, in which γ̇ is given (1/γ̇ for γ̇ = 1)",
    ),
];

/// Files written by [`AnalysisReport::write`].
#[derive(Debug, Clone, Default)]
pub struct Written {
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// Writes `path` atomically ([`PartialFile`]): under its temporary name, renamed onto `path`
/// once `write` succeeded and its buffer was flushed; on error the temporary file is removed and
/// `path` is untouched.
///
/// `write` receives a buffered file: polars' Parquet writer issues one `write` call per page
/// header and buffer, 8 001 system calls for a 9 kB summary table unbuffered (`strace -c` of
/// `grainflow analyze`).
pub(crate) fn write_file(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<()>,
) -> Result<()> {
    let partial = PartialFile::new(path);
    let f = partial
        .create()
        .map_err(AnalysisError::io(partial.path()))?;
    let mut f = BufWriter::new(f);
    write(&mut f)?;
    // A flush error is data lost: report it rather than let the drop swallow it.
    f.flush().map_err(AnalysisError::io(partial.path()))?;
    drop(f);
    partial.publish().map_err(AnalysisError::io(path))
}

/// Writes a summary table as `summary.parquet`, `summary.csv` and `summary.json` in `out_dir`
/// (each atomically); the files written. Used by [`AnalysisReport::write`] and by
/// [`crate::combine::write`].
pub(crate) fn write_summary(summary: &mut DataFrame, out_dir: &Path) -> Result<Vec<PathBuf>> {
    write_table(summary, out_dir, "summary")
}

/// Writes `table` as `<stem>.parquet`, `<stem>.csv` and `<stem>.json` in `out_dir` (each
/// atomically); the files written.
pub(crate) fn write_table(
    table: &mut DataFrame,
    out_dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>> {
    let p = out_dir.join(format!("{stem}.parquet"));
    write_parquet(&p, table)?;
    let mut files = vec![p];
    let p = out_dir.join(format!("{stem}.csv"));
    write_file(&p, |f| {
        CsvWriter::new(f)
            .finish(table)
            .map_err(AnalysisError::polars(format!("writing {stem}.csv")))
    })?;
    files.push(p);
    let p = out_dir.join(format!("{stem}.json"));
    write_file(&p, |f| {
        JsonWriter::new(f)
            .with_json_format(JsonFormat::Json)
            .finish(table)
            .map_err(AnalysisError::polars(format!("writing {stem}.json")))
    })?;
    files.push(p);
    Ok(files)
}

/// The column `name` of `df` as f64 values (null where undefined), cast from any numeric type;
/// an error naming the column if it is missing or not numeric.
pub(crate) fn f64_column(df: &DataFrame, name: &str) -> Result<Vec<Option<f64>>> {
    let what = || AnalysisError::polars(format!("the column {name}"));
    let c = df
        .column(name)
        .map_err(what())?
        .cast(&DataType::Float64)
        .map_err(what())?;
    Ok(c.f64().map_err(what())?.iter().collect())
}

fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<()> {
    write_file(path, |f| {
        ParquetWriter::new(f)
            .finish(df)
            .map_err(AnalysisError::polars(format!("writing {}", path.display())))?;
        Ok(())
    })
}

/// Per-bin means of every numeric column of a time series, `bin` steps per bin.
pub fn binned(ts: &DataFrame, bin: usize) -> Result<DataFrame> {
    let n = ts.height();
    let bin = bin.max(1);
    let nb = n.div_ceil(bin);
    let mut cols = Vec::new();
    let steps: Vec<u64> = ts
        .column("step")
        .and_then(|c| c.u64())
        .map_err(AnalysisError::polars("binning"))?
        .into_no_null_iter()
        .collect();
    cols.push(Column::new(
        "step_start".into(),
        (0..nb).map(|b| steps[b * bin]).collect::<Vec<_>>(),
    ));
    cols.push(Column::new(
        "steps".into(),
        (0..nb)
            .map(|b| ((b + 1) * bin).min(n) as u64 - (b * bin) as u64)
            .collect::<Vec<_>>(),
    ));
    for c in ts.columns() {
        if c.name() == "step" {
            continue;
        }
        let Ok(v) = c.f64() else { continue };
        let vals: Vec<Option<f64>> = v.iter().collect();
        let means: Vec<Option<f64>> = vals
            .chunks(bin)
            .map(|ch| {
                let (s, k) = ch
                    .iter()
                    .flatten()
                    .fold((0.0, 0usize), |(s, k), x| (s + x, k + 1));
                (k > 0).then(|| s / k as f64)
            })
            .collect();
        cols.push(Column::new(c.name().clone(), means));
    }
    DataFrame::new(nb, cols).map_err(AnalysisError::polars("binning the time series"))
}

impl AnalysisReport {
    /// The summary table: one row per run, scene columns then `<name>` and `<name>_err` for
    /// every estimate. Undefined values are null (never NaN).
    pub fn summary(&self) -> Result<DataFrame> {
        let runs = &self.runs;
        let h = runs.len();
        let s = |f: &dyn Fn(&RunResult) -> f64| runs.iter().map(f).collect::<Vec<f64>>();
        let u = |f: &dyn Fn(&RunResult) -> u64| runs.iter().map(f).collect::<Vec<u64>>();
        let mut cols = vec![
            Column::new(
                "run".into(),
                runs.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
            ),
            Column::new(
                "path".into(),
                runs.iter()
                    .map(|r| r.path.display().to_string())
                    .collect::<Vec<_>>(),
            ),
            Column::new("grain_count".into(), u(&|r| u64::from(r.scene.grain_count))),
            Column::new("packing_fraction".into(), s(&|r| r.scene.packing_fraction)),
            Column::new("restitution".into(), s(&|r| r.scene.restitution)),
            Column::new("shear_rate".into(), s(&|r| r.scene.shear_rate)),
            Column::new("dt".into(), s(&|r| r.scene.dt)),
            Column::new("box_x".into(), s(&|r| r.scene.box_x)),
            Column::new("box_y".into(), s(&|r| r.scene.box_y)),
            Column::new("first_step".into(), u(&|r| r.first_step)),
            Column::new("last_step".into(), u(&|r| r.last_step)),
            Column::new("steps_analysed".into(), u(&|r| r.steps_analysed)),
            Column::new(
                "truncated".into(),
                runs.iter().map(|r| r.truncated).collect::<Vec<_>>(),
            ),
            Column::new(
                "warnings".into(),
                runs.iter()
                    .map(|r| {
                        r.warnings
                            .iter()
                            .chain(&self.warnings)
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(" | ")
                    })
                    .collect::<Vec<_>>(),
            ),
        ];
        if let Some(first) = runs.first() {
            for e in &first.estimates {
                let get = |f: &dyn Fn(&Estimate) -> Option<f64>| {
                    runs.iter()
                        .map(|r| r.estimate(&e.name).and_then(f))
                        .collect::<Vec<Option<f64>>>()
                };
                cols.push(Column::new(e.name.as_str().into(), get(&|x| x.value)));
                cols.push(Column::new(
                    format!("{}_err", e.name).into(),
                    get(&|x| x.error),
                ));
            }
        }
        DataFrame::new(h, cols).map_err(AnalysisError::polars("building the summary"))
    }

    /// Units and descriptions of every summary column.
    pub fn columns(&self) -> Vec<(String, String, String)> {
        let mut v: Vec<(String, String, String)> = SCENE_COLUMNS
            .iter()
            .map(|(a, b, c)| ((*a).to_owned(), (*b).to_owned(), (*c).to_owned()))
            .collect();
        if let Some(first) = self.runs.first() {
            for e in &first.estimates {
                v.push((e.name.clone(), e.unit.clone(), e.description.clone()));
                v.push((
                    format!("{}_err", e.name),
                    e.unit.clone(),
                    format!("standard error of {}", e.name),
                ));
            }
        }
        v
    }

    /// Writes the summary (`summary.parquet`, `.csv`, `.json`, `columns.csv`), per-run tables
    /// (`<run>/timeseries.parquet`, `timeseries_binned.parquet`, `force_corr.parquet`,
    /// `cluster_sizes.parquet`, `network_snapshot.parquet`) and, if enabled, the figures.
    pub fn write(&self, out_dir: &Path) -> Result<Written> {
        std::fs::create_dir_all(out_dir).map_err(AnalysisError::io(out_dir))?;
        let mut w = Written::default();
        let mut summary = self.summary()?;
        w.files.extend(write_summary(&mut summary, out_dir)?);
        let p = out_dir.join("columns.csv");
        // The columns, then what their unit symbols mean (docs/units.md), as rows named
        // `unit:SYMBOL` that match no column.
        let mut cols = self.columns();
        cols.extend(
            UNIT_SYMBOLS
                .iter()
                .map(|(a, b, c)| (format!("unit:{a}"), (*b).to_owned(), (*c).to_owned())),
        );
        let mut df = DataFrame::new(
            cols.len(),
            vec![
                Column::new(
                    "column".into(),
                    cols.iter().map(|c| c.0.clone()).collect::<Vec<_>>(),
                ),
                Column::new(
                    "unit".into(),
                    cols.iter().map(|c| c.1.clone()).collect::<Vec<_>>(),
                ),
                Column::new(
                    "description".into(),
                    cols.iter().map(|c| c.2.clone()).collect::<Vec<_>>(),
                ),
            ],
        )
        .map_err(AnalysisError::polars("building columns.csv"))?;
        write_file(&p, |f| {
            CsvWriter::new(f)
                .finish(&mut df)
                .map_err(AnalysisError::polars("writing columns.csv"))
        })?;
        w.files.push(p);
        for run in &self.runs {
            let dir = out_dir.join(&run.name);
            std::fs::create_dir_all(&dir).map_err(AnalysisError::io(&dir))?;
            let p = dir.join("timeseries.parquet");
            write_parquet(&p, &mut run.timeseries.clone())?;
            w.files.push(p);
            let bin = match self.options.bin_steps {
                0 => (run.timeseries.height() / 200).max(1),
                b => b as usize,
            };
            let p = dir.join("timeseries_binned.parquet");
            write_parquet(&p, &mut binned(&run.timeseries, bin)?)?;
            w.files.push(p);
            for (name, t) in &run.tables {
                let p = dir.join(format!("{name}.parquet"));
                write_parquet(&p, &mut t.clone())?;
                w.files.push(p);
            }
            if self.options.figures {
                w.files.extend(crate::figures::run_figures(run, &dir)?);
            }
        }
        if self.options.figures {
            w.files
                .extend(crate::figures::cross_run_figures(self, out_dir)?);
        }
        Ok(w)
    }

    /// The human-readable summary: per run, every estimate with its error and unit.
    pub fn summary_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{UNITS_LEGEND}");
        for run in &self.runs {
            let sc = &run.scene;
            let _ = writeln!(
                s,
                "{} ({}): N = {}, ν = {:.4}, e = {}, γ̇ = {}, Δt = {:e}; steps {}..={} ({} analysed{})",
                run.name,
                run.path.display(),
                sc.grain_count,
                sc.packing_fraction,
                sc.restitution,
                sc.shear_rate,
                sc.dt,
                run.first_step,
                run.last_step,
                run.steps_analysed,
                if run.truncated {
                    ", TRUNCATED recording"
                } else {
                    ""
                }
            );
            for e in &run.estimates {
                let v = match (e.value, e.error) {
                    (Some(v), Some(err)) => format!("{v:>12.5e} ± {err:.2e}"),
                    (Some(v), None) => format!("{v:>12.5e}"),
                    _ => format!("{:>12}", "—"),
                };
                let unit = if e.unit == "1" {
                    String::new()
                } else {
                    e.unit.clone()
                };
                let _ = writeln!(s, "  {:<18} {v:<28} {unit:<10} {}", e.name, e.description);
            }
            for w in &run.warnings {
                let _ = writeln!(s, "  warning: {w}");
            }
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        if let Some((what, l, _)) = &self.reference {
            let _ = writeln!(s, "N_c reference: {what}, ⟨ℓ⟩_ref = {l:.4} σ");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_that_fails_half_way_leaves_nothing_under_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("summary.csv");
        let r = write_file(&p, |f| {
            f.write_all(b"column,unit\nhalf").unwrap();
            Err(AnalysisError::io(&p)(std::io::Error::other("disk full")))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        // The same over an existing table: it is left as it was.
        std::fs::write(&p, b"old").unwrap();
        let r = write_file(&p, |_| {
            Err(AnalysisError::io(&p)(std::io::Error::other("x")))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
