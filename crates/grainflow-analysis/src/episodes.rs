//! Collisions as physical events: **episodes**.
//!
//! A time-stepping contact solver sees a collision as one or more steps in which a pair
//! carries an impulse (P > 0). In dense flow a pair that stays in contact does not carry an
//! impulse at every step (the solver can balance it with its neighbours' impulses for a step,
//! "flicker"), and a pair that separates by a hair and comes back is a new impulse of the
//! discretisation, not a new collision of the flow. Counting "P > 0 now, P = 0 at the previous
//! step" therefore counts steps, and the count grows without bound as Δt → 0 (measured at
//! ν = 0.8, e = 0: 118 → 7 323 per unit time from Δt γ̇ = 3·10⁻³ to 10⁻⁵).
//!
//! The rule here is defined in separation, never in steps:
//!
//! - an episode of the pair (i, j) **starts** at a step in which the pair carries an impulse
//!   and is not in an open episode;
//! - the episode stays **open** while the pair's surface gap stays at most ε (the
//!   `threshold`, in σ): steps with P = 0 inside it do not end it;
//! - it **ends** at the first recorded state after one of its impulses in which the gap
//!   exceeds ε (the pair has separated). Gaps are those of the recorded end-of-step
//!   positions, with the Lees–Edwards minimum image of [`LeesEdwardsBox::min_image`] at the step's
//!   offset, so pairs outside the recorded contact set need nothing beyond the recording.
//!
//! With ε above the overlaps the solver leaves (≈ 10⁻⁵ σ at Δt γ̇ = 10⁻³) and far below any
//! length of the flow, the number of episodes per unit time converges as Δt → 0 (see
//! `docs/observables.md`, "Collision episodes"). It depends on ε in dense flow, where pairs
//! rattle within ε of each other: a collision frequency is a property of the flow only
//! together with its ε, which is why ω is also reported at [`SENSITIVITY_THRESHOLDS`].
//!
//! The first analysed step (and any step after a gap in the step sequence) has no history
//! unless it is step 0, the initial state, before any impulse: its contacts and every pair
//! within ε of contact are taken as open episodes, and the step's starts are not counted (its
//! ω and episode Σ^bc are null).

use crate::geometry::{LeesEdwardsBox, NeighbourGrid};

/// The separation thresholds ε (σ) at which ω is reported besides the chosen one, so that its
/// ε-dependence is visible in every summary.
pub const SENSITIVITY_THRESHOLDS: [f64; 3] = [1e-4, 1e-3, 1e-2];

/// A pair i < j as one sortable key, `i << 32 | j`.
#[inline]
pub fn pair_key(i: u32, j: u32) -> u64 {
    (u64::from(i) << 32) | u64::from(j)
}

/// The grains of a key.
#[inline]
pub fn key_pair(key: u64) -> (u32, u32) {
    ((key >> 32) as u32, key as u32)
}

/// The recorded state after one step, as the episode rule needs it.
#[derive(Clone, Copy)]
pub struct State<'a> {
    /// Step index.
    pub step: u64,
    /// End-of-step positions (wrapped).
    pub x: &'a [f64],
    /// See `x`.
    pub y: &'a [f64],
    /// Lees–Edwards offset of these positions.
    pub lees_edwards_offset: f64,
    /// Grain diameters.
    pub diameter: &'a [f64],
    /// The box.
    pub bx: LeesEdwardsBox,
}

