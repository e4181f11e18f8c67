//! The simulator's Lees–Edwards cell list, whose rows across the sheared boundary are searched
//! around x ∓ δ. The box itself (offset, minimum image, wrapping) is the recording's contract
//! and lives in [`grainflow_format::lees_edwards`], shared with the analysis; the time t of
//! δ(t) is n·Δt from the step index (fixed stepping) or the accumulated time (adaptive).

pub use grainflow_format::lees_edwards::{LeesEdwardsBox, PairVector};

/// A pair i < j within contact range, with j's nearest image seen from i
/// ([`LeesEdwardsBox::pair_vector`]): what [`CellList::close_pairs`] yields.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClosePair {
    /// The grain of lower index.
    pub i: u32,
    /// The grain of higher index.
    pub j: u32,
    /// r_j' − r_i and the image indices of j.
    pub vector: PairVector,
}

impl ClosePair {
    /// The contact-range test of a step, in the one form every search uses (so that they
    /// yield the same bits): the pair vector of [`LeesEdwardsBox::pair_vector`] from grain i at
    /// (xi, yi) to grain j at (xj, yj), and whether |r_j' − r_i| ≤ (D_i + D_j)/2 + `margin`.
    #[inline]
    pub fn test(
        bx: &LeesEdwardsBox,
        (i, xi, yi, di): (usize, f64, f64, f64),
        (j, xj, yj, dj): (usize, f64, f64, f64),
        delta: f64,
        margin: f64,
    ) -> (bool, ClosePair) {
        let vector = bx.pair_vector(xi, yi, xj, yj, delta);
        let s = 0.5 * (di + dj) + margin;
        let pair = ClosePair {
            i: i as u32,
            j: j as u32,
            vector,
        };
        (vector.dx * vector.dx + vector.dy * vector.dy <= s * s, pair)
    }

    /// Every field as bits (exact comparisons of searches).
    pub fn bits(&self) -> (u32, u32, u64, u64, i32, i32) {
        let ClosePair {
            i,
            j,
            vector:
                PairVector {
                    dx,
                    dy,
                    image_x,
                    image_y,
                },
        } = *self;
        (i, j, dx.to_bits(), dy.to_bits(), image_x, image_y)
    }
}

/// A cell list over the primary cell with Lees–Edwards-aware neighbour search.
///
/// Rebuilt from scratch every step from the positions alone (no history), so that the pairs it
/// yields depend on the state only.
#[derive(Clone, Debug, Default)]
pub struct CellList {
    ncx: usize,
    ncy: usize,
    hx: f64,
    hy: f64,
    /// First entry of each cell in `items` (length ncx·ncy + 1).
    start: Vec<u32>,
    /// Grain ids ordered by cell, ascending id within a cell.
    items: Vec<u32>,
    cell_of: Vec<u32>,
    /// Next free slot of each cell while filling `items` (kept to avoid an allocation per step).
    fill: Vec<u32>,
    /// (column, row) of each grain's cell.
    cxy: Vec<(u32, u32)>,
    wx: Vec<f64>,
    wy: Vec<f64>,
    /// Scratch of [`close_pairs`](Self::close_pairs): positions and diameters in cell order.
    sx: Vec<f64>,
    sy: Vec<f64>,
    sd: Vec<f64>,
    brute: bool,
}

impl CellList {
    /// The grains in cell order (row by row from the bottom, ascending id within a cell): a
    /// spatial order of the last build's positions; `None` for the brute-force search of a
    /// box too small for cells.
    pub fn spatial_order(&self) -> Option<&[u32]> {
        (!self.brute).then_some(&self.items[..])
    }

