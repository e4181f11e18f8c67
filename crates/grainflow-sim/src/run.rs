//! Running a world to a given step into a sink, with run statistics and an optional progress
//! display (stderr; the wall clock is used for display only, never recorded).

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use grainflow_format::Flushed;

use crate::scene::ResolvedScene;
use crate::sink::{RunEnd, StepSink, StepView};
use crate::world::{SimError, World};

/// Error of a run: from the engine or from the sink.
#[derive(Debug, thiserror::Error)]
pub enum RunError<E: std::error::Error + 'static> {
    /// The engine failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The sink failed.
    #[error("recording failed: {0}")]
    Sink(#[source] E),
}

/// Statistics of a run, accumulated over the steps it performed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Steps performed by this run (not counting the initial state).
    pub steps: u64,
    /// Steps whose solver did not converge within `max_sweeps`.
    pub unconverged_steps: u64,
    /// Index of the first unconverged step, if any.
    pub first_unconverged: Option<u64>,
    /// Largest end-of-step overlap seen, in σ.
    pub max_overlap: f64,
    /// Total Gauss–Seidel sweeps.
    pub total_sweeps: u64,
    /// Total contacts in the solver's systems (sum over steps).
    pub total_candidates: u64,
    /// Sum of the static pressure p^s = (Σ^s_xx + Σ^s_yy)/2 over post-warm-up steps.
    pub sum_static_pressure: f64,
    /// Number of post-warm-up steps.
    pub measured_steps: u64,
    /// Wall time of the run.
    pub wall: Duration,
    /// The step after which the sink stopped the run, if it did.
    pub stopped_at: Option<u64>,
    /// For a file recording, the longest wall time between two chunks reaching the operating
    /// system: what a kill at the worst moment loses (the recording's steps are bounded in
    /// steps and bytes, not in time, so that its bytes do not depend on the machine).
    pub longest_chunk_interval: Option<Duration>,
}

impl RunSummary {
    /// Mean static pressure over the post-warm-up steps (NaN if none).
    pub fn mean_static_pressure(&self) -> f64 {
        self.sum_static_pressure / self.measured_steps as f64
    }

    fn record(&mut self, s: &StepView<'_>, warmup_steps: u64) {
        self.steps += 1;
        if !s.solver.converged {
            self.unconverged_steps += 1;
            self.first_unconverged.get_or_insert(s.step);
        }
        self.max_overlap = self.max_overlap.max(s.solver.max_overlap);
        self.total_sweeps += u64::from(s.solver.sweeps);
        self.total_candidates += u64::from(s.solver.candidates);
        if s.step >= warmup_steps {
            self.sum_static_pressure += 0.5 * (s.diagnostics.static_xx + s.diagnostics.static_yy);
            self.measured_steps += 1;
        }
    }
}

/// A progress line on stderr, at most once per `interval`.
#[derive(Debug)]
pub struct Progress {
    start: Instant,
    last: Instant,
    interval: Duration,
    start_step: u64,
    recording: Option<Watched>,
}

/// A recording watched by the progress display: its size so far and the projected final size,
/// refined at every flush; once, after the first chunk, the projection is checked against the
/// free space of its file system.
#[derive(Debug)]
struct Watched {
    flushed: Arc<Flushed>,
    /// Steps the finished file will hold (0: not known in advance, adaptive steps).
    total_steps: u64,
    /// Directory whose file system holds the recording.
    dir: PathBuf,
    checked: bool,
}

impl Progress {
    /// A progress display refreshed every `interval`.
    pub fn new(interval: Duration) -> Progress {
        let now = Instant::now();
        Progress {
            start: now,
            last: now,
            interval,
            start_step: 0,
            recording: None,
        }
    }

    /// Shows the size of the recording behind `flushed` (in `dir`) on the progress line, with
    /// its projected final size for `total_steps` recorded steps (0: unknown).
    pub fn watch_recording(
        &mut self,
        flushed: Option<Arc<Flushed>>,
        total_steps: u64,
        dir: PathBuf,
    ) -> &mut Progress {
        self.recording = flushed.map(|flushed| Watched {
            flushed,
            total_steps,
            dir,
            checked: false,
        });
        self
    }

    /// The recording part of the progress line (empty before the first chunk), and a warning
    /// once if the projected final size exceeds the free space left.
    fn recording_status(&mut self) -> (String, Option<String>) {
        let Some(r) = self.recording.as_mut() else {
            return (String::new(), None);
        };
        let (steps, bytes) = r.flushed.get();
        if steps == 0 {
            return (String::new(), None);
        }
        if r.total_steps == 0 {
            return (
                format!("  rec {}", crate::budget::human_bytes(bytes as f64)),
                None,
            );
        }
        let projected = bytes as f64 / steps as f64 * r.total_steps as f64;
        let line = format!(
            "  rec {} of ~{}",
            crate::budget::human_bytes(bytes as f64),
            crate::budget::human_bytes(projected)
        );
        let mut warning = None;
        if !r.checked {
            r.checked = true;
            if let Ok(free) = crate::budget::available_space(&r.dir) {
                let more = projected - bytes as f64;
                if more > free as f64 {
                    warning = Some(format!(
                        "warning: after its first chunk the recording is projected to reach {}, \
                         {} more than the {} free in {}",
                        crate::budget::human_bytes(projected),
                        crate::budget::human_bytes(more),
                        crate::budget::human_bytes(free as f64),
                        r.dir.display()
                    ));
                }
            }
        }
        (line, warning)
    }