impl State<'_> {
    /// Surface gap |r_j' − r_i| − (D_i + D_j)/2 of the pair at this state (minimum image).
    #[inline]
    pub fn gap(&self, i: u32, j: u32) -> f64 {
        let (i, j) = (i as usize, j as usize);
        let p = self.bx.min_image(
            self.x[j] - self.x[i],
            self.y[j] - self.y[i],
            self.lees_edwards_offset,
        );
        (p.dx * p.dx + p.dy * p.dy).sqrt() - 0.5 * (self.diameter[i] + self.diameter[j])
    }

    /// [`gap`](Self::gap) bit for bit, for a state whose positions and offset are wrapped
    /// ([`LeesEdwardsBox::is_wrapped`]): the branch-free minimum image of the hot loops.
    #[inline]
    fn gap_wrapped(&self, i: u32, j: u32) -> f64 {
        let (i, j) = (i as usize, j as usize);
        let (dx, dy) = self.bx.min_image_wrapped(
            self.x[j] - self.x[i],
            self.y[j] - self.y[i],
            self.lees_edwards_offset,
        );
        (dx * dx + dy * dy).sqrt() - 0.5 * (self.diameter[i] + self.diameter[j])
    }
}

/// The open episodes of one threshold, carried from step to step (and across MCAP chunks).
#[derive(Debug, Default)]
pub struct Episodes {
    /// ε in σ (the gap beyond which an episode ends).
    threshold: f64,
    /// Pairs in an open episode after the last step, sorted.
    open: Vec<u64>,
    /// Step the open set belongs to.
    last_step: Option<u64>,
    /// Scratch: open ∪ contacts.
    union: Vec<u64>,
    /// Scratch for the near-pair search of a step without history.
    grid: NeighbourGrid,
}

impl Episodes {
    /// Episodes ending at a gap above `threshold` (σ, > 0).
    pub fn new(threshold: f64) -> Self {
        Self {
            threshold,
            ..Self::default()
        }
    }

    /// The threshold ε in σ.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Pairs in an open episode after the last step (sorted keys, see [`pair_key`]).
    pub fn open(&self) -> &[u64] {
        &self.open
    }

    /// Advances over one step whose contacts with P > 0 are the pair keys `keys` (i < j, in
    /// the recorded order; `sorted`: the same keys sorted, see [`StepPairs`]). Appends to
    /// `starts` one flag per contact: whether its impulse starts an episode. Returns whether
    /// the step had a history (the previous step was seen); when it did not, every flag is
    /// false and the step's count is undefined.
    pub fn advance(
        &mut self,
        state: &State<'_>,
        pairs: &StepPairs,
        starts: &mut Vec<bool>,
    ) -> bool {
        // Step 0 is the initial state: no impulse ever, so no open episode (its history is
        // known and empty).
        let known = if state.step == 0 {
            self.open.clear();
            true
        } else {
            self.last_step == Some(state.step - 1)
        };
        if known {
            starts.extend(
                pairs
                    .keys
                    .iter()
                    .map(|k| self.open.binary_search(k).is_err()),
            );
        } else {
            starts.extend(std::iter::repeat_n(false, pairs.keys.len()));
        }
        self.union.clear();
        if known {
            merge_sorted(&self.open, &pairs.sorted, &mut self.union);
        } else {
            // No history: the contacts and every pair already within ε of contact.
            self.union.extend_from_slice(&pairs.sorted);
            let dmax = state.diameter.iter().copied().fold(0.0, f64::max);
            let range = dmax + self.threshold;
            self.grid.build(&state.bx, state.x, state.y, range);
            let union = &mut self.union;
            self.grid.for_each_pair(
                &state.bx,
                state.x,
                state.y,
                state.lees_edwards_offset,
                range,
                |a, b, _, _| union.push(pair_key(a as u32, b as u32)),
            );
            self.union.sort_unstable();
            self.union.dedup();
        }
        let thr = self.threshold;
        self.open.clear();
        self.open.extend(self.union.iter().copied().filter(|&k| {
            let (i, j) = key_pair(k);
            state.gap(i, j) <= thr
        }));
        self.last_step = Some(state.step);
        known
    }
}

