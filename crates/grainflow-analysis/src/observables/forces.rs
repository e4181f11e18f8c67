//! Total force on each grain and the spatial force–force correlation C(ℓ) (paper Fig. 1 and
//! Eq. 7).
//!
//! - F_a = Σ_contacts ±P n̂ / Δt (i receives −P n̂, j receives +P n̂). A grain is
//!   force-bearing when it has at least one active contact.
//! - C(ℓ) = ⟨F_a · F_b⟩_{pairs a ≠ b at distance ℓ} / ⟨|F|²⟩, over pairs of force-bearing
//!   grains of the same step, with ℓ = |r_b' − r_a| the minimum-image distance (Lees–Edwards
//!   aware), binned in bins of `corr_bin` σ up to half the smaller box side. The bin mean is over
//!   pairs (not weighted by the pair density). C(0) = 1 by the normalisation.
//! - ⟨ℓ⟩ (Eq. 7, `mean_l`) = Σ ℓ C(ℓ) / Σ C(ℓ) with the signed C over [`integration_bins`]:
//!   from contact (the first bin where C differs from zero) to where C is lost in its noise
//!   (the first window of one grain diameter whose χ² of C against its jackknife errors is that
//!   of noise, see [`NOISE_RUN_LENGTH`]); null where the signed weights cancel
//!   ([`signed_mean_length_over`]). Also the |C|-weighted mean over the same bins
//!   (`mean_l_abs`; for C(ℓ) = A e^{−ℓ/λ} over [a, b] it gives λ + (a e^{−a/λ} − b e^{−b/λ}) /
//!   (e^{−a/λ} − e^{−b/λ}), tested) and the decay length of the tail ([`tail_length`]). C
//!   changes sign between the first neighbour shells on dense data (action–reaction makes it
//!   negative at contact for binary collisions, Σ_{a≠b} F_a·F_b = −Σ|F_a|²). All three depend
//!   on Δt in dense inelastic flow (`docs/observables.md`).
//! - N_c = 2 (⟨ℓ⟩ / ⟨ℓ⟩_ref)² with the reference run named by the user (cross-run, in
//!   [`crate::report`]).
//!
//! Computed every `force_corr_stride` steps: O(N_f²) per sampled step while the range ℓ_max is
//! near half the box (the default 25 σ at N ≈ 1000); in a wider box only the partners within
//! ℓ_max in y (by bisection) and, by x column, about ℓ_max in x are visited, a fraction
//! ≈ (2ℓ_max)²/(L_x L_y) of the pairs.

use polars::prelude::*;
use rayon::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::frames::{Batch, StepData};
use crate::geometry::LeesEdwardsBox;
use crate::observable::{BatchValues, Finished, Inputs, Observable, Scalar, Series, SeriesSpec};
use crate::options::{RunContext, WindowClock};

/// Bins with fewer pairs (over the whole run) than this, or than [`MIN_PAIR_FRACTION`] of the
/// mean pair count of the populated bins, are ignored by ⟨ℓ⟩.
pub const MIN_PAIRS: f64 = 20.0;
/// See [`MIN_PAIRS`].
pub const MIN_PAIR_FRACTION: f64 = 0.01;

/// Total force on every grain of a step and whether it bears force.
pub fn grain_forces(sd: &StepData<'_>, n: usize, dt: f64) -> (Vec<f64>, Vec<f64>, Vec<bool>) {
    let (mut fx, mut fy, mut bears) = (vec![0.0; n], vec![0.0; n], vec![false; n]);
    add_forces(sd, dt, &mut fx, &mut fy, &mut bears);
    (fx, fy, bears)
}

/// Adds the contact forces ±P n̂/Δt of a step to `fx`, `fy` and marks the grains that bear one.
fn add_forces(sd: &StepData<'_>, dt: f64, fx: &mut [f64], fy: &mut [f64], bears: &mut [bool]) {
    for k in 0..sd.i.len() {
        let (i, j) = (sd.i[k] as usize, sd.j[k] as usize);
        let f = sd.impulse[k] / dt;
        let (x, y) = (f * sd.nx[k], f * sd.ny[k]);
        fx[i] -= x;
        fy[i] -= y;
        fx[j] += x;
        fy[j] += y;
        bears[i] = true;
        bears[j] = true;
    }
}

/// Most bins of C(ℓ) (the r² → bin table holds bins² entries of 2 bytes: 32 MB at the limit).
pub const MAX_BINS: usize = 4096;

/// Pairs per block of the C(ℓ) kernel (distances and bins first, then the accumulation).
const BLOCK: usize = 64;

/// The binning of C(ℓ) in bins of width b, done on r² without a square root or a division:
/// bin k holds [k b, (k + 1) b), i.e. r²/b² ∈ [k², (k + 1)²), so the integer m = ⌊r² (1/b)²⌋
/// lies in one bin and `of_cell[m]` = ⌊√m⌋ names it (the table covers r < n_bins b; pairs
/// beyond go to the extra bin n_bins). Same bins as ⌊√r² / b⌋ up to the rounding of r² at the
/// bin edges.
#[derive(Debug, Default)]
struct Bins {
    /// (1/b)², with 1/b rounded once (exact for b = 0.1, 0.05, ...: an r of exactly k b lands
    /// in bin k, as with √r² / b).
    inv_b2: f64,
    /// n_bins² b²: pairs at r² ≥ this are beyond the range.
    r2max: f64,
    /// The last table entry, as f64 (clamps the rounding of r² (1/b)² just below the range).
    cap: f64,
    /// Bin of each integer m = ⌊r² / b²⌋ < n_bins².
    of_cell: Vec<u16>,
}

impl Bins {
    fn new(bin: f64, nbins: usize) -> Self {
        let inv_b = 1.0 / bin;
        let cells = nbins * nbins;
        let of_cell = (0..cells)
            .map(|m| (m as u64).isqrt() as u16)
            .chain(std::iter::once(nbins as u16))
            .collect::<Vec<_>>();
        let rmax = nbins as f64 * bin;
        Self {
            inv_b2: inv_b * inv_b,
            r2max: rmax * rmax,
            cap: (cells - 1) as f64,
            of_cell,
        }
    }
}

/// Positions and forces of force-bearing grains, one slice per column (all of them, or one x
/// column of [`Columns`]).
#[derive(Clone, Copy)]
struct Grains<'a> {
    xs: &'a [f64],
    ys: &'a [f64],
    gx: &'a [f64],
    gy: &'a [f64],
}

impl<'a> Grains<'a> {
    fn of(s: &'a Scratch) -> Self {
        Self {
            xs: &s.xs,
            ys: &s.ys,
            gx: &s.gx,
            gy: &s.gy,
        }
    }

