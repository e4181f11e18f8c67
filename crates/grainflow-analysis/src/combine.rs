//! Cross-run tables and figures from per-run summary tables, without the recordings: the last
//! step of a sweep (`grainflow combine`), where each run was analysed on its own and only its
//! `summary.parquet` is kept.
//!
//! The summaries are stacked into one table (a summary of an older grainflow, which lacks
//! observables added since, gets nulls in their columns: [`stack`]), N_c = 2 (⟨ℓ⟩/⟨ℓ⟩_ref)²
//! is computed across them against a reference run or length (Eq. 7 and the text of Fig. 5;
//! per-run analyses cannot, having no reference), runs of the same scene that differ only in their seed are averaged
//! into one point ([`point_means`]), and Figs. 1, 3, 4 and 5 are drawn from the points.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::figures::{self, CorrCurve, RunPoint};
use crate::observables::forces::MEAN_L;
use crate::report::{N_C, SCENE_COLUMNS, f64_column, write_summary, write_table};

/// The reference of the cross-run N_c.
#[derive(Debug, Clone, PartialEq)]
pub enum CombineReference {
    /// The run of this name (the summaries' `run` column).
    Run(String),
    /// A length ⟨ℓ⟩_ref in σ.
    Length(f64),
}

/// A Parquet table; errors name the file.
fn read_parquet(p: &Path) -> Result<DataFrame> {
    let f = std::fs::File::open(p).map_err(AnalysisError::io(p))?;
    ParquetReader::new(f)
        .finish()
        .map_err(AnalysisError::polars(format!("reading {}", p.display())))
}

/// The `run` column of a summary (the runs' names).
fn run_names(df: &DataFrame) -> Result<Vec<Option<String>>> {
    let what = || AnalysisError::polars("the summary column run");
    Ok(df
        .column("run")
        .map_err(what())?
        .str()
        .map_err(what())?
        .iter()
        .map(|s| s.map(str::to_owned))
        .collect())
}

/// Summary tables stacked into one, and what some of them lacked.
#[derive(Debug)]
pub struct Stacked {
    /// Every run of every summary, in order, with every column any of them has.
    pub table: DataFrame,
    /// The summaries that lack some of the table's columns, with those columns (null in
    /// their rows): summaries analysed by an older grainflow, which had fewer observables.
    pub missing: Vec<(PathBuf, Vec<String>)>,
}

