//! Lees–Edwards geometry: minimum image and a neighbour grid, with the conventions of
//! `docs/units.md` (the image of the box above is shifted by +δ in x).

/// The periodic, sheared box of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeBox {
    /// Length along x (flow), in σ.
    pub lx: f64,
    /// Length along y (gradient), in σ.
    pub ly: f64,
    /// Shear rate γ̇ (0 = plain periodic box).
    pub shear_rate: f64,
}

impl LeBox {
    /// Affine velocity u_x(y) = γ̇ (y − L_y/2) of the mean shear flow.
    #[inline]
    pub fn affine_vx(&self, y: f64) -> f64 {
        self.shear_rate * (y - 0.5 * self.ly)
    }

    /// Minimum-image vector r_j' − r_i for the raw difference (dx0, dy0) = r_j − r_i at
    /// Lees–Edwards offset `delta`: crossing the sheared boundary by k_y boxes shifts x by
    /// k_y δ. Returns (dx, dy, k_y). Same arithmetic as the simulator's pair vector.
    #[inline]
    pub fn min_image(&self, dx0: f64, dy0: f64, delta: f64) -> (f64, f64, i32) {
        let ky = -round_half_away(dy0 / self.ly);
        let dy = dy0 + ky * self.ly;
        let dx1 = dx0 + ky * delta;
        let kx = -round_half_away(dx1 / self.lx);
        (dx1 + kx * self.lx, dy, ky as i32)
    }

    /// Whether positions lie in `[0, L_x] × [0, L_y]` and δ in `[0, L_x]`, the precondition of
    /// [`LeBox::min_image_wrapped`] (recordings store wrapped positions; the closed upper end
    /// admits a coordinate that wrapping rounded up to L, e.g. −10⁻¹⁷ + L).
    pub fn is_wrapped(&self, x: &[f64], y: &[f64], delta: f64) -> bool {
        (0.0..=self.lx).contains(&delta)
            && x.iter().all(|x| (0.0..=self.lx).contains(x))
            && y.iter().all(|y| (0.0..=self.ly).contains(y))
    }

    /// [`LeBox::min_image`] (without k_y) for differences of wrapped positions at δ ∈ [0, L_x]
    /// (see [`LeBox::is_wrapped`]): the raw difference lies in [−L_y, L_y] in y and, after the
    /// shift, in [−2L_x, 2L_x] in x, where the roundings are sums of comparisons with
    /// multiples of L/2. Without branches or divisions (the hot pair loops). The same vector
    /// as `min_image` except for pairs within an ulp of exactly half a box apart, where the
    /// minimum image is ambiguous anyway (both images are equally far in that direction).
    #[inline]
    pub fn min_image_wrapped(&self, dx0: f64, dy0: f64, delta: f64) -> (f64, f64) {
        let step = |c: bool| if c { 1.0 } else { 0.0 };
        let (hx, hy) = (0.5 * self.lx, 0.5 * self.ly);
        let ky = step(dy0 <= -hy) - step(dy0 >= hy);
        let dy = dy0 + ky * self.ly;
        let dx1 = dx0 + ky * delta;
        let kx =
            step(dx1 <= -hx) + step(dx1 <= -3.0 * hx) - step(dx1 >= hx) - step(dx1 >= 3.0 * hx);
        (dx1 + kx * self.lx, dy)
    }
}

/// `t.round()` (half away from zero), without the libm call for |t| < 1.5, the only case for
/// differences of wrapped positions (the default x86-64 target has no rounding instruction).
/// Equal to `f64::round` for every input except the sign of a zero result.
#[inline]
pub fn round_half_away(t: f64) -> f64 {
    let a = t.abs();
    if a < 0.5 {
        0.0
    } else if a < 1.5 {
        1.0f64.copysign(t)
    } else {
        t.round()
    }
}

/// A cell list over the primary cell for "all pairs closer than `range`" queries, searching
/// the rows across the sheared boundary around x ∓ δ. Falls back to all pairs for boxes less
/// than three cells wide.
#[derive(Debug, Default)]
pub struct NeighbourGrid {
    ncx: usize,
    ncy: usize,
    hx: f64,
    hy: f64,
    start: Vec<usize>,
    items: Vec<usize>,
    cell: Vec<(usize, usize)>,
    fill: Vec<usize>,
    brute: bool,
}