    fn column(c: &'a Columns, k: usize) -> Self {
        let r = c.start[k]..c.start[k + 1];
        Self {
            xs: &c.xs[r.clone()],
            ys: &c.ys[r.clone()],
            gx: &c.gx[r.clone()],
            gy: &c.gy[r],
        }
    }
}

/// Adds F_a·F_b and 1 to the distance bin of the pairs (a, b) for b in `run`, with the
/// vector r_b − (x_r, y_r) mapped by `min_image` (pairs beyond the range go to the extra bin
/// n_bins), in the order of `run`. `acc[k]` = [Σ F·F, pairs] of bin k.
#[inline]
fn accumulate_run(
    s: Grains<'_>,
    bins: &Bins,
    acc: &mut [[f64; 2]],
    (xr, yr, fxa, fya): (f64, f64, f64, f64),
    run: std::ops::Range<usize>,
    min_image: &impl Fn(f64, f64) -> (f64, f64),
) {
    let (inv_b2, r2max, cap) = (bins.inv_b2, bins.r2max, bins.cap);
    let beyond = (bins.of_cell.len() - 1) as i32;
    let of_cell = &bins.of_cell[..];
    let (mut mbuf, mut dot) = ([0i32; BLOCK], [0.0f64; BLOCK]);
    let mut b0 = run.start;
    while b0 < run.end {
        let len = BLOCK.min(run.end - b0);
        let pairs = s.xs[b0..b0 + len]
            .iter()
            .zip(&s.ys[b0..b0 + len])
            .zip(s.gx[b0..b0 + len].iter().zip(&s.gy[b0..b0 + len]));
        // Branch-free (vectorisable): the table cell of each pair (`beyond` past the range)
        // and F_a·F_b.
        for ((m, d), ((&xb, &yb), (&gxb, &gyb))) in mbuf.iter_mut().zip(dot.iter_mut()).zip(pairs) {
            let (dx, dy) = min_image(xb - xr, yb - yr);
            let r2 = dx * dx + dy * dy;
            let q = r2 * inv_b2;
            let q = if q < cap { q } else { cap };
            *m = if r2 < r2max { floor_index(q) } else { beyond };
            *d = fxa * gxb + fya * gyb;
        }
        for (&m, &d) in mbuf[..len].iter().zip(&dot[..len]) {
            let k = &mut acc[of_cell[m as usize] as usize];
            k[0] += d;
            k[1] += 1.0;
        }
        b0 += len;
    }
}

/// ⌊q⌋ for 0 ≤ q < 2³¹ without the saturating float-to-int conversion (scalar on SSE2):
/// q − ½ rounded to an integer by adding 1.5 · 2⁵² (the sum lies in [2⁵², 2⁵³), where doubles
/// are the integers), whose low 32 bits are then that integer. Equal to
/// ⌊q⌋ except for q exactly an odd integer, which gives q − 1 (round half to even): such a
/// pair sits exactly on a bin edge, where the binning is decided by rounding either way.
#[inline]
fn floor_index(q: f64) -> i32 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((q - 0.5) + MAGIC).to_bits() as u32 as i32
}

/// All pairs a < b of the force-bearing grains in `s`, for positions wrapped into the box and
/// δ ∈ [0, L_x], with `s` sorted by y: for b > a, 0 ≤ y_b − y_a ≤ L_y, so the minimum image
/// is the direct one up to the first b with y_b − y_a ≥ L_y/2 and the one across the
/// sheared boundary below from there on (k_y = −1: r_b − (x_a + δ, y_a + L_y)); only x is
/// left to wrap, by one comparison each way. Partners farther than the range in y are skipped
/// by bisection, and, in a box more than about twice as wide as the range, those farther in x
/// by [`Columns`] (the same pairs in another order: the sums of a bin agree to rounding).
/// Returns Σ |F_a|².
fn accumulate_sorted(
    s: &Scratch,
    columns: &mut Columns,
    bins: &Bins,
    acc: &mut [[f64; 2]],
    bx: &LeesEdwardsBox,
    delta: f64,
) -> f64 {
    let (lx, ly) = (bx.lx, bx.ly);
    let (hx, hy) = (0.5 * lx, 0.5 * ly);
    let wrap_x = move |dx: f64, dy: f64| {
        let step = |c: bool| if c { lx } else { 0.0 };
        (dx + step(dx <= -hx) - step(dx >= hx), dy)
    };
    // Only pairs with |dy| < ℓ_max can be in range: 0 ≤ y_b − y_a < min(L_y/2, ℓ_max) directly,
    // y_b − y_a ≥ max(L_y/2, L_y − ℓ_max) across the boundary; those between are skipped
    // (none when ℓ_max = L_y/2).
    let rmax = bins.r2max.sqrt();
    let (direct_max, image_min) = (hy.min(rmax), hy.max(ly - rmax));
    let nf = s.xs.len();
    let all = Grains::of(s);
    // Columns pay when the range leaves most of the box's width out (large boxes).
    let ncol = (lx * COLUMNS_PER_RANGE as f64 / rmax) as usize;
    let span = COLUMNS_PER_RANGE + 1;
    let columns = (ncol > 2 * span + 1).then(|| {
        columns.build(s, lx, ncol);
        &*columns
    });
    let mut f2 = 0.0;
    for a in 0..nf {
        let (xa, ya, fxa, fya) = (s.xs[a], s.ys[a], s.gx[a], s.gy[a]);
        f2 += fxa * fxa + fya * fya;
        let above = &s.ys[a + 1..];
        let direct_end = a + 1 + above.partition_point(|&y| y - ya < direct_max);
        let image_start = a + 1 + above.partition_point(|&y| y - ya < image_min);
        let xi = xa + delta;
        let xi = if xi >= lx { xi - lx } else { xi };
        // The direct partners, then those across the sheared boundary; with columns, only the
        // columns within the range in x of the partner's reference point (each column once:
        // ncol > 2 span + 1), in each column its grains of the y run, found by their index in
        // the y order.
        for (x_ref, y_ref, run) in [(xa, ya, a + 1..direct_end), (xi, ya + ly, image_start..nf)] {
            let Some(c) = columns else {
                accumulate_run(all, bins, acc, (x_ref, y_ref, fxa, fya), run, &wrap_x);
                continue;
            };
            if run.is_empty() {
                continue;
            }
            let home = c.of(x_ref);
            for k in 0..2 * span + 1 {
                let col = (home + ncol + k - span) % ncol;
                let idx = &c.index[c.start[col]..c.start[col + 1]];
                let lo = idx.partition_point(|&g| g < run.start);
                let hi = idx.partition_point(|&g| g < run.end);
                accumulate_run(
                    Grains::column(c, col),
                    bins,
                    acc,
                    (x_ref, y_ref, fxa, fya),
                    lo..hi,
                    &wrap_x,
                );
            }
        }
    }
    f2
}

