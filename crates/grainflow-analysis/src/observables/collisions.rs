//! Contacts and collisions: number of active contacts, coordination z = 2 C / N, new contacts
//! (a pair active at this step that was not at the previous step: one collision, counted once
//! per pair) and the collision frequency per grain ω = 2 N_new / (N Δt) (each collision
//! involves two grains), the ω of the paper's Eq. 6. Undefined (null) at the first step of a
//! selection, whose previous step was not read.

use crate::error::Result;
use crate::frames::Batch;
use crate::observable::{BatchValues, Observable, SeriesSpec};
use crate::options::RunContext;

/// The collision observable.
#[derive(Debug, Default)]
pub struct Collisions;

impl Observable for Collisions {
    fn name(&self) -> &'static str {
        "collisions"
    }

    fn series(&self) -> Vec<SeriesSpec> {
        vec![
            SeriesSpec::new("contacts", "1", "active contacts (impulse > 0) per step"),
            SeriesSpec::new("z", "1", "coordination number 2 C / N"),
            SeriesSpec::new(
                "new_contacts",
                "1",
                "pairs active now but not at the previous step",
            ),
            SeriesSpec::new(
                "omega",
                "1/t",
                "collision frequency per grain ω = 2 N_new / (N Δt) (Eq. 6)",
            ),
        ]
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let mut out: BatchValues = crate::observable::with_capacity(4, batch.len());
        let nf = ctx.n as f64;
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let c = sd.ci.len() as f64;
            out[0].push(Some(c));
            out[1].push(Some(2.0 * c / nf));
            if sd.has_prev {
                let new = sd.was_active_prev.iter().filter(|&&w| !w).count() as f64;
                out[2].push(Some(new));
                out[3].push(Some(2.0 * new / (nf * ctx.dt)));
            } else {
                out[2].push(None);
                out[3].push(None);
            }
        }
        Ok(out)
    }
}
