//! Lees–Edwards periodic box: image offset, minimum image, wrapping, and a cell list whose
//! rows across the sheared boundary are searched around x ∓ δ.
//!
//! Convention (schemas/grainflow/v1): the image of the box above (y + L_y) is shifted by +δ in
//! x and moves with +γ̇ L_y in x, δ = (γ̇ L_y t) mod L_x with t = n·Δt computed from the step
//! index (fixed stepping) or the accumulated time (adaptive stepping). A grain at (x, y) therefore has images at (x + k_x L_x + k_y δ, y + k_y L_y).

/// The simulation box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeesEdwardsBox {
    /// Length along x (flow).
    pub lx: f64,
    /// Length along y (gradient).
    pub ly: f64,
    /// Shear rate γ̇ (0: plain periodic box).
    pub shear_rate: f64,
}

/// Relative position of j's nearest image seen from i, with the image indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairVector {
    /// x component of r_j' − r_i.
    pub dx: f64,
    /// y component of r_j' − r_i.
    pub dy: f64,
    /// x image index of j.
    pub image_x: i32,
    /// y image index of j (±1 = across the sheared boundary).
    pub image_y: i32,
}

impl LeesEdwardsBox {
    /// Image offset δ = (γ̇ L_y t) mod L_x ∈ [0, L_x) at time `t`.
    pub fn offset(&self, t: f64) -> f64 {
        if self.shear_rate == 0.0 {
            return 0.0;
        }
        let d = (self.shear_rate * self.ly * t).rem_euclid(self.lx);
        // rem_euclid can round up to exactly lx for tiny negative inputs.
        if d >= self.lx { 0.0 } else { d }
    }

    /// Velocity of the image above relative to the primary cell, γ̇ L_y (along x).
    pub fn image_velocity(&self) -> f64 {
        self.shear_rate * self.ly
    }

    /// Nearest image of (xj, yj) seen from (xi, yi) at offset `delta`. Valid for any positions
    /// (not necessarily wrapped) as long as the true distance is below half the box.
    #[inline]
    pub fn pair_vector(&self, xi: f64, yi: f64, xj: f64, yj: f64, delta: f64) -> PairVector {
        let dy0 = yj - yi;
        let ky = nearest_image(dy0, self.ly);
        let dy = dy0 + ky * self.ly;
        let dx0 = xj - xi + ky * delta;
        let kx = nearest_image(dx0, self.lx);
        let dx = dx0 + kx * self.lx;
        PairVector {
            dx,
            dy,
            image_x: kx as i32,
            image_y: ky as i32,
        }
    }

    /// Wraps a position into the primary cell [0, L_x) × [0, L_y) at offset `delta`; returns the
    /// number of times it crossed the sheared boundary upwards (the velocity must change by
    /// −k γ̇ L_y in x).
    #[inline]
    pub fn wrap(&self, x: &mut f64, y: &mut f64, delta: f64) -> i32 {
        let ky = (*y / self.ly).floor();
        let mut k = 0;
        if ky != 0.0 {
            *y -= ky * self.ly;
            if *y >= self.ly {
                *y -= self.ly;
            }
            if *y < 0.0 {
                *y = 0.0;
            }
            *x -= ky * delta;
            k = ky as i32;
        }
        *x = x.rem_euclid(self.lx);
        if *x >= self.lx {
            *x = 0.0;
        }
        k
    }
}

/// The integer k (as f64) that brings `d + k·l` into [−l/2, l/2]. Comparisons for the usual
/// case |d| < 3l/2 (no division, no libm call: this sits in the pair search's inner loop), a
/// rounded division otherwise.
#[inline]
fn nearest_image(d: f64, l: f64) -> f64 {
    let a = d.abs();
    if a <= 0.5 * l {
        0.0
    } else if a < 1.5 * l {
        if d > 0.0 { -1.0 } else { 1.0 }
    } else {
        -(d / l).round()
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
    brute: bool,
}

impl CellList {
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

    #[test]
    fn offset_is_periodic_and_in_range() {
        let bx = LeesEdwardsBox {
            lx: 10.0,
            ly: 10.0,
            shear_rate: 1.0,
        };
        assert_eq!(bx.offset(0.25), 2.5);
        for t in [0.0, 0.999_999_999, 1.0, 12345.678, 1e9 + 0.3] {
            let d = bx.offset(t);
            assert!((0.0..10.0).contains(&d), "{t} -> {d}");
        }
    }
}
