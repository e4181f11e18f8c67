//! Overlap-free random initial configurations at a prescribed packing fraction.
//!
//! Grains are placed at random in the box ([`Placement`]: stratified by area along y by default,
//! or uniformly), then overlaps are removed by minimising
//! the harmonic overlap energy U = ½ Σ (σ_ij (1 + ε) − r_ij)²₊ with FIRE (Bitzek et al. 2006),
//! with the diameters inflated by ε = 1e-4; it stops once no inflated overlap exceeds ε σ_min/4,
//! so that every true gap is ≥ ¾ ε σ_min > 0. Above ν = 0.80 the diameters are grown towards the target in steps of
//! Δν = 0.005 (0.001 above 0.83), each followed by a FIRE relaxation (a slow compression reaches higher density
//! than a single quench). The minimisation stops as soon as no pair overlaps.

use crate::lees_edwards::{CellList, LeesEdwardsBox};
use crate::rng::Rng;

/// Systems of at least this many grains are labelled in space order
/// ([`random_configuration`]). Below it the solver's data (32 bytes per grain, 56 per
/// contact row: ≈ 0.6 MB at 8192 grains in dense flow) fit in this machine's 1 MB L2 cache
/// per core, and at 4000 grains the order measured nothing beyond the runs' noise (`grainflow
/// bench sim`, "Grain labels in space order"); smaller scenes keep the recordings they gave
/// before the order was introduced, bit for bit.
pub const SPACE_ORDER_MIN_GRAINS: usize = 8192;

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

/// Random overlap-free positions for `diameter` in box `lx × ly` (packing fraction `nu`),
/// placed by `placement` before the minimisation. `limit` is only used in the error message.
///
/// `class` says which grains are interchangeable: grains of one class have diameters drawn
/// independently of their index (one class for monodisperse and polydisperse grains, one per
/// size for bidisperse ones, whose sizes are assigned by index). In systems of at least
/// [`SPACE_ORDER_MIN_GRAINS`] grains, within each class the grains are labelled in space
/// order before the minimisation: uniform positions are relabelled ([`label_in_space_order`]),
/// which is harmless since they are i.i.d. and independent of the index (within a class of one
/// diameter the set of (position, diameter) pairs is exactly the one without relabelling, the
/// minimisation then differing only in the order of its sums, and i.i.d. diameters paired with
/// the positions in another order keep the pairs' joint distribution); stratified heights
/// depend on the grain's own area and so are made in space order instead
/// ([`stratified_heights`] without shuffle, [`sort_within_strips`]). After the minimisation,
/// grains of equal diameter are labelled in space order again, which changes no position's
/// diameter.
#[allow(clippy::too_many_arguments)] // the scene's parts the packing reads, each once
pub fn random_configuration(
    diameter: &[f64],
    class: &[u64],
    lx: f64,
    ly: f64,
    nu: f64,
    limit: f64,
    placement: Placement,
    rng: &mut Rng,
) -> Result<(Vec<f64>, Vec<f64>), PackingError> {
    let n = diameter.len();
    let strip = diameter.iter().copied().fold(0.0, f64::max);
    let space_order = n >= SPACE_ORDER_MIN_GRAINS;
    let (mut x, mut y) = match placement {
        Placement::Uniform => {
            let mut x: Vec<f64> = Vec::with_capacity(n);
            let mut y: Vec<f64> = Vec::with_capacity(n);
            for _ in 0..n {
                x.push(rng.uniform() * lx);
                y.push(rng.uniform() * ly);
            }
            if space_order {
                label_in_space_order(&mut x, &mut y, class, strip);
            }
            (x, y)
        }
        Placement::Stratified => {
            // In space order from the start: heights in label order within each class, and
            // within each strip of a class the x values in label order.
            let y = stratified_heights(diameter, class, ly, !space_order, rng);
            let mut x: Vec<f64> = (0..n).map(|_| rng.uniform() * lx).collect();
            if space_order {
                sort_within_strips(&mut x, &y, class, strip);
            }
            (x, y)
        }
    };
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
    // After the minimisation the positions fit their grains' diameters: only grains of
    // the same diameter may trade them now.
    if space_order {
        let same_size: Vec<u64> = diameter.iter().map(|d| d.to_bits()).collect();
        label_in_space_order(&mut x, &mut y, &same_size, strip);
    }
    Ok((x, y))
}