    /// Builds the list for positions (x, y) (wrapped or slightly outside the cell), at offset
    /// `delta`, for pairs closer than `range` (centre distance).
    pub fn build(&mut self, bx: &LeesEdwardsBox, x: &[f64], y: &[f64], delta: f64, range: f64) {
        let n = x.len();
        // Cells strictly wider than the interaction range, so floating-point rounding in the
        // shifted-row search can never lose a pair.
        let h = range * (1.0 + 1e-9) + 1e-12;
        self.ncx = (bx.lx / h).floor() as usize;
        self.ncy = (bx.ly / h).floor() as usize;
        self.brute = self.ncx < 4 || self.ncy < 3;
        if self.brute {
            return;
        }
        self.hx = bx.lx / self.ncx as f64;
        self.hy = bx.ly / self.ncy as f64;
        let nc = self.ncx * self.ncy;
        self.wx.clear();
        self.wy.clear();
        self.wx.extend_from_slice(x);
        self.wy.extend_from_slice(y);
        self.cell_of.clear();
        self.cxy.clear();
        self.start.clear();
        self.start.resize(nc + 1, 0);
        for i in 0..n {
            let (mut xi, mut yi) = (self.wx[i], self.wy[i]);
            bx.wrap(&mut xi, &mut yi, delta);
            self.wx[i] = xi;
            self.wy[i] = yi;
            let cx = ((xi / self.hx) as usize).min(self.ncx - 1);
            let cy = ((yi / self.hy) as usize).min(self.ncy - 1);
            let c = cy * self.ncx + cx;
            self.cell_of.push(c as u32);
            self.cxy.push((cx as u32, cy as u32));
            self.start[c + 1] += 1;
        }
        for c in 0..nc {
            self.start[c + 1] += self.start[c];
        }
        self.items.clear();
        self.items.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..nc]);
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            self.items[self.fill[c] as usize] = i as u32;
            self.fill[c] += 1;
        }
    }

    /// Calls `f(i, j)` for every pair i < j that may be within `range` (a superset of the
    /// close pairs, each pair exactly once), in no particular order.
    ///
    /// Half stencil: from each grain's cell, its own cell (later grains only), the cell to the
    /// right and the three cells of the row above; for the top row, the row above is the
    /// bottom row shifted by +δ, searched over the four cells around x − δ. Every pair of
    /// neighbouring cells is thus visited from exactly one side.
    pub fn for_each_candidate(&self, n: usize, delta: f64, mut f: impl FnMut(usize, usize)) {
        if self.brute {
            for i in 0..n {
                for j in i + 1..n {
                    f(i, j);
                }
            }
            return;
        }
        let ncx = self.ncx;
        let shift = delta / self.hx;
        let wrap = |k: i64| -> usize {
            let m = ncx as i64;
            let mut k = k;
            while k < 0 {
                k += m;
            }
            while k >= m {
                k -= m;
            }
            k as usize
        };
        let mut visit = |cell: usize, i: usize, same: bool| {
            let (a, b) = (self.start[cell] as usize, self.start[cell + 1] as usize);
            for &j in &self.items[a..b] {
                let j = j as usize;
                if !same {
                    f(i.min(j), i.max(j));
                } else if j > i {
                    f(i, j);
                }
            }
        };
        for i in 0..n {
            let (cx, cy) = self.cxy[i];
            let (cx, cy) = (cx as usize, cy as usize);
            let row = cy * ncx;
            visit(row + cx, i, true);
            visit(row + if cx + 1 == ncx { 0 } else { cx + 1 }, i, false);
            let (above, lo, count) = if cy + 1 == self.ncy {
                (0, floor_i64(cx as f64 - shift) - 1, 4)
            } else {
                ((cy + 1) * ncx, cx as i64 - 1, 3)
            };
            let mut k = wrap(lo);
            for _ in 0..count {
                visit(above + k, i, false);
                k += 1;
                if k == ncx {
                    k = 0;
                }
            }
        }
    }
}