/// Columns per range ℓ_max of C(ℓ): the x columns of [`Columns`] are at least ℓ_max /
/// `COLUMNS_PER_RANGE` wide, and a grain's partners within ℓ_max lie in the `COLUMNS_PER_RANGE`
/// + 1 columns on either side of its own.
const COLUMNS_PER_RANGE: usize = 8;

/// The force-bearing grains of [`Scratch`] (sorted by y) by x column: `ncol` columns of equal
/// width over [0, L_x), each holding its grains in y order with their index in [`Scratch`].
#[derive(Debug, Default)]
struct Columns {
    width: f64,
    ncol: usize,
    /// Column k is `start[k]..start[k + 1]` of the arrays below.
    start: Vec<usize>,
    index: Vec<usize>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    gx: Vec<f64>,
    gy: Vec<f64>,
}

impl Columns {
    /// The column of a wrapped x.
    #[inline]
    fn of(&self, x: f64) -> usize {
        ((x / self.width) as usize).min(self.ncol - 1)
    }

    /// Fills the columns from the y-sorted grains of `s` (a stable counting sort: each column
    /// keeps the y order).
    fn build(&mut self, s: &Scratch, lx: f64, ncol: usize) {
        self.width = lx / ncol as f64;
        self.ncol = ncol;
        let nf = s.xs.len();
        self.start.clear();
        self.start.resize(ncol + 1, 0);
        for &x in &s.xs {
            let col = self.of(x);
            self.start[col + 1] += 1;
        }
        for k in 0..ncol {
            self.start[k + 1] += self.start[k];
        }
        let mut next = self.start.clone();
        for v in [&mut self.xs, &mut self.ys, &mut self.gx, &mut self.gy] {
            v.clear();
            v.resize(nf, 0.0);
        }
        self.index.clear();
        self.index.resize(nf, 0);
        for g in 0..nf {
            let col = self.of(s.xs[g]);
            let p = next[col];
            next[col] += 1;
            self.index[p] = g;
            self.xs[p] = s.xs[g];
            self.ys[p] = s.ys[g];
            self.gx[p] = s.gx[g];
            self.gy[p] = s.gy[g];
        }
    }
}

/// All pairs a < b of the force-bearing grains in `s` with the general minimum image (any
/// positions and δ). Returns Σ |F_a|².
fn accumulate_general(
    s: &Scratch,
    bins: &Bins,
    acc: &mut [[f64; 2]],
    bx: &LeesEdwardsBox,
    delta: f64,
) -> f64 {
    let b = *bx;
    let min_image = move |dx0: f64, dy0: f64| {
        let p = b.min_image(dx0, dy0, delta);
        (p.dx, p.dy)
    };
    let nf = s.xs.len();
    let mut f2 = 0.0;
    for a in 0..nf {
        let (xa, ya, fxa, fya) = (s.xs[a], s.ys[a], s.gx[a], s.gy[a]);
        f2 += fxa * fxa + fya * fya;
        accumulate_run(
            Grains::of(s),
            bins,
            acc,
            (xa, ya, fxa, fya),
            a + 1..nf,
            &min_image,
        );
    }
    f2
}

/// Per-thread buffers of [`ForceCorrelation`], reused from one sampled step to the next.
#[derive(Default)]
struct Scratch {
    order: Vec<usize>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    bears: Vec<bool>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    gx: Vec<f64>,
    gy: Vec<f64>,
    /// The same grains by x column, for boxes much wider than the range.
    columns: Columns,
}

/// How far C(ℓ) is followed: the integration of Eq. 7 stops at the first window of
/// consecutive usable bins, together at least this long (σ) and at least [`NOISE_RUN_BINS`]
/// bins, in which C is consistent with zero: χ² = Σ (C_k / err_k)² below
/// w + [`NOISE_SIGMAS`] √(2w) for w bins (its mean and standard deviation for pure noise).
/// One grain diameter, so that the sign changes between the first neighbour shells (where C
/// "fluctuates at small distance", as the paper puts it) do not end the integration before the
/// exponential tail; χ² over a window rather than single bins, so that a weak but coherent tail
/// (each bin within its noise, together not) is followed, and a window whose C changes sign is
/// not mistaken for noise.
pub const NOISE_RUN_LENGTH: f64 = 1.0;
/// See [`NOISE_RUN_LENGTH`].
pub const NOISE_RUN_BINS: usize = 3;
/// See [`NOISE_RUN_LENGTH`]; also the threshold |C| ≥ 3 err of the first bin.
pub const NOISE_SIGMAS: f64 = 3.0;

/// The bins Eq. 7 integrates over: the usable bins (at least [`MIN_PAIRS`] pairs and
/// [`MIN_PAIR_FRACTION`] of the mean, C defined) from the first one where C differs from zero
/// (|C| ≥ [`NOISE_SIGMAS`] jackknife errors: contact) up to the last one before the first
/// window in which C is lost in its noise (see [`NOISE_RUN_LENGTH`]). Without errors, all
/// usable bins. `None` when no bin is usable or no bin differs from zero.
pub fn integration_bins(
    bin: f64,
    c: &[Option<f64>],
    c_err: Option<&[Option<f64>]>,
    pairs: &[f64],
) -> Option<Vec<usize>> {
    let populated: Vec<f64> = pairs.iter().copied().filter(|&p| p > 0.0).collect();
    let mean_pairs = populated.iter().sum::<f64>() / populated.len().max(1) as f64;
    let min_pairs = MIN_PAIRS.max(MIN_PAIR_FRACTION * mean_pairs);
    let ok: Vec<usize> = (0..c.len())
        .filter(|&k| pairs[k] >= min_pairs && c[k].is_some_and(f64::is_finite))
        .collect();
    let Some(err) = c_err else {
        return (!ok.is_empty()).then_some(ok);
    };
    // (C/err)² of a bin; a bin without an error counts as signal.
    let z2 = |k: usize| -> f64 {
        match (c[k], err.get(k).copied().flatten()) {
            (Some(v), Some(e)) if e > 0.0 => (v / e).powi(2),
            (Some(0.0), _) => 0.0,
            _ => f64::INFINITY,
        }
    };
    let start = ok
        .iter()
        .position(|&k| z2(k) >= NOISE_SIGMAS * NOISE_SIGMAS)?;
    let w = NOISE_RUN_BINS.max((NOISE_RUN_LENGTH / bin).ceil() as usize);
    let mut end = ok.len();
    for p in start + 1..ok.len() {
        let window = &ok[p..(p + w).min(ok.len())];
        let n = window.len() as f64;
        let chi2: f64 = window.iter().map(|&k| z2(k)).sum();
        if chi2 < n + NOISE_SIGMAS * (2.0 * n).sqrt() {
            end = p;
            break;
        }
    }
    Some(ok[start..end].to_vec())
}

