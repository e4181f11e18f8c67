//! A benchmark run as the product does it: warm-up in memory, then every measured step
//! recorded to a temporary MCAP file (deleted afterwards), analysed from the recording by
//! `grainflow_analysis::analyze_run` with the default options. The [`Probe`] watches every step
//! as well, for the solver statistics (sweeps, convergence, overlaps).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Result;
use grainflow_analysis::{AnalysisOptions, analyze_run};
use grainflow_format::{Encoding, RecordingWriter, WriterOptions};
use grainflow_sim::record::{McapSink, run_header, writer_options};
use grainflow_sim::{
    ControlFlow, FnSink, NullSink, ResolvedScene, RunEnd, StepSink, StepView, World, emit_current,
    run_until,
};
use serde::{Deserialize, Serialize};

use super::probe::Probe;
use super::report::Spec;
use super::sched::{steal_s, thread_on_cpu_s};

/// A summary value of the analysis with its error bar (None = undefined).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Val {
    pub value: Option<f64>,
    pub error: Option<f64>,
}

/// One simulated, recorded and analysed run.
pub struct Measured {
    /// Wall seconds of the measured part: simulation + recording (writer thread), until the
    /// recording is closed.
    pub seconds: f64,
    /// Wall seconds of `analyze_run` on the recording.
    pub analyse_seconds: f64,
    /// Solver statistics of every step (warm-up included) and the measured-step counts.
    pub probe: Probe,
    /// The requested summary values.
    pub values: BTreeMap<String, Val>,
    /// The analysis's warnings.
    pub warnings: Vec<String>,
    /// Why the run stopped early, if it did (no analysis then).
    pub failure: Option<String>,
    /// Bytes of the recording.
    pub bytes: u64,
    /// Steps the analysis read.
    pub steps_analysed: u64,
}

impl Measured {
    /// Mean sweeps per measured step.
    pub fn sweeps_per_step(&self) -> f64 {
        self.probe.sweeps as f64 / self.probe.measured.max(1) as f64
    }

    /// Fraction of all steps (warm-up included) the solver did not converge.
    pub fn unconverged_fraction(&self) -> f64 {
        self.probe.unconverged as f64 / self.probe.steps.max(1) as f64
    }
}

/// `name`'s value in 3 significant digits for a progress line, `—` when undefined.
pub fn value_note(values: &BTreeMap<String, Val>, name: &str) -> String {
    values
        .get(name)
        .and_then(|v| v.value)
        .map_or("—".into(), |v| super::report::sig(v, 3))
}

/// A temporary file path, removed on drop (also when the run fails). The benches' one.
pub(crate) struct TempPath(pub PathBuf);

