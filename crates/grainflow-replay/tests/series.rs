//! The replay's time series are the analysis crate's numbers: replaying the committed sample
//! recording (a real simulator run, N = 200) gives, step for step and bit for bit, the `p_s`,
//! `p_bc`, `p_k` and `dv2` columns of `grainflow analyze`'s time-series table, and the
//! recorded solver statistics.

use std::path::{Path, PathBuf};

use grainflow_analysis::{AnalysisOptions, Selection, analyze_run};
use grainflow_format::{Recording, StepRange};
use grainflow_replay::{ReplayOptions, ReplaySummary, Target, replay};

fn sample() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample-nu080-e050.mcap")
}

/// The analysis of `selection` (warm-up included, no figures).
fn analysis(selection: Selection) -> grainflow_analysis::RunResult {
    let opts = AnalysisOptions {
        selection,
        include_warmup: true,
        figures: false,
        ..AnalysisOptions::default()
    };
    analyze_run(&sample(), &opts).unwrap()
}

fn column(run: &grainflow_analysis::RunResult, name: &str) -> Vec<Option<f64>> {
    let ca = run.timeseries.column(name).unwrap().f64().unwrap();
    (0..ca.len()).map(|k| ca.get(k)).collect()
}

fn assert_same_series(replayed: &ReplaySummary, run: &grainflow_analysis::RunResult) {
    let steps: Vec<i64> = {
        let ca = run.timeseries.column("step").unwrap().u64().unwrap();
        (0..ca.len())
            .map(|k| i64::try_from(ca.get(k).unwrap()).unwrap())
            .collect()
    };
    assert_eq!(
        replayed.series.step, steps,
        "replayed and analysed steps differ"
    );
    for (ours, theirs) in [
        ("p_s", "p_s"),
        ("p_bc", "p_bc"),
        ("p_k", "p_k"),
        ("temperature", "dv2"),
    ] {
        let got = replayed.series.get(ours).unwrap();
        let want = column(run, theirs);
        assert_eq!(got.len(), want.len(), "{ours}");
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            // Undefined in the analysis (the episode Σ^bc of the first step, whose history
            // was not read) is NaN in the replay.
            let Some(w) = *w else {
                assert!(
                    g.is_nan(),
                    "{ours} at step {}: replay {g:e}, analysis null",
                    steps[k]
                );
                continue;
            };
            assert!(
                g.to_bits() == w.to_bits(),
                "{ours} at step {}: replay {g:e}, analysis {theirs} {w:e}",
                steps[k]
            );
        }
    }
}

#[test]
fn series_equal_the_analysis_time_series_on_the_sample_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recording::open(&sample()).unwrap();
    let opts = ReplayOptions {
        stride: Some(50),
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.path().join("all.rrd")), &opts).unwrap();
    assert_eq!(s.steps, rec.step_count());
    assert_same_series(&s, &analysis(Selection::All));

    // The pressures are not zero (a real, dense, sheared run) and p^s dominates p^k there.
    let (p_s, p_k) = (s.series.get("p_s").unwrap(), s.series.get("p_k").unwrap());
    let last = p_s.len() - 1;
    assert!(
        p_s[last] > 10.0 * p_k[last],
        "p_s {} p_k {}",
        p_s[last],
        p_k[last]
    );

    // Sweeps and max overlap are the recorded solver statistics.
    let recorded: Vec<_> = rec
        .steps(StepRange::all())
        .map(|st| st.unwrap().solver.unwrap_or_default())
        .collect();
    let sweeps = s.series.get("sweeps").unwrap();
    let overlap = s.series.get("max_overlap").unwrap();
    for (k, r) in recorded.iter().enumerate() {
        assert_eq!(sweeps[k], f64::from(r.sweeps), "sweeps at step {k}");
        assert_eq!(overlap[k], r.max_overlap, "max overlap at step {k}");
    }
}

#[test]
fn series_of_a_sub_range_are_aligned_with_the_analysis_of_that_range() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Recording::open(&sample()).unwrap();
    // A range that starts inside the network window's look-back and mid-chunk.
    let opts = ReplayOptions {
        range: StepRange::new(137, 262),
        stride: Some(10),
        ..ReplayOptions::default()
    };
    let s = replay(&rec, &Target::Save(dir.path().join("sub.rrd")), &opts).unwrap();
    assert_eq!((s.span, s.steps, s.frames), ((137, 261), 125, 13));
    assert_same_series(&s, &analysis(Selection::Steps(137, 262)));
}