/// Episode trackers at several thresholds advanced together in one pass over the pairs, each
/// pair's gap computed once per step. Every tracker's result is the one [`Episodes::advance`]
/// gives alone at its threshold, bit for bit (tested): [`Episodes`] is the rule's reference
/// implementation, this is its fast form, and it runs the reference itself on a step without
/// history.
///
/// The open sets are nested: with the same steps seen, a pair open at ε is open at every
/// ε' ≥ ε (by induction over the steps: the unions open ∪ contacts are nested, and so are
/// their parts with gap ≤ ε; a step without history starts from the contacts and the pairs
/// within ε of contact, also nested). So one sorted list holds the pairs open at the largest
/// ε, each with its **level**: the number of thresholds, from the largest down, at which it is
/// open. A pair of level l in a contact at rank r (0 = the largest ε) starts an episode there
/// when l ≤ r; after the step, a pair with gap g is open at the ranks r < m, m = the number of
/// thresholds ≥ g, if it carried an impulse, and at r < min(m, l) if it did not (an episode
/// that has ended at ε stays ended).
#[derive(Debug, Default)]
pub struct EpisodeTrackers {
    /// The thresholds (σ) in descending order (by rank).
    thresholds: Vec<f64>,
    /// The rank of each tracker, in the caller's order.
    rank: Vec<usize>,
    /// Pairs open at the largest threshold after the last step (sorted) and their levels.
    open: Vec<u64>,
    level: Vec<u32>,
    /// Scratch for the next step's `open` and `level`.
    next_open: Vec<u64>,
    next_level: Vec<u32>,
    /// Step the open sets belong to.
    last_step: Option<u64>,
    /// The reference trackers, run on a step without history.
    fresh: Vec<Episodes>,
}

impl EpisodeTrackers {
    /// Trackers at `thresholds` (σ, > 0), in this order.
    pub fn new(thresholds: impl IntoIterator<Item = f64>) -> Self {
        let given: Vec<f64> = thresholds.into_iter().collect();
        let mut by_rank: Vec<usize> = (0..given.len()).collect();
        by_rank.sort_by(|&a, &b| given[b].total_cmp(&given[a]));
        let mut rank = vec![0; given.len()];
        for (r, &t) in by_rank.iter().enumerate() {
            rank[t] = r;
        }
        Self {
            thresholds: by_rank.iter().map(|&t| given[t]).collect(),
            rank,
            fresh: given.iter().map(|&eps| Episodes::new(eps)).collect(),
            ..Self::default()
        }
    }

    /// Number of trackers.
    pub fn len(&self) -> usize {
        self.rank.len()
    }

    /// Whether there is no tracker.
    pub fn is_empty(&self) -> bool {
        self.rank.is_empty()
    }

    /// Pairs in an open episode of tracker `t` after the last step (sorted keys).
    pub fn open(&self, t: usize) -> Vec<u64> {
        let r = self.rank[t] as u32;
        self.open
            .iter()
            .zip(&self.level)
            .filter(|&(_, &l)| l > r)
            .map(|(&k, _)| k)
            .collect()
    }

