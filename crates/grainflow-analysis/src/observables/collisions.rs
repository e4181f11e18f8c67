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
use crate::observable::{BatchValues, Observable, SeriesSpec};
use crate::options::RunContext;

/// The collision observable.
#[derive(Debug, Default)]
pub struct Collisions;

/// Summary names of ω at [`SENSITIVITY_THRESHOLDS`], in that order.
pub const OMEGA_SENSITIVITY: [&str; 3] = ["omega_eps_1e_4", "omega_eps_1e_3", "omega_eps_1e_2"];

impl Observable for Collisions {
    fn name(&self) -> &'static str {
        "collisions"
    }

    fn series(&self) -> Vec<SeriesSpec> {
        let mut s = vec![
            SeriesSpec::new("contacts", "1", "active contacts (impulse > 0) per step"),
            SeriesSpec::new("z", "1", "coordination number 2 C / N"),
            SeriesSpec::new(
                "collisions",
                "1",
                "collision episodes starting at the step (separation threshold ε)",
            ),
            SeriesSpec::new(
                "omega",
                "1/t",
                "collision frequency per grain ω = 2 N_episodes / (N Δt) at threshold ε (Eq. 6)",
            ),
        ];
        const DESCRIPTIONS: [&str; 3] = [
            "ω of episodes with threshold ε = 1e-4 σ",
            "ω of episodes with threshold ε = 1e-3 σ",
            "ω of episodes with threshold ε = 1e-2 σ",
        ];
        for (name, description) in OMEGA_SENSITIVITY.into_iter().zip(DESCRIPTIONS) {
            s.push(SeriesSpec::new(name, "1/t", description));
        }
        s.push(SeriesSpec::new(
            "new_contacts",
            "1",
            "pairs active now but not at the previous step (Δt-dependent)",
        ));
        s.push(SeriesSpec::new(
            "omega_steps",
            "1/t",
            "per-step count 2 N_new / (N Δt): counts solver flicker, Δt-dependent in dense flow",
        ));
        s
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let mut out: BatchValues = crate::observable::with_capacity(9, batch.len());
        let nf = ctx.n as f64;
        let count = |flags: &[bool]| flags.iter().filter(|&&f| f).count() as f64;
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let c = sd.i.len() as f64;
            let freq = |n: f64| 2.0 * n / (nf * sd.dt);
            out[0].push(Some(c));
            out[1].push(Some(2.0 * c / nf));
            if sd.episode_known {
                let starts = count(sd.episode_start);
                out[2].push(Some(starts));
                out[3].push(Some(freq(starts)));
                for t in 0..SENSITIVITY_THRESHOLDS.len() {
                    out[4 + t].push(Some(freq(count(batch.sensitivity_starts(t, k)))));
                }
            } else {
                for col in &mut out[2..7] {
                    col.push(None);
                }
            }
            if sd.has_prev {
                let new = sd.was_active_prev.iter().filter(|&&w| !w).count() as f64;
                out[7].push(Some(new));
                out[8].push(Some(freq(new)));
            } else {
                out[7].push(None);
                out[8].push(None);
            }
        }
        Ok(out)
    }
}
