//! The driver: streams one recording through every registered observable, then forms the
//! steady-state estimates.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use grainflow_format::{Recording, StepParts, proto};
use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::frames::{Batch, FrameBuilder};
use crate::observable::{Inputs, Scalar, SeriesSpec};
use crate::options::{AnalysisOptions, RunContext};
use crate::registry;
use crate::stats::{BlockSums, blocking, jackknife_error};

/// How an estimate was formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateKind {
    /// Mean of a per-step series; error from blocking.
    Mean,
    /// A scalar computed by an observable at the end; error from the jackknife.
    Scalar,
    /// A formula over means; error from the jackknife.
    Derived,
    /// Formed across runs (N_c).
    CrossRun,
}

/// A steady-state value with its error bar.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Summary column name (the error is in `<name>_err`).
    pub name: String,
    /// Unit.
    pub unit: String,
    /// What it is.
    pub description: String,
    /// Value (`None` = undefined: written as null, never NaN).
    pub value: Option<f64>,
    /// One standard error.
    pub error: Option<f64>,
    /// How it was formed.
    pub kind: EstimateKind,
}

/// The analysis of one recording.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The recording.
    pub path: PathBuf,
    /// Short unique name (the file stem), used for output folders.
    pub name: String,
    /// The resolved scene of the header.
    pub scene: proto::ResolvedScene,
    /// Analysed steps `[first, last]`.
    pub first_step: u64,
    /// See `first_step`.
    pub last_step: u64,
    /// Number of analysed steps.
    pub steps_analysed: u64,
    /// Whether the recording was cut (analysed up to its last complete chunk).
    pub truncated: bool,
    /// One row per analysed step: step, time, strain and every series.
    pub timeseries: DataFrame,
    /// Extra tables (force_corr, cluster_sizes, network_snapshot).
    pub tables: Vec<(String, DataFrame)>,
    /// Steady-state estimates, in summary-column order.
    pub estimates: Vec<Estimate>,
    /// Warnings (truncation, unconverged error bars, ...).
    pub warnings: Vec<String>,
    /// Wall time of the analysis in seconds.
    pub seconds: f64,
    /// Bytes of the recording file.
    pub file_bytes: u64,
    /// Where the wall time went.
    pub timings: Timings,
}

/// Wall-clock seconds spent in each stage of [`analyze_run`]. Decoding (with the frame checks)
/// of the next chunk runs concurrently with the observables on the current one, so the parts
/// add up to more than the total; `wait` is the time the first chunk took, when nothing
/// else could run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timings {
    /// Reading, decompressing, decoding and checking chunks (`FrameBuilder::build`).
    pub decode: f64,
    /// Decoding of the first chunk, before any observable could start.
    pub wait: f64,
    /// Wall time of the pipelined loop (decode ∥ observables), after the first chunk.
    pub pipeline: f64,
    /// Per observable (by name): `process` over all batches plus `finish`.
    pub observables: Vec<(&'static str, f64)>,
    /// Statistics and tables after the last batch (observables' `finish` included).
    pub statistics: f64,
}

impl Timings {
    fn new(names: impl Iterator<Item = &'static str>) -> Self {
        Self {
            observables: names.map(|n| (n, 0.0)).collect(),
            ..Self::default()
        }
    }
}

impl RunResult {
    /// The estimate called `name`.
    pub fn estimate(&self, name: &str) -> Option<&Estimate> {
        self.estimates.iter().find(|e| e.name == name)
    }

    /// The value of the estimate called `name`.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.estimate(name).and_then(|e| e.value)
    }

    /// The table called `name`.
    pub fn table(&self, name: &str) -> Option<&DataFrame> {
        self.tables.iter().find(|(n, _)| n == name).map(|(_, t)| t)
    }
}

fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

/// One warning per chunk skipped as damaged, naming the steps lost (never a silent loss).
pub fn damage_warnings(rec: &Recording) -> Vec<String> {
    rec.skipped()
        .iter()
        .map(|d| {
            format!(
                "damaged chunk skipped (--skip-damaged): steps {}..={} lost; {d}",
                d.steps.0, d.steps.1
            )
        })
        .collect()
}

