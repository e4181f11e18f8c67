//! Contacts and collisions.
//!
//! - `contacts`, `z`: active contacts C (impulse > 0) and the coordination 2C/N.
//! - `collisions`, `omega`: collision episodes ([`crate::episodes`], threshold ε =
//!   `--episode-threshold`) starting at the step, and the collision frequency per grain
//!   ω = 2 N_start / (N Δt) (each collision involves two grains), the ω of the paper's Eq. 6.
//!   A property of the flow: it converges as Δt → 0 (at given ε).
//! - `omega_eps_1e_4`, `omega_eps_1e_3`, `omega_eps_1e_2`: the same at ε = 10⁻⁴, 10⁻³,
//!   10⁻² σ, so that the ε-dependence of ω is visible in every summary.
//! - `new_contacts`, `omega_steps`: the per-step count (pairs active now and not at the
//!   previous step) and its frequency. **Method-dependent**: in dense flow it counts the
//!   solver's flicker and grows without bound as Δt → 0; kept for comparison.
//!
//! All are null at the first analysed step, whose history was not read.

use crate::episodes::SENSITIVITY_THRESHOLDS;
use crate::error::Result;
use crate::frames::Batch;
use crate::observable::{BatchValues, Inputs, Observable, Series, SeriesSpec};
use crate::options::RunContext;

/// The collision observable.
#[derive(Debug, Default)]
pub struct Collisions;

crate::declare_series! {
    CONTACTS = SeriesSpec::new("contacts", "1", "active contacts (impulse > 0) per step");
    Z = SeriesSpec::new("z", "1", "coordination number 2 C / N");
    COLLISIONS = SeriesSpec::new(
        "collisions",
        "1",
        "collision episodes starting at the step (separation threshold ε)",
    );
    OMEGA = SeriesSpec::new(
        "omega",
        "1/t",
        "collision frequency per grain ω = 2 N_episodes / (N Δt) at threshold ε (Eq. 6)",
    );
    OMEGA_EPS_1E_4 = SeriesSpec::new(
        "omega_eps_1e_4",
        "1/t",
        "ω of episodes with threshold ε = 1e-4 σ",
    );
    OMEGA_EPS_1E_3 = SeriesSpec::new(
        "omega_eps_1e_3",
        "1/t",
        "ω of episodes with threshold ε = 1e-3 σ",
    );
    OMEGA_EPS_1E_2 = SeriesSpec::new(
        "omega_eps_1e_2",
        "1/t",
        "ω of episodes with threshold ε = 1e-2 σ",
    );
    NEW_CONTACTS = SeriesSpec::new(
        "new_contacts",
        "1",
        "pairs active now but not at the previous step (Δt-dependent)",
    );
    OMEGA_STEPS = SeriesSpec::new(
        "omega_steps",
        "1/t",
        "per-step count 2 N_new / (N Δt): counts solver flicker, Δt-dependent in dense flow",
    );
}

/// ω at each of [`SENSITIVITY_THRESHOLDS`], in that order.
pub const OMEGA_SENSITIVITY: [Series; 3] = [OMEGA_EPS_1E_4, OMEGA_EPS_1E_3, OMEGA_EPS_1E_2];

impl Observable for Collisions {
    fn name(&self) -> &'static str {
        "collisions"
    }
    /// Reads episode starts at every threshold, and the per-step count from `was_active_prev`.
    fn inputs(&self) -> Inputs {
        Inputs::ALL
    }

    fn series(&self) -> &'static [Series] {
        SERIES
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let mut out = BatchValues::new(SERIES, batch.len());
        let nf = ctx.n as f64;
        let count = |flags: &[bool]| flags.iter().filter(|&&f| f).count() as f64;
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let c = sd.i.len() as f64;
            let freq = |n: f64| 2.0 * n / (nf * sd.dt);
            out.push(CONTACTS, c);
            out.push(Z, 2.0 * c / nf);
            if sd.episode_known {
                let starts = count(sd.episode_start);
                out.push(COLLISIONS, starts);
                out.push(OMEGA, freq(starts));
                for (t, s) in OMEGA_SENSITIVITY.into_iter().enumerate() {
                    out.push(s, freq(count(batch.sensitivity_starts(t, k))));
                }
            } else {
                out.push_undefined(&[COLLISIONS, OMEGA]);
                out.push_undefined(&OMEGA_SENSITIVITY);
            }
            if sd.has_prev {
                let new = sd.was_active_prev.iter().filter(|&&w| !w).count() as f64;
                out.push(NEW_CONTACTS, new);
                out.push(OMEGA_STEPS, freq(new));
            } else {
                out.push_undefined(&[NEW_CONTACTS, OMEGA_STEPS]);
            }
        }
        Ok(out)
    }
}

// One ω series per sensitivity threshold.
const _: () = assert!(OMEGA_SENSITIVITY.len() == SENSITIVITY_THRESHOLDS.len());
