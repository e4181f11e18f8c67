//! Granular temperature δv² = (1/N) Σ_i |v_i − γ̇ (y_i − L_y/2) x̂|² (both components, number
//! mean) and p* = n m̄ δv²/2 (paper, text of Eq. 5).
//!
//! δv is measured from the affine profile, as the paper does. In a large box the mean flow can
//! depart from that profile for tens of strain (a slow, box-sized secondary flow), and δv² then
//! holds the secondary flow's energy besides the grains' agitation. So the observable also splits
//! δv_x² exactly into the two: with ū_b the mean δv_x of the grains in horizontal layer b (layers
//! of [`MEAN_FLOW_LAYER_WIDTH`] σ) and n_b their number,
//! (1/N) Σ_i δv_x,i² = (1/N) Σ_b n_b ū_b² + (1/N) Σ_i (δv_x,i − ū_b(i))²:
//! `dvx2_mean_flow` is the first term, `dv2_thermal` = δv² − `dvx2_mean_flow`. The flow's
//! longest mode along y, ū(y) ≈ a cos 2πy/L_y + b sin 2πy/L_y, is the projection of the layer
//! means on it: a = (2/N) Σ_b n_b ū_b cos θ_b, b likewise with sin, θ_b = 2π (b + ½)/B
//! (`mean_flow_cos`, `mean_flow_sin`): a mean flow seeded by the initial state keeps its phase
//! for tens of strain, a stationary one wanders (docs/bench/secondary_flow.md).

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
    DVX2_MEAN_FLOW = SeriesSpec::new(
        "dvx2_mean_flow",
        "σ²/t²",
        "(1/N) Σ_b n_b ū_b²: the energy of the mean flow's departure from the affine profile, \
         ū_b the mean δv_x in horizontal layers of ≈ 4 σ (noise floor ≈ B/N ⟨δv_x²⟩, B layers)",
    );
    DV2_THERMAL = SeriesSpec::new(
        "dv2_thermal",
        "σ²/t²",
        "δv² − dvx2_mean_flow: the grains' agitation about their layer's mean flow",
    );
    MEAN_FLOW_COS = SeriesSpec::new(
        "mean_flow_cos",
        "σ/t",
        "a of the mean flow's longest mode along y, ū(y) ≈ a cos 2πy/L_y + b sin 2πy/L_y: \
         (2/N) Σ_b n_b ū_b cos 2π(b + ½)/B",
    );
    MEAN_FLOW_SIN = SeriesSpec::new(
        "mean_flow_sin",
        "σ/t",
        "b of the mean flow's longest mode along y: (2/N) Σ_b n_b ū_b sin 2π(b + ½)/B",
    );
}

/// Target width (σ) of the horizontal layers in which the mean flow is measured: the box height
/// is cut into B = ⌊L_y / 4σ⌋ equal layers (at least one). Wide enough to hold tens of grains
/// at the paper's densities (so the layer means' own noise, about B/N of ⟨δv_x²⟩, stays below
/// 1 % from N = 1000 on), narrow enough to resolve a box-sized secondary flow in 7 or more
/// layers from N = 1000 on (L_y ≈ 31 σ at ν = 0.82, 34 σ at ν = 0.7).
pub const MEAN_FLOW_LAYER_WIDTH: f64 = 4.0;

/// The number of layers for a box of height `ly` (σ).
pub fn mean_flow_layers(ly: f64, sigma: f64) -> usize {
    let b = (ly / (MEAN_FLOW_LAYER_WIDTH * sigma)).floor();
    if b.is_finite() && b >= 1.0 {
        b as usize
    } else {
        1
    }
}

/// The horizontal layers in which the mean flow is measured ([`mean_flow_layers`] equal layers
/// of the box height): which layer a grain is in, for every observable that uses the layers'
/// mean flow (`dvx2_mean_flow` here, `dv1dv2_thermal` of the velocity correlation).
#[derive(Debug, Clone, Copy)]
pub struct MeanFlowLayers {
    count: usize,
    per_length: f64,
    ly: f64,
}

impl MeanFlowLayers {
    /// The layers of a box of height `ly` (σ).
    pub fn new(ly: f64, sigma: f64) -> Self {
        let count = mean_flow_layers(ly, sigma);
        Self {
            count,
            per_length: count as f64 / ly,
            ly,
        }
    }

    /// The number of layers B.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The layer holding height `y`. The recorder wraps y into [0, L_y) (`rem_euclid`, a
    /// division, only for a y outside it); `min` catches y · B / L_y rounding up to B.
    #[inline]
    pub fn of(&self, y: f64) -> usize {
        let y = if (0.0..self.ly).contains(&y) {
            y
        } else {
            y.rem_euclid(self.ly)
        };
        ((y * self.per_length) as usize).min(self.count - 1)
    }

    /// The mean of `ux[g]` over the grains g of each layer (0 in an empty layer), from their
    /// heights `y`, into `mean` (B values); `n` is scratch for the counts.
    pub fn means(&self, y: &[f64], ux: &[f64], mean: &mut Vec<f64>, n: &mut Vec<u32>) {
        mean.clear();
        mean.resize(self.count, 0.0);
        n.clear();
        n.resize(self.count, 0);
        for (&y, &u) in y.iter().zip(ux) {
            let b = self.of(y);
            mean[b] += u;
            n[b] += 1;
        }
        for (m, &n) in mean.iter_mut().zip(n.iter()) {
            if n > 0 {
                *m /= f64::from(n);
            }
        }
    }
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
        let layering = MeanFlowLayers::new(ctx.bx.ly, ctx.sigma);
        let layers = layering.count();
        let mut layer_sum = vec![0.0; layers];
        let mut layer_n = vec![0u32; layers];
        // The longest mode's weights at the layers' centres.
        let phase: Vec<(f64, f64)> = (0..layers)
            .map(|b| (std::f64::consts::TAU * (b as f64 + 0.5) / layers as f64).sin_cos())
            .collect();
        for k in 0..batch.len() {
            let sd = batch.step(k);
            let (mut sx, mut sy) = (0.0, 0.0);
            layer_sum.fill(0.0);
            layer_n.fill(0);
            for g in 0..sd.x.len() {
                let ux = sd.vx[g] - ctx.bx.affine_vx(sd.y[g]);
                sx += ux * ux;
                sy += sd.vy[g] * sd.vy[g];
                let b = layering.of(sd.y[g]);
                layer_sum[b] += ux;
                layer_n[b] += 1;
            }
            let mean_flow = layer_sum
                .iter()
                .zip(&layer_n)
                .filter(|&(_, &n)| n > 0)
                .map(|(&s, &n)| s * s / f64::from(n))
                .sum::<f64>()
                / nf;
            let dv2 = (sx + sy) / nf;
            out.push(DV2, dv2);
            out.push(DVX2, sx / nf);
            out.push(DVY2, sy / nf);
            out.push(P_STAR, 0.5 * ctx.number_density * ctx.mean_mass * dv2);
            out.push(DVX2_MEAN_FLOW, mean_flow);
            out.push(DV2_THERMAL, dv2 - mean_flow);
            let (mut a, mut b) = (0.0, 0.0);
            for (&sum, &(sin, cos)) in layer_sum.iter().zip(&phase) {
                a += sum * cos;
                b += sum * sin;
            }
            out.push(MEAN_FLOW_COS, 2.0 * a / nf);
            out.push(MEAN_FLOW_SIN, 2.0 * b / nf);
        }
        Ok(out)
    }
}