/// ⟨ℓ⟩ of Eq. 7 over the bins `range` (indices into `ell`, `c`), with |C| as the weight:
/// Σ ℓ_k |C_k| / Σ |C_k|. `None` if undefined.
pub fn mean_length_over(ell: &[f64], c: &[Option<f64>], range: &[usize]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for &k in range {
        let w = c[k]?.abs();
        num += ell[k] * w;
        den += w;
    }
    let l = num / den;
    (den > 0.0 && l.is_finite()).then_some(l)
}

/// ⟨ℓ⟩ of Eq. 7 as written, with the signed C: Σ ℓ_k C_k / Σ C_k over the bins `range`.
/// `None` if undefined (Σ C = 0) or if it falls outside the range (C of both signs with
/// weights that cancel: the ratio is then not a mean of ℓ).
pub fn signed_mean_length_over(ell: &[f64], c: &[Option<f64>], range: &[usize]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for &k in range {
        let w = c[k]?;
        num += ell[k] * w;
        den += w;
    }
    let l = num / den;
    let (lo, hi) = (ell[*range.first()?], ell[*range.last()?]);
    (den != 0.0 && l.is_finite() && (lo..=hi).contains(&l)).then_some(l)
}

/// Least bins in the tail of C for [`tail_length`].
pub const TAIL_MIN_BINS: usize = 5;
/// The tail starts this far (σ) beyond the first bin of the integration range, past the
/// contact shell.
pub const TAIL_OFFSET: f64 = 1.0;

/// The tail of C: the bins of `range` at least [`TAIL_OFFSET`] beyond its first bin. `None`
/// when fewer than [`TAIL_MIN_BINS`] remain.
pub fn tail_bins(ell: &[f64], range: &[usize]) -> Option<Vec<usize>> {
    let first = ell[*range.first()?];
    let tail: Vec<usize> = range
        .iter()
        .copied()
        .filter(|&k| ell[k] >= first + TAIL_OFFSET - 1e-9)
        .collect();
    (tail.len() >= TAIL_MIN_BINS).then_some(tail)
}

/// Decay length λ of an exponential tail C ≈ A e^{−ℓ/λ} (A of either sign) over the bins
/// `tail`: weighted least squares on C itself, with weights 1/err² (equal weights without
/// errors), so that bins whose noise crosses zero count as they are. For a given λ the best A
/// is linear; χ²(λ) is minimised over λ on a logarithmic grid from a tenth of a bin to ten
/// times the tail's extent, then refined by golden section. `None` when the minimum lies at
/// the grid's ends (no decay resolved: flat, growing, or shorter than a bin).
pub fn tail_length(
    ell: &[f64],
    c: &[Option<f64>],
    c_err: Option<&[Option<f64>]>,
    tail: &[usize],
) -> Option<f64> {
    let pts: Vec<(f64, f64, f64)> = tail
        .iter()
        .map(|&k| {
            let w = match c_err.and_then(|e| e[k]) {
                Some(e) if e > 0.0 => 1.0 / (e * e),
                _ => 1.0,
            };
            Some((ell[k], c[k]?, w))
        })
        .collect::<Option<_>>()?;
    let (x0, x1) = (pts.first()?.0, pts.last()?.0);
    let chi2 = |lambda: f64| {
        let (mut cf, mut ff) = (0.0, 0.0);
        for &(x, y, w) in &pts {
            let f = (-(x - x0) / lambda).exp();
            cf += w * y * f;
            ff += w * f * f;
        }
        let a = cf / ff;
        pts.iter()
            .map(|&(x, y, w)| w * (y - a * (-(x - x0) / lambda).exp()).powi(2))
            .sum::<f64>()
    };
    let spacing = (x1 - x0) / (pts.len() - 1).max(1) as f64;
    let (lo, hi) = ((0.1 * spacing).ln(), (10.0 * (x1 - x0)).ln());
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return None;
    }
    const GRID: usize = 200;
    let at = |k: usize| (lo + (hi - lo) * k as f64 / GRID as f64).exp();
    let best = (0..=GRID)
        .map(|k| (k, chi2(at(k))))
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    if best == 0 || best == GRID {
        return None;
    }
    // Golden section on ln λ within the neighbouring grid points.
    let (mut a, mut b) = (at(best - 1).ln(), at(best + 1).ln());
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (m1, m2) = (b - g * (b - a), a + g * (b - a));
        if chi2(m1.exp()) < chi2(m2.exp()) {
            b = m2;
        } else {
            a = m1;
        }
    }
    let l = (0.5 * (a + b)).exp();
    l.is_finite().then_some(l)
}

/// ⟨ℓ⟩ (Eq. 7) of a correlation function tabulated at bin centres `ell` (bins of width `bin`)
/// with jackknife errors `c_err` (or `None`: no noise cut-off), over [`integration_bins`];
/// returns (⟨ℓ⟩, lower edge, upper edge of the integration range).
pub fn mean_length(
    ell: &[f64],
    bin: f64,
    c: &[Option<f64>],
    c_err: Option<&[Option<f64>]>,
    pairs: &[f64],
) -> Option<(f64, f64, f64)> {
    let range = integration_bins(bin, c, c_err, pairs)?;
    let l = mean_length_over(ell, c, &range)?;
    let (first, last) = (*range.first()?, *range.last()?);
    Some((l, ell[first] - 0.5 * bin, ell[last] + 0.5 * bin))
}

/// The force-correlation observable.
#[derive(Debug, Default)]
pub struct ForceCorrelation {
    nbins: usize,
    bin: f64,
    /// Per jackknife block: Σ F·F per bin, pairs per bin, Σ |F|², force-bearing grains.
    ff: Vec<Vec<f64>>,
    np: Vec<Vec<f64>>,
    f2: Vec<f64>,
    nf: Vec<f64>,
    sampled: u64,
    /// The r² → bin table, built once per run.
    bins: Bins,
    /// With a force window (`--force-window` > 0): impulses Σ P n̂ per grain and whether
    /// the grain carried one in the current window, and the windows' clock.
    window: Window,
    /// Steps since the end of the last sampled window (None before the first): a window is
    /// sampled when it ends at least `force_corr_stride` steps after the last sampled one.
    steps_since_sample: Option<u64>,
}

/// The running window of [`ForceCorrelation`] (see `AnalysisOptions::force_window`).
#[derive(Debug, Default)]
struct Window {
    jx: Vec<f64>,
    jy: Vec<f64>,
    bears: Vec<bool>,
    clock: WindowClock,
}

/// The forces of one sample: per grain F_x, F_y and whether it bears force.
type Forces = (Vec<f64>, Vec<f64>, Vec<bool>);

struct Sample {
    block: usize,
    ff: Vec<f64>,
    np: Vec<f64>,
    f2: f64,
    nf: f64,
}