impl NeighbourGrid {
    /// Builds the grid for positions wrapped into the primary cell.
    pub fn build(&mut self, bx: &LeBox, x: &[f64], y: &[f64], range: f64) {
        let range = range.max(1e-9);
        self.ncx = (bx.lx / range).floor() as usize;
        self.ncy = (bx.ly / range).floor() as usize;
        self.brute = self.ncx < 3 || self.ncy < 3;
        if self.brute {
            return;
        }
        self.hx = bx.lx / self.ncx as f64;
        self.hy = bx.ly / self.ncy as f64;
        let nc = self.ncx * self.ncy;
        self.cell.clear();
        self.start.clear();
        self.start.resize(nc + 1, 0);
        for (&xa, &ya) in x.iter().zip(y) {
            let c = (self.col(xa), self.row(ya));
            self.cell.push(c);
            self.start[c.1 * self.ncx + c.0 + 1] += 1;
        }
        for k in 0..nc {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start);
        self.items.clear();
        self.items.resize(x.len(), 0);
        for (a, &(cx, cy)) in self.cell.iter().enumerate() {
            let k = cy * self.ncx + cx;
            self.items[self.fill[k]] = a;
            self.fill[k] += 1;
        }
    }

    // Truncation is the floor for the non-negative values left by `max(0)` (and avoids a
    // libm call per grain).
    fn col(&self, x: f64) -> usize {
        ((x / self.hx).max(0.0) as usize).min(self.ncx - 1)
    }

    fn row(&self, y: f64) -> usize {
        ((y / self.hy).max(0.0) as usize).min(self.ncy - 1)
    }

