//! Granular temperature δv² = (1/N) Σ_i |v_i − γ̇ (y_i − L_y/2) x̂|² (both components, number
//! mean) and p* = n m̄ δv²/2 (paper, text of Eq. 5).

use crate::error::Result;
use crate::frames::Batch;
use crate::observable::{BatchValues, Observable, SeriesSpec};
use crate::options::RunContext;

/// The temperature observable.
#[derive(Debug, Default)]
pub struct Temperature;

impl Observable for Temperature {
    fn name(&self) -> &'static str {
        "temperature"
    }

    fn series(&self) -> Vec<SeriesSpec> {
        vec![
            SeriesSpec::new(
                "dv2",
                "σ²/t²",
                "granular temperature δv² = ⟨|δv|²⟩ per grain, both components",
            ),
            SeriesSpec::new("dvx2", "σ²/t²", "⟨δv_x²⟩ per grain").series_only(),
            SeriesSpec::new("dvy2", "σ²/t²", "⟨δv_y²⟩ per grain").series_only(),
            SeriesSpec::new("p_star", "m/t²", "p* = n m̄ δv²/2 (Eq. 5)"),
        ]
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let mut out: BatchValues = crate::observable::with_capacity(4, batch.len());
        let nf = ctx.n as f64;
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let (mut sx, mut sy) = (0.0, 0.0);
            for g in 0..sd.x.len() {
                let ux = sd.vx[g] - ctx.bx.affine_vx(sd.y[g]);
                sx += ux * ux;
                sy += sd.vy[g] * sd.vy[g];
            }
            let dv2 = (sx + sy) / nf;
            let vals = [
                dv2,
                sx / nf,
                sy / nf,
                0.5 * ctx.number_density * ctx.mean_mass * dv2,
            ];
            for (col, v) in out.iter_mut().zip(vals) {
                col.push(v.is_finite().then_some(v));
            }
        }
        Ok(out)
    }
}