impl ForceCorrelation {
    fn init(&mut self, ctx: &RunContext) -> Result<()> {
        if self.ff.is_empty() {
            self.bin = ctx.opts.forces.corr_bin;
            let rmax = (0.5 * ctx.bx.lx.min(ctx.bx.ly)).min(ctx.opts.forces.corr_range);
            self.nbins = ((rmax / self.bin).floor() as usize).max(1);
            if self.nbins > MAX_BINS {
                return Err(AnalysisError::Option(format!(
                    "--corr-bin {}: the range of C(ℓ) ({rmax:.1} σ) would be {} bins of C(ℓ); at most \
                     {MAX_BINS} are allowed (the r² → bin table grows as bins²): use a bin of at \
                     least {:.3e} σ",
                    self.bin,
                    self.nbins,
                    rmax / MAX_BINS as f64
                )));
            }
            let b = ctx.jackknife_blocks;
            self.ff = vec![vec![0.0; self.nbins]; b];
            self.np = vec![vec![0.0; self.nbins]; b];
            self.f2 = vec![0.0; b];
            self.nf = vec![0.0; b];
            self.bins = Bins::new(self.bin, self.nbins);
        }
        Ok(())
    }

    /// One sample of C(ℓ) at step `sd`: with the step's own forces P n̂/Δt, or with the
    /// window-mean forces `window` when given.
    fn sample(
        &self,
        sd: &StepData<'_>,
        window: Option<&Forces>,
        ctx: &RunContext,
        s: &mut Scratch,
    ) -> Sample {
        let n = ctx.n;
        s.fx.clear();
        s.fy.clear();
        s.bears.clear();
        if let Some((fx, fy, bears)) = window {
            s.fx.extend_from_slice(fx);
            s.fy.extend_from_slice(fy);
            s.bears.extend_from_slice(bears);
        } else {
            s.fx.resize(n, 0.0);
            s.fy.resize(n, 0.0);
            s.bears.resize(n, false);
            add_forces(sd, sd.dt, &mut s.fx, &mut s.fy, &mut s.bears);
        }
        // The force-bearing grains, contiguous, in order of y (then grain id) when the
        // positions are wrapped (see `accumulate_sorted`), else in grain order.
        let (bx, delta) = (ctx.bx, sd.lees_edwards_offset);
        s.order.clear();
        s.order.extend((0..n).filter(|&a| s.bears[a]));
        let wrapped = bx.is_wrapped(sd.x, sd.y, delta);
        if wrapped {
            s.order
                .sort_unstable_by(|&a, &b| sd.y[a].total_cmp(&sd.y[b]).then(a.cmp(&b)));
        }
        s.xs.clear();
        s.ys.clear();
        s.gx.clear();
        s.gy.clear();
        for &a in &s.order {
            s.xs.push(sd.x[a]);
            s.ys.push(sd.y[a]);
            s.gx.push(s.fx[a]);
            s.gy.push(s.fy[a]);
        }
        // One extra bin collects the pairs beyond the range (discarded).
        let mut acc = vec![[0.0; 2]; self.nbins + 1];
        let f2 = if wrapped {
            let mut columns = std::mem::take(&mut s.columns);
            let f2 = accumulate_sorted(s, &mut columns, &self.bins, &mut acc, &bx, delta);
            s.columns = columns;
            f2
        } else {
            accumulate_general(s, &self.bins, &mut acc, &bx, delta)
        };
        let (ff, np) = acc[..self.nbins].iter().map(|&[f, p]| (f, p)).unzip();
        let nf = s.xs.len();
        Sample {
            block: ctx.block_of(sd.step),
            ff,
            np,
            f2,
            nf: nf as f64,
        }
    }

    /// Advances the force window over the batch: accumulates the impulses Σ P n̂ of every step;
    /// at the step where the window spans `force_window` strain (time without shear) it yields
    /// the window-mean forces F̄ = Σ P n̂ / T (T the window's duration; force-bearing = any
    /// impulse in the window), and a new window starts. Windows follow each other without
    /// gaps from the first analysed step. C(ℓ) is sampled about every `force_corr_stride`
    /// steps, as without a window: the first window, then each one that ends at least that many
    /// steps after the last sampled one (every window when windows are that long; windows of one
    /// step are sampled at the steps a per-step run samples). Counting windows instead starved
    /// long windows of samples (W = 0.03 at Δt·γ̇ = 10⁻³: 33 of 333 windows over 10 strain).
    fn windows(&mut self, batch: &Batch, ctx: &RunContext) -> Vec<(usize, Option<Forces>)> {
        let n = ctx.n;
        let stride = ctx.opts.forces.stride;
        let w = &mut self.window;
        let mut out = Vec::new();
        for k in 0..batch.len() {
            let sd = batch.step(k);
            if w.jx.len() != n {
                *w = Window {
                    jx: vec![0.0; n],
                    jy: vec![0.0; n],
                    bears: vec![false; n],
                    clock: WindowClock::new(ctx.opts.forces.window, ctx.bx.shear_rate),
                };
            }
            // Impulses: add_forces with Δt = 1.
            add_forces(&sd, 1.0, &mut w.jx, &mut w.jy, &mut w.bears);
            if let Some(s) = &mut self.steps_since_sample {
                *s += 1;
            }
            let Some(t) = w.clock.tick(sd.dt) else {
                continue;
            };
            if self.steps_since_sample.is_none_or(|s| s >= stride) {
                self.steps_since_sample = Some(0);
                out.push((
                    k,
                    Some((
                        w.jx.iter().map(|j| j / t).collect(),
                        w.jy.iter().map(|j| j / t).collect(),
                        w.bears.clone(),
                    )),
                ));
            }
            w.jx.fill(0.0);
            w.jy.fill(0.0);
            w.bears.fill(false);
        }
        out
    }

    fn table(ff: &[f64], np: &[f64], f2: f64, nf: f64) -> Vec<Option<f64>> {
        let norm = f2 / nf;
        ff.iter()
            .zip(np)
            .map(|(&s, &c)| {
                let v = s / c / norm;
                (c > 0.0 && v.is_finite()).then_some(v)
            })
            .collect()
    }
}

/// Options of the force correlation (`AnalysisOptions::forces`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceOptions {
    /// Bin width of C(ℓ), in σ.
    pub corr_bin: f64,
    /// Compute C(ℓ) every this many steps (it costs O(N²) per step); with `window` > 0, for
    /// the windows that end at least this many steps after the last sampled one (every window
    /// when windows are that long).
    pub stride: u64,
    /// C(ℓ) of the forces averaged over consecutive windows of this strain (time units
    /// without shear), F̄ = Σ P n̂ / T, instead of the step's own forces P n̂/Δt (0, the
    /// paper's). C(ℓ), ⟨ℓ⟩ and N_c are those of forces resolved over a time W: the step's
    /// own forces are the window W = Δt (measured: their tail length at Δt is within ≈ 13 %
    /// of that of W = Δt windows of a finer run, `docs/bench/nc.md`), which is most of why
    /// they move with Δt in dense flow; at a fixed window W ≥ 0.01 they converge as Δt → 0.
    pub window: f64,
    /// C(ℓ) is tabulated up to min(this, half the smaller box side), in σ. Beyond a few tens
    /// of σ it is noise, and the pairs it skips make large boxes cheaper (the cost is
    /// ∝ N_f² × 2 ℓ_max / L_y instead of N_f²).
    pub corr_range: f64,
}

