//! Where steps go: the engine does no I/O, it hands every step to a [`StepSink`] (in the style
//! of ripgrep's `Sink`). The MCAP recorder (`crate::record::McapSink`) is one sink; the
//! in-memory [`MemorySink`] serves tests.
//!
//! Steps are handed over as `grainflow_format::StepView`, borrowed columns of the engine's
//! arrays: the recorder encodes them without copying, and tests keep owned copies as the
//! format's `proto::Step` ([`OwnedStep`]).

pub use grainflow_format::proto::{Diagnostics, SolverStats, Step as OwnedStep};
pub use grainflow_format::{ContactsView, GrainsView, StepView};

/// Receives every step of a run.
pub trait StepSink {
    /// Error a sink can fail with (stops the run).
    type Error;
    /// Called once per step, in order, starting with the initial state (step 0) for a fresh run.
    fn step(&mut self, step: &StepView<'_>) -> Result<(), Self::Error>;
}

/// A sink that discards everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct NullSink;

impl StepSink for NullSink {
    type Error = std::convert::Infallible;
    fn step(&mut self, _: &StepView<'_>) -> Result<(), Self::Error> {
        Ok(())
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
    fn step(&mut self, s: &StepView<'_>) -> Result<(), Self::Error> {
        if s.step.is_multiple_of(self.stride) {
            self.steps.push(s.to_owned_step());
        }
        self.solver.push(s.solver);
        self.diagnostics.push(s.diagnostics);
        Ok(())
    }
}

/// Any `FnMut(&StepView)` is a sink.
pub struct FnSink<F>(pub F);

impl<F: FnMut(&StepView<'_>)> StepSink for FnSink<F> {
    type Error = std::convert::Infallible;
    fn step(&mut self, s: &StepView<'_>) -> Result<(), Self::Error> {
        (self.0)(s);
        Ok(())
    }
}
