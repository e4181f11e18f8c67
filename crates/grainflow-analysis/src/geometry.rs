//! The analysis's neighbour grid. The Lees–Edwards box (offset, minimum image, affine flow) is
//! the recording's contract, [`grainflow_format::lees_edwards`], the same functions the
//! simulator computes its pair vectors with (conventions of `docs/units.md`: the image of the
//! box above is shifted by +δ in x).

pub use grainflow_format::lees_edwards::{LeesEdwardsBox, PairVector};

/// A cell list over the primary cell for "all pairs closer than `range`" queries. Each
/// unordered pair of neighbouring cells is visited once (a half stencil: the cell itself, its
/// right neighbour and the three cells above; from the top row, the four cells of the bottom
/// row that the Lees–Edwards image shifted by δ puts above it), over positions copied in cell
/// order, so that candidates are contiguous and need no "b > a" test. Falls back to all pairs
/// for boxes less than four cells wide or three cells high.
#[derive(Debug, Default)]
pub struct NeighbourGrid {
    ncx: usize,
    ncy: usize,
    hx: f64,
    hy: f64,
    /// Cell k holds the sorted entries `start[k]..start[k + 1]`.
    start: Vec<usize>,
    /// Grain id, x and y of each entry, in cell order (grain order within a cell).
    id: Vec<usize>,
    sx: Vec<f64>,
    sy: Vec<f64>,
    cell: Vec<usize>,
    fill: Vec<usize>,
    brute: bool,
}

impl NeighbourGrid {
    /// Builds the grid for positions wrapped into the primary cell.
    pub fn build(&mut self, bx: &LeesEdwardsBox, x: &[f64], y: &[f64], range: f64) {
        let range = range.max(1e-9);
        self.ncx = (bx.lx / range).floor() as usize;
        self.ncy = (bx.ly / range).floor() as usize;
        self.brute = self.ncx < 4 || self.ncy < 3;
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
            let k = self.row(ya) * self.ncx + self.col(xa);
            self.cell.push(k);
            self.start[k + 1] += 1;
        }
        for k in 0..nc {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..nc]);
        let n = x.len();
        for v in [&mut self.sx, &mut self.sy] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.id.clear();
        self.id.resize(n, 0);
        for (a, &k) in self.cell.iter().enumerate() {
            let e = self.fill[k];
            self.id[e] = a;
            self.sx[e] = x[a];
            self.sy[e] = y[a];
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
    /// distance is at most `range`, with (dx, dy) = r_b' − r_a. The order of the calls is
    /// that of the cells (not of the grains).
    pub fn for_each_pair(
        &self,
        bx: &LeesEdwardsBox,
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
                    let PairVector { dx, dy, .. } = bx.min_image(x[b] - x[a], y[b] - y[a], delta);
                    if dx * dx + dy * dy <= r2 {
                        f(a, b, dx, dy);
                    }
                }
            }
            return;
        }
        // The box by value in the closures: captured by reference, its fields are reloaded
        // for every candidate (the stores of the distances might alias them).
        let b = *bx;
        if bx.is_wrapped(x, y, delta) {
            self.half_stencil(delta, r2, true, &mut f, move |dx0, dy0| {
                b.min_image_wrapped(dx0, dy0, delta)
            });
        } else {
            self.half_stencil(delta, r2, false, &mut f, move |dx0, dy0| {
                let p = b.min_image(dx0, dy0, delta);
                (p.dx, p.dy)
            });
        }
    }

    /// The pairs of the half stencil; `min_image` maps a raw difference to the minimum image.
    ///
    /// With `wrapped` positions, interior cells (not in the first or last column nor in the
    /// top row) skip it: their stencil cells are the raw neighbours, and in a grid at least
    /// five cells wide and four high any other image of a pair is at least 3 h_x > range away
    /// in x or 2 h_y > range in y, so a pair within range there is its raw difference, which
    /// the minimum image maps to itself plus +0.0 (its image indices are 0): the same pairs
    /// and vectors, bit for bit (tests `grid_finds_…` and
    /// `simulator_and_analysis_pair_vectors_agree_bit_for_bit` cover both paths).
    fn half_stencil(
        &self,
        delta: f64,
        r2: f64,
        wrapped: bool,
        f: &mut impl FnMut(usize, usize, f64, f64),
        min_image: impl Fn(f64, f64) -> (f64, f64),
    ) {
        let (ncx, ncy) = (self.ncx, self.ncy);
        let raw_interior = wrapped && ncx >= 5 && ncy >= 4;
        let wrap = |c: isize| c.rem_euclid(ncx as isize) as usize;
        // Bottom-row cells seen above the top row through the image shifted by δ: a grain of
        // top cell c at x meets those at x − δ ± h, i.e. in columns c − 1 + ⌊−δ/h⌋ .. + 3.
        let shift = (-delta / self.hx).floor() as isize;
        let mut scratch = StencilScratch::default();
        for r in 0..ncy {
            for c in 0..ncx {
                let k = r * ncx + c;
                if self.start[k] == self.start[k + 1] {
                    continue;
                }
                let mut cells = [0usize; 6];
                cells[0] = k;
                cells[1] = r * ncx + wrap(c as isize + 1);
                let n_cells = if r + 1 < ncy {
                    for (slot, dc) in cells[2..].iter_mut().zip(-1isize..=1) {
                        *slot = (r + 1) * ncx + wrap(c as isize + dc);
                    }
                    5
                } else {
                    for (slot, dc) in cells[2..].iter_mut().zip(0isize..4) {
                        *slot = wrap(c as isize - 1 + shift + dc);
                    }
                    6
                };
                let interior = raw_interior && r + 1 < ncy && c >= 1 && c + 1 < ncx;
                if interior {
                    self.cell_pairs(k, &cells[..n_cells], r2, f, &mut scratch, |dx0, dy0| {
                        (dx0 + 0.0, dy0 + 0.0)
                    });
                } else {
                    self.cell_pairs(k, &cells[..n_cells], r2, f, &mut scratch, &min_image);
                }
            }
        }
    }

    /// The pairs of cell `k`'s entries with those of its stencil `cells` (`cells[0] == k`).
    ///
    /// The entry ranges of the stencil cells are merged where consecutive (cells are
    /// row-major: the own and right cells are usually one run, the three above another);
    /// entry p of the cell meets the entries after it in the first run and all of the others.
    /// Each candidate's vector is written to the next hit slot and the slot kept only if the
    /// candidate is within range (no branch per candidate), then the hits are called.
    #[inline(always)]
    fn cell_pairs(
        &self,
        k: usize,
        cells: &[usize],
        r2: f64,
        f: &mut impl FnMut(usize, usize, f64, f64),
        s: &mut StencilScratch,
        min_image: impl Fn(f64, f64) -> (f64, f64),
    ) {
        let StencilScratch { hits, runs } = s;
        runs.clear();
        let mut longest = 0;
        for &m in cells {
            let (lo, hi) = (self.start[m], self.start[m + 1]);
            match runs.last_mut() {
                Some(last) if last.1 == lo => last.1 = hi,
                _ if lo == hi => continue,
                _ => runs.push((lo, hi)),
            }
            longest = longest.max(runs[runs.len() - 1].1 - runs[runs.len() - 1].0);
        }
        if hits.len() < longest {
            hits.resize(longest, (0, 0.0, 0.0));
        }
        for p in self.start[k]..self.start[k + 1] {
            let (xp, yp, ip) = (self.sx[p], self.sy[p], self.id[p]);
            for (q, &(lo, hi)) in runs.iter().enumerate() {
                // The first run starts with the own cell: only the entries after p.
                let lo = if q == 0 { p + 1 } else { lo };
                if lo >= hi {
                    continue;
                }
                let slots = &mut hits[..hi - lo];
                let mut n_hit = 0;
                for (e, (&xe, &ye)) in self.sx[lo..hi].iter().zip(&self.sy[lo..hi]).enumerate() {
                    let (dx, dy) = min_image(xe - xp, ye - yp);
                    slots[n_hit] = (lo + e, dx, dy);
                    n_hit += usize::from(dx * dx + dy * dy <= r2);
                }
                for &(e, dx, dy) in &slots[..n_hit] {
                    let ie = self.id[e];
                    if ip < ie {
                        f(ip, ie, dx, dy);
                    } else {
                        f(ie, ip, -dx, -dy);
                    }
                }
            }
        }
    }
}