/// How the grains are placed in the box before the overlaps are removed
/// ([`random_configuration`]; the scene's `grains.placement`).
///
/// Why it matters: the minimisation moves grains by about a diameter, so it keeps the box-scale
/// density fluctuations of the placement. Under shear a layer that starts denser than the rest
/// is sheared less, and the mean flow this gives (a box-sized departure from the affine
/// profile, in the mode of the longest wavelength along y) outlives tens of strain: at N = 1000,
/// ν = 0.7, e = 0.5, uniform placement leaves its energy at twice its late level over strain
/// 10–30 and within 20 % of it only after strain 100, and T 3.7 ± 1.5 % high over strain 10–30
/// (docs/bench/secondary_flow.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Positions i.i.d. uniform in the box: the density of a horizontal layer of n grains
    /// fluctuates by about 1/√n (the placement of every recording made before the option
    /// existed, 2026-12-21).
    Uniform,
    /// x uniform; y stratified by area ([`stratified_heights`]): before the minimisation every
    /// horizontal layer holds the box's mean packing fraction up to the area of the two grains
    /// at its ends.
    Stratified,
}

impl Placement {
    /// The scene-file spelling.
    pub fn name(self) -> &'static str {
        match self {
            Placement::Uniform => "uniform",
            Placement::Stratified => "stratified",
        }
    }
}

