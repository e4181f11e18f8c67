//! The contact search of a step: a Verlet list over the Lees–Edwards box, rebuilt only when a
//! pair outside it could have come within contact range since it was built.
//!
//! A step needs every pair i < j with |r_j' − r_i| ≤ (D_i + D_j)/2 + m at its mid-step
//! positions (m: the margin of predictive activation, 0 otherwise), in (i, j) order, each with
//! the pair vector of [`LeesEdwardsBox::pair_vector`]. The list holds the pairs within
//! (D_i + D_j)/2 + m_b + s of a build (s: [`SKIN_PER_DMAX`] × D_max); a step tests only those,
//! with the same arithmetic, so it yields exactly the pairs and the bits of a search from
//! scratch (tested against [`CellList::close_pairs`] at every step of sheared runs), whatever
//! the history of rebuilds: the recording does not depend on them, and neither does a resumed
//! run.
//!
//! **When the list is still complete.** Between the mid-step configurations of steps n and
//! n + 1 every grain moves by h_n v_k (h_n = t_{n+1/2} − t_{n−1/2}, v_k its velocity after
//! step n), and the Lees–Edwards offset by γ̇ L_y h_n, so a pair's minimum-image vector changes
//! by h_n (δv_j − δv_i) + h_n γ̇ r_y x̂, with δv = v − γ̇ (y − L_y/2) x̂ the fluctuating velocity
//! and r_y the pair's y separation at the end of step n (the affine shear of the pair; the
//! boundary's image velocity γ̇ L_y cancels the offset's motion). A pair that is outside the
//! list and comes within range has closed at least s + m_b − m_t while it was within
//! L + 2s (L = D_max + m_b + s, the list's range; one step moves a pair by at most s/2, or the
//! list is rebuilt),
//! hence by at most 2 max_k A_k + γ̇ T (L + 2s), with A_k = Σ h_n |δv_k| the distance grain k
//! has moved against the affine flow since the build and T = Σ h_n the time since. The list is
//! rebuilt before a step at which that bound reaches the skin left, s + m_b − m_t (a margin
//! of 10⁻⁹ σ covers the rounding of positions). Boxes too small for the bound's minimum images
//! (less than 4 (L + 2s) across) search from scratch every step.

use crate::lees_edwards::{CellList, ClosePair, LeesEdwardsBox};

/// The skin s of the list, as a fraction of the largest diameter: the list holds the pairs
/// within (D_i + D_j)/2 + m + s. A larger skin tests more pairs every step, a smaller one
/// rebuilds more often; the choice changes no result. Measured (2026-12-21, N = 1000, Δt γ̇ =
/// 10⁻³, 3 strain recorded, CPU time on one core, four interleaved repetitions at load ≈ 2):
/// skins of 0.08, 0.15 and 0.3 D_max were not resolved from one another (medians within 7 %
/// at ν = 0.8, e = 0 and 0.5 and ν = 0.7, e = 0.92, ranges overlapping). `tests/neighbours.rs`
/// counts 33 builds in 600 steps of dense shear (N = 300, ν = 0.8, e = 0) at this skin.
pub const SKIN_PER_DMAX: f64 = 0.15;

/// Absolute allowance (in σ) for the rounding of positions in the completeness bound.
const ROUNDING: f64 = 1e-9;

/// The Verlet list and the bound that says when it must be rebuilt (module docs).
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    /// The pairs (i, j), i < j, within the list's range at its build, in (i, j) order.
    pairs: Vec<(u32, u32)>,
    /// Whether `pairs` is a list that can be kept (false before the first build).
    built: bool,
    /// The margin m_b of the build.
    margin_built: f64,
    /// Mid-step time of the build and of the last step.
    t_built: f64,
    t_last: f64,
    /// A_k: each grain's distance against the affine flow since the build.
    drift: Vec<f64>,
    /// The cell list of the builds (at the list's range).
    cells: CellList,
    /// Scratch of a build: the pairs found, sorted, and the counts per grain.
    found: Vec<ClosePair>,
    sorted: Vec<ClosePair>,
    counts: Vec<u32>,
    /// Builds since the list was made (benchmarks, tests).
    builds: u64,
}

