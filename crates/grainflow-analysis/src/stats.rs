//! Steady-state means and error bars.
//!
//! - Primary time series: mean over the selected steps, standard error from
//!   Flyvbjerg–Petersen blocking (repeated pairwise averaging of the series), with the block
//!   size chosen by the criterion of Lee, Needs & Towler (2011) used by `pyblock`: the smallest
//!   blocking level k with 2^{3k} > 2 n (SE_k / SE_0)⁴, where SE_k is the naive standard error
//!   of the level-k block means. When no level with at least [`MIN_BLOCKS`] blocks meets it,
//!   the largest SE among those levels is returned and the estimate is flagged unconverged.
//! - Derived quantities (ratios, χ, p^kt, ⟨ℓ⟩, ...): delete-one-block jackknife over
//!   contiguous blocks of the range (`AnalysisOptions::jackknife_blocks`, default 16).

/// Fewest blocks a blocking level may have to count.
pub const MIN_BLOCKS: usize = 4;

/// Mean and blocking standard error of a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blocked {
    /// Sample mean.
    pub mean: f64,
    /// Standard error of the mean at the chosen blocking level.
    pub error: f64,
    /// Block size (in samples) of the chosen level.
    pub block_size: usize,
    /// Whether the optimal-block criterion was met.
    pub converged: bool,
}

fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 {
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v)
}

/// Flyvbjerg–Petersen blocking of `x`. `None` for an empty series.
pub fn blocking(x: &[f64]) -> Option<Blocked> {
    if x.is_empty() {
        return None;
    }
    let (mean, v0) = mean_var(x);
    let n0 = x.len();
    let se0 = (v0 / n0 as f64).sqrt();
    if x.len() < 2 * MIN_BLOCKS || se0 == 0.0 {
        return Some(Blocked {
            mean,
            error: se0,
            block_size: 1,
            converged: se0 == 0.0,
        });
    }
    let mut data = x.to_vec();
    let mut level = 0u32;
    let mut best = (se0, 1usize);
    loop {
        let n = data.len();
        if n < MIN_BLOCKS {
            break;
        }
        let (_, v) = mean_var(&data);
        let se = (v / n as f64).sqrt();
        if se > best.0 {
            best = (se, 1 << level);
        }
        let lhs = 2f64.powi(3 * level as i32);
        if lhs > 2.0 * n0 as f64 * (se / se0).powi(4) {
            return Some(Blocked {
                mean,
                error: se,
                block_size: 1 << level,
                converged: true,
            });
        }
        data = data.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        level += 1;
    }
    Some(Blocked {
        mean,
        error: best.0,
        block_size: best.1,
        converged: false,
    })
}

/// Jackknife standard error from the full-sample estimate's leave-one-block-out values.
/// `None` if fewer than two are finite.
pub fn jackknife_error(loo: &[Option<f64>]) -> Option<f64> {
    let v: Vec<f64> = loo
        .iter()
        .flatten()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if v.len() < 2 {
        return None;
    }
    let b = v.len() as f64;
    let m = v.iter().sum::<f64>() / b;
    Some(((b - 1.0) / b * v.iter().map(|x| (x - m) * (x - m)).sum::<f64>()).sqrt())
}

/// Sums and counts of a series per jackknife block, to form leave-one-out means.
#[derive(Debug, Clone)]
pub struct BlockSums {
    /// Sum of the values in each block.
    pub sum: Vec<f64>,
    /// Number of values in each block.
    pub count: Vec<usize>,
}

impl BlockSums {
    /// Empty sums for `blocks` blocks.
    pub fn new(blocks: usize) -> Self {
        Self {
            sum: vec![0.0; blocks],
            count: vec![0; blocks],
        }
    }

    /// Adds a value to block `b`.
    pub fn add(&mut self, b: usize, v: f64) {
        self.sum[b] += v;
        self.count[b] += 1;
    }

    /// Mean over all blocks.
    pub fn mean(&self) -> Option<f64> {
        let c: usize = self.count.iter().sum();
        (c > 0).then(|| self.sum.iter().sum::<f64>() / c as f64)
    }

    /// Mean leaving block `b` out.
    pub fn mean_without(&self, b: usize) -> Option<f64> {
        let c: usize = self.count.iter().sum::<usize>() - self.count[b];
        (c > 0).then(|| (self.sum.iter().sum::<f64>() - self.sum[b]) / c as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn blocking_of_white_noise_matches_the_naive_error() {
        let mut r = lcg(7);
        let x: Vec<f64> = (0..1 << 14).map(|_| r()).collect();
        let b = blocking(&x).unwrap();
        let naive = (1.0 / 12.0 / x.len() as f64).sqrt();
        assert!(
            (b.error / naive - 1.0).abs() < 0.2,
            "{} vs {naive}",
            b.error
        );
        assert!(b.converged);
    }

    #[test]
    fn blocking_of_correlated_noise_sees_the_correlation_time() {
        // AR(1) with φ = 0.95: SE = σ_x / √n · √((1+φ)/(1−φ)) ≈ 6.24 × naive.
        let mut r = lcg(11);
        let phi: f64 = 0.95;
        let mut v = 0.0;
        let x: Vec<f64> = (0..1 << 17)
            .map(|_| {
                v = phi * v + r();
                v
            })
            .collect();
        let b = blocking(&x).unwrap();
        let (_, var) = mean_var(&x);
        let expected = (var / x.len() as f64 * (1.0 + phi) / (1.0 - phi)).sqrt();
        assert!(
            (b.error / expected - 1.0).abs() < 0.25,
            "{} vs {expected}",
            b.error
        );
    }

    #[test]
    fn a_drifting_series_finds_no_plateau_and_reports_the_largest_blocking_error() {
        // A linear trend: the block means keep their spread, the naive SE of level k grows
        // like 2^{k/2}, the criterion 2^{3k} > 2n (SE_k/SE_0)⁴ is never met with ≥ 4 blocks.
        let x: Vec<f64> = (0..4096).map(f64::from).collect();
        let b = blocking(&x).unwrap();
        assert!(!b.converged);
        let mut data = x.clone();
        let mut largest: f64 = 0.0;
        while data.len() >= MIN_BLOCKS {
            let (_, v) = mean_var(&data);
            largest = largest.max((v / data.len() as f64).sqrt());
            data = data.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        }
        assert_eq!(b.error, largest);
        assert_eq!(b.block_size, 1024);
    }

    #[test]
    fn jackknife_of_the_mean_is_the_standard_error_of_block_means() {
        let loo = [Some(1.0), Some(2.0), Some(3.0), None];
        let e = jackknife_error(&loo).unwrap();
        // values 1,2,3: mean 2, Σ(d²) = 2, (b−1)/b = 2/3 → √(4/3).
        assert!((e - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(jackknife_error(&[Some(1.0)]), None);
    }
}
