//! Pre-collisional velocity correlation (paper Fig. 4 insets): for every pair of grains a, b
//! whose centres are within `vcorr_radius` (1.8 σ) of each other (minimum image, Lees–Edwards
//! aware), the product of the normal components of their fluctuating velocities,
//! (δv_a · n̂_ab)(δv_b · n̂_ab), n̂_ab = (r_b' − r_a)/|r_b' − r_a|. Pairs engaged in a
//! collision episode ([`crate::episodes`]: an impulse during the step that produced this state,
//! or an episode still open at its end, i.e. not yet separated by ε since their last impulse)
//! are excluded, so the velocities are pre-collisional: the pairs counted approach each other
//! without having touched since they last separated. δv is invariant under the
//! Lees–Edwards image map (the image moves with the shifted mean flow), so pairs across the
//! sheared boundary need no velocity correction.
//!
//! Series `dv1dv2` = mean product over the step's pairs; the summary's `vcorr` is
//! ⟨δv₁δv₂⟩ / δv² with δv² the two-component temperature, as written in the paper (a
//! perfect correlation of the normal components gives 1/2, since ⟨(δv·n̂)²⟩ = δv²/2 for
//! isotropic fluctuations).
//!
//! δv is measured from the affine profile, so a box-sized secondary flow (the layers' mean
//! flow ū_b of the temperature observable) adds itself to both grains of a pair: about
//! ⟨ū²⟩/2 to the product, which is a correlation of the flow, not of the grains' approach
//! (docs/reproduction.md, "The initial placement"). Series `dv1dv2_thermal` is the same mean
//! with δv' = δv − ū_b x̂, each grain's velocity about its layer's mean flow (the layers of
//! `dvx2_mean_flow`, [`MeanFlowLayers`]); the summary's `vcorr_thermal` is it over
//! `dv2_thermal`. The layer means include the grains themselves, which biases it by about
//! −B/(4N) for uncorrelated velocities (B layers: −0.002 at N = 1000, ν = 0.7).

use rayon::prelude::*;

use crate::episodes::key_pair;
use crate::error::Result;
use crate::frames::{Adjacency, Batch, StepData};
use crate::geometry::NeighbourGrid;
use crate::observable::{BatchValues, Inputs, Observable, Series, SeriesSpec};
use crate::observables::temperature::MeanFlowLayers;
use crate::options::RunContext;

/// The velocity-correlation observable.
#[derive(Debug, Default)]
pub struct VelocityCorrelation;

/// Per-thread buffers, reused from one sampled step to the next.
#[derive(Default)]
struct Scratch {
    dvx: Vec<f64>,
    /// δv_x − ū_b of each grain, and the layers' mean flow and counts.
    dvx_thermal: Vec<f64>,
    layer_mean: Vec<f64>,
    layer_n: Vec<u32>,
    grid: NeighbourGrid,
    /// The step's pairs engaged in a collision episode.
    collided: Adjacency,
    /// Scratch: the engaged pairs split into grains.
    ei: Vec<u32>,
    ej: Vec<u32>,
    /// The step's pairs within the radius: (a, b, r_b' − r_a).
    pairs: Vec<(u32, u32, f64, f64)>,
}

/// One step's sums over its pairs.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    /// Σ (δv_a·n̂)(δv_b·n̂).
    sum: f64,
    /// Σ (δv'_a·n̂)(δv'_b·n̂), δv' about the layer's mean flow.
    sum_thermal: f64,
    /// The number of pairs.
    count: f64,
}