    /// Calls `f(a, b, dx, dy)` once for every unordered pair a < b whose minimum-image
    /// distance is at most `range`, with (dx, dy) = r_b' − r_a.
    pub fn for_each_pair(
        &self,
        bx: &LeBox,
        x: &[f64],
        y: &[f64],
        delta: f64,
        range: f64,
        mut f: impl FnMut(usize, usize, f64, f64),
    ) {
        let r2 = range * range;
        let n = x.len();
        if self.brute {
            for a in 0..n {
                for b in a + 1..n {
                    let (dx, dy, _) = bx.min_image(x[b] - x[a], y[b] - y[a], delta);
                    if dx * dx + dy * dy <= r2 {
                        f(a, b, dx, dy);
                    }
                }
            }
            return;
        }
        let (ncx, ncy) = (self.ncx as isize, self.ncy as isize);
        let wrapped = bx.is_wrapped(x, y, delta);
        // Candidates b > a of the 9 cells around a, in the order rows, columns, cell items;
        // gathered without branches, then tested (the order of the calls is that order).
        let mut cand: Vec<usize> = Vec::with_capacity(64);
        let mut hits: Vec<(usize, f64, f64)> = Vec::with_capacity(64);
        for a in 0..n {
            let (_, cy) = self.cell[a];
            cand.clear();
            for dr in -1isize..=1 {
                let mut row = cy as isize + dr;
                let mut ky = 0.0;
                if row < 0 {
                    row += ncy;
                    ky = -1.0;
                } else if row >= ncy {
                    row -= ncy;
                    ky = 1.0;
                }
                // Grains of that row, seen from a through image k_y, sit at x_b + k_y δ:
                // search around x_a − k_y δ in their own coordinates.
                let v = x[a] - ky * delta;
                let xs = if wrapped {
                    // v ∈ [−L_x, 2L_x]: the same cell as rem_euclid, without fmod.
                    if v < 0.0 {
                        v + bx.lx
                    } else if v >= bx.lx {
                        v - bx.lx
                    } else {
                        v
                    }
                } else {
                    v.rem_euclid(bx.lx)
                };
                let c0 = self.col(xs) as isize;
                for dc in -1isize..=1 {
                    // (c0 + dc) mod ncx without an integer division (c0 ∈ [0, ncx)).
                    let mut col = c0 + dc;
                    if col < 0 {
                        col += ncx;
                    } else if col >= ncx {
                        col -= ncx;
                    }
                    let k = row as usize * self.ncx + col as usize;
                    cand.extend(
                        self.items[self.start[k]..self.start[k + 1]]
                            .iter()
                            .filter(|&&b| b > a),
                    );
                }
            }
            let (xa, ya) = (x[a], y[a]);
            if !wrapped {
                for &b in &cand {
                    let (dx, dy, _) = bx.min_image(x[b] - xa, y[b] - ya, delta);
                    if dx * dx + dy * dy <= r2 {
                        f(a, b, dx, dy);
                    }
                }
                continue;
            }
            // Distances of all candidates, compacted to those in range without branches.
            hits.clear();
            hits.resize(cand.len(), (0, 0.0, 0.0));
            let mut m = 0;
            for &b in &cand {
                let (dx, dy) = bx.min_image_wrapped(x[b] - xa, y[b] - ya, delta);
                hits[m] = (b, dx, dy);
                m += usize::from(dx * dx + dy * dy <= r2);
            }
            for &(b, dx, dy) in &hits[..m] {
                f(a, b, dx, dy);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_finds_the_same_pairs_as_brute_force_across_the_sheared_boundary() {
        let bx = LeBox {
            lx: 10.0,
            ly: 8.0,
            shear_rate: 1.0,
        };
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 300;
        let x: Vec<f64> = (0..n).map(|_| rnd() * bx.lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rnd() * bx.ly).collect();
        for delta in [0.0, 0.37, 3.3, 9.99] {
            let range = 1.8;
            let mut brute = Vec::new();
            for a in 0..n {
                for b in a + 1..n {
                    let (dx, dy, _) = bx.min_image(x[b] - x[a], y[b] - y[a], delta);
                    if dx * dx + dy * dy <= range * range {
                        brute.push((a, b));
                    }
                }
            }
            let mut g = NeighbourGrid::default();
            g.build(&bx, &x, &y, range);
            let mut found = Vec::new();
            g.for_each_pair(&bx, &x, &y, delta, range, |a, b, _, _| found.push((a, b)));
            found.sort_unstable();
            assert_eq!(found, brute, "delta {delta}");
        }
    }

    #[test]
    fn fast_rounding_equals_f64_round() {
        let mut t = -3.0f64;
        while t <= 3.0 {
            for v in [t, t.next_up(), t.next_down()] {
                assert_eq!(round_half_away(v), v.round(), "{v}");
            }
            t += 0.125;
        }
        assert!(round_half_away(f64::NAN).is_nan());
        assert_eq!(round_half_away(1e300), 1e300);
    }

    #[test]
    fn branch_free_min_image_equals_the_general_one_for_wrapped_positions() {
        let bx = LeBox {
            lx: 7.3,
            ly: 5.1,
            shear_rate: 1.0,
        };
        let mut s = 99u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..100_000 {
            let (xa, xb, ya, yb, d) = (
                rnd() * bx.lx,
                rnd() * bx.lx,
                rnd() * bx.ly,
                rnd() * bx.ly,
                rnd() * bx.lx,
            );
            assert!(bx.is_wrapped(&[xa, xb], &[ya, yb], d));
            let (dx, dy, _) = bx.min_image(xb - xa, yb - ya, d);
            assert_eq!(bx.min_image_wrapped(xb - xa, yb - ya, d), (dx, dy));
        }
        // Half a box apart, the ties of the rounding.
        let (dx, dy, _) = bx.min_image(0.5 * bx.lx, 0.5 * bx.ly, 0.0);
        assert_eq!(
            bx.min_image_wrapped(0.5 * bx.lx, 0.5 * bx.ly, 0.0),
            (dx, dy)
        );
        // Coordinates at the closed upper end, where rounding can put a wrapped value.
        assert!(bx.is_wrapped(&[bx.lx], &[bx.ly], bx.lx));
        for (dx0, dy0, d) in [
            (bx.lx, bx.ly, bx.lx),
            (-bx.lx, -bx.ly, bx.lx),
            (bx.lx, 0.0, 0.0),
        ] {
            let (dx, dy, _) = bx.min_image(dx0, dy0, d);
            assert_eq!(
                bx.min_image_wrapped(dx0, dy0, d),
                (dx, dy),
                "{dx0} {dy0} {d}"
            );
        }
        assert!(!bx.is_wrapped(&[-1e-300], &[0.0], 0.0));
        assert!(!bx.is_wrapped(&[0.0], &[0.0], bx.lx * 1.5));
    }

    #[test]
    fn min_image_across_the_sheared_boundary_shifts_x_by_the_offset() {
        let bx = LeBox {
            lx: 10.0,
            ly: 10.0,
            shear_rate: 1.0,
        };
        // j just above the top boundary's image: j at y = 0.2, i at y = 9.9; the image of j
        // is at (x_j + δ, 10.2).
        let (dx, dy, ky) = bx.min_image(1.0 - 2.0, 0.2 - 9.9, 3.0);
        assert_eq!(ky, 1);
        assert!((dy - 0.3).abs() < 1e-12);
        assert!((dx - 2.0).abs() < 1e-12);
    }
}
