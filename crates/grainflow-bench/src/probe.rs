//! A sink that keeps the solver statistics of every step (sweeps, convergence, overlaps,
//! non-finite values) for the error and convergence studies; the observables themselves come
//! from the analysis of the recording (`recorded.rs`), with the definitions of
//! docs/observables.md.

use grainflow_sim::{ResolvedScene, StepView};

/// Collects the solver statistics of every step, and counts the steps from `from` on.
pub struct Probe {
    from: u64,
    /// Steps seen (all, warm-up included).
    pub steps: u64,
    /// Steps measured (from `from` on).
    pub measured: u64,
    /// Sweeps over the measured steps.
    pub sweeps: u64,
    /// Steps whose solver did not converge (all steps).
    pub unconverged: u64,
    /// Largest end-of-step overlap, in σ (all steps).
    pub max_overlap: f64,
    /// Whether any recorded number was not finite.
    pub non_finite: bool,
}

impl Probe {
    /// A probe for `scene` measuring from step index `from` (≥ 1) on.
    pub fn new(_scene: &ResolvedScene, from: u64) -> Probe {
        Probe {
            from,
            steps: 0,
            measured: 0,
            sweeps: 0,
            unconverged: 0,
            max_overlap: 0.0,
            non_finite: false,
        }
    }

    /// Takes one step.
    pub fn observe(&mut self, s: &StepView<'_>) {
        self.steps += 1;
        let st = s.solver;
        if !st.converged {
            self.unconverged += 1;
        }
        self.max_overlap = self.max_overlap.max(st.max_overlap);
        let g = &s.grains;
        let d = s.diagnostics;
        let finite =
            g.x.iter()
                .chain(g.y)
                .chain(g.vx)
                .chain(g.vy)
                .chain(s.contacts.impulse)
                .all(|v| v.is_finite())
                && [
                    d.static_xx,
                    d.static_xy,
                    d.static_yy,
                    d.collisional_xx,
                    d.collisional_yy,
                ]
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            self.non_finite = true;
        }
        if s.step >= self.from {
            self.measured += 1;
            self.sweeps += u64::from(st.sweeps);
        }
    }
}
