//! Where steps go: the engine does no I/O, it hands every step to a [`StepSink`] (in the style
//! of ripgrep's `Sink`: `begin`, `step` — which may stop the run — and `finish`). The MCAP
//! recorder (`crate::record::McapSink`) is an ordinary sink that closes its file in `finish`;
//! the in-memory [`MemorySink`] serves tests; [`StopWhen`] ends a run on a condition.
//!
//! Steps are handed over as `grainflow_format::StepView`, borrowed columns of the engine's
//! arrays: the recorder encodes them without copying, and tests keep owned copies as the
//! format's `proto::Step` ([`OwnedStep`]).

pub use grainflow_format::proto::{Diagnostics, SolverStats, Step as OwnedStep};
pub use grainflow_format::{ContactsView, GrainsView, StepView};
pub use std::ops::ControlFlow;

/// Receives every step of a run, in the manner of ripgrep's `Sink`: the run calls
/// [`begin`](Self::begin) once, [`step`](Self::step) for every step in order, and
/// [`finish`](Self::finish) once at the end, whether the run completed, was stopped by the
/// sink, or failed. A sink stops a run by returning [`ControlFlow::Break`] from `step`.
pub trait StepSink {
    /// Error a sink can fail with (stops the run).
    type Error;
    /// Called once before the run computes its first step (default: nothing).
    fn begin(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    /// Called once per step, in order, starting with the initial state (step 0) for a fresh
    /// run; `Ok(ControlFlow::Break(()))` ends the run after this step.
    fn step(&mut self, step: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error>;
    /// Called once when the run ends, with how it ended (default: nothing). Called on a failed
    /// run too, so that a sink can close what it holds (the recorder closes its file).
    fn finish(&mut self, end: RunEnd) -> Result<(), Self::Error> {
        let _ = end;
        Ok(())
    }
}

/// How a run ended, as told to [`StepSink::finish`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// It reached its planned end.
    Completed,
    /// The sink stopped it (its `step` returned `ControlFlow::Break`).
    Stopped,
    /// The engine or the sink failed.
    Failed,
}

/// A sink that discards everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct NullSink;

impl StepSink for NullSink {
    type Error = std::convert::Infallible;
    fn step(&mut self, _: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error> {
        Ok(ControlFlow::Continue(()))
    }
}

/// Keeps every step in memory (or only every `stride`-th, plus the per-step statistics).
#[derive(Clone, Debug)]
pub struct MemorySink {
    /// Keep the full step when `step % stride == 0`.
    pub stride: u64,
    /// The kept steps.
    pub steps: Vec<OwnedStep>,
    /// Solver statistics of every step.
    pub solver: Vec<SolverStats>,
    /// Diagnostics of every step.
    pub diagnostics: Vec<Diagnostics>,
}

impl Default for MemorySink {
    fn default() -> Self {
        MemorySink::new()
    }
}

impl MemorySink {
    /// Keeps every step.
    pub fn new() -> MemorySink {
        MemorySink::with_stride(1)
    }
    /// Keeps every `stride`-th step in full (stats of all steps).
    pub fn with_stride(stride: u64) -> MemorySink {
        MemorySink {
            stride: stride.max(1),
            steps: Vec::new(),
            solver: Vec::new(),
            diagnostics: Vec::new(),
        }
    }
}

impl StepSink for MemorySink {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error> {
        if s.step.is_multiple_of(self.stride) {
            self.steps.push(s.to_owned_step());
        }
        self.solver.push(s.solver);
        self.diagnostics.push(s.diagnostics);
        Ok(ControlFlow::Continue(()))
    }
}

/// Any `FnMut(&StepView)` is a sink (it never stops the run).
pub struct FnSink<F>(pub F);

impl<F: FnMut(&StepView<'_>)> StepSink for FnSink<F> {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error> {
        (self.0)(s);
        Ok(ControlFlow::Continue(()))
    }
}

/// A sink that stops the run at the first step for which its `FnMut(&StepView) -> bool`
/// returns true (after that step), e.g. once a steady state or a strain is reached.
pub struct StopWhen<F>(pub F);

impl<F: FnMut(&StepView<'_>) -> bool> StepSink for StopWhen<F> {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<ControlFlow<()>, Self::Error> {
        Ok(if (self.0)(s) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        })
    }
}