/// Analyses one recording.
pub fn analyze_run(path: &Path, opts: &AnalysisOptions) -> Result<RunResult> {
    let t0 = Instant::now();
    opts.validate()?;
    let mut rec = Recording::open(path)?;
    rec.skip_damaged(opts.skip_damaged);
    let ctx = RunContext::new(&rec, opts)?;
    let scene = rec.header().scene.clone().unwrap_or_default();
    let mut warnings = Vec::new();
    let (_, last_readable) = rec.step_span().unwrap_or((0, 0));
    if let Some(t) = rec.truncation() {
        warnings.push(format!(
            "truncated recording: analysed up to step {last_readable} ({t})"
        ));
    } else if last_readable < scene.total_steps {
        warnings.push(format!(
            "incomplete run: the recording ends at step {last_readable} of {} planned",
            scene.total_steps
        ));
    }
    let mut obs = registry::observables(opts);
    let specs: Vec<Vec<SeriesSpec>> = obs
        .iter()
        .map(|o| o.series().iter().map(|s| s.spec).collect())
        .collect();
    let mut columns: Vec<Vec<Vec<Option<f64>>>> =
        specs.iter().map(|s| vec![Vec::new(); s.len()]).collect();
    let (mut steps, mut times, mut strains) = (Vec::new(), Vec::new(), Vec::new());
    let mut dts = Vec::new();
    let mut timings = Timings::new(obs.iter().map(|o| o.name()));
    // Pipeline: the next chunk is decoded and checked while the observables process this one.
    // Only what the selected observables read is computed besides the recorded columns.
    let inputs = obs
        .iter()
        .fold(Inputs::NONE, |acc, o| acc.union(o.inputs()));
    let mut builder = FrameBuilder::new(inputs);
    let parts = StepParts {
        contacts: inputs.reads_contacts(),
    };
    let mut chunks = rec.step_batches_of(ctx.range, opts.decode_window(), parts);
    let mut fetch = || -> (Option<Result<Batch>>, f64) {
        let t = Instant::now();
        let b = chunks.next().map(|r| {
            r.map_err(AnalysisError::from)
                .and_then(|s| builder.build(s, &ctx))
        });
        (b, t.elapsed().as_secs_f64())
    };
    let (mut next, t_first) = fetch();
    timings.decode += t_first;
    timings.wait += t_first;
    while let Some(b) = next.take() {
        let b = b?;
        let t_wait = Instant::now();
        let (processed, (following, t_decode)) = rayon::join(
            || -> Result<()> {
                if b.is_empty() {
                    return Ok(());
                }
                for k in 0..b.len() {
                    let sd = b.step(k);
                    steps.push(sd.step);
                    times.push(sd.time);
                    dts.push(sd.dt);
                    strains.push(sd.strain);
                }
                for ((o, cols), t) in obs
                    .iter_mut()
                    .zip(columns.iter_mut())
                    .zip(timings.observables.iter_mut())
                {
                    let t0 = Instant::now();
                    let vals = o.process(&b, &ctx)?.into_columns();
                    t.1 += t0.elapsed().as_secs_f64();
                    if vals.len() != cols.len() || vals.iter().any(|v| v.len() != b.len()) {
                        return Err(AnalysisError::BadStep {
                            path: ctx.path.clone(),
                            step: steps.last().copied().unwrap_or(0),
                            what: format!("observable {} returned a badly shaped batch", o.name()),
                        });
                    }
                    for (c, v) in cols.iter_mut().zip(vals) {
                        c.extend(v.into_iter().map(finite));
                    }
                }
                Ok(())
            },
            &mut fetch,
        );
        processed?;
        timings.decode += t_decode;
        timings.pipeline += t_wait.elapsed().as_secs_f64();
        next = following;
    }
    if steps.is_empty() {
        return Err(AnalysisError::EmptySelection {
            path: ctx.path.clone(),
            what: format!("no steps could be read in {}", ctx.range),
        });
    }
    drop(chunks);
    warnings.extend(damage_warnings(&rec));
    let t_finish = Instant::now();
    let mut scalars: Vec<Scalar> = Vec::new();
    let mut tables = Vec::new();
    for (o, t) in obs.iter_mut().zip(timings.observables.iter_mut()) {
        let t0 = Instant::now();
        let f = o.finish(&ctx)?;
        t.1 += t0.elapsed().as_secs_f64();
        scalars.extend(f.scalars);
        tables.extend(f.tables);
        warnings.extend(f.warnings);
    }

    // Time-series frame.
    let n = steps.len();
    let mut ts_cols = vec![
        Column::new("step".into(), steps.clone()),
        Column::new("time".into(), times),
        Column::new("strain".into(), strains),
    ];
    for (spec, cols) in specs.iter().zip(&columns) {
        for (s, c) in spec.iter().zip(cols) {
            ts_cols.push(Column::new(s.name.into(), c.clone()));
        }
    }
    let timeseries =
        DataFrame::new(n, ts_cols).map_err(AnalysisError::polars("building the time series"))?;

    // Steady-state estimates.
    let blocks = ctx.jackknife_blocks;
    let mut estimates = Vec::new();
    let mut full: HashMap<String, f64> = HashMap::new();
    let mut loo: Vec<HashMap<String, f64>> = vec![HashMap::new(); blocks];
    let mut unconverged: Vec<String> = Vec::new();
    // Time averages: each step stands for its Δt_n. With a fixed step every weight is 1 and
    // the means are plain step means (bit for bit as before); with adaptive steps a value
    // enters as v Δt_n / ⟨Δt⟩, whose plain mean is the time average Σ v Δt / Σ Δt over the
    // steps where the series is defined.
    let adaptive = dts.iter().any(|&d| d != ctx.dt);
    for (spec, cols) in specs.iter().zip(&columns) {
        for (s, c) in spec.iter().zip(cols) {
            let mut bs = BlockSums::new(blocks);
            let mut vals = Vec::with_capacity(n);
            let mean_dt = if adaptive {
                let (sum, count) = c
                    .iter()
                    .zip(&dts)
                    .filter(|(v, _)| v.is_some())
                    .fold((0.0, 0usize), |(s, k), (_, &d)| (s + d, k + 1));
                sum / count.max(1) as f64
            } else {
                ctx.dt
            };
            for ((&st, v), &d) in steps.iter().zip(c).zip(&dts) {
                if let Some(v) = *v {
                    let v = if adaptive { v * (d / mean_dt) } else { v };
                    bs.add(ctx.block_of(st), v);
                    vals.push(v);
                }
            }
            let b = blocking(&vals);
            if let Some(m) = bs.mean() {
                full.insert(s.name.to_owned(), m);
            }
            for (k, map) in loo.iter_mut().enumerate() {
                if let Some(m) = bs.mean_without(k) {
                    map.insert(s.name.to_owned(), m);
                }
            }
            if !s.summary {
                continue;
            }
            if let Some(b) = b
                && !b.converged
                && vals.len() >= 8
            {
                unconverged.push(format!(
                    "{} ({} samples, blocks of {})",
                    s.name,
                    vals.len(),
                    b.block_size
                ));
            }
            estimates.push(Estimate {
                name: s.name.to_owned(),
                unit: s.unit.to_owned(),
                description: s.description.to_owned(),
                value: finite(b.map(|b| b.mean)),
                error: finite(b.map(|b| b.error)),
                kind: crate::run::EstimateKind::Mean,
            });
        }
    }
    if !unconverged.is_empty() {
        warnings.push(format!(
            "blocking found no plateau for {}: their errors are the largest blocking estimate, \
             a lower bound of the true standard error (the series is correlated over more than \
             a quarter of the run); analyse a longer run (more strain after the warm-up) for \
             converged error bars",
            unconverged.join(", ")
        ));
    }
    for s in &scalars {
        if let Some(v) = finite(s.value) {
            full.insert(s.name.to_owned(), v);
        }
        for (k, map) in loo.iter_mut().enumerate() {
            if let Some(v) = s
                .leave_one_out
                .get(k)
                .copied()
                .flatten()
                .filter(|v| v.is_finite())
            {
                map.insert(s.name.to_owned(), v);
            }
        }
        estimates.push(Estimate {
            name: s.name.to_owned(),
            unit: s.unit.to_owned(),
            description: s.description.to_owned(),
            value: finite(s.value),
            error: finite(jackknife_error(&s.leave_one_out)),
            kind: EstimateKind::Scalar,
        });
    }
    for d in registry::derived() {
        let value = finite((d.eval)(&|k| full.get(k).copied(), &ctx));
        let jack: Vec<Option<f64>> = loo
            .iter()
            .map(|m| (d.eval)(&|k| m.get(k).copied(), &ctx))
            .collect();
        estimates.push(Estimate {
            name: d.name.to_owned(),
            unit: d.unit.to_owned(),
            description: d.description.to_owned(),
            value,
            error: value.and(finite(jackknife_error(&jack))),
            kind: EstimateKind::Derived,
        });
    }
    if let Some(Some(c)) = estimates
        .iter()
        .find(|e| e.name == crate::observables::stress::STRESS_CHECK.spec.name)
        .map(|e| e.value)
        && c > 1e-9
    {
        warnings.push(format!(
            "stresses differ from the simulator's online diagnostics by {c:.3e} on average \
             (expected below 1e-12 for recordings written by grainflow-sim)"
        ));
    }
    Ok(RunResult {
        name: path
            .file_stem()
            .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned()),
        path: path.to_owned(),
        scene,
        first_step: steps[0],
        last_step: steps[n - 1],
        steps_analysed: n as u64,
        truncated: rec.truncation().is_some(),
        timeseries,
        tables,
        estimates,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
        file_bytes: rec.file_bytes(),
        timings: Timings {
            statistics: t_finish.elapsed().as_secs_f64(),
            ..timings
        },
    })
}