/// Buffers of [`NeighbourGrid::cell_pairs`], reused over the cells of one pass.
#[derive(Default)]
struct StencilScratch {
    /// Entry and vector of each hit of one run (at least as long as the longest run).
    hits: Vec<(usize, f64, f64)>,
    runs: Vec<(usize, usize)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_finds_the_same_pairs_as_brute_force_across_the_sheared_boundary() {
        let bx = LeesEdwardsBox {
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
        // Offsets outside [0, L_x] take the general minimum image; range 2.5 gives the
        // smallest grid (4 × 3 cells), 1.8 a 5 × 4 one, 4 the all-pairs fallback.
        for (delta, range) in [0.0, 0.37, 3.3, 9.99, 12.5, -3.0]
            .into_iter()
            .flat_map(|d| [(d, 1.8), (d, 2.5), (d, 4.0)])
        {
            let mut brute = Vec::new();
            for a in 0..n {
                for b in a + 1..n {
                    let PairVector { dx, dy, .. } = bx.min_image(x[b] - x[a], y[b] - y[a], delta);
                    if dx * dx + dy * dy <= range * range {
                        brute.push((a, b, dx.to_bits(), dy.to_bits()));
                    }
                }
            }
            let mut g = NeighbourGrid::default();
            g.build(&bx, &x, &y, range);
            let mut found = Vec::new();
            g.for_each_pair(&bx, &x, &y, delta, range, |a, b, dx, dy| {
                found.push((a, b, dx.to_bits(), dy.to_bits()));
            });
            found.sort_unstable();
            assert_eq!(found, brute, "delta {delta}, range {range}");
        }
    }
}