    fn update(&mut self, w: &World, until: u64, force: bool) {
        let now = Instant::now();
        if !force && now.duration_since(self.last) < self.interval {
            return;
        }
        self.last = now;
        let el = now.duration_since(self.start).as_secs_f64();
        let done = w.step_index().saturating_sub(self.start_step);
        let rate = if el > 0.0 { done as f64 / el } else { 0.0 };
        let left = until.saturating_sub(w.step_index());
        let eta = if rate > 0.0 {
            left as f64 / rate
        } else {
            f64::NAN
        };
        let v = w.view();
        let p = 0.5 * (v.diagnostics.static_xx + v.diagnostics.static_yy);
        let (rec, warning) = self.recording_status();
        let mut e = std::io::stderr().lock();
        if let Some(warning) = warning {
            let _ = writeln!(e, "\n{warning}");
        }
        // Adaptive steps (until = 0): the step count is unknown, show Δt instead of an ETA.
        if until == 0 {
            let _ = write!(
                e,
                "\rstep {} time {:.4} strain {:.3}  {:.0} steps/s  Δt {:.2e}  p^s {:.4e}  sweeps {}  overlap {:.2e}{rec}   ",
                w.step_index(),
                v.time,
                v.strain,
                rate,
                v.dt,
                p,
                v.solver.sweeps,
                v.solver.max_overlap
            );
            if force {
                let _ = writeln!(e);
            }
            return;
        }
        let _ = write!(
            e,
            "\rstep {}/{} strain {:.3}  {:.0} steps/s  p^s {:.4e}  sweeps {}  overlap {:.2e}  ETA {:.0} s{rec}   ",
            w.step_index(),
            until,
            v.strain,
            rate,
            p,
            v.solver.sweeps,
            v.solver.max_overlap,
            eta
        );
        if force {
            let _ = writeln!(e);
        }
    }
}

/// Advances `world` to step `until`, handing every new step to `sink`. The caller hands the
/// initial state (step 0) of a fresh run to the sink itself if it wants it recorded
/// (see [`emit_current`]). `warmup_steps` only affects the summary's mean pressure.
pub fn run_until<S>(
    world: &mut World,
    until: u64,
    warmup_steps: u64,
    sink: &mut S,
    progress: Option<&mut Progress>,
) -> Result<RunSummary, RunError<S::Error>>
where
    S: StepSink,
    S::Error: std::error::Error + 'static,
{
    run_while(
        world,
        |w| w.step_index() < until,
        until,
        warmup_steps,
        sink,
        progress,
    )
}

/// Advances `world` to the end of `scene`'s run (step `total_steps` with fixed steps, the end
/// time with adaptive steps), handing every new step to `sink`.
pub fn run_scene<S>(
    world: &mut World,
    scene: &ResolvedScene,
    sink: &mut S,
    progress: Option<&mut Progress>,
) -> Result<RunSummary, RunError<S::Error>>
where
    S: StepSink,
    S::Error: std::error::Error + 'static,
{
    let total = scene.total_steps;
    run_while(
        world,
        |w| !w.finished(total),
        total,
        scene.warmup_steps,
        sink,
        progress,
    )
}

fn run_while<S>(
    world: &mut World,
    more: impl Fn(&World) -> bool,
    until: u64,
    warmup_steps: u64,
    sink: &mut S,
    mut progress: Option<&mut Progress>,
) -> Result<RunSummary, RunError<S::Error>>
where
    S: StepSink,
    S::Error: std::error::Error + 'static,
{
    let start = Instant::now();
    let mut summary = RunSummary::default();
    if let Some(p) = progress.as_deref_mut() {
        p.start_step = world.step_index();
        p.start = start;
    }
    sink.begin().map_err(RunError::Sink)?;
    let r = steps_into(
        world,
        &more,
        until,
        warmup_steps,
        sink,
        &mut progress,
        &mut summary,
    );
    let end = match (&r, summary.stopped_at) {
        (Err(_), _) => RunEnd::Failed,
        (Ok(()), Some(_)) => RunEnd::Stopped,
        (Ok(()), None) => RunEnd::Completed,
    };
    // Told on failure too (the recorder closes its file); the run's error comes first.
    let f = sink.finish(end).map_err(RunError::Sink);
    r?;
    f?;
    if let Some(p) = progress {
        p.update(world, until, true);
    }
    summary.wall = start.elapsed();
    Ok(summary)
}

/// The step loop of [`run_while`].
fn steps_into<S>(
    world: &mut World,
    more: &impl Fn(&World) -> bool,
    until: u64,
    warmup_steps: u64,
    sink: &mut S,
    progress: &mut Option<&mut Progress>,
    summary: &mut RunSummary,
) -> Result<(), RunError<S::Error>>
where
    S: StepSink,
    S::Error: std::error::Error + 'static,
{
    while more(world) {
        let r = world.step();
        let v = world.view();
        summary.record(&v, warmup_steps);
        // The failed step is still handed to the sink, so a blow-up is recorded.
        let flow = sink.step(&v).map_err(RunError::Sink)?;
        r?;
        if flow.is_break() {
            summary.stopped_at = Some(v.step);
            break;
        }
        if let Some(p) = progress.as_deref_mut() {
            p.update(world, until, false);
        }
    }
    Ok(())
}

/// Hands the current state of `world` to `sink` (the initial state of a fresh run).
pub fn emit_current<S: StepSink>(world: &World, sink: &mut S) -> Result<(), S::Error> {
    // The initial state cannot stop a run that has not started.
    sink.step(&world.view()).map(|_| ())
}