/// Heights stratified by area: the grains are put in a random order in which each exchange
/// class (one per size of a bidisperse mixture) is spread evenly (member r of a class of m gets
/// the key (r + u)/m, u uniform, in a random order of the members with `shuffle`, else in
/// label order, which puts each class's labels in height order), and grain k of that order
/// is placed uniformly within the k-th slice of the box height, slices as tall as the grains'
/// areas: y_k = L_y (A_<k + u a_k)/A with a = D², A_<k the sum over the grains before it and
/// A the total. So the area of the grains in any layer [y0, y1) is A (y1 − y0)/L_y up to the
/// area of the two grains at its ends, and the sizes mix evenly along y. With `shuffle`, the
/// height a grain gets is independent of its index within its class; without it the grains of
/// a class are exchangeable anyway (equal diameters, or i.i.d. ones independent of the index),
/// so the configuration's distribution is the same.
pub fn stratified_heights(
    diameter: &[f64],
    class: &[u64],
    ly: f64,
    shuffle: bool,
    rng: &mut Rng,
) -> Vec<f64> {
    let n = diameter.len();
    let mut by_class: Vec<usize> = (0..n).collect();
    by_class.sort_unstable_by_key(|&i| (class[i], i));
    let mut key = vec![0.0; n];
    for members in by_class.chunk_by_mut(|&a, &b| class[a] == class[b]) {
        if shuffle {
            // Fisher–Yates with the scene's generator.
            for k in (1..members.len()).rev() {
                let j = (rng.next_u64() % (k as u64 + 1)) as usize;
                members.swap(k, j);
            }
        }
        let m = members.len() as f64;
        for (r, &i) in members.iter().enumerate() {
            key[i] = (r as f64 + rng.uniform()) / m;
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_unstable_by(|&a, &b| key[a].total_cmp(&key[b]).then(a.cmp(&b)));
    let total: f64 = diameter.iter().map(|d| d * d).sum();
    let mut below = 0.0;
    let mut y = vec![0.0; n];
    for &i in &order {
        let a = diameter[i] * diameter[i];
        // below + u a < total: y stays inside [0, L_y).
        y[i] = (ly * (below + rng.uniform() * a) / total).min(ly * (1.0 - f64::EPSILON));
        below += a;
    }
    y
}

/// Puts the x values of each class's grains in label order within each strip of height
/// `strip`, for heights that are already in label order within each class
/// ([`stratified_heights`] without shuffle): the labels are then in [`space_order`]. The x
/// values are i.i.d. and independent of the diameters, so handing them out in another order
/// within a strip leaves the configuration's distribution as it was.
fn sort_within_strips(x: &mut [f64], y: &[f64], class: &[u64], strip: f64) {
    let n = x.len();
    let row = |i: usize| (y[i] / strip).floor() as u64;
    let mut by_class: Vec<usize> = (0..n).collect();
    by_class.sort_unstable_by_key(|&i| (class[i], i));
    for group in by_class.chunk_by(|&a, &b| class[a] == class[b] && row(a) == row(b)) {
        let mut xs: Vec<f64> = group.iter().map(|&i| x[i]).collect();
        xs.sort_unstable_by(f64::total_cmp);
        for (&i, v) in group.iter().zip(xs) {
            x[i] = v;
        }
    }
}

/// The grains of each class (`class[i]`) in space order: by horizontal strip of height
/// `strip` (y ≥ 0), then by x, ties by index. Returns `from`: label k is to take the state
/// of grain `from[k]`, where the grain of the m-th smallest index of a class takes the m-th
/// place of that class in this order (so `from` maps each class onto itself).
///
/// Why: the solver, the contact search and the recorder read the grains by index; with
/// indices in space order, the grains one contact or one cell touches sit together in
/// memory. Strips keep that under shear: the affine flow moves a strip's grains along x
/// together, so a grain's neighbours stay in its own strip and the two beside it, and only
/// the grains' diffusion across strips wears the order down (`grainflow bench sim`, "Grain
/// labels in space order", times the order fresh, worn and random).
pub fn space_order(x: &[f64], y: &[f64], class: &[u64], strip: f64) -> Vec<usize> {
    let n = x.len();
    debug_assert!(y.len() == n && class.len() == n && strip > 0.0);
    let row = |i: usize| (y[i] / strip).floor() as u64;
    let mut by_space: Vec<usize> = (0..n).collect();
    by_space.sort_unstable_by(|&a, &b| {
        class[a]
            .cmp(&class[b])
            .then(row(a).cmp(&row(b)))
            .then(x[a].total_cmp(&x[b]))
            .then(a.cmp(&b))
    });
    let mut by_label: Vec<usize> = (0..n).collect();
    by_label.sort_unstable_by_key(|&i| (class[i], i));
    // Both orders list the classes in the same order with the same counts, so the m-th
    // entries of the two are grains of one class.
    let mut from = vec![0; n];
    for (&to, &src) in by_label.iter().zip(&by_space) {
        from[to] = src;
    }
    from
}

/// Relabels the positions of each class in space order ([`space_order`]).
pub fn label_in_space_order(x: &mut [f64], y: &mut [f64], class: &[u64], strip: f64) {
    let from = space_order(x, y, class, strip);
    let (x0, y0) = (x.to_vec(), y.to_vec());
    for (k, &f) in from.iter().enumerate() {
        x[k] = x0[f];
        y[k] = y0[f];
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's mixture at ν = 0.7 (N = 1000, 50:50, diameter ratio 1.4, mean 1): diameters,
    /// exchange classes and the square box's side.
    fn mixture(n: usize, nu: f64) -> (Vec<f64>, Vec<u64>, f64) {
        let small = 2.0 / 2.4;
        let d: Vec<f64> = (0..n)
            .map(|i| if i < n / 2 { small } else { 1.4 * small })
            .collect();
        let class = d.iter().map(|d| d.to_bits()).collect();
        let area: f64 = d.iter().map(|d| std::f64::consts::PI * d * d / 4.0).sum();
        (d, class, (area / nu).sqrt())
    }

    /// The grains' area in each of `b` horizontal layers (by centre), over the layer's mean.
    fn layer_area_ratios(d: &[f64], y: &[f64], ly: f64, b: usize) -> Vec<f64> {
        let mut a = vec![0.0; b];
        for (d, y) in d.iter().zip(y) {
            a[((y.rem_euclid(ly) / ly * b as f64) as usize).min(b - 1)] += d * d;
        }
        let mean = a.iter().sum::<f64>() / b as f64;
        a.iter().map(|v| v / mean).collect()
    }

    /// Before the minimisation, stratified heights give every layer of the box the mean area
    /// up to the areas of the two grains cut by its ends (the slices are contiguous and as tall
    /// as the grains' areas), for any number of layers.
    #[test]
    fn stratified_heights_fill_every_layer_to_within_two_grains() {
        let (d, class, l) = mixture(1000, 0.7);
        let a_max = d.iter().map(|d| d * d).fold(0.0, f64::max);
        let total: f64 = d.iter().map(|d| d * d).sum();
        for seed in 1..4 {
            let y = stratified_heights(&d, &class, l, true, &mut Rng::new(seed, 1));
            assert!(y.iter().all(|y| (0.0..l).contains(y)));
            for b in [2, 8, 33] {
                let mean = total / b as f64;
                for (k, r) in layer_area_ratios(&d, &y, l, b).iter().enumerate() {
                    assert!(
                        ((r - 1.0) * mean).abs() <= 2.0 * a_max,
                        "seed {seed}, {b} layers: layer {k} holds {r} of the mean area"
                    );
                }
            }
        }
    }

    /// The minimisation moves grains across the layers, but the box-scale density fluctuations
    /// it leaves stay well below those of a uniform placement: over five seeds the rms layer
    /// area (8 layers of 125 grains, the mean flow's layers at N = 1000) deviates 0.022 from
    /// the mean with stratified placement against 0.058 with uniform placement (measured
    /// 2026-12-21; a uniform placement's expectation is √(7/8 · ⟨a²⟩/⟨a⟩² / 125) ≈ 0.088 before
    /// the minimisation). Bound: half the uniform placement's, which a placement no more
    /// stratified than uniform fails.
    #[test]
    fn stratified_placement_keeps_the_layers_near_the_mean_packing_fraction() {
        let (d, class, l) = mixture(1000, 0.7);
        let rms = |placement: Placement| -> f64 {
            (1..6)
                .map(|seed| {
                    let mut rng = Rng::new(seed, 1);
                    let (_, y) =
                        random_configuration(&d, &class, l, l, 0.7, 0.9, placement, &mut rng)
                            .unwrap();
                    let r = layer_area_ratios(&d, &y, l, 8);
                    (r.iter().map(|v| (v - 1.0).powi(2)).sum::<f64>() / 8.0).sqrt()
                })
                .sum::<f64>()
                / 5.0
        };
        let (stratified, uniform) = (rms(Placement::Stratified), rms(Placement::Uniform));
        assert!(
            stratified < 0.5 * uniform,
            "layer area rms {stratified:.4} (stratified) against {uniform:.4} (uniform)"
        );
    }

    /// The relabelling moves positions only between grains of one class, keeps every
    /// position, and leaves each class's labels in strip-then-x order.
    #[test]
    fn space_order_permutes_within_classes() {
        let mut rng = Rng::new(7, 0);
        let n = 500;
        let (lx, ly, strip) = (20.0, 15.0, 1.4);
        let mut x: Vec<f64> = (0..n).map(|_| rng.uniform() * lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.uniform() * ly).collect();
        // Bidisperse by index (small first), as the scene assigns them.
        let class: Vec<u64> = (0..n).map(|i| u64::from(i >= 300)).collect();
        let before = |c: u64, x: &[f64], y: &[f64]| {
            let mut p: Vec<(u64, u64)> = (0..n)
                .filter(|&i| class[i] == c)
                .map(|i| (x[i].to_bits(), y[i].to_bits()))
                .collect();
            p.sort_unstable();
            p
        };
        let (s0, l0) = (before(0, &x, &y), before(1, &x, &y));
        label_in_space_order(&mut x, &mut y, &class, strip);
        assert_eq!(before(0, &x, &y), s0, "small grains' positions changed");
        assert_eq!(before(1, &x, &y), l0, "large grains' positions changed");
        for c in 0..2 {
            let ids: Vec<usize> = (0..n).filter(|&i| class[i] == c).collect();
            for w in ids.windows(2) {
                let key = |i: usize| ((y[i] / strip).floor(), x[i]);
                let (a, b) = (key(w[0]), key(w[1]));
                assert!(
                    a.0 < b.0 || (a.0 == b.0 && a.1 <= b.1),
                    "grains {} and {} of class {c} out of space order: {a:?} then {b:?}",
                    w[0],
                    w[1]
                );
            }
        }
    }
}
