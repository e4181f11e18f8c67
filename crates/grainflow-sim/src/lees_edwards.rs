//! The simulator's Lees–Edwards cell list, whose rows across the sheared boundary are searched
//! around x ∓ δ. The box itself (offset, minimum image, wrapping) is the recording's contract
//! and lives in [`grainflow_format::lees_edwards`], shared with the analysis; the time t of
//! δ(t) is n·Δt from the step index (fixed stepping) or the accumulated time (adaptive).

pub use grainflow_format::lees_edwards::{LeesEdwardsBox, PairVector};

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