impl CellList {
    /// Appends to `out` every pair i < j with |r_j' − r_i| ≤ (D_i + D_j)/2 + `margin` at
    /// offset `delta`, in no particular order: exactly the pairs, and bit for bit the vectors,
    /// of [`for_each_candidate`](Self::for_each_candidate) filtered with
    /// [`LeesEdwardsBox::pair_vector`]`(x[i], y[i], x[j], y[j], delta)` (tested). `x`, `y` are
    /// the positions of the last [`build`](Self::build), `d` the diameters, and
    /// max (D_i + D_j)/2 + `margin` at most its range.
    ///
    /// Why not that filter itself: this walks the cells, not the grains, over copies of the
    /// positions in cell order, so that a cell pair's grains are adjacent in memory whatever
    /// the grains' numbering (the grains are never renumbered), and it stores every tested
    /// pair and advances the end of `out` by the test's outcome instead of branching on it.
    /// Measured by perf against the sweeps of the same run (which it does not touch): a fifth
    /// less of the samples than the filter at N = 64 000 (ν = 0.8, e = 0.5), the same at
    /// N = 1000 (ν = 0.8, e = 0); a variant that branches on the outcome was no faster.
    pub fn close_pairs(
        &mut self,
        bx: &LeesEdwardsBox,
        (x, y, d): (&[f64], &[f64], &[f64]),
        delta: f64,
        margin: f64,
        out: &mut Vec<ClosePair>,
    ) {
        let n = x.len();
        let test = |i: usize, j: usize, (xi, yi, di): (f64, f64, f64), (xj, yj, dj)| {
            ClosePair::test(bx, (i, xi, yi, di), (j, xj, yj, dj), delta, margin)
        };
        if self.brute {
            for i in 0..n {
                for j in i + 1..n {
                    let (hit, pair) = test(i, j, (x[i], y[i], d[i]), (x[j], y[j], d[j]));
                    if hit {
                        out.push(pair);
                    }
                }
            }
            return;
        }
        self.sx.clear();
        self.sy.clear();
        self.sd.clear();
        for &g in &self.items {
            let g = g as usize;
            self.sx.push(x[g]);
            self.sy.push(y[g]);
            self.sd.push(d[g]);
        }
        let (sx, sy, sd, ids) = (&self.sx, &self.sy, &self.sd, &self.items);
        let at = |p: usize| (sx[p], sy[p], sd[p]);
        // The pairs of slots a × b (a < b within one cell when `same`), lower id first.
        let mut block = |a: std::ops::Range<usize>, b: std::ops::Range<usize>, same: bool| {
            let base = out.len();
            out.resize(base + a.len() * b.len(), ClosePair::default());
            let mut w = base;
            for p in a {
                let from = if same { p + 1 } else { b.start };
                for q in from..b.end {
                    let (gp, gq) = (ids[p] as usize, ids[q] as usize);
                    let (hit, pair) = if gp < gq {
                        test(gp, gq, at(p), at(q))
                    } else {
                        test(gq, gp, at(q), at(p))
                    };
                    out[w] = pair;
                    w += usize::from(hit);
                }
            }
            out.truncate(w);
        };
        let (ncx, ncy) = (self.ncx, self.ncy);
        let shift = delta / self.hx;
        let range = |c: usize| self.start[c] as usize..self.start[c + 1] as usize;
        // The stencil of `for_each_candidate`, cell by cell.
        for cy in 0..ncy {
            let row = cy * ncx;
            let (above, count) = if cy + 1 == ncy {
                (0, 4)
            } else {
                ((cy + 1) * ncx, 3)
            };
            for cx in 0..ncx {
                let own = range(row + cx);
                if own.is_empty() {
                    continue;
                }
                block(own.clone(), own.clone(), true);
                block(own.clone(), range(row + (cx + 1) % ncx), false);
                let lo = if cy + 1 == ncy {
                    floor_i64(cx as f64 - shift) - 1
                } else {
                    cx as i64 - 1
                };
                let mut k = lo.rem_euclid(ncx as i64) as usize;
                for _ in 0..count {
                    block(own.clone(), range(above + k), false);
                    k += 1;
                    if k == ncx {
                        k = 0;
                    }
                }
            }
        }
    }
}