/// Reads and stacks summary tables (`summary.parquet` of `grainflow analyze`), in order.
///
/// A newer grainflow adds observables, so the summaries of one sweep analysed at different
/// times may differ by whole columns: the stack holds the union, in the order of the summary
/// with the most columns (then any column it lacks, in order of appearance), each null in the
/// rows of a summary without it, and [`Stacked::missing`] names them. A column that two
/// summaries hold with different types is an error. Same-named columns are taken to mean the
/// same (the summaries do not record the analysis's version or options).
pub fn stack(paths: &[PathBuf]) -> Result<Stacked> {
    if paths.is_empty() {
        return Err(AnalysisError::Option("no summary table given".into()));
    }
    let tables = paths
        .iter()
        .map(|p| read_parquet(p))
        .collect::<Result<Vec<_>>>()?;
    // Every summary of every version has the scene columns; a table without them is another
    // table (e.g. `grainflow export`'s steps), not an older summary.
    for (df, p) in tables.iter().zip(paths) {
        if let Some((c, _, _)) = SCENE_COLUMNS.iter().find(|(c, _, _)| df.column(c).is_err()) {
            return Err(AnalysisError::Option(format!(
                "{} is not a summary table of `grainflow analyze`: it has no column {c}",
                p.display()
            )));
        }
    }
    // The union of the columns, with each one's type and the first summary that holds it.
    let widest = (0..tables.len())
        .max_by_key(|&k| (tables[k].width(), std::cmp::Reverse(k)))
        .expect("at least one summary");
    let mut union: Vec<(PlSmallStr, DataType, usize)> = Vec::new();
    for k in std::iter::once(widest).chain(0..tables.len()) {
        for c in tables[k].columns() {
            match union.iter().find(|(n, _, _)| n == c.name()) {
                None => union.push((c.name().clone(), c.dtype().clone(), k)),
                Some((n, t, first)) if t != c.dtype() => {
                    return Err(AnalysisError::Option(format!(
                        "column {n} is {} in {} but {t} in {} (summaries of different grainflow \
                         versions; re-analyse them with the same command)",
                        c.dtype(),
                        paths[k].display(),
                        paths[*first].display()
                    )));
                }
                Some(_) => {}
            }
        }
    }
    let names: Vec<PlSmallStr> = union.iter().map(|(n, _, _)| n.clone()).collect();
    let mut missing = Vec::new();
    let mut all: Option<DataFrame> = None;
    for (mut df, p) in tables.into_iter().zip(paths) {
        let mut lacks = Vec::new();
        for (name, dtype, _) in &union {
            if df.column(name).is_err() {
                let rows = df.height();
                df.with_column(Column::full_null(name.clone(), rows, dtype))
                    .map_err(AnalysisError::polars(format!("widening {}", p.display())))?;
                lacks.push(name.to_string());
            }
        }
        if !lacks.is_empty() {
            missing.push((p.clone(), lacks));
        }
        let df = df
            .select(names.iter().cloned())
            .map_err(AnalysisError::polars(format!("ordering {}", p.display())))?;
        match &mut all {
            None => all = Some(df),
            Some(all) => {
                all.vstack_mut(&df)
                    .map_err(AnalysisError::polars(format!("stacking {}", p.display())))?;
            }
        }
    }
    let mut table = all.expect("at least one summary");
    table.rechunk_mut();
    Ok(Stacked { table, missing })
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
            let row = run_names(&df)?
                .iter()
                .position(|r| r.as_deref() == Some(name.as_str()))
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

/// The columns that make runs the same point of a study: runs equal in all of them differ only
/// in their seed (the initial packing), i.e. are replicas.
pub const POINT_KEYS: [&str; 5] = [
    "grain_count",
    "packing_fraction",
    "restitution",
    "shear_rate",
    "dt",
];

/// One row per point (runs equal in every [`POINT_KEYS`] column, in order of first
/// appearance): the key columns, `runs` (how many runs the point has), `run` (their names,
/// space-separated) and, for every value column with an `_err` partner, the mean over the runs
/// that have a value and its error: the larger of the runs' standard deviation / √k and their
/// own errors combined, √(Σ err²/k) / √k. The first guards against slow fluctuations that one
/// run's blocking misses (its error bar is a lower bound then), the second against a lucky
/// small spread of few replicas. A point of one run keeps that run's value and error.
pub fn point_means(df: &DataFrame) -> Result<DataFrame> {
    let keys: Vec<Vec<Option<f64>>> = POINT_KEYS
        .iter()
        .map(|k| f64_column(df, k))
        .collect::<Result<_>>()?;
    let names = run_names(df)?;
    let key_of = |row: usize| -> Vec<u64> {
        keys.iter()
            .map(|c| c[row].map_or(u64::MAX, f64::to_bits))
            .collect()
    };
    // Groups in order of first appearance.
    let mut groups: Vec<(Vec<u64>, Vec<usize>)> = Vec::new();
    for row in 0..df.height() {
        let k = key_of(row);
        match groups.iter_mut().find(|g| g.0 == k) {
            Some(g) => g.1.push(row),
            None => groups.push((k, vec![row])),
        }
    }
    let mut columns: Vec<Column> = Vec::new();
    for (name, col) in POINT_KEYS.iter().zip(&keys) {
        let v: Vec<Option<f64>> = groups.iter().map(|g| col[g.1[0]]).collect();
        columns.push(Column::new((*name).into(), v));
    }
    let runs: Vec<u32> = groups.iter().map(|g| g.1.len() as u32).collect();
    columns.push(Column::new("runs".into(), runs));
    let run_names: Vec<String> = groups
        .iter()
        .map(|g| {
            g.1.iter()
                .map(|&r| names[r].as_deref().unwrap_or("?"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    columns.push(Column::new("run".into(), run_names));
    let all: Vec<String> = df
        .get_column_names()
        .iter()
        .map(ToString::to_string)
        .collect();
    for name in &all {
        let err_name = format!("{name}_err");
        if !all.contains(&err_name) || POINT_KEYS.contains(&name.as_str()) {
            continue;
        }
        let (v, e) = (f64_column(df, name)?, f64_column(df, &err_name)?);
        let (mut mean, mut error) = (Vec::new(), Vec::new());
        for g in &groups {
            let vals: Vec<(f64, Option<f64>)> =
                g.1.iter()
                    .filter_map(|&r| v[r].filter(|x| x.is_finite()).map(|x| (x, e[r])))
                    .collect();
            let (m, err) = replica_mean(&vals);
            mean.push(m);
            error.push(err);
        }
        columns.push(Column::new(name.as_str().into(), mean));
        columns.push(Column::new(err_name.as_str().into(), error));
    }
    DataFrame::new(groups.len(), columns).map_err(AnalysisError::polars("building the point table"))
}

/// Mean and error of replicas (value, own error) of one point: the larger of their standard
/// deviation / √k and their own errors combined, √(Σ err²/k) / √k (see [`point_means`]);
/// (None, None) without a value. The error is None when a single run has none. The rule of the
/// point tables, and of `grainflow bench accuracy`.
pub fn replica_mean(vals: &[(f64, Option<f64>)]) -> (Option<f64>, Option<f64>) {
    let k = vals.len();
    if k == 0 {
        return (None, None);
    }
    if k == 1 {
        return (Some(vals[0].0), vals[0].1);
    }
    let kf = k as f64;
    let mean = vals.iter().map(|v| v.0).sum::<f64>() / kf;
    let sd = (vals.iter().map(|v| (v.0 - mean).powi(2)).sum::<f64>() / (kf - 1.0)).sqrt();
    let own = (vals.iter().map(|v| v.1.unwrap_or(0.0).powi(2)).sum::<f64>() / kf).sqrt();
    (Some(mean), Some(sd.max(own) / kf.sqrt()))
}

/// The force correlations C(ℓ) of the runs of `summaries`, from the per-run table
/// `<run>/force_corr.parquet` that `grainflow analyze` writes beside each `summary.parquet`;
/// runs without one are left out (the figure that uses them says what it shows).
pub fn corr_curves(summaries: &[PathBuf]) -> Result<Vec<CorrCurve>> {
    let mut out = Vec::new();
    for p in summaries {
        let df = read_parquet(p)?;
        let nu = f64_column(&df, "packing_fraction")?;
        let e = f64_column(&df, "restitution")?;
        let dir = p.parent().unwrap_or(Path::new("."));
        for (k, run) in run_names(&df)?.iter().enumerate() {
            let (Some(run), Some(nu), Some(e)) = (run, nu[k], e[k]) else {
                continue;
            };
            let table = dir.join(run).join("force_corr.parquet");
            if !table.exists() {
                continue;
            }
            out.push(CorrCurve::of_table(nu, e, &read_parquet(&table)?)?);
        }
    }
    Ok(out)
}

/// Writes the stacked summary as `summary.parquet`, `.csv` and `.json` (atomically) into
/// `out_dir`, the seed means of its points ([`point_means`]) as `points.parquet`, `.csv` and
/// `.json`, and, with `figures`, the cross-run figures drawn from the points and the inset of
/// Fig. 5 from `curves` ([`corr_curves`]); returns the files written.
pub fn write(
    df: &mut DataFrame,
    out_dir: &Path,
    figures: bool,
    curves: &[CorrCurve],
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).map_err(AnalysisError::io(out_dir))?;
    let mut files = write_summary(df, out_dir)?;
    let mut means = point_means(df)?;
    files.extend(write_table(&mut means, out_dir, "points")?);
    if figures {
        files.extend(figures::figures_of_points(&points(&means)?, out_dir)?);
        files.extend(figures::fig5_corr(curves, out_dir)?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> DataFrame {
        let f = |v: &[Option<f64>]| v.to_vec();
        df!(
            "run" => ["a_s1", "b_s1", "a_s2", "a_s3"],
            "grain_count" => [100u64, 100, 100, 100],
            "packing_fraction" => [0.8, 0.7, 0.8, 0.8],
            "restitution" => [0.5, 0.5, 0.5, 0.5],
            "shear_rate" => [1.0, 1.0, 1.0, 1.0],
            "dt" => [1e-3, 1e-3, 1e-3, 1e-3],
            "p_s" => f(&[Some(1.0), Some(10.0), Some(3.0), Some(2.0)]),
            "p_s_err" => f(&[Some(0.1), Some(0.5), Some(0.1), Some(0.1)]),
            "n_c" => f(&[Some(4.0), None, None, Some(6.0)]),
            "n_c_err" => f(&[Some(3.0), None, None, Some(3.0)]),
            "steps_analysed" => [10u64, 10, 10, 10],
        )
        .unwrap()
    }

    #[test]
    fn replicas_become_one_point_with_the_larger_error() {
        let m = point_means(&table()).unwrap();
        assert_eq!(m.height(), 2, "ν = 0.8 (three seeds) and ν = 0.7");
        let col = |n: &str| f64_column(&m, n).unwrap();
        assert_eq!(col("packing_fraction"), [Some(0.8), Some(0.7)]);
        assert_eq!(
            m.column("runs").unwrap().u32().unwrap().get(0),
            Some(3),
            "three replicas"
        );
        assert_eq!(
            m.column("run").unwrap().str().unwrap().get(0),
            Some("a_s1 a_s2 a_s3")
        );
        // Mean 2, spread 1 (sd of 1, 3, 2) beats the own errors 0.1: error 1/√3.
        assert_eq!(col("p_s")[0], Some(2.0));
        assert!((col("p_s_err")[0].unwrap() - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        // A point of one run keeps its value and error.
        assert_eq!((col("p_s")[1], col("p_s_err")[1]), (Some(10.0), Some(0.5)));
        // Nulls are left out: n_c from two runs, whose own errors (3) beat their spread (√2).
        assert_eq!(col("n_c")[0], Some(5.0));
        assert!((col("n_c_err")[0].unwrap() - 3.0 / 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(col("n_c")[1], None);
        // Columns without an error partner are not averaged.
        assert!(m.column("steps_analysed").is_err());
    }

    /// Writes `df`, with the scene columns of a summary of run `run` in front, as a summary
    /// table in `dir` under `name`.
    fn summary(dir: &Path, name: &str, run: &str, df: &DataFrame) -> PathBuf {
        let mut df = df!(
            "run" => [run],
            "path" => [format!("{run}.mcap")],
            "grain_count" => [100u64],
            "packing_fraction" => [0.8],
            "restitution" => [0.5],
            "shear_rate" => [1.0],
            "dt" => [1e-3],
            "box_x" => [10.0],
            "box_y" => [10.0],
            "first_step" => [0u64],
            "last_step" => [10u64],
            "steps_analysed" => [10u64],
            "truncated" => [false],
            "warnings" => [""],
        )
        .unwrap()
        .hstack(df.columns())
        .unwrap();
        let p = dir.join(name);
        let f = std::fs::File::create(&p).unwrap();
        ParquetWriter::new(f).finish(&mut df).unwrap();
        p
    }

    #[test]
    fn an_older_summary_gets_nulls_in_the_columns_added_since() {
        let dir = tempfile::tempdir().unwrap();
        let old = summary(
            dir.path(),
            "old.parquet",
            "a",
            &df!("p_s" => [1.0]).unwrap(),
        );
        let new = summary(
            dir.path(),
            "new.parquet",
            "b",
            &df!("dv2" => [4.0], "p_s" => [2.0]).unwrap(),
        );
        let s = stack(&[old.clone(), new]).unwrap();
        // The widest summary's order; the older row is null in the newer column.
        let names: Vec<&str> = s
            .table
            .get_column_names()
            .iter()
            .map(|n| n.as_str())
            .collect();
        assert_eq!(names[SCENE_COLUMNS.len()..], ["dv2", "p_s"]);
        assert_eq!(f64_column(&s.table, "p_s").unwrap(), [Some(1.0), Some(2.0)]);
        assert_eq!(f64_column(&s.table, "dv2").unwrap(), [None, Some(4.0)]);
        assert_eq!(s.missing, [(old, vec!["dv2".to_owned()])]);
    }

    #[test]
    fn summaries_disagreeing_on_a_columns_type_are_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let a = summary(dir.path(), "a.parquet", "a", &df!("p_s" => [1.0]).unwrap());
        let b = summary(dir.path(), "b.parquet", "b", &df!("p_s" => ["x"]).unwrap());
        let e = stack(&[a, b]).unwrap_err().to_string();
        assert!(e.contains("column p_s") && e.contains("b.parquet"), "{e}");
    }

    #[test]
    fn a_table_without_the_scene_columns_is_not_taken_for_an_older_summary() {
        let dir = tempfile::tempdir().unwrap();
        let a = summary(dir.path(), "a.parquet", "a", &df!("p_s" => [1.0]).unwrap());
        let steps = dir.path().join("steps.parquet");
        let mut df = df!("step" => [0u64, 1], "p_s" => [1.0, 2.0]).unwrap();
        ParquetWriter::new(std::fs::File::create(&steps).unwrap())
            .finish(&mut df)
            .unwrap();
        let e = stack(&[a, steps]).unwrap_err().to_string();
        assert!(
            e.contains("steps.parquet") && e.contains("not a summary table") && e.contains("run"),
            "{e}"
        );
    }
}
