//! Overlap-free random initial configurations at a prescribed packing fraction.
//!
//! Grains are placed uniformly at random in the box, then overlaps are removed by minimising
//! the harmonic overlap energy U = ½ Σ (σ_ij (1 + ε) − r_ij)²₊ with FIRE (Bitzek et al. 2006),
//! with the diameters inflated by ε = 1e-4; it stops once no inflated overlap exceeds ε σ_min/4,
//! so that every true gap is ≥ ¾ ε σ_min > 0. Above ν = 0.80 the diameters are grown towards the target in steps of
//! Δν = 0.005 (0.001 above 0.83), each followed by a FIRE relaxation (a slow compression reaches higher density
//! than a single quench). The minimisation stops as soon as no pair overlaps.

use crate::lees_edwards::{CellList, LeesEdwardsBox};
use crate::rng::Rng;

/// Relative inflation of the diameters during the minimisation.
pub const INFLATION: f64 = 1e-4;
/// The minimisation stops when no inflated overlap exceeds this fraction of the inflation.
const STOP: f64 = 0.25;

/// The generator could not produce an overlap-free configuration.
#[derive(Debug, thiserror::Error)]
#[error(
    "could not generate an overlap-free configuration at packing fraction {packing_fraction} \
     (stuck at ν = {reached:.4} with {overlaps} overlapping pairs after {iterations} FIRE iterations); \
     the generator is only guaranteed below about {limit} for this size distribution"
)]
pub struct PackingError {
    /// Target packing fraction.
    pub packing_fraction: f64,
    /// Packing fraction of the stage that failed.
    pub reached: f64,
    /// Overlapping pairs left.
    pub overlaps: usize,
    /// Iterations spent.
    pub iterations: u64,
    /// Nominal limit of the generator for the size distribution.
    pub limit: f64,
}

/// Random overlap-free positions for `diameter` in box `lx × ly` (packing fraction `nu`).
/// `limit` is only used in the error message.
pub fn random_configuration(
    diameter: &[f64],
    lx: f64,
    ly: f64,
    nu: f64,
    limit: f64,
    rng: &mut Rng,
) -> Result<(Vec<f64>, Vec<f64>), PackingError> {
    let n = diameter.len();
    let mut x: Vec<f64> = Vec::with_capacity(n);
    let mut y: Vec<f64> = Vec::with_capacity(n);
    for _ in 0..n {
        x.push(rng.uniform() * lx);
        y.push(rng.uniform() * ly);
    }
    let bx = LeesEdwardsBox {
        lx,
        ly,
        shear_rate: 0.0,
    };
    let mut fire = Fire::new(n);
    let mut stages = Vec::new();
    let start = nu.min(0.80);
    let mut s = start;
    stages.push(s);
    while s < nu {
        s = (s + if s < 0.83 { 0.005 } else { 0.001 }).min(nu);
        stages.push(s);
    }
    let mut total_iter = 0;
    for &stage in &stages {
        let scale = (stage / nu).sqrt() * (1.0 + INFLATION);
        let d: Vec<f64> = diameter.iter().map(|d| d * scale).collect();
        match fire.relax(&bx, &d, &mut x, &mut y, 400_000) {
            Ok(it) => total_iter += it,
            Err((it, overlaps)) => {
                return Err(PackingError {
                    packing_fraction: nu,
                    reached: stage,
                    overlaps,
                    iterations: total_iter + it,
                    limit,
                });
            }
        }
    }
    Ok((x, y))
}

struct Fire {
    vx: Vec<f64>,
    vy: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    cells: CellList,
}

impl Fire {
    fn new(n: usize) -> Fire {
        Fire {
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            cells: CellList::default(),
        }
    }

    /// Harmonic forces; returns the number of pairs overlapping by more than `tol`.
    fn forces(&mut self, bx: &LeesEdwardsBox, d: &[f64], x: &[f64], y: &[f64], tol: f64) -> usize {
        let n = x.len();
        let dmax = d.iter().copied().fold(0.0, f64::max);
        self.fx.iter_mut().for_each(|f| *f = 0.0);
        self.fy.iter_mut().for_each(|f| *f = 0.0);
        self.cells.build(bx, x, y, 0.0, dmax);
        let (fx, fy) = (&mut self.fx, &mut self.fy);
        let mut overlaps = 0;
        self.cells.for_each_candidate(n, 0.0, |i, j| {
            let p = bx.pair_vector(x[i], y[i], x[j], y[j], 0.0);
            let sij = 0.5 * (d[i] + d[j]);
            let r2 = p.dx * p.dx + p.dy * p.dy;
            if r2 < sij * sij {
                let r = r2.sqrt();
                let ov = sij - r;
                if ov > tol {
                    overlaps += 1;
                }
                let (ux, uy) = if r > 0.0 {
                    (p.dx / r, p.dy / r)
                } else {
                    (1.0, 0.0)
                };
                fx[i] -= ov * ux;
                fy[i] -= ov * uy;
                fx[j] += ov * ux;
                fy[j] += ov * uy;
            }
        });
        overlaps
    }

    /// FIRE until no pair overlaps; Ok(iterations) or Err((iterations, overlaps)).
    fn relax(
        &mut self,
        bx: &LeesEdwardsBox,
        d: &[f64],
        x: &mut [f64],
        y: &mut [f64],
        max_iter: u64,
    ) -> Result<u64, (u64, usize)> {
        let n = x.len();
        let (dt0, dt_max, alpha0, f_inc, f_dec, f_alpha, n_min): (
            f64,
            f64,
            f64,
            f64,
            f64,
            f64,
            u64,
        ) = (0.05, 0.5, 0.1, 1.1, 0.5, 0.99, 5);
        self.vx.iter_mut().for_each(|v| *v = 0.0);
        self.vy.iter_mut().for_each(|v| *v = 0.0);
        let (mut dt, mut alpha, mut n_pos) = (dt0, alpha0, 0u64);
        let mut overlaps = 0;
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let tol = STOP * INFLATION * dmin;
        for it in 0..max_iter {
            overlaps = self.forces(bx, d, x, y, tol);
            if overlaps == 0 {
                return Ok(it);
            }
            let (mut p, mut v2, mut f2) = (0.0, 0.0, 0.0);
            for i in 0..n {
                p += self.fx[i] * self.vx[i] + self.fy[i] * self.vy[i];
                v2 += self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i];
                f2 += self.fx[i] * self.fx[i] + self.fy[i] * self.fy[i];
            }
            if p > 0.0 {
                let mix = if f2 > 0.0 {
                    alpha * (v2 / f2).sqrt()
                } else {
                    0.0
                };
                for i in 0..n {
                    self.vx[i] = (1.0 - alpha) * self.vx[i] + mix * self.fx[i];
                    self.vy[i] = (1.0 - alpha) * self.vy[i] + mix * self.fy[i];
                }
                n_pos += 1;
                if n_pos > n_min {
                    dt = (dt * f_inc).min(dt_max);
                    alpha *= f_alpha;
                }
            } else {
                n_pos = 0;
                dt *= f_dec;
                alpha = alpha0;
                self.vx.iter_mut().for_each(|v| *v = 0.0);
                self.vy.iter_mut().for_each(|v| *v = 0.0);
            }
            for i in 0..n {
                self.vx[i] += dt * self.fx[i];
                self.vy[i] += dt * self.fy[i];
                x[i] += dt * self.vx[i];
                y[i] += dt * self.vy[i];
                bx.wrap(&mut x[i], &mut y[i], 0.0);
            }
        }
        Err((max_iter, overlaps))
    }
}
