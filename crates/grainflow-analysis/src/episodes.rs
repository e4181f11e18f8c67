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

/// The contact pairs of one step as keys, built once for every threshold's [`Episodes`].
#[derive(Debug, Default)]
pub struct StepPairs {
    /// [`pair_key`] of each contact, in the recorded order.
    pub keys: Vec<u64>,
    /// The same, sorted.
    pub sorted: Vec<u64>,
}

impl StepPairs {
    /// Rebuilds from the contacts (ci[k], cj[k]), i < j.
    pub fn build(&mut self, ci: &[u32], cj: &[u32]) {
        self.keys.clear();
        self.keys
            .extend(ci.iter().zip(cj).map(|(&i, &j)| pair_key(i, j)));
        self.sorted.clear();
        self.sorted.extend_from_slice(&self.keys);
        if !self.sorted.is_sorted() {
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
    fn union_of_sorted_keys() {
        let mut out = Vec::new();
        merge_sorted(&[1, 4, 6], &[2, 4, 9], &mut out);
        assert_eq!(out, vec![1, 2, 4, 6, 9]);
        assert_eq!(key_pair(pair_key(7, 1 << 31)), (7, 1 << 31));
    }
}