impl Default for ForceOptions {
    fn default() -> Self {
        Self {
            corr_bin: 0.1,
            stride: 10,
            window: 0.0,
            corr_range: 25.0,
        }
    }
}

impl ForceOptions {
    /// Checks the values, naming the CLI option.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !(self.corr_bin.is_finite() && self.corr_bin > 0.0) {
            return Err(format!("--corr-bin must be > 0 (σ), got {}", self.corr_bin));
        }
        if !(self.corr_range.is_finite() && self.corr_range > 0.0) {
            return Err(format!(
                "--corr-range must be > 0 (σ), got {}",
                self.corr_range
            ));
        }
        if self.stride == 0 {
            return Err("--force-corr-stride must be ≥ 1".into());
        }
        if !(self.window.is_finite() && self.window >= 0.0) {
            return Err(format!(
                "--force-window must be ≥ 0 (strain), got {}",
                self.window
            ));
        }
        Ok(())
    }
}

/// Summary name of ⟨ℓ⟩ (Eq. 7, signed C).
pub const MEAN_L: &str = "mean_l";
/// Summary name of the |C|-weighted mean length.
pub const MEAN_L_ABS: &str = "mean_l_abs";
/// Summary name of the exponential tail's decay length.
pub const TAIL_LENGTH: &str = "tail_length";
/// The scalars [`ForceCorrelation`] reports at the end, by summary name.
pub const SCALARS: &[&str] = &[MEAN_L, MEAN_L_ABS, TAIL_LENGTH];

crate::declare_series! {
    F2 = SeriesSpec::new("f2", "m²σ²/t⁴", "⟨|F|²⟩ over force-bearing grains");
    FORCE_BEARING = SeriesSpec::new(
        "force_bearing",
        "1",
        "fraction of grains with at least one contact",
    );
}