/// The state of a step the search reads: mid-step positions, diameters, and the velocities
/// and end-of-step y of the previous step (wrapped, as the grains carry them into this step).
#[derive(Clone, Copy, Debug)]
pub struct SearchInput<'a> {
    /// Mid-step positions of this step.
    pub xm: &'a [f64],
    /// See `xm`.
    pub ym: &'a [f64],
    /// Grain diameters.
    pub diameter: &'a [f64],
    /// Largest diameter.
    pub dmax: f64,
    /// Velocities entering this step (those after the previous one).
    pub vx: &'a [f64],
    /// See `vx`.
    pub vy: &'a [f64],
    /// End-of-step y of the previous step (the y of the fluctuating velocities).
    pub y: &'a [f64],
    /// Mid-step time t_{n+1/2} of this step.
    pub t_mid: f64,
    /// Lees–Edwards offset at `t_mid`.
    pub delta_mid: f64,
    /// Margin m of this step.
    pub margin: f64,
}

impl NeighbourList {
    /// Number of builds so far (a build is a search from scratch with the cell list).
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Appends to `out` (cleared first) every pair i < j with |r_j' − r_i| ≤ (D_i + D_j)/2 + m,
    /// in (i, j) order, with its pair vector (module docs).
    pub fn close_pairs(
        &mut self,
        bx: &LeesEdwardsBox,
        s: &SearchInput<'_>,
        out: &mut Vec<ClosePair>,
    ) {
        out.clear();
        let n = s.xm.len();
        let skin = SKIN_PER_DMAX * s.dmax;
        let keep = self.built && self.drift.len() == n && {
            // Advance the drifts over the motion since the last step's mid-step.
            let h = s.t_mid - self.t_last;
            let g = bx.shear_rate;
            let (mut far, mut fastest, mut total) = (0.0f64, 0.0f64, 0.0f64);
            for (k, a) in self.drift.iter_mut().enumerate() {
                let ux = s.vx[k] - bx.affine_vx(s.y[k]);
                let speed = (ux * ux + s.vy[k] * s.vy[k]).sqrt();
                *a += h * speed;
                far = far.max(*a);
                fastest = fastest.max(speed);
                total += speed;
            }
            let range = s.dmax + self.margin_built + skin;
            let bound = 2.0 * far + g * (s.t_mid - self.t_built) * (range + 2.0 * skin);
            let room = skin + self.margin_built - s.margin;
            // The bound's premises: one step moves a pair by at most half the skin, and the
            // pairs it follows are far from half a box (their minimum images are continuous).
            let one_step = h * (2.0 * fastest + g * (range + 2.0 * skin));
            let fits = 4.0 * (range + 2.0 * skin) <= bx.lx.min(bx.ly);
            // (`max` passes over a NaN speed; their sum does not: a blown-up state rebuilds.)
            total.is_finite()
                && h >= 0.0
                && one_step <= 0.5 * skin
                && fits
                && bound + ROUNDING < room
        };
        self.t_last = s.t_mid;
        if !keep {
            self.build(bx, s, skin);
        }
        let (x, y, d) = (s.xm, s.ym, s.diameter);
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            let (hit, pair) = ClosePair::test(
                bx,
                (i, x[i], y[i], d[i]),
                (j, x[j], y[j], d[j]),
                s.delta_mid,
                s.margin,
            );
            if hit {
                out.push(pair);
            }
        }
        // Every test (they run with debug assertions) checks the list at every step it takes.
        #[cfg(debug_assertions)]
        check_against_scratch(bx, s, out);
    }

    /// A search from scratch at the list's range (margin + skin).
    fn build(&mut self, bx: &LeesEdwardsBox, s: &SearchInput<'_>, skin: f64) {
        let n = s.xm.len();
        let list_margin = s.margin + skin;
        self.cells
            .build(bx, s.xm, s.ym, s.delta_mid, s.dmax + list_margin);
        self.found.clear();
        self.cells.close_pairs(
            bx,
            (s.xm, s.ym, s.diameter),
            s.delta_mid,
            list_margin,
            &mut self.found,
        );
        sort_by_pair(&mut self.found, &mut self.sorted, &mut self.counts, n);
        self.pairs.clear();
        self.pairs.extend(self.found.iter().map(|c| (c.i, c.j)));
        self.drift.clear();
        self.drift.resize(n, 0.0);
        self.margin_built = s.margin;
        self.t_built = s.t_mid;
        self.built = true;
        self.builds += 1;
    }
}