impl TempPath {
    /// A fresh recording path in the temporary directory, unique within this process.
    pub fn recording() -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        TempPath(
            std::env::temp_dir().join(format!("grainflow-bench-{}-{k}.mcap", std::process::id())),
        )
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `scene` recorded with `encoding` (the header and the writer options follow it).
pub(crate) fn with_encoding(scene: &ResolvedScene, encoding: Encoding) -> ResolvedScene {
    let mut s = scene.clone();
    s.record.encoding = Some(encoding.name().to_owned());
    s
}

/// Runs a copy of `world` to step `until` into a recording at `path` with `encoding` and the
/// writer options `opts` (the scene's if `None`), or without a recording (`encoding` `None`);
/// returns the wall time.
pub(crate) fn timed_run(
    world: &World,
    scene: &ResolvedScene,
    text: &str,
    until: u64,
    encoding: Option<Encoding>,
    opts: Option<&WriterOptions>,
    path: &Path,
) -> Result<f64> {
    let mut w = world.clone();
    let t0 = Instant::now();
    match encoding {
        None => {
            run_until(&mut w, until, 0, &mut NullSink, None)?;
        }
        Some(enc) => {
            let scene = with_encoding(scene, enc);
            let o = opts.cloned().unwrap_or_else(|| writer_options(&scene));
            let writer = RecordingWriter::create(path, &run_header(&scene, text), o)?;
            let mut sink = McapSink::new(writer)?;
            emit_current(&w, &mut sink)?;
            run_until(&mut w, until, 0, &mut sink, None)?;
            sink.close()?;
        }
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// The recording's cost against no recording, measured in adjacent pairs of blocks: see
/// [`paired_overhead`].
#[derive(Clone, Debug)]
pub(crate) struct PairedOverhead {
    /// Σ recorded block time / Σ unrecorded block time.
    pub ratio: f64,
    /// Standard error of `ratio` from the spread of the per-block ratios (/ √blocks).
    pub error: f64,
    /// Median of the per-block ratios.
    pub median: f64,
    /// Blocks measured (pairs).
    pub blocks: usize,
    /// Unrecorded seconds per step (Σ / steps).
    pub seconds_per_step: f64,
    /// Σ of the simulating thread's time on a core in the recorded blocks / in the unrecorded
    /// ones: what recording costs that thread itself (the copy of each step, and whatever
    /// slows its instructions while the recorder runs beside it), without the hypervisor's
    /// steal and the time it slept on a full channel.
    pub thread_cpu_ratio: f64,
    /// Steal of all CPUs during the recorded blocks, as a share of their wall time (1 = one
    /// CPU's worth), and during the unrecorded blocks ([`crate::sched::steal_s`]).
    pub steal_recorded: f64,
    pub steal_unrecorded: f64,
    /// Bytes of the recording per step it holds (header and summary included).
    pub bytes_per_step: f64,
}

/// Forwards the steps only: the recording stays open across the blocks of
/// [`paired_overhead`] (each `run_until` would otherwise close it at its end).
struct StepsOnly<'a, S>(&'a mut S);

impl<S: StepSink> StepSink for StepsOnly<'_, S> {
    type Error = S::Error;
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, S::Error> {
        self.0.step(s)
    }
}

/// The writer's overhead measured so that the machine's drifts cancel: one continuous
/// recording of `blocks × block_steps` steps from `world`, and, beside each block, the same
/// block run again without a recording from a copy of the state at its start. The two runs of
/// a pair are adjacent in time (which goes first alternates), so a change of the machine's
/// speed slower than a block (≈ 0.1 s) moves both alike; on this shared 2-core machine whole
/// runs timed a minute apart varied by ± 25 %. A pause of 20 ms before every timed block lets
/// the writer thread drain what the previous block gave it (it holds at most 64 steps), so
/// neither block is charged with the other's writing. The cost of opening and closing the file
/// is left out (it is paid once per run, not per step).
pub(crate) fn paired_overhead(
    world: &World,
    scene: &ResolvedScene,
    text: &str,
    opts: &WriterOptions,
    path: &Path,
    blocks: usize,
    block_steps: u64,
) -> Result<PairedOverhead> {
    let pause = || std::thread::sleep(std::time::Duration::from_millis(20));
    let mut rec = world.clone();
    let writer = RecordingWriter::create(path, &run_header(scene, text), opts.clone())?;
    let mut sink = McapSink::new(writer)?;
    emit_current(&rec, &mut sink)?;
    let (mut with, mut without) = (Vec::new(), Vec::new());
    // (thread CPU s, steal s) summed over the recorded and over the unrecorded blocks.
    let (mut os_with, mut os_without) = ((0.0, 0.0), (0.0, 0.0));
    let measured = |os: &mut (f64, f64), run: &mut dyn FnMut() -> Result<()>| -> Result<f64> {
        pause();
        let (cpu0, steal0) = (thread_on_cpu_s(), steal_s());
        let t0 = Instant::now();
        run()?;
        let wall = t0.elapsed().as_secs_f64();
        os.0 += thread_on_cpu_s() - cpu0;
        os.1 += steal_s() - steal0;
        Ok(wall)
    };
    for b in 0..blocks {
        let until = rec.step_index() + block_steps;
        let mut bare = rec.clone();
        let mut run_bare = || -> Result<()> {
            run_until(&mut bare, until, 0, &mut NullSink, None)?;
            Ok(())
        };
        let t_bare_first = if b % 2 == 1 {
            Some(measured(&mut os_without, &mut run_bare)?)
        } else {
            None
        };
        with.push(measured(&mut os_with, &mut || {
            run_until(&mut rec, until, 0, &mut StepsOnly(&mut sink), None)?;
            Ok(())
        })?);
        without.push(match t_bare_first {
            Some(t) => t,
            None => measured(&mut os_without, &mut run_bare)?,
        });
    }
    sink.close()?;
    let bytes = std::fs::metadata(path)?.len();
    let ratios: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a / b).collect();
    let n = ratios.len() as f64;
    let mean = ratios.iter().sum::<f64>() / n;
    let var = ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let sum_without = without.iter().sum::<f64>();
    let sum_with = with.iter().sum::<f64>();
    Ok(PairedOverhead {
        ratio: sum_with / sum_without,
        thread_cpu_ratio: os_with.0 / os_without.0,
        steal_recorded: os_with.1 / sum_with,
        steal_unrecorded: os_without.1 / sum_without,
        error: (var / n).sqrt(),
        median: sorted[sorted.len() / 2],
        blocks,
        seconds_per_step: sum_without / (blocks as f64 * block_steps as f64),
        bytes_per_step: bytes as f64 / (blocks as f64 * block_steps as f64 + 1.0),
    })
}