/// The sums of one step.
fn sample(sd: &StepData<'_>, ctx: &RunContext, s: &mut Scratch) -> Sample {
    let radius = ctx.opts.vcorr.radius;
    let n = sd.x.len();
    s.dvx.clear();
    s.dvx.extend(
        sd.vx
            .iter()
            .zip(sd.y)
            .map(|(&v, &y)| v - ctx.bx.affine_vx(y)),
    );
    let layers = MeanFlowLayers::new(ctx.bx.ly, ctx.sigma);
    layers.means(sd.y, &s.dvx, &mut s.layer_mean, &mut s.layer_n);
    s.dvx_thermal.clear();
    s.dvx_thermal.extend(
        s.dvx
            .iter()
            .zip(sd.y)
            .map(|(&u, &y)| u - s.layer_mean[layers.of(y)]),
    );
    // Pairs engaged in an episode (i < j, as the grid's a < b).
    s.ei.clear();
    s.ej.clear();
    for &k in sd.engaged {
        let (i, j) = key_pair(k);
        s.ei.push(i);
        s.ej.push(j);
    }
    s.collided.build(n, &s.ei, &s.ej);
    s.grid.build(&ctx.bx, sd.x, sd.y, radius);
    // The pairs first (a tiny closure the grid's loops inline), then the products in one
    // loop.
    let pairs = &mut s.pairs;
    pairs.clear();
    s.grid.for_each_pair(
        &ctx.bx,
        sd.x,
        sd.y,
        sd.lees_edwards_offset,
        radius,
        |a, b, dx, dy| {
            pairs.push((a as u32, b as u32, dx, dy));
        },
    );
    let (dvx, dvx_thermal, collided) = (&s.dvx, &s.dvx_thermal, &s.collided);
    let (mut sum, mut sum_thermal, mut count) = (0.0, 0.0, 0usize);
    for &(a, b, dx, dy) in pairs.iter() {
        let r2 = dx * dx + dy * dy;
        if r2 == 0.0 || collided.contains(a, b) {
            continue;
        }
        let (a, b) = (a as usize, b as usize);
        // (δv_a·n̂)(δv_b·n̂) with n̂ = d/|d|: (δv_a·d)(δv_b·d)/|d|², no square root.
        let (wa, wb) = (sd.vy[a] * dy, sd.vy[b] * dy);
        sum += (dvx[a] * dx + wa) * (dvx[b] * dx + wb) / r2;
        sum_thermal += (dvx_thermal[a] * dx + wa) * (dvx_thermal[b] * dx + wb) / r2;
        count += 1;
    }
    Sample {
        sum,
        sum_thermal,
        count: count as f64,
    }
}

/// Options of the velocity correlation (`AnalysisOptions::vcorr`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VcorrOptions {
    /// Radius of the disk around each grain, in σ (paper: 1.8).
    pub radius: f64,
    /// Compute it every this many steps (1 = every step).
    pub stride: u64,
}

impl Default for VcorrOptions {
    fn default() -> Self {
        Self {
            radius: 1.8,
            stride: 5,
        }
    }
}

impl VcorrOptions {
    /// Checks the values, naming the CLI option.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(format!(
                "--vcorr-radius must be > 0 (σ), got {}",
                self.radius
            ));
        }
        if self.stride == 0 {
            return Err("--vcorr-stride must be ≥ 1".into());
        }
        Ok(())
    }
}

crate::declare_series! {
    DV1DV2 = SeriesSpec::new(
        "dv1dv2",
        "σ²/t²",
        "⟨(δv_a·n̂)(δv_b·n̂)⟩ over pairs within the vcorr radius not in a collision episode",
    );
    DV1DV2_THERMAL = SeriesSpec::new(
        "dv1dv2_thermal",
        "σ²/t²",
        "dv1dv2 with each δv taken about its layer's mean flow (δv − ū_b x̂, the layers of \
         dvx2_mean_flow)",
    );
    VCORR_PAIRS = SeriesSpec::new(
        "vcorr_pairs",
        "1",
        "pairs in the velocity-correlation average",
    )
    .series_only();
}

impl Observable for VelocityCorrelation {
    fn name(&self) -> &'static str {
        "vcorr"
    }
    /// Reads the pairs engaged in an episode (left out of the pre-collision pairs).
    fn inputs(&self) -> Inputs {
        Inputs {
            episodes: true,
            ..Inputs::NONE
        }
    }

    fn series(&self) -> &'static [Series] {
        SERIES
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let stride = ctx.opts.vcorr.stride;
        let start = ctx.range.start;
        let sampled: Vec<usize> = (0..batch.len())
            .filter(|&k| (batch.step(k).step - start).is_multiple_of(stride))
            .collect();
        let res: Vec<(usize, Sample)> = sampled
            .par_iter()
            .map_init(Scratch::default, |scratch, &k| {
                (k, sample(&batch.step(k), ctx, scratch))
            })
            .collect();
        let mut out = BatchValues::undefined(SERIES, batch.len());
        for (k, sample) in res {
            let Sample {
                sum,
                sum_thermal,
                count,
            } = sample;
            out.set(DV1DV2, k, (count > 0.0).then(|| sum / count));
            out.set(
                DV1DV2_THERMAL,
                k,
                (count > 0.0).then(|| sum_thermal / count),
            );
            out.set(VCORR_PAIRS, k, Some(count));
        }
        Ok(out)
    }
}