    /// Advances every tracker over one step, as [`Episodes::advance`] does for each: tracker
    /// t appends its flags to `starts[t]` (one per contact, in the recorded order). Appends to
    /// `engaged` the pairs engaged in an episode of tracker 0 (the step's contacts ∪ its
    /// episodes open at the end of the step), sorted. Returns whether the step had a history
    /// (the same for every tracker: they see the same steps).
    pub fn advance(
        &mut self,
        state: &State<'_>,
        pairs: &StepPairs,
        starts: &mut [Vec<bool>],
        engaged: &mut Vec<u64>,
    ) -> bool {
        if self.is_empty() {
            return true;
        }
        let known = if state.step == 0 {
            self.open.clear();
            self.level.clear();
            true
        } else {
            self.last_step == Some(state.step - 1)
        };
        self.last_step = Some(state.step);
        if !known {
            self.restart(state, pairs, starts, engaged);
            return false;
        }
        let wrapped = state
            .bx
            .is_wrapped(state.x, state.y, state.lees_edwards_offset);
        let gap = |k: u64| {
            let (i, j) = key_pair(k);
            if wrapped {
                state.gap_wrapped(i, j)
            } else {
                state.gap(i, j)
            }
        };
        let level_before =
            |open: &[u64], level: &[u32], k: u64| open.binary_search(&k).map_or(0, |p| level[p]);
        if !pairs.in_order {
            for &k in &pairs.keys {
                let l = level_before(&self.open, &self.level, k);
                for (st, &r) in starts.iter_mut().zip(&self.rank) {
                    st.push(l as usize <= r);
                }
            }
        }
        let r0 = self.rank[0] as u32;
        let (thresholds, rank) = (&self.thresholds, &self.rank);
        let (next_open, next_level) = (&mut self.next_open, &mut self.next_level);
        next_open.clear();
        next_level.clear();
        let mut visit = |k: u64, l: u32, contact: bool| {
            if contact && pairs.in_order {
                for (st, &r) in starts.iter_mut().zip(rank) {
                    st.push(l as usize <= r);
                }
            }
            let g = gap(k);
            let m = thresholds.iter().take_while(|&&eps| g <= eps).count() as u32;
            let l_next = if contact { m } else { m.min(l) };
            if l_next > 0 {
                next_open.push(k);
                next_level.push(l_next);
            }
            if contact || r0 < l_next {
                engaged.push(k);
            }
        };
        // One merge of the open pairs (with their levels) and the step's sorted contacts.
        let (a, b) = (&self.open, &pairs.sorted);
        let (mut p, mut q) = (0, 0);
        while p < a.len() && q < b.len() {
            match a[p].cmp(&b[q]) {
                std::cmp::Ordering::Less => {
                    visit(a[p], self.level[p], false);
                    p += 1;
                }
                std::cmp::Ordering::Greater => {
                    visit(b[q], 0, true);
                    q += 1;
                }
                std::cmp::Ordering::Equal => {
                    visit(a[p], self.level[p], true);
                    p += 1;
                    q += 1;
                }
            }
        }
        for (&k, &l) in a[p..].iter().zip(&self.level[p..]) {
            visit(k, l, false);
        }
        for &k in &b[q..] {
            visit(k, 0, true);
        }
        std::mem::swap(&mut self.open, &mut self.next_open);
        std::mem::swap(&mut self.level, &mut self.next_level);
        true
    }

    /// A step without history: each reference tracker starts from the step alone, and the
    /// levels are read off their open sets.
    fn restart(
        &mut self,
        state: &State<'_>,
        pairs: &StepPairs,
        starts: &mut [Vec<bool>],
        engaged: &mut Vec<u64>,
    ) {
        for ((ep, st), eps) in self
            .fresh
            .iter_mut()
            .zip(starts.iter_mut())
            .zip(self.rank.iter().map(|&r| self.thresholds[r]))
        {
            *ep = Episodes::new(eps);
            ep.advance(state, pairs, st);
        }
        merge_sorted(&pairs.sorted, self.fresh[0].open(), engaged);
        let widest = self.rank.iter().position(|&r| r == 0).unwrap_or(0);
        self.open.clear();
        self.open.extend_from_slice(self.fresh[widest].open());
        self.level.clear();
        self.level.extend(self.open.iter().map(|k| {
            self.fresh
                .iter()
                .filter(|ep| ep.open().binary_search(k).is_ok())
                .count() as u32
        }));
    }
}

/// The contact pairs of one step as keys, built once for every threshold's [`Episodes`].
#[derive(Debug, Default)]
pub struct StepPairs {
    /// [`pair_key`] of each contact, in the recorded order.
    pub keys: Vec<u64>,
    /// The same, sorted.
    pub sorted: Vec<u64>,
    /// Whether `keys` was already sorted (the simulator records contacts in (i, j) order).
    pub in_order: bool,
}

impl StepPairs {
    /// Rebuilds from the contacts (ci[k], cj[k]), i < j.
    pub fn build(&mut self, ci: &[u32], cj: &[u32]) {
        self.keys.clear();
        self.keys
            .extend(ci.iter().zip(cj).map(|(&i, &j)| pair_key(i, j)));
        self.sorted.clear();
        self.sorted.extend_from_slice(&self.keys);
        self.in_order = self.sorted.is_sorted();
        if !self.in_order {
            self.sorted.sort_unstable();
        }
    }
}