/// Hands every step to the probe and to the recording.
struct Tee<'a, S> {
    probe: &'a mut Probe,
    rec: &'a mut S,
}

impl<S: StepSink> StepSink for Tee<'_, S> {
    type Error = S::Error;
    fn begin(&mut self) -> Result<(), S::Error> {
        self.rec.begin()
    }
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, S::Error> {
        self.probe.observe(s);
        self.rec.step(s)
    }
    fn finish(&mut self, end: RunEnd) -> Result<(), S::Error> {
        self.rec.finish(end)
    }
}

/// Runs `spec` (whose `length` is warm-up + measured strain) with the first `warmup` strain
/// unrecorded, records the rest (the warmed-up state first, so that the analysis has the
/// previous step of the first measured one), analyses the recording and returns `names`.
pub fn simulate_and_analyse(spec: &Spec, warmup: f64, names: &[&str]) -> Result<Measured> {
    let text = spec.toml();
    let scene = spec.resolve()?;
    let warm_steps = (warmup / spec.dt).round() as u64;
    let mut world = World::new(&scene)?;
    let mut probe = Probe::new(&scene, warm_steps + 1);
    let mut failure = None;
    {
        let mut sink = FnSink(|v: &StepView<'_>| probe.observe(v));
        if let Err(e) = run_until(&mut world, warm_steps, 0, &mut sink, None) {
            failure = Some(format!("warm-up: {e}"));
        }
    }
    let path = TempPath::recording();
    let mut seconds = 0.0;
    if failure.is_none() {
        let writer =
            RecordingWriter::create(&path.0, &run_header(&scene, &text), writer_options(&scene))?;
        let t0 = Instant::now();
        let mut rec = McapSink::new(writer)?;
        emit_current(&world, &mut rec)?;
        let r = {
            let mut tee = Tee {
                probe: &mut probe,
                rec: &mut rec,
            };
            run_until(&mut world, scene.total_steps, 0, &mut tee, None)
        };
        // The run closed the recording through the tee (failed runs included).
        if r.is_ok() {
            rec.close()?;
        }
        seconds = t0.elapsed().as_secs_f64();
        if let Err(e) = r {
            failure = Some(format!("{e}"));
        }
    }
    let mut values = BTreeMap::new();
    let (mut warnings, mut analyse_seconds, mut steps_analysed) = (Vec::new(), 0.0, 0);
    let bytes = std::fs::metadata(&path.0).map_or(0, |m| m.len());
    if failure.is_none() {
        let t0 = Instant::now();
        let run = analyze_run(&path.0, &AnalysisOptions::default())?;
        analyse_seconds = t0.elapsed().as_secs_f64();
        steps_analysed = run.steps_analysed;
        for &n in names {
            let v = run.estimate(n).map_or_else(Val::default, |e| Val {
                value: e.value,
                error: e.error,
            });
            values.insert(n.to_owned(), v);
        }
        warnings = run.warnings;
    }
    Ok(Measured {
        seconds,
        analyse_seconds,
        probe,
        values,
        warnings,
        failure,
        bytes,
        steps_analysed,
    })
}

/// Relative deviation of `x` from `reference` and its statistical uncertainty
/// √(σ² + σ_ref²)/|ref| (None where an error bar is missing).
pub fn deviation(x: Val, reference: Val) -> Option<(f64, Option<f64>)> {
    let (v, r) = (x.value?, reference.value?);
    if r == 0.0 {
        return None;
    }
    let unc = match (x.error, reference.error) {
        (Some(e), Some(er)) => Some((e * e + er * er).sqrt() / r.abs()),
        _ => None,
    };
    Some(((v - r) / r.abs(), unc))
}

/// `+1.23 % ± 0.45`, in parentheses when within twice the uncertainty (not resolved).
pub fn deviation_cell(d: Option<(f64, Option<f64>)>) -> String {
    match d {
        None => "—".into(),
        Some((rel, Some(unc))) if rel.abs() <= 2.0 * unc => {
            format!("({:+.1} % ± {:.1})", 100.0 * rel, 100.0 * unc)
        }
        Some((rel, Some(unc))) => format!("{:+.1} % ± {:.1}", 100.0 * rel, 100.0 * unc),
        Some((rel, None)) => format!("{:+.1} %", 100.0 * rel),
    }
}
