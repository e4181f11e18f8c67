//! Granular temperature δv² = (1/N) Σ_i |v_i − γ̇ (y_i − L_y/2) x̂|² (both components, number
//! mean) and p* = n m̄ δv²/2 (paper, text of Eq. 5).

use crate::error::Result;
use crate::frames::Batch;
use crate::observable::{BatchValues, Inputs, Observable, Series, SeriesSpec};
use crate::options::RunContext;

/// The temperature observable.
#[derive(Debug, Default)]
pub struct Temperature;

crate::declare_series! {
    DV2 = SeriesSpec::new(
        "dv2",
        "σ²/t²",
        "granular temperature δv² = ⟨|δv|²⟩ per grain, both components",
    );
    DVX2 = SeriesSpec::new("dvx2", "σ²/t²", "⟨δv_x²⟩ per grain").series_only();
    DVY2 = SeriesSpec::new("dvy2", "σ²/t²", "⟨δv_y²⟩ per grain").series_only();
    P_STAR = SeriesSpec::new("p_star", "m/t²", "p* = n m̄ δv²/2 (Eq. 5)");
}

impl Observable for Temperature {
    fn name(&self) -> &'static str {
        "temperature"
    }
    /// Reads the recorded grains only.
    fn inputs(&self) -> Inputs {
        Inputs::NONE
    }

    fn series(&self) -> &'static [Series] {
        SERIES
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let mut out = BatchValues::new(SERIES, batch.len());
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
            out.push(DV2, dv2);
            out.push(DVX2, sx / nf);
            out.push(DVY2, sy / nf);
            out.push(P_STAR, 0.5 * ctx.number_density * ctx.mean_mass * dv2);
        }
        Ok(out)
    }
}