/// Panics unless `got` is what a search from scratch yields at this step, bit for bit.
#[cfg(debug_assertions)]
fn check_against_scratch(bx: &LeesEdwardsBox, s: &SearchInput<'_>, got: &[ClosePair]) {
    let mut cells = CellList::default();
    cells.build(bx, s.xm, s.ym, s.delta_mid, s.dmax + s.margin);
    let mut want = Vec::new();
    cells.close_pairs(
        bx,
        (s.xm, s.ym, s.diameter),
        s.delta_mid,
        s.margin,
        &mut want,
    );
    sort_by_pair(&mut want, &mut Vec::new(), &mut Vec::new(), s.xm.len());
    if !got
        .iter()
        .map(ClosePair::bits)
        .eq(want.iter().map(ClosePair::bits))
    {
        let missing: Vec<_> = want
            .iter()
            .filter(|w| !got.iter().any(|g| (g.i, g.j) == (w.i, w.j)))
            .map(|w| (w.i, w.j))
            .take(5)
            .collect();
        panic!(
            "the Verlet list yields {} pairs at t = {}, a search from scratch {} (missing, \
             first five: {missing:?})",
            got.len(),
            s.t_mid,
            want.len()
        );
    }
}

/// Sorts `cands` by (i, j) in time linear in their number and `n` (the grains): a counting
/// sort by i, then each grain's few partners by j (insertion sort; 0.6–1.2 per grain in dense
/// flow: `bench sim` counts 584 and 1 197 contacts per 1000 grains at ν = 0.8 and 0.82, e = 0).
/// The pairs are distinct, so the order is the one `sort_unstable_by_key(|c| (c.i, c.j))`
/// gives. `sorted` and `counts` are scratch; `cands` holds the result.
pub(crate) fn sort_by_pair(
    cands: &mut Vec<ClosePair>,
    sorted: &mut Vec<ClosePair>,
    counts: &mut Vec<u32>,
    n: usize,
) {
    counts.clear();
    counts.resize(n + 1, 0);
    for c in cands.iter() {
        counts[c.i as usize + 1] += 1;
    }
    for k in 1..=n {
        counts[k] += counts[k - 1];
    }
    // counts[i] is now where grain i's pairs begin; it advances as they are placed.
    sorted.clear();
    sorted.resize(cands.len(), ClosePair::default());
    for c in cands.iter() {
        let at = &mut counts[c.i as usize];
        sorted[*at as usize] = *c;
        *at += 1;
    }
    // Each grain's run, [end of the previous grain's run, counts[i]), by j.
    let mut start = 0;
    for &end in &counts[..n] {
        let run = &mut sorted[start..end as usize];
        for a in 1..run.len() {
            let mut b = a;
            while b > 0 && run[b - 1].j > run[b].j {
                run.swap(b - 1, b);
                b -= 1;
            }
        }
        start = end as usize;
    }
    std::mem::swap(cands, sorted);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lees_edwards::PairVector;

    /// The linear sort gives the order of the comparison sort on distinct pairs, including
    /// grains without pairs and pairs listed in any order (as the cell list emits them).
    #[test]
    fn sort_by_pair_is_the_comparison_sort() {
        let n = 50;
        let mut rng = crate::rng::Rng::new(7, 0);
        let mut pairs = std::collections::BTreeSet::new();
        while pairs.len() < 300 {
            let a = (rng.uniform() * n as f64) as u32;
            let b = (rng.uniform() * n as f64) as u32;
            if a != b {
                pairs.insert((a.min(b), a.max(b)));
            }
        }
        let mut cands: Vec<ClosePair> = pairs
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| ClosePair {
                i,
                j,
                vector: PairVector {
                    dx: k as f64,
                    dy: -(k as f64),
                    image_x: (k % 3) as i32 - 1,
                    image_y: 0,
                },
            })
            .collect();
        // A deterministic shuffle.
        for k in (1..cands.len()).rev() {
            let m = (rng.uniform() * (k + 1) as f64) as usize;
            cands.swap(k, m.min(k));
        }
        let mut want = cands.clone();
        want.sort_unstable_by_key(|c| (c.i, c.j));
        let (mut scratch, mut counts) = (Vec::new(), Vec::new());
        sort_by_pair(&mut cands, &mut scratch, &mut counts, n);
        let key = ClosePair::bits;
        assert_eq!(
            cands.iter().map(key).collect::<Vec<_>>(),
            want.iter().map(key).collect::<Vec<_>>()
        );
        // Empty input.
        let mut none = Vec::new();
        sort_by_pair(&mut none, &mut scratch, &mut counts, n);
        assert!(none.is_empty());
    }
}