/// Appends to `out` the sorted union of the sorted, duplicate-free `a` and `b`.
pub fn merge_sorted(a: &[u64], b: &[u64], out: &mut Vec<u64>) {
    let (mut p, mut q) = (0, 0);
    while p < a.len() && q < b.len() {
        match a[p].cmp(&b[q]) {
            std::cmp::Ordering::Less => {
                out.push(a[p]);
                p += 1;
            }
            std::cmp::Ordering::Greater => {
                out.push(b[q]);
                q += 1;
            }
            std::cmp::Ordering::Equal => {
                out.push(a[p]);
                p += 1;
                q += 1;
            }
        }
    }
    out.extend_from_slice(&a[p..]);
    out.extend_from_slice(&b[q..]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit disks on the x axis of a 10 × 10 periodic box, gap `g` apart.
    fn advance(ep: &mut Episodes, step: u64, g: f64, contact: bool) -> (bool, Vec<bool>) {
        let x = [2.0, 3.0 + g];
        let y = [5.0, 5.0];
        let state = State {
            step,
            x: &x,
            y: &y,
            lees_edwards_offset: 0.0,
            diameter: &[1.0, 1.0],
            bx: LeesEdwardsBox {
                lx: 10.0,
                ly: 10.0,
                shear_rate: 0.0,
            },
        };
        let (ci, cj): (&[u32], &[u32]) = if contact { (&[0], &[1]) } else { (&[], &[]) };
        let mut pairs = StepPairs::default();
        pairs.build(ci, cj);
        let mut starts = Vec::new();
        let known = ep.advance(&state, &pairs, &mut starts);
        (known, starts)
    }

    #[test]
    fn flicker_and_micro_separations_below_the_threshold_do_not_start_episodes() {
        let mut ep = Episodes::new(1e-3);
        // Step 0: the initial state, known to have no open episode.
        assert_eq!(advance(&mut ep, 0, 5.0, false), (true, vec![]));
        // Impact, then flicker (P = 0, gap below ε), then an impulse again: one episode.
        assert_eq!(advance(&mut ep, 1, 0.0, true), (true, vec![true]));
        assert_eq!(advance(&mut ep, 2, 5e-4, false), (true, vec![]));
        assert_eq!(ep.open(), &[pair_key(0, 1)]);
        assert_eq!(advance(&mut ep, 3, 0.0, true), (true, vec![false]));
        // Separation beyond ε, then back: a new episode.
        assert_eq!(advance(&mut ep, 4, 2e-3, false), (true, vec![]));
        assert!(ep.open().is_empty());
        assert_eq!(advance(&mut ep, 5, 0.0, true), (true, vec![true]));
        // A gap in the step sequence loses the history: the pair in contact is taken as open.
        assert_eq!(advance(&mut ep, 7, 0.0, true), (false, vec![false]));
        assert_eq!(advance(&mut ep, 8, 0.0, true), (true, vec![false]));
        // A fresh tracker at step 0 with a contact: an episode starts.
        let mut fresh = Episodes::new(1e-3);
        assert_eq!(advance(&mut fresh, 0, 0.0, true), (true, vec![true]));
    }

    #[test]
    fn trackers_in_one_pass_equal_each_threshold_alone() {
        // An 8 × 8 lattice of unit disks 3·10⁻³ apart, each rattling about its site
        // (u ← 0.8 u + 0.002 ξ, so gaps of ±10⁻² occur and every threshold is crossed), in a
        // sheared box whose offset moves by a lattice spacing per step. Contacts: overlapping
        // pairs, of which a fifth flicker (no impulse), and some pairs within 10⁻³ of contact
        // (predictive activation). Step 0, then a gap in the step sequence (a step without
        // history), and steps whose contacts are not in (i, j) order.
        let (side, a) = (8usize, 1.003);
        let n = side * side;
        let bx = LeesEdwardsBox {
            lx: side as f64 * a,
            ly: side as f64 * a,
            shear_rate: 1.0,
        };
        let diameter = vec![1.0; n];
        let mut s = 7u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut ux, mut uy) = (vec![0.0; n], vec![0.0; n]);
        let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
        // The chosen ε first (as the frame builder passes it), repeated among the others.
        let thresholds = [1e-3, 1e-4, 1e-3, 1e-2];
        let mut fast = EpisodeTrackers::new(thresholds);
        let mut alone: Vec<Episodes> = thresholds.iter().map(|&e| Episodes::new(e)).collect();
        let steps = (0..150u64).chain(152..300);
        let (mut started, mut ended_open) = (vec![0usize; 4], 0usize);
        for step in steps {
            let offset = a * (step % side as u64) as f64;
            for g in 0..n {
                ux[g] = 0.8 * ux[g] + 0.002 * (2.0 * rnd() - 1.0) * 3f64.sqrt();
                uy[g] = 0.8 * uy[g] + 0.002 * (2.0 * rnd() - 1.0) * 3f64.sqrt();
                x[g] = ((g % side) as f64 * a + 0.5 + ux[g]).rem_euclid(bx.lx);
                y[g] = ((g / side) as f64 * a + 0.5 + uy[g]).rem_euclid(bx.ly);
            }
            let state = State {
                step,
                x: &x,
                y: &y,
                lees_edwards_offset: offset,
                diameter: &diameter,
                bx,
            };
            let mut contacts: Vec<(u32, u32)> = Vec::new();
            for p in 0..n as u32 {
                for q in p + 1..n as u32 {
                    let g = state.gap(p, q);
                    if (g <= 0.0 && rnd() < 0.8) || (g > 0.0 && g < 1e-3 && rnd() < 0.3) {
                        contacts.push((p, q));
                    }
                }
            }
            if step % 7 == 3 {
                contacts.reverse();
            }
            let (ci, cj): (Vec<u32>, Vec<u32>) = contacts.into_iter().unzip();
            let mut pairs = StepPairs::default();
            pairs.build(&ci, &cj);
            let mut fast_starts = vec![Vec::new(); 4];
            let mut engaged = Vec::new();
            let known = fast.advance(&state, &pairs, &mut fast_starts, &mut engaged);
            for (t, ep) in alone.iter_mut().enumerate() {
                let mut st = Vec::new();
                assert_eq!(ep.advance(&state, &pairs, &mut st), known, "step {step}");
                assert_eq!(fast_starts[t], st, "starts, step {step}, tracker {t}");
                assert_eq!(fast.open(t), ep.open(), "open, step {step}, tracker {t}");
                started[t] += st.iter().filter(|&&b| b).count();
            }
            let mut want = Vec::new();
            merge_sorted(&pairs.sorted, alone[0].open(), &mut want);
            assert_eq!(engaged, want, "engaged, step {step}");
            ended_open += alone[3].open().len() - alone[0].open().len();
        }
        // The comparison saw episodes at every threshold, more at the smaller ε, and pairs
        // open at 10⁻² but not at 10⁻³.
        // (Measured: 3 860, 3 350 and 1 271 starts at 10⁻⁴, 10⁻³, 10⁻²; 15 625 pair-steps.)
        assert!(started[1] > started[0] && started[0] > started[3] && started[3] > 1000);
        assert!(ended_open > 1000, "{ended_open}");
    }

    #[test]
    fn union_of_sorted_keys() {
        let mut out = Vec::new();
        merge_sorted(&[1, 4, 6], &[2, 4, 9], &mut out);
        assert_eq!(out, vec![1, 2, 4, 6, 9]);
        assert_eq!(key_pair(pair_key(7, 1 << 31)), (7, 1 << 31));
    }
}