impl Observable for ForceCorrelation {
    fn name(&self) -> &'static str {
        "forces"
    }
    /// Reads the recorded contacts only.
    fn inputs(&self) -> Inputs {
        Inputs {
            contacts: true,
            ..Inputs::NONE
        }
    }

    fn series(&self) -> &'static [Series] {
        SERIES
    }

    fn process(&mut self, batch: &Batch, ctx: &RunContext) -> Result<BatchValues> {
        self.init(ctx)?;
        let stride = ctx.opts.forces.stride;
        let start = ctx.range.start;
        // Sampled steps, with the window-mean forces when there is a window.
        let ks: Vec<(usize, Option<Forces>)> = if ctx.opts.forces.window > 0.0 {
            self.windows(batch, ctx)
        } else {
            (0..batch.len())
                .filter(|&k| (batch.step(k).step - start).is_multiple_of(stride))
                .map(|k| (k, None))
                .collect()
        };
        let mut samples: Vec<Option<Sample>> = (0..batch.len()).map(|_| None).collect();
        let this = &*self;
        let done: Vec<(usize, Sample)> = ks
            .par_iter()
            .map_init(Scratch::default, |scratch, (k, forces)| {
                (
                    *k,
                    this.sample(&batch.step(*k), forces.as_ref(), ctx, scratch),
                )
            })
            .collect();
        for (k, s) in done {
            samples[k] = Some(s);
        }
        let mut out = BatchValues::new(SERIES, batch.len());
        for s in samples {
            let Some(s) = s else {
                out.push_undefined(SERIES);
                continue;
            };
            self.sampled += 1;
            for k in 0..self.nbins {
                self.ff[s.block][k] += s.ff[k];
                self.np[s.block][k] += s.np[k];
            }
            self.f2[s.block] += s.f2;
            self.nf[s.block] += s.nf;
            out.push_opt(F2, (s.nf > 0.0).then(|| s.f2 / s.nf));
            out.push(FORCE_BEARING, s.nf / ctx.n as f64);
        }
        Ok(out)
    }

    fn finish(&mut self, ctx: &RunContext) -> Result<Finished> {
        self.init(ctx)?;
        let nb = self.ff.len();
        let total = |v: &[Vec<f64>], skip: Option<usize>| -> Vec<f64> {
            let mut t = vec![0.0; self.nbins];
            for (b, row) in v.iter().enumerate() {
                if Some(b) != skip {
                    for (x, y) in t.iter_mut().zip(row) {
                        *x += y;
                    }
                }
            }
            t
        };
        let sum_skip = |v: &[f64], skip: Option<usize>| -> f64 {
            v.iter()
                .enumerate()
                .filter(|(b, _)| Some(*b) != skip)
                .map(|(_, x)| x)
                .sum()
        };
        let ell: Vec<f64> = (0..self.nbins)
            .map(|k| (k as f64 + 0.5) * self.bin)
            .collect();
        let (ff, np) = (total(&self.ff, None), total(&self.np, None));
        let (f2, nf) = (sum_skip(&self.f2, None), sum_skip(&self.nf, None));
        let c = Self::table(&ff, &np, f2, nf);
        let loo_c: Vec<Vec<Option<f64>>> = (0..nb)
            .map(|b| {
                Self::table(
                    &total(&self.ff, Some(b)),
                    &total(&self.np, Some(b)),
                    sum_skip(&self.f2, Some(b)),
                    sum_skip(&self.nf, Some(b)),
                )
            })
            .collect();
        let c_err: Vec<Option<f64>> = (0..self.nbins)
            .map(|k| {
                let v: Vec<Option<f64>> = loo_c.iter().map(|cb| cb[k]).collect();
                crate::stats::jackknife_error(&v)
            })
            .collect();
        // The integration range is chosen once, on all steps, and kept for the
        // leave-one-block-out values (the jackknife error does not include its choice).
        let range = integration_bins(self.bin, &c, Some(&c_err), &np);
        // Fewer than NOISE_RUN_BINS bins: ⟨ℓ⟩ would be (close to) the centre of the contact
        // bin, a property of the binning rather than of C(ℓ), with a jackknife error that
        // leaves out the choice of the range. It is left empty, and the warning says why.
        let resolved = range.as_ref().filter(|r| r.len() >= NOISE_RUN_BINS);
        let full = resolved.and_then(|r| {
            let l = mean_length_over(&ell, &c, r)?;
            Some((
                l,
                ell[r[0]] - 0.5 * self.bin,
                ell[*r.last()?] + 0.5 * self.bin,
            ))
        });
        let loo_l: Vec<Option<f64>> = loo_c
            .iter()
            .map(|cb| resolved.and_then(|r| mean_length_over(&ell, cb, r)))
            .collect();
        // Eq. 7 with the signed C over the same bins, and the exponential tail; the tail's
        // bins are chosen once on all steps, like the range.
        let signed =
            |cb: &[Option<f64>]| resolved.and_then(|r| signed_mean_length_over(&ell, cb, r));
        let full_signed = signed(&c);
        let loo_signed: Vec<Option<f64>> = loo_c.iter().map(|cb| signed(cb)).collect();
        let tail = range.as_ref().and_then(|r| tail_bins(&ell, r));
        let lambda = |cb: &[Option<f64>], err: Option<&[Option<f64>]>| {
            tail.as_ref().and_then(|t| tail_length(&ell, cb, err, t))
        };
        let full_lambda = lambda(&c, Some(&c_err));
        let loo_lambda: Vec<Option<f64>> =
            loo_c.iter().map(|cb| lambda(cb, Some(&c_err))).collect();
        let mut in_tail = vec![false; self.nbins];
        for &k in tail.iter().flatten() {
            in_tail[k] = true;
        }
        let c_raw: Vec<Option<f64>> = ff
            .iter()
            .zip(&np)
            .map(|(&s, &n)| (n > 0.0).then(|| s / n))
            .collect();
        let mut in_range = vec![false; self.nbins];
        for &k in resolved.into_iter().flatten() {
            in_range[k] = true;
        }
        let df = DataFrame::new(
            self.nbins,
            vec![
                Column::new("ell".into(), ell.clone()),
                Column::new("c".into(), c),
                Column::new("c_err".into(), c_err),
                Column::new("ff".into(), c_raw),
                Column::new("pairs".into(), np),
                Column::new("in_range".into(), in_range),
                Column::new("in_tail".into(), in_tail),
            ],
        )
        .map_err(AnalysisError::polars("building the C(ℓ) table"))?;
        let mut warnings = Vec::new();
        if let Some(r) = range.as_ref()
            && r.len() < NOISE_RUN_BINS
        {
            warnings.push(format!(
                "force correlation: no ⟨ℓ⟩ (nor N_c): C(ℓ) stands above its noise in {} bin(s) \
                 only ({} sampled steps), fewer than the {NOISE_RUN_BINS} that make ⟨ℓ⟩ more \
                 than the centre of the contact bin; a longer run, a smaller \
                 --force-corr-stride or a finer --corr-bin resolves it",
                r.len(),
                self.sampled
            ));
        } else if full.is_none() {
            warnings.push(format!(
                "force correlation: no ⟨ℓ⟩ ({} sampled steps, {} force-bearing grain samples): \
                 C(ℓ) is empty or consistent with zero from contact on; a longer run or a \
                 smaller --force-corr-stride gives more samples",
                self.sampled, nf
            ));
        } else if let Some((_, _, hi)) = full
            && hi >= self.nbins as f64 * self.bin - 1e-9
        {
            let half_box = 0.5 * ctx.bx.lx.min(ctx.bx.ly);
            warnings.push(if ctx.opts.forces.corr_range < half_box {
                format!(
                    "force correlation: C(ℓ) is still above its noise at the end of its range \
                     ({hi:.2} σ, --corr-range {}): ⟨ℓ⟩ (and N_c) are limited by it; a larger \
                     --corr-range (up to half the box, {half_box:.1} σ) gives the full decay",
                    ctx.opts.forces.corr_range
                )
            } else {
                format!(
                    "force correlation: C(ℓ) is still above its noise at half the box \
                     ({hi:.2} σ): ⟨ℓ⟩ (and N_c) are limited by the box size; a larger N gives the \
                     full decay"
                )
            });
        }
        Ok(Finished {
            scalars: vec![
                Scalar {
                    name: MEAN_L,
                    unit: "σ",
                    description: "mean force-correlation length ⟨ℓ⟩ = Σ ℓ C / Σ C (Eq. 7, signed C) from contact to where C(ℓ) is lost in its noise",
                    value: full_signed,
                    leave_one_out: loo_signed,
                },
                Scalar {
                    name: MEAN_L_ABS,
                    unit: "σ",
                    description: "Σ ℓ |C| / Σ |C| over the same bins (a + λ for an exponential tail starting at contact a)",
                    value: full.map(|m| m.0),
                    leave_one_out: loo_l,
                },
                Scalar {
                    name: TAIL_LENGTH,
                    unit: "σ",
                    description: "decay length λ of the exponential tail C ∝ e^{−ℓ/λ} (weighted least squares on C from 1 σ past contact to the end of the ⟨ℓ⟩ range)",
                    value: full_lambda,
                    leave_one_out: loo_lambda,
                },
            ],
            tables: vec![("force_corr".into(), df)],
            warnings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expected(lambda: f64, a: f64, b: f64) -> f64 {
        let (ea, eb) = ((-a / lambda).exp(), (-b / lambda).exp());
        lambda + (a * ea - b * eb) / (ea - eb)
    }

    #[test]
    fn floor_index_is_the_floor_off_the_integers() {
        let mut q = 0.0f64;
        while q < 3.0e6 {
            for v in [q, q.next_up(), q.next_down().max(0.0), q + 0.5] {
                let f = v.floor();
                let exact_odd = v == f && f % 2.0 == 1.0;
                let want = if exact_odd { f - 1.0 } else { f };
                assert_eq!(f64::from(floor_index(v)), want, "{v}");
            }
            q = q * 1.37 + 0.73;
        }
        assert_eq!(floor_index(0.0), 0);
        assert_eq!(floor_index(100.0), 100);
        assert_eq!(floor_index(2_147_483_645.5), 2_147_483_645);
        assert_eq!(floor_index(2_147_483_645.0), 2_147_483_644);
    }

    #[test]
    fn mean_length_of_an_exponential_is_its_decay_length_corrected_for_the_range() {
        // Reference: ∫_a^b ℓ e^{−ℓ/λ} dℓ / ∫_a^b e^{−ℓ/λ} dℓ (midpoint rule, bins of 0.01 λ_min).
        let bin = 0.01;
        let ell: Vec<f64> = (0..2000).map(|k| (f64::from(k) + 0.5) * bin).collect();
        let pairs = vec![100.0; ell.len()];
        for lambda in [0.5, 1.0, 2.5] {
            let c: Vec<Option<f64>> = ell.iter().map(|l| Some((-l / lambda).exp())).collect();
            let (l, a, b) = mean_length(&ell, bin, &c, None, &pairs).unwrap();
            assert_eq!((a, b), (0.0, 20.0));
            let e = expected(lambda, a, b);
            assert!((l - e).abs() < 1e-3 * e, "λ {lambda}: {l} vs {e}");
            // The overall sign does not matter.
            let neg: Vec<Option<f64>> = c.iter().map(|v| v.map(|x| -x)).collect();
            assert_eq!(mean_length(&ell, bin, &neg, None, &pairs).unwrap().0, l);
        }
    }

    #[test]
    fn signed_eq_7_and_the_tail_fit_recover_an_exponential_decay() {
        // C = −0.5 e^{−ℓ/λ} from contact a = 1 on, after a positive contact shell on [0.9, 1):
        // the tail fit gives λ exactly (ln |C| is linear); Eq. 7 with the signed C is
        // Σ ℓ C / Σ C over the same bins (by hand); with a single sign it equals the |C| mean.
        let bin = 0.1;
        let ell: Vec<f64> = (0..300).map(|k| (f64::from(k) + 0.5) * bin).collect();
        for lambda in [0.7, 2.0, 4.0] {
            let c: Vec<Option<f64>> = ell
                .iter()
                .map(|&l| {
                    Some(if l < 0.9 {
                        0.0
                    } else if l < 1.0 {
                        0.2
                    } else {
                        -0.5 * (-l / lambda).exp()
                    })
                })
                .collect();
            let range: Vec<usize> = (9..300).collect();
            let tail = tail_bins(&ell, &range).unwrap();
            assert_eq!(tail[0], 19, "the tail starts 1 σ past the first bin");
            let fit = tail_length(&ell, &c, None, &tail).unwrap();
            assert!((fit - lambda).abs() < 1e-6 * lambda, "{fit} vs {lambda}");
            // Noise of zero mean that crosses zero in the far tail does not break the fit.
            let noisy: Vec<Option<f64>> = c
                .iter()
                .enumerate()
                .map(|(k, v)| v.map(|v| v + if k % 2 == 0 { 2e-4 } else { -2e-4 }))
                .collect();
            let err = vec![Some(2e-4); ell.len()];
            let fit = tail_length(&ell, &noisy, Some(&err), &tail).unwrap();
            assert!(
                (fit / lambda - 1.0).abs() < 0.02,
                "noisy: {fit} vs {lambda}"
            );
            let (mut num, mut den) = (0.0, 0.0);
            for &k in &range {
                num += ell[k] * c[k].unwrap();
                den += c[k].unwrap();
            }
            let signed = signed_mean_length_over(&ell, &c, &range).unwrap();
            assert!((signed - num / den).abs() < 1e-12);
            let one_sign: Vec<usize> = (10..300).collect();
            let a = signed_mean_length_over(&ell, &c, &one_sign).unwrap();
            let b = mean_length_over(&ell, &c, &one_sign).unwrap();
            assert!((a - b).abs() < 1e-12 * b);
        }
        // Weights that cancel: Σ C = 0 is undefined, a ratio outside the range is no mean.
        let c = vec![Some(1.0), Some(-1.0), Some(0.5), Some(-0.6)];
        let ell = [1.0, 2.0, 3.0, 4.0];
        assert!(signed_mean_length_over(&ell, &c, &[0, 1]).is_none());
        assert!(signed_mean_length_over(&ell, &c, &[0, 1, 2, 3]).is_none());
        // Growth and a constant are no decay.
        let grow: Vec<Option<f64>> = ell.iter().map(|l| Some(l.exp())).collect();
        assert!(tail_length(&ell, &grow, None, &[0, 1, 2, 3]).is_none());
        let flat = vec![Some(0.3); 4];
        assert!(tail_length(&ell, &flat, None, &[0, 1, 2, 3]).is_none());
    }

    #[test]
    fn integration_follows_c_through_sign_changes_and_stops_in_the_noise() {
        // A positive contact peak, a negative exponential tail (λ = 2) and, from ℓ = 8 on,
        // noise of mean zero: the range runs over the sign change and ends at ℓ = 8.
        let bin = 0.1;
        let ell: Vec<f64> = (0..150).map(|k| (f64::from(k) + 0.5) * bin).collect();
        let pairs = vec![1000.0; ell.len()];
        let c: Vec<Option<f64>> = ell
            .iter()
            .enumerate()
            .map(|(k, &l)| {
                Some(if l < 1.0 {
                    0.3
                } else if l < 8.0 {
                    -(-l / 2.0).exp()
                } else if k % 2 == 0 {
                    1e-3
                } else {
                    -1e-3
                })
            })
            .collect();
        let err = vec![Some(2e-3); ell.len()];
        let (l, a, b) = mean_length(&ell, bin, &c, Some(&err), &pairs).unwrap();
        assert_eq!(a, 0.0);
        // The window test ends the range within its own length before the noise starts
        // (where the tail bins in the window no longer outweigh the noise).
        // A window across the sign change (mean ≈ 0) is not noise: the range goes on.
        assert!(b > 7.0 - 1e-9 && b < 8.0 + 1e-9, "upper edge {b}");
        // Reference value: |C| = 0.3 on [0, 1), e^{−ℓ/2} up to b (midpoint sums of 0.1 σ).
        let (mut num, mut den) = (0.0, 0.0);
        for &l in ell.iter().filter(|&&l| l < b) {
            let w = if l < 1.0 { 0.3 } else { (-l / 2.0f64).exp() };
            num += l * w;
            den += w;
        }
        assert!((l - num / den).abs() < 1e-12, "{l} vs {}", num / den);
        // Noise everywhere: no length. Leading noise (pairs closer than contact in synthetic
        // data) is skipped.
        let flat: Vec<Option<f64>> = (0..150)
            .map(|k| Some(if k % 2 == 0 { 1e-3 } else { -1e-3 }))
            .collect();
        assert!(mean_length(&ell, bin, &flat, Some(&err), &pairs).is_none());
        let mut late = c.clone();
        late[..8].copy_from_slice(&flat[..8]);
        let (_, a2, b2) = mean_length(&ell, bin, &late, Some(&err), &pairs).unwrap();
        assert!(
            (a2 - 0.8).abs() < 1e-9 && (b2 - b).abs() < 1e-9,
            "{a2} {b2}"
        );
        // A weak tail, every bin within 3 errors of zero but coherent: followed to its end.
        let weak: Vec<Option<f64>> = ell
            .iter()
            .map(|&l| {
                Some(if l < 1.0 {
                    0.3
                } else if l < 6.0 {
                    -4e-3
                } else {
                    0.0
                })
            })
            .collect();
        let (_, _, b3) = mean_length(&ell, bin, &weak, Some(&err), &pairs).unwrap();
        assert!(b3 > 5.0 - 1e-9 && b3 < 6.0 + 1e-9, "weak tail ends at {b3}");
        // Sparse bins are skipped, not counted as noise or integrated.
        let mut sparse = pairs.clone();
        sparse[5] = 1.0;
        let r = integration_bins(bin, &c, Some(&err), &sparse).unwrap();
        assert!(!r.contains(&5) && r.contains(&6));
    }
}
