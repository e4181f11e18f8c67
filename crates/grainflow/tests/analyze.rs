//! `grainflow analyze` and `grainflow export` end to end: the binary on synthetic recordings
//! with known content (isolated binary collisions, `grainflow_analysis::synthetic`), clean,
//! truncated and broken inputs. Every failure must be a clear message and exit code 1, never a
//! panic; a truncated recording is analysed up to its cut with a warning.

mod common;

use common::grainflow;

use std::path::{Path, PathBuf};
use std::process::Output;

use grainflow_analysis::polars::prelude::*;
use grainflow_analysis::synthetic;
use grainflow_format::{WriterOptions, proto};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A failed command: exit code 1, an `error:` line mentioning every `needles`, no panic.
fn assert_clean_failure(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "stdout {} stderr {err}",
        stdout(o)
    );
    assert!(err.starts_with("error:"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

/// 60 steps (10 of warm-up) of 150 grains in isolated pairs `separation` to `separation` +
/// 0.26 apart (three bins of C(ℓ)), in chunks of 7 steps.
fn recording(dir: &Path, name: &str, e: f64, separation: f64) -> PathBuf {
    let path = dir.join(name);
    let h = synthetic::header(vec![1.0; 150], 20.0, 20.0, e, 1.0, 1e-3, 60, 10);
    let steps: Vec<proto::Step> =
        synthetic::binary_pair_steps(&h, 60, separation, 0.26, 5).collect();
    let opts = WriterOptions {
        flush_every_steps: 7,
        ..WriterOptions::default()
    };
    synthetic::write(&path, &h, steps, opts).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn parquet(path: &Path) -> DataFrame {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetReader::new(f).finish().unwrap()
}

fn names(df: &DataFrame) -> Vec<String> {
    df.get_column_names()
        .iter()
        .map(|c| c.as_str().to_owned())
        .collect()
}

/// The summary columns documented in docs/analysis.md ("Outputs"), each with `_err` for the
/// estimates.
const SCENE: &[&str] = &[
    "run",
    "path",
    "grain_count",
    "packing_fraction",
    "restitution",
    "shear_rate",
    "dt",
    "box_x",
    "box_y",
    "first_step",
    "last_step",
    "steps_analysed",
    "truncated",
    "warnings",
];
const ESTIMATES: &[&str] = &[
    "p_s",
    "s_s",
    "p_bc",
    "s_bc",
    "p_k",
    "s_k",
    "stress_check",
    "dv2",
    "p_star",
    "dvx2_mean_flow",
    "dv2_thermal",
    "mean_flow_cos",
    "mean_flow_sin",
    "contacts",
    "z",
    "new_contacts",
    "omega",
    "dv1dv2",
    "f2",
    "force_bearing",
    "clusters",
    "cluster_mean",
    "cluster_mean_w",
    "cluster_max",
    "cluster_fraction",
    "mean_l",
    "p_s_over_p_bc",
    "s_s_over_s_bc",
    "chi",
    "p_kt",
    "p_s_over_p_star",
    "p_bc_over_p_star",
    "p_kt_over_p_star",
    "p_kt_over_p_bc",
    "vcorr",
    "p_total",
    "n_c",
];

#[test]
fn analyze_writes_the_documented_tables_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let reference = recording(dir.path(), "ref.mcap", 0.92, 1.02);
    let other = recording(dir.path(), "wide.mcap", 0.5, 1.52);
    let out = dir.path().join("out");
    let o = grainflow(&[
        "analyze",
        s(&reference),
        s(&other),
        "--out",
        s(&out),
        "--nc-reference",
        s(&reference),
        "--force-corr-stride",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("n_c") && text.contains("wrote"), "{text}");

    let summary = parquet(&out.join("summary.parquet"));
    assert_eq!(summary.height(), 2);
    let cols = names(&summary);
    for c in SCENE {
        assert!(cols.iter().any(|x| x == c), "summary lacks {c}: {cols:?}");
    }
    for c in ESTIMATES {
        for name in [(*c).to_owned(), format!("{c}_err")] {
            assert!(cols.contains(&name), "summary lacks {name}");
        }
    }
    // The same columns in CSV and JSON; units of every column in columns.csv.
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header, cols.iter().map(String::as_str).collect::<Vec<_>>());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rows = json.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    // N_c = 2 on the reference run by construction; isolated pairs 1.52–1.78 σ apart against
    // 1.02–1.28 σ: 2 (1.65 / 1.15)² with the mean bin centres of 0.1 σ bins (4 % for noise
    // bins).
    assert_eq!(rows[0]["n_c"], 2.0);
    let nc = rows[1]["n_c"].as_f64().unwrap();
    let want = 2.0 * (1.65f64 / 1.15).powi(2);
    assert!((nc - want).abs() < 0.04 * want, "N_c {nc} vs {want}");
    let units = std::fs::read_to_string(out.join("columns.csv")).unwrap();
    assert!(units.lines().any(|l| l.starts_with("p_s,m/t²")), "{units}");
    // The header, one row per column, then the unit symbols.
    assert_eq!(
        units.lines().count(),
        cols.len() + 1 + grainflow_analysis::report::UNIT_SYMBOLS.len()
    );

    for run in ["ref", "wide"] {
        let ts = parquet(&out.join(run).join("timeseries.parquet"));
        // Warm-up (10 steps) skipped by default.
        assert_eq!(ts.height(), 50);
        let tc = names(&ts);
        for c in [
            "step", "time", "strain", "p_s", "p_bc", "dv2", "omega", "dv1dv2",
        ] {
            assert!(tc.iter().any(|x| x == c), "timeseries lacks {c}: {tc:?}");
        }
        let fc = parquet(&out.join(run).join("force_corr.parquet"));
        assert_eq!(
            names(&fc),
            ["ell", "c", "c_err", "ff", "pairs", "in_range", "in_tail"]
        );
        let binned = parquet(&out.join(run).join("timeseries_binned.parquet"));
        assert!(names(&binned).starts_with(&["step_start".into(), "steps".into()]));
        for f in [
            "cluster_sizes.parquet",
            "network_snapshot.parquet",
            "timeseries.png",
            "temperature.png",
            "force_corr.png",
            "network.png",
        ] {
            assert!(out.join(run).join(f).is_file(), "{run}/{f} missing");
        }
    }
    for f in [
        "fig3_ratios.png",
        "fig4_pressures.png",
        "fig5_nc.png",
        "fig1_nc_map.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn analyze_json_prints_the_summary_and_warnings_go_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), "run.mcap", 0.92, 1.02);
    let out = dir.path().join("out");
    let o = grainflow(&[
        "analyze",
        s(&rec),
        "--out",
        s(&out),
        "--json",
        "--no-figures",
        "--steps",
        "20..40",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v[0]["first_step"], 20);
    assert_eq!(v[0]["last_step"], 39);
    assert_eq!(v[0]["steps_analysed"], 20);
    // No N_c reference: n_c is null (never NaN) and the user is told.
    assert!(v[0]["n_c"].is_null());
    assert!(
        stderr(&o).contains("warning: no N_c reference"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("fig1_nc_map.png").exists());
}

/// `--observables` runs only those named: their summary values are there, the others' and the
/// formulas that need them are null, `--timings` lists only them; an unknown name is a clear
/// error.
#[test]
fn analyze_runs_only_the_observables_named() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), "r.mcap", 0.5, 1.02);
    let out = dir.path().join("out");
    let o = grainflow(&[
        "analyze",
        s(&rec),
        "--out",
        s(&out),
        "--json",
        "--no-figures",
        "--observables",
        "stress,temperature",
        "--timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // `--timings` goes to stderr (stdout stays JSON): one line per stage and per observable run.
    let err = stderr(&o);
    for stage in ["total", "decode", "stress", "temperature", "statistics"] {
        assert!(
            err.contains(&format!("timings: r: {stage}")),
            "{stage}: {err}"
        );
    }
    assert!(!err.contains("timings: r: collisions"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for present in [
        "p_s",
        "p_bc",
        "dv2",
        "p_star",
        "p_s_over_p_bc",
        "p_s_over_p_star",
    ] {
        assert!(v[0][present].is_number(), "{present}: {}", v[0][present]);
    }
    for absent in ["omega", "chi", "p_kt", "mean_l", "clusters", "vcorr"] {
        assert!(v[0][absent].is_null(), "{absent}: {}", v[0][absent]);
    }
    assert_clean_failure(
        &grainflow(&[
            "analyze",
            s(&rec),
            "--out",
            s(&out),
            "--observables",
            "stress,colisions",
        ]),
        &["--observables", "\"colisions\"", "collisions"],
    );
}

#[test]
fn analyze_reports_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), "run.mcap", 0.92, 1.02);
    let out = dir.path().join("out");
    let missing = dir.path().join("missing.mcap");
    assert_clean_failure(
        &grainflow(&["analyze", s(&missing), "--out", s(&out)]),
        &["missing.mcap"],
    );
    // An empty range names what was asked, what the file holds and the warm-up.
    assert_clean_failure(
        &grainflow(&["analyze", s(&rec), "--out", s(&out), "--steps", "100..200"]),
        &["no steps left", "100..", "0..=59"],
    );
    assert_clean_failure(
        &grainflow(&["analyze", s(&rec), "--out", s(&out), "--steps", "0..5"]),
        &["warm-up ends at step 10", "--include-warmup"],
    );
    assert_clean_failure(
        &grainflow(&[
            "analyze",
            s(&rec),
            "--out",
            s(&out),
            "--nc-reference",
            s(&missing),
        ]),
        &["N_c reference", "missing.mcap", "does not exist"],
    );
    assert_clean_failure(
        &grainflow(&["analyze", s(&rec), "--out", s(&out), "--steps", "abc"]),
        &["--steps", "A..B"],
    );
    assert_clean_failure(
        &grainflow(&["analyze", s(&rec), "--out", s(&out), "--vcorr-radius=-1"]),
        &["--vcorr-radius"],
    );
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not a recording").unwrap();
    assert_clean_failure(
        &grainflow(&["analyze", s(&junk), "--out", s(&out)]),
        &["junk.mcap"],
    );
    // Nothing was written by the failed runs.
    assert!(!out.join("summary.parquet").exists());
}

#[test]
fn truncated_recordings_are_analysed_and_exported_up_to_the_cut_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), "run.mcap", 0.92, 1.02);
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = dir.path().join("out");
    let o = grainflow(&[
        "analyze",
        s(&cut),
        "--out",
        s(&out),
        "--json",
        "--no-figures",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("truncated recording"), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v[0]["truncated"], true);
    let last = v[0]["last_step"].as_u64().unwrap();
    assert!((10..59).contains(&last), "last step {last}");
    assert!(v[0]["warnings"].as_str().unwrap().contains("truncated"));

    let frames = dir.path().join("frames");
    let o = grainflow(&["export", s(&cut), "--parquet", s(&frames)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: truncated"), "{}", stderr(&o));
    let steps = parquet(&frames.join("steps.parquet"));
    assert_eq!(steps.height() as u64, last - 10 + 1);
}

#[test]
fn export_writes_the_documented_frames() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording(dir.path(), "run.mcap", 0.92, 1.02);
    let frames = dir.path().join("frames");
    let o = grainflow(&[
        "export",
        s(&rec),
        "--parquet",
        s(&frames),
        "--steps",
        "10..20",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("exported 10 steps"), "{}", stdout(&o));
    let steps = parquet(&frames.join("steps.parquet"));
    let grains = parquet(&frames.join("grains.parquet"));
    let contacts = parquet(&frames.join("contacts.parquet"));
    assert_eq!(steps.height(), 10);
    assert_eq!(grains.height(), 10 * 150);
    // 75 pairs in contact per step.
    assert_eq!(contacts.height(), 10 * 75);
    assert_eq!(names(&grains), grainflow_analysis::frames::GRAIN_COLUMNS);
    assert_eq!(
        names(&contacts),
        grainflow_analysis::frames::CONTACT_COLUMNS
    );
    for c in [
        "step",
        "time",
        "strain",
        "lees_edwards_offset",
        "contacts",
        "online_static_xx",
    ] {
        assert!(names(&steps).iter().any(|x| x == c), "steps lacks {c}");
    }
    // The first exported step has no previous step read: was_active_prev is null there only.
    let w = contacts.column("was_active_prev").unwrap().bool().unwrap();
    assert_eq!(w.null_count(), 75);
    assert_eq!(w.get(0), None);
    assert!(w.get(75).is_some());
    // Values: grain 1 sits 1.02 σ from grain 0 (isolated pairs).
    let x: Vec<f64> = grains
        .column("x")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let y: Vec<f64> = grains
        .column("y")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    // Grains 0 and 1 are a pair, 1.02 to 1.28 σ apart.
    let d = (x[1] - x[0]).hypot(y[1] - y[0]);
    assert!((1.02..1.28).contains(&d), "pair distance {d}");

    let missing = dir.path().join("missing.mcap");
    assert_clean_failure(
        &grainflow(&["export", s(&missing), "--parquet", s(&frames)]),
        &["missing.mcap"],
    );
    assert_clean_failure(
        &grainflow(&["export", s(&rec), "--parquet", s(&frames), "--time", "5..6"]),
        &["no steps left"],
    );
}

/// `combine` stacks per-run summaries analysed one by one into the table a joint `analyze`
/// writes, and computes N_c across them against a reference run.
#[test]
fn combine_builds_the_cross_run_table_from_per_run_summaries() {
    let dir = tempfile::tempdir().unwrap();
    let reference = recording(dir.path(), "ref.mcap", 0.92, 1.02);
    let other = recording(dir.path(), "wide.mcap", 0.5, 1.52);
    let mut summaries = Vec::new();
    for (rec, name) in [(&reference, "a"), (&other, "b")] {
        let out = dir.path().join(name);
        let o = grainflow(&[
            "analyze",
            s(rec),
            "--out",
            s(&out),
            "--no-figures",
            "--force-corr-stride",
            "1",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        summaries.push(out.join("summary.parquet"));
    }
    let out = dir.path().join("combined");
    let o = grainflow(&[
        "combine",
        s(&summaries[0]),
        s(&summaries[1]),
        "--out",
        s(&out),
        "--nc-reference-run",
        "ref",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("combined 2 run(s)"), "{}", stdout(&o));
    let table = parquet(&out.join("summary.parquet"));
    assert_eq!(table.height(), 2);
    let col = |name: &str| -> Vec<f64> {
        table
            .column(name)
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect()
    };
    let (nc, l) = (col("n_c"), col("mean_l"));
    assert_eq!(nc[0], 2.0);
    assert_eq!(nc[1], 2.0 * (l[1] / l[0]).powi(2));
    // The same as the joint analysis against the same reference.
    let joint = dir.path().join("joint");
    let o = grainflow(&[
        "analyze",
        s(&reference),
        s(&other),
        "--out",
        s(&joint),
        "--no-figures",
        "--force-corr-stride",
        "1",
        "--nc-reference",
        s(&reference),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let n_c = |table: &DataFrame| -> Vec<f64> {
        table
            .column("n_c")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect()
    };
    assert_eq!(n_c(&parquet(&joint.join("summary.parquet"))), nc);
    // Two different scenes: two points of one run each, equal to the runs' values.
    let points = parquet(&out.join("points.parquet"));
    assert_eq!(points.height(), 2);
    assert_eq!(n_c(&points), nc);
    // ν ≈ 0.29 is far from the packing fractions of the paper's Fig. 5 inset: none drawn.
    assert!(!out.join("fig5_corr.png").exists());
    for fig in ["fig3_ratios.png", "fig4_pressures.png", "fig5_nc.png"] {
        assert!(out.join(fig).exists(), "{fig}");
    }
    // A reference that is not among the runs, and a table that is not a summary: named.
    assert_clean_failure(
        &grainflow(&[
            "combine",
            s(&summaries[0]),
            "--out",
            s(&out),
            "--nc-reference-run",
            "nope",
        ]),
        &["nope"],
    );
    let frames = dir.path().join("frames");
    let o = grainflow(&["export", s(&reference), "--parquet", s(&frames)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_clean_failure(
        &grainflow(&[
            "combine",
            s(&summaries[0]),
            s(&frames.join("steps.parquet")),
            "--out",
            s(&out),
        ]),
        &["steps.parquet", "not a summary table"],
    );
}