/// ⌊x⌋ as an integer, without a libm call.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn close_pairs_cells(
        bx: &LeesEdwardsBox,
        x: &[f64],
        y: &[f64],
        delta: f64,
        r: f64,
    ) -> Vec<(usize, usize)> {
        let mut cl = CellList::default();
        cl.build(bx, x, y, delta, r);
        let mut out = Vec::new();
        cl.for_each_candidate(x.len(), delta, |i, j| {
            let p = bx.pair_vector(x[i], y[i], x[j], y[j], delta);
            if p.dx * p.dx + p.dy * p.dy < r * r {
                out.push((i, j));
            }
        });
        let before = out.len();
        out.sort_unstable();
        out.dedup();
        assert_eq!(before, out.len(), "a pair was yielded twice");
        out
    }

    /// Brute force over explicit images (no minimum-image shortcut): the reference.
    fn close_pairs_brute(
        bx: &LeesEdwardsBox,
        x: &[f64],
        y: &[f64],
        delta: f64,
        r: f64,
    ) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let mut hit = false;
                for ky in -1..=1 {
                    for kx in -2..=2 {
                        let dx = x[j] + f64::from(kx) * bx.lx + f64::from(ky) * delta - x[i];
                        let dy = y[j] + f64::from(ky) * bx.ly - y[i];
                        if dx * dx + dy * dy < r * r {
                            hit = true;
                        }
                    }
                }
                if hit {
                    out.push((i, j));
                }
            }
        }
        out
    }

    #[test]
    fn cell_list_matches_brute_force_at_many_offsets() {
        // Dense random points (many pairs within range) in a sheared box, at offsets including
        // exact cell boundaries, just either side of them, 0, L_x − ε, and offsets after
        // thousands of wraps (δ computed from t as the integrator does).
        let bx = LeesEdwardsBox {
            lx: 13.7,
            ly: 11.3,
            shear_rate: 1.0,
        };
        let mut rng = Rng::new(7, 0);
        let n = 400;
        let x: Vec<f64> = (0..n).map(|_| rng.uniform() * bx.lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.uniform() * bx.ly).collect();
        let r = 1.4;
        let mut cl = CellList::default();
        cl.build(&bx, &x, &y, 0.0, r);
        let hx = cl.hx;
        let mut offsets = vec![0.0, bx.lx - 1e-12, 0.5 * bx.lx];
        for k in 0..cl.ncx {
            let b = k as f64 * hx;
            offsets.extend([b, b + 1e-13, (b - 1e-13).max(0.0), b + 0.5 * hx]);
        }
        for t in [1234.5678, 98765.4321, 3.0e6 + 0.1] {
            offsets.push(bx.offset(t));
        }
        for _ in 0..40 {
            offsets.push(rng.uniform() * bx.lx);
        }
        let mut total = 0;
        for &d in &offsets {
            let a = close_pairs_cells(&bx, &x, &y, d, r);
            let b = close_pairs_brute(&bx, &x, &y, d, r);
            assert_eq!(a, b, "offset {d}");
            total += a.len();
        }
        assert!(total > 100 * offsets.len());
    }

    /// The pairs of `for_each_candidate` filtered as the engine filtered them before
    /// `close_pairs` existed (the reference: its bits are those of every older recording).
    fn filtered_candidates(
        bx: &LeesEdwardsBox,
        (x, y, d): (&[f64], &[f64], &[f64]),
        delta: f64,
        margin: f64,
    ) -> Vec<ClosePair> {
        let range = d.iter().copied().fold(0.0, f64::max) + margin;
        let mut cl = CellList::default();
        cl.build(bx, x, y, delta, range);
        let mut out = Vec::new();
        cl.for_each_candidate(x.len(), delta, |i, j| {
            let p = bx.pair_vector(x[i], y[i], x[j], y[j], delta);
            let s = 0.5 * (d[i] + d[j]) + margin;
            if p.dx * p.dx + p.dy * p.dy <= s * s {
                out.push(ClosePair {
                    i: i as u32,
                    j: j as u32,
                    vector: p,
                });
            }
        });
        out
    }

    #[test]
    fn close_pairs_are_the_filtered_candidates_bit_for_bit() {
        // Bidisperse grains in sheared boxes (wide enough for cells, and one too small for
        // them), positions slightly outside the primary cell as at mid-step, at offsets on
        // and next to cell boundaries, with and without a margin.
        let key = ClosePair::bits;
        let mut checked = 0;
        for (lx, ly, n) in [(13.7, 11.3, 150), (31.0, 29.5, 900), (4.1, 3.3, 12)] {
            let bx = LeesEdwardsBox {
                lx,
                ly,
                shear_rate: 1.0,
            };
            let mut rng = Rng::new(11, n as u64);
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * (lx + 0.4) - 0.2).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * (ly + 0.4) - 0.2).collect();
            let d: Vec<f64> = (0..n)
                .map(|k| if k % 2 == 0 { 1.0 / 1.2 } else { 1.4 / 1.2 })
                .collect();
            let mut offsets = vec![0.0, lx - 1e-12, 0.5 * lx, bx.offset(98765.4321)];
            offsets.extend((0..8).map(|_| rng.uniform() * lx));
            for delta in offsets {
                for margin in [0.0, 0.05] {
                    let mut want = filtered_candidates(&bx, (&x, &y, &d), delta, margin);
                    let range = 1.4 / 1.2 + margin;
                    let mut cl = CellList::default();
                    cl.build(&bx, &x, &y, delta, range);
                    let mut got = Vec::new();
                    cl.close_pairs(&bx, (&x, &y, &d), delta, margin, &mut got);
                    let mut got: Vec<_> = got.iter().map(key).collect();
                    let mut want: Vec<_> = want.drain(..).map(|c| key(&c)).collect();
                    got.sort_unstable();
                    want.sort_unstable();
                    let first = got.iter().zip(&want).position(|(a, b)| a != b);
                    assert!(
                        got == want,
                        "box {lx}×{ly}, δ {delta}, margin {margin}: {} pairs, want {}; first \
                         difference at {first:?}",
                        got.len(),
                        want.len()
                    );
                    checked += got.len();
                }
            }
        }
        assert!(checked > 10_000, "{checked} pairs");
    }

    #[test]
    fn cell_list_with_unwrapped_positions() {
        // Positions slightly outside the primary cell (mid-step configuration) give the same
        // pairs as their wrapped images.
        let bx = LeesEdwardsBox {
            lx: 10.0,
            ly: 12.0,
            shear_rate: 0.7,
        };
        let mut rng = Rng::new(9, 0);
        let n = 300;
        let delta = 3.21;
        let x: Vec<f64> = (0..n).map(|_| rng.uniform() * 10.4 - 0.2).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.uniform() * 12.4 - 0.2).collect();
        let (mut xw, mut yw) = (x.clone(), y.clone());
        for i in 0..n {
            bx.wrap(&mut xw[i], &mut yw[i], delta);
        }
        assert_eq!(
            close_pairs_cells(&bx, &x, &y, delta, 1.2),
            close_pairs_brute(&bx, &xw, &yw, delta, 1.2)
        );
    }
}
