//! Pre-collisional velocity correlation (paper Fig. 4 insets): for every pair of grains a, b
//! whose centres are within `vcorr_radius` (1.8 σ) of each other (minimum image, Lees–Edwards
//! aware), the product of the normal components of their fluctuating velocities,
//! (δv_a · n̂_ab)(δv_b · n̂_ab), n̂_ab = (r_b' − r_a)/|r_b' − r_a|. Pairs that carried an
//! impulse during the step that produced this state (they have just collided) are excluded, so
//! the velocities are pre-collisional for the next step. δv is invariant under the
//! Lees–Edwards image map (the image moves with the shifted mean flow), so pairs across the
//! sheared boundary need no velocity correction.
//!
//! Series `dv1dv2` = mean product over the step's pairs; the summary's `vcorr` is
//! ⟨δv₁δv₂⟩ / δv² with δv² the two-component temperature, as written in the paper (a
//! perfect correlation of the normal components gives 1/2, since ⟨(δv·n̂)²⟩ = δv²/2 for
//! isotropic fluctuations).

use rayon::prelude::*;

use crate::error::Result;
use crate::frames::Batch;
use crate::geometry::NeighbourGrid;
use crate::observable::{BatchValues, Observable, SeriesSpec};
use crate::options::RunContext;

/// The velocity-correlation observable.
#[derive(Debug, Default)]
pub struct VelocityCorrelation;

fn pair_key(i: usize, j: usize) -> u64 {
    ((i as u64) << 32) | j as u64
}

impl Observable for VelocityCorrelation {
    fn name(&self) -> &'static str {
        "vcorr"
    }

    fn series(&self) -> Vec<SeriesSpec> {
        vec![
            SeriesSpec::new(
                "dv1dv2",
                "σ²/t²",
                "⟨(δv_a·n̂)(δv_b·n̂)⟩ over non-colliding pairs within the vcorr radius",
            ),
            SeriesSpec::new(
                "vcorr_pairs",
                "1",
                "pairs in the velocity-correlation average",
            )
            .series_only(),
        ]
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        let radius = ctx.opts.vcorr_radius;
        let stride = ctx.opts.vcorr_stride;
        let start = ctx.range.start;
        let steps: Vec<usize> = (0..batch.len()).collect();
        let res: Vec<Option<(f64, f64)>> = steps
            .par_iter()
            .map(|&k| {
                let sd = batch.step(k);
                if !(sd.step - start).is_multiple_of(stride) {
                    return None;
                }
                let dvx: Vec<f64> = sd
                    .vx
                    .iter()
                    .zip(sd.y)
                    .map(|(&v, &y)| v - ctx.bx.affine_vx(y))
                    .collect();
                let mut excluded: Vec<u64> = sd
                    .ci
                    .iter()
                    .zip(sd.cj)
                    .map(|(&i, &j)| pair_key(i as usize, j as usize))
                    .collect();
                excluded.sort_unstable();
                let mut grid = NeighbourGrid::default();
                grid.build(&ctx.bx, sd.x, sd.y, radius);
                let (mut sum, mut count) = (0.0, 0usize);
                grid.for_each_pair(&ctx.bx, sd.x, sd.y, sd.delta, radius, |a, b, dx, dy| {
                    if excluded.binary_search(&pair_key(a, b)).is_ok() {
                        return;
                    }
                    let r = (dx * dx + dy * dy).sqrt();
                    if r == 0.0 {
                        return;
                    }
                    let (nx, ny) = (dx / r, dy / r);
                    let va = dvx[a] * nx + sd.vy[a] * ny;
                    let vb = dvx[b] * nx + sd.vy[b] * ny;
                    sum += va * vb;
                    count += 1;
                });
                Some((sum, count as f64))
            })
            .collect();
        let mut out: BatchValues = crate::observable::with_capacity(2, batch.len());
        for r in res {
            match r {
                Some((s, c)) => {
                    out[0].push((c > 0.0).then(|| s / c));
                    out[1].push(Some(c));
                }
                None => {
                    out[0].push(None);
                    out[1].push(None);
                }
            }
        }
        Ok(out)
    }
}
