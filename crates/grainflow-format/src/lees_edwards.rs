//! The Lees–Edwards geometry of a recording, written once for both sides: the box, the image
//! offset δ(t), the image convention, the minimum image, wrapping and the affine flow.
//!
//! Convention (`schemas/grainflow/v1`, `docs/units.md`): the image of the box above (y + L_y)
//! is shifted by +δ in x and moves with +γ̇ L_y in x, δ = (γ̇ L_y t) mod L_x. A grain at (x, y)
//! therefore has images at (x + k_x L_x + k_y δ, y + k_y L_y). The simulator computes its pair
//! vectors, offsets and wrapping with these functions and the analysis recomputes gaps and
//! pair distances from recorded positions with the same ones, so both see the same numbers bit
//! for bit.

/// The periodic, sheared box of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeesEdwardsBox {
    /// Length along x (flow), in σ.
    pub lx: f64,
    /// Length along y (gradient), in σ.
    pub ly: f64,
    /// Shear rate γ̇ (0: plain periodic box).
    pub shear_rate: f64,
}

/// Relative position of j's nearest image seen from i, with the image indices.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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

    /// Affine velocity u_x(y) = γ̇ (y − L_y/2) of the mean shear flow.
    #[inline]
    pub fn affine_vx(&self, y: f64) -> f64 {
        self.shear_rate * (y - 0.5 * self.ly)
    }

    /// Minimum image r_j' − r_i of the raw difference (dx0, dy0) = r_j − r_i at offset `delta`:
    /// crossing the sheared boundary by k_y boxes shifts x by k_y δ. Valid for any positions
    /// (not necessarily wrapped); exactly half a box apart, the image away from zero is taken
    /// (d + k l ∈ [−l/2, l/2)), as [`min_image_wrapped`](Self::min_image_wrapped) does.
    #[inline]
    pub fn min_image(&self, dx0: f64, dy0: f64, delta: f64) -> PairVector {
        let ky = nearest_image(dy0, self.ly);
        let kx = nearest_image(dx0 + ky * delta, self.lx);
        let (image_x, image_y) = (kx as i32, ky as i32);
        let (dx, dy) = self.image_vector(dx0, dy0, delta, image_x, image_y);
        PairVector {
            dx,
            dy,
            image_x,
            image_y,
        }
    }

    /// r_j' − r_i for the raw difference (dx0, dy0) = r_j − r_i and j taken at the given image:
    /// (dx0 + k_y δ + k_x L_x, dy0 + k_y L_y), in exactly this order of operations. With the
    /// images of [`min_image`](Self::min_image) it is its vector bit for bit (it computes it
    /// so), which lets a compact recording store a contact's images and derive its geometry.
    #[inline]
    pub fn image_vector(
        &self,
        dx0: f64,
        dy0: f64,
        delta: f64,
        image_x: i32,
        image_y: i32,
    ) -> (f64, f64) {
        let (kx, ky) = (f64::from(image_x), f64::from(image_y));
        let dy = dy0 + ky * self.ly;
        let dx1 = dx0 + ky * delta;
        (dx1 + kx * self.lx, dy)
    }

    /// Nearest image of (xj, yj) seen from (xi, yi) at offset `delta`
    /// ([`min_image`](Self::min_image) of the difference).
    #[inline]
    pub fn pair_vector(&self, xi: f64, yi: f64, xj: f64, yj: f64, delta: f64) -> PairVector {
        self.min_image(xj - xi, yj - yi, delta)
    }

    /// Whether positions lie in `[0, L_x] × [0, L_y]` and δ in `[0, L_x]`, the precondition of
    /// [`min_image_wrapped`](Self::min_image_wrapped) (recordings store wrapped positions; the
    /// closed upper end admits a coordinate that wrapping rounded up to L, e.g. −10⁻¹⁷ + L).
    pub fn is_wrapped(&self, x: &[f64], y: &[f64], delta: f64) -> bool {
        (0.0..=self.lx).contains(&delta)
            && x.iter().all(|x| (0.0..=self.lx).contains(x))
            && y.iter().all(|y| (0.0..=self.ly).contains(y))
    }

    /// [`min_image`](Self::min_image) (without the indices) for differences of wrapped
    /// positions at δ ∈ [0, L_x] (see [`is_wrapped`](Self::is_wrapped)): the raw difference
    /// lies in [−L_y, L_y] in y and, after the shift, in [−2L_x, 2L_x] in x, where the image
    /// indices are sums of comparisons with multiples of L/2. Without branches (the hot pair
    /// loops of the analysis); bit for bit the vector of `min_image`.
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

    /// Wraps a position into the primary cell [0, L_x) × [0, L_y) at offset `delta`; returns the
    /// number of times it crossed the sheared boundary upwards (the velocity must change by
    /// −k γ̇ L_y in x).
    #[inline]
    pub fn wrap(&self, x: &mut f64, y: &mut f64, delta: f64) -> i32 {
        // A position already in the cell, the usual case: for 0 ≤ y < L_y the rounded y/L_y
        // lies in [0, 1) (rounding is monotonic and y/L_y < 1 exactly), so ⌊y/L_y⌋ = 0, and
        // x mod L_x = x: this is the general path's result bit for bit, without its division
        // and its two libm calls.
        if (0.0..self.ly).contains(y) && (0.0..self.lx).contains(x) {
            return 0;
        }
        self.wrap_general(x, y, delta)
    }

    /// [`wrap`](Self::wrap) for any position: the floor of y/L_y cells crossed, the
    /// Lees–Edwards shift of x by each, then x modulo L_x, with the round-up to L folded to 0.
    fn wrap_general(&self, x: &mut f64, y: &mut f64, delta: f64) -> i32 {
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

/// The integer k (as f64) that brings `d + k·l` into [−l/2, l/2): −round(d/l), ties away from
/// zero. Comparisons for the usual case |d| < 3l/2 (no division, no libm call: this sits in the
/// pair searches' inner loops), a rounded division otherwise.
#[inline]
fn nearest_image(d: f64, l: f64) -> f64 {
    let a = d.abs();
    if a < 0.5 * l {
        0.0
    } else if a < 1.5 * l {
        if d > 0.0 { -1.0 } else { 1.0 }
    } else {
        -(d / l).round()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `wrap`'s fast path for positions already in the cell gives the general path's bits
    /// (`wrap_general`, the function as it was before the fast path), on positions inside, on
    /// the edges (±0, one ulp below L, L itself), and outside the cell.
    #[test]
    fn wrap_fast_path_is_the_general_path() {
        let below = |v: f64| f64::from_bits(v.to_bits() - 1);
        for (lx, ly) in [(10.0, 10.0), (3.0, 7.1), (28.7, 31.3)] {
            let bx = LeesEdwardsBox {
                lx,
                ly,
                shear_rate: 1.0,
            };
            let edges = [
                0.0,
                -0.0,
                1e-300,
                below(lx),
                below(ly),
                lx,
                ly,
                -1e-12,
                0.5 * lx,
            ];
            let mut values: Vec<f64> = edges.to_vec();
            let mut u = 0.3_f64;
            for _ in 0..2000 {
                u = (u * 3.7 + 0.11).fract();
                values.push((u - 0.2) * 1.4 * lx.max(ly));
            }
            for &x0 in &values {
                for &y0 in &values {
                    let (mut xa, mut ya, mut xb, mut yb) = (x0, y0, x0, y0);
                    let (ka, kb) = (
                        bx.wrap(&mut xa, &mut ya, 1.3),
                        bx.wrap_general(&mut xb, &mut yb, 1.3),
                    );
                    assert_eq!(
                        (ka, xa.to_bits(), ya.to_bits()),
                        (kb, xb.to_bits(), yb.to_bits()),
                        "({x0:e}, {y0:e}) in {lx} × {ly}"
                    );
                }
            }
        }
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

    #[test]
    fn nearest_image_is_minus_the_rounded_ratio() {
        let l = 3.7;
        let mut t = -4.0f64;
        while t <= 4.0 {
            for v in [t, t.next_up(), t.next_down()] {
                let d = v * l;
                let k = nearest_image(d, l);
                // d + k l lands in [−l/2, l/2) (up to the rounding of d + k l itself).
                let r = d + k * l;
                assert!(
                    (-0.5 * l - 1e-12..0.5 * l + 1e-12).contains(&r),
                    "{d} -> {r}"
                );
                if (d / l).abs() != 0.5 && (d / l).abs() != 1.5 {
                    assert_eq!(k, -(d / l).round(), "{d}");
                }
            }
            t += 0.125;
        }
    }

    #[test]
    fn branch_free_min_image_equals_the_general_one_for_wrapped_positions() {
        let bx = LeesEdwardsBox {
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
        let general = |dx0: f64, dy0: f64, d: f64| {
            let p = bx.min_image(dx0, dy0, d);
            (p.dx.to_bits(), p.dy.to_bits())
        };
        let fast = |dx0: f64, dy0: f64, d: f64| {
            let (dx, dy) = bx.min_image_wrapped(dx0, dy0, d);
            (dx.to_bits(), dy.to_bits())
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
            assert_eq!(fast(xb - xa, yb - ya, d), general(xb - xa, yb - ya, d));
        }
        // Half a box apart (the ties) and coordinates at the closed upper end, where rounding
        // can put a wrapped value.
        assert!(bx.is_wrapped(&[bx.lx], &[bx.ly], bx.lx));
        let (hx, hy) = (0.5 * bx.lx, 0.5 * bx.ly);
        for (dx0, dy0, d) in [
            (hx, hy, 0.0),
            (-hx, -hy, 0.0),
            (hx, -hy, 0.3),
            (bx.lx, bx.ly, bx.lx),
            (-bx.lx, -bx.ly, bx.lx),
            (bx.lx, 0.0, 0.0),
            (-3.0 * hx, 0.0, 0.0),
        ] {
            assert_eq!(fast(dx0, dy0, d), general(dx0, dy0, d), "{dx0} {dy0} {d}");
        }
        assert!(!bx.is_wrapped(&[-1e-300], &[0.0], 0.0));
        assert!(!bx.is_wrapped(&[0.0], &[0.0], bx.lx * 1.5));
        assert!(!bx.is_wrapped(&[0.5, f64::NAN], &[0.0, 0.0], 0.0));
    }

    #[test]
    fn min_image_across_the_sheared_boundary_shifts_x_by_the_offset() {
        let bx = LeesEdwardsBox {
            lx: 10.0,
            ly: 10.0,
            shear_rate: 1.0,
        };
        // j just above the top boundary's image: j at y = 0.2, i at y = 9.9; the image of j
        // is at (x_j + δ, 10.2).
        let p = bx.min_image(1.0 - 2.0, 0.2 - 9.9, 3.0);
        assert_eq!((p.image_x, p.image_y), (0, 1));
        assert!((p.dy - 0.3).abs() < 1e-12);
        assert!((p.dx - 2.0).abs() < 1e-12);
    }
}
