//! Non-linear Gauss–Seidel (NLGS) for the normal impulses of frictionless contacts
//! (docs/simulator.md, "Solver").
//!
//! Each contact is one [`Row`] of 56 bytes holding everything its update reads except the two
//! grains' velocities. The rows are visited in *colour order*: a greedy edge colouring of the
//! contact graph (in (i, j) order, so a function of the state alone) puts contacts that share
//! no grain next to each other. Consecutive updates then have no data dependency through the
//! velocities, and the processor overlaps them instead of waiting for each store to reach the
//! next load (docs/performance.md measures the effect). The sweep itself is ordinary
//! Gauss–Seidel in that order: each update sees every earlier update of the sweep.

/// One contact's solver data.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    /// First grain.
    pub i: u32,
    /// Second grain (its image across the boundaries is folded into `b`).
    pub j: u32,
    /// Unit normal n̂ from i to j's image, x.
    pub nx: f64,
    /// Unit normal, y.
    pub ny: f64,
    /// Reduced mass μ.
    pub mu: f64,
    /// 1/μ, for the residual.
    pub inv_mu: f64,
    /// b − s_x n_x: the Newton target b = −e min(u⁻, 0) minus the image velocity's normal
    /// component, so that the correction is μ (b′ − (v_j − v_i)·n̂).
    pub b: f64,
    /// Current impulse P ≥ 0.
    pub p: f64,
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Sweeps done.
    pub sweeps: u32,
    /// Quad-norm residual of the last sweep.
    pub residual: f64,
    /// Whether `residual < tolerance` was reached within the sweep limit.
    pub converged: bool,
}

/// A grain as the solver sees it: velocity (v_x, v_y) and inverse mass, one 32-byte record so
/// that an update touches one cache line (and one bounds check) per grain.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Body {
    /// Velocity, x.
    pub vx: f64,
    /// Velocity, y.
    pub vy: f64,
    /// 1/m.
    pub inv_mass: f64,
    /// Padding to 32 bytes (alignment of the records to cache-line quarters).
    pub pad: f64,
}

/// One Gauss–Seidel sweep over `rows` in order: P ← max(0, P + ω μ (b′ − u)), velocities
/// updated at once. Returns (Σ ΔP²/μ, Σ P²/μ), the two sums of the quad norm.
///
/// Not inlined, so that the micro-benchmark of a contact update (`grainflow bench kernel`)
/// times exactly the machine code the engine runs.
#[inline(never)]
pub fn sweep(rows: &mut [Row], bodies: &mut [Body], omega: f64) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    for r in rows.iter_mut() {
        let (bi, bj) = (bodies[r.i as usize], bodies[r.j as usize]);
        let u = (bj.vx - bi.vx) * r.nx + (bj.vy - bi.vy) * r.ny;
        let p_new = (r.p + omega * r.mu * (r.b - u)).max(0.0);
        let dp = p_new - r.p;
        if dp != 0.0 {
            let (ai, aj) = (dp * bi.inv_mass, dp * bj.inv_mass);
            let gi = &mut bodies[r.i as usize];
            gi.vx = bi.vx - ai * r.nx;
            gi.vy = bi.vy - ai * r.ny;
            let gj = &mut bodies[r.j as usize];
            gj.vx = bj.vx + aj * r.nx;
            gj.vy = bj.vy + aj * r.ny;
            r.p = p_new;
        }
        num += dp * dp * r.inv_mu;
        den += p_new * p_new * r.inv_mu;
    }
    (num, den)
}

/// The quad norm r = sqrt(Σ ΔP²/μ / Σ P²/μ) of a sweep's two sums (as [`sweep`] returns
/// them); 0 when no contact carries an impulse.
pub fn quad_norm((num, den): (f64, f64)) -> f64 {
    if den > 0.0 { (num / den).sqrt() } else { 0.0 }
}

/// Sweeps until the quad norm ([`quad_norm`]) falls below `tolerance` or
/// `max_sweeps` is reached.
pub fn solve(
    rows: &mut [Row],
    bodies: &mut [Body],
    omega: f64,
    tolerance: f64,
    max_sweeps: u32,
) -> SolveStats {
    run(
        rows,
        bodies,
        Controller::fixed(omega, tolerance, max_sweeps),
    )
    .stats()
}

/// Sweeps `rows` in order as `ctl` says (one [`sweep`] per call of
/// [`Controller::after_sweep`]) and returns the controller as the solve left it.
pub(crate) fn run(rows: &mut [Row], bodies: &mut [Body], mut ctl: Controller) -> Controller {
    if rows.is_empty() {
        ctl.stats.converged = true;
        return ctl;
    }
    while ctl.wants_sweep() {
        let r = quad_norm(sweep(rows, bodies, ctl.omega()));
        ctl.after_sweep(r);
    }
    ctl
}

/// What a solve does after each sweep: stop at the tolerance or the sweep limit, and the ω of
/// the next sweep ([`RelaxationRule`]). A function of the sweeps' residuals alone, so that
/// every thread of a parallel solve ([`crate::parallel`]), fed the same residuals, takes the
/// same decisions.
#[derive(Clone, Copy, Debug)]
pub struct Controller {
    stats: SolveStats,
    tolerance: f64,
    max_sweeps: u32,
    omega: f64,
    /// `Some((delay, refine))` for the adaptive rule ([`solve_adaptive`]).
    adaptive: Option<(u32, bool)>,
    switched: bool,
    since: u32,
    last: f64,
}

impl Controller {
    /// ω fixed at `omega` ([`solve`]).
    pub fn fixed(omega: f64, tolerance: f64, max_sweeps: u32) -> Controller {
        Controller {
            stats: SolveStats::default(),
            tolerance,
            max_sweeps,
            omega,
            adaptive: None,
            switched: false,
            since: 0,
            last: f64::NAN,
        }
    }

    /// The adaptive rule with `delay` and `refine` ([`solve_adaptive`]).
    pub fn adaptive(tolerance: f64, max_sweeps: u32, delay: u32, refine: bool) -> Controller {
        Controller {
            adaptive: Some((delay, refine)),
            ..Controller::fixed(1.0, tolerance, max_sweeps)
        }
    }

    /// Whether another sweep is due: not converged and below the sweep limit.
    pub fn wants_sweep(&self) -> bool {
        !self.stats.converged && self.stats.sweeps < self.max_sweeps
    }

    /// ω of the next sweep.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// The statistics so far.
    pub fn stats(&self) -> SolveStats {
        self.stats
    }

    /// Takes the quad norm of the sweep just done: counts it, stops at the tolerance, and
    /// (adaptive rule) sets the next ω.
    pub fn after_sweep(&mut self, residual: f64) {
        let before = self.last;
        self.last = residual;
        self.stats.sweeps += 1;
        self.stats.residual = residual;
        self.since += 1;
        if residual < self.tolerance {
            self.stats.converged = true;
            return;
        }
        let Some((delay, refine)) = self.adaptive else {
            return;
        };
        if !self.switched && self.stats.sweeps == delay {
            self.omega = young(residual / before);
            self.switched = true;
            self.since = 0;
        } else if self.switched && refine && self.since == delay {
            let lambda = residual / before;
            if lambda.is_finite() && lambda > 0.0 && lambda < 1.0 {
                let omega = self.omega;
                let rho = (lambda + omega - 1.0).powi(2) / (lambda * omega * omega);
                self.omega = omega.max(young(rho));
            }
            self.since = 0;
        }
    }
}

/// How ω is chosen (`solver.relaxation_rule`, docs/simulator.md "Solver"; the scene's default
/// is [`crate::scene::default_relaxation_rule`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RelaxationRule {
    /// ω = `solver.relaxation` for every sweep.
    Fixed,
    /// Adaptive SOR of Hageman and Young: [`ADAPTIVE_DELAY`] sweeps at ω = 1, then Young's ω
    /// for the Gauss–Seidel rate ρ the last two residuals show, raised (never lowered) every
    /// [`ADAPTIVE_DELAY`] sweeps from the rate of the over-relaxed sweeps; at most
    /// [`OMEGA_MAX`]. A function of the step's residuals alone, so deterministic.
    Adaptive,
}

/// Sweeps at ω = 1 before the adaptive rule first sets ω, and between its refinements (the
/// best delay of `grainflow bench sweeps`, docs/bench/sweeps.md).
pub const ADAPTIVE_DELAY: u32 = 3;
/// The largest ω the adaptive rule takes.
pub const OMEGA_MAX: f64 = 1.9;

/// Young's optimal SOR factor 2 / (1 + √(1 − ρ)) for a Gauss–Seidel rate ρ (= ρ_J², the
/// Jacobi rate squared), at most [`OMEGA_MAX`]; 1 for a rate that is not a number.
pub fn young(rho: f64) -> f64 {
    if rho.is_finite() {
        (2.0 / (1.0 + (1.0 - rho.clamp(0.0, 1.0)).sqrt())).min(OMEGA_MAX)
    } else {
        1.0
    }
}

/// [`solve`] with ω chosen by [`RelaxationRule::Adaptive`]: `delay` sweeps at ω = 1, then
/// ω = [`young`] of the ratio ρ of the last two residuals; with `refine`, every `delay` sweeps
/// after that the Gauss–Seidel rate is re-estimated from the over-relaxed rate λ as
/// ρ = (λ + ω − 1)² / (λ ω²) and ω raised to its Young factor (Hageman and Young's adaptive
/// SOR). Without `refine`, ω stays at its first value. Returns the stats and the last ω (1 if
/// the solve converged before the first switch).
pub fn solve_adaptive(
    rows: &mut [Row],
    bodies: &mut [Body],
    tolerance: f64,
    max_sweeps: u32,
    delay: u32,
    refine: bool,
) -> (SolveStats, f64) {
    let ctl = run(
        rows,
        bodies,
        Controller::adaptive(tolerance, max_sweeps, delay, refine),
    );
    (ctl.stats(), ctl.omega())
}

/// Reusable buffers of the greedy edge colouring.
#[derive(Clone, Debug, Default)]
pub(crate) struct Colouring {
    /// Colours already taken at each grain (bit c = colour c).
    used: Vec<u64>,
    colour: Vec<u8>,
    /// For each row in colour order, the index of its contact in (i, j) order.
    pub order: Vec<u32>,
    /// Colour c holds the rows `starts[c]..starts[c + 1]` of `order` (65 entries; colour
    /// [`OVERFLOW_COLOUR`] may hold contacts that share a grain).
    pub starts: Vec<u32>,
}

/// The colour that more than 63 contacts at one grain share: the only colour class that may not
/// be a matching.
pub(crate) const OVERFLOW_COLOUR: usize = 63;

impl Colouring {
    /// Colours the contacts `(i[k], j[k])` (given in (i, j) order) greedily with the smallest
    /// colour free at both grains, and fills `order` with the contact indices sorted by
    /// (colour, k). More than 64 contacts at one grain share the last colour (still a valid
    /// Gauss–Seidel order, only less parallel).
    pub fn build(&mut self, i: &[u32], j: &[u32], grains: usize) {
        self.used.clear();
        self.used.resize(grains, 0);
        self.colour.clear();
        let mut count = [0u32; 65];
        for (&a, &b) in i.iter().zip(j) {
            let (a, b) = (a as usize, b as usize);
            let c = (!(self.used[a] | self.used[b]))
                .trailing_zeros()
                .min(OVERFLOW_COLOUR as u32);
            self.used[a] |= 1 << c;
            self.used[b] |= 1 << c;
            self.colour.push(c as u8);
            count[c as usize + 1] += 1;
        }
        for c in 0..64 {
            count[c + 1] += count[c];
        }
        self.starts.clear();
        self.starts.extend_from_slice(&count);
        self.order.clear();
        self.order.resize(i.len(), 0);
        for (k, &c) in self.colour.iter().enumerate() {
            let slot = &mut count[c as usize];
            self.order[*slot as usize] = k as u32;
            *slot += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colouring_separates_contacts_that_share_a_grain() {
        // A triangle and a star: every colour class must be a matching.
        let i = [0, 0, 0, 0, 1, 4];
        let j = [1, 2, 3, 4, 2, 5];
        let mut c = Colouring::default();
        c.build(&i, &j, 6);
        let mut seen = c.order.clone();
        seen.sort_unstable();
        assert_eq!(seen, vec![0, 1, 2, 3, 4, 5], "order is a permutation");
        // Recompute colours and check each class is a matching.
        let col = &c.colour;
        for a in 0..6 {
            for b in a + 1..6 {
                let share = i[a] == i[b] || i[a] == j[b] || j[a] == i[b] || j[a] == j[b];
                assert!(
                    !(share && col[a] == col[b]),
                    "contacts {a} and {b} share a grain and a colour"
                );
            }
        }
        // Sorted by colour, stable in k.
        for w in c.order.windows(2) {
            let (p, q) = (w[0] as usize, w[1] as usize);
            assert!((col[p], p) < (col[q], q));
        }
    }

    #[test]
    fn one_sweep_solves_an_isolated_contact_exactly() {
        // Head-on pair approaching at u⁻ = −2 with e = 0.5: P = μ (1 + e) 2, u⁺ = +1.
        let (m1, m2) = (1.0, 3.0);
        let mu = m1 * m2 / (m1 + m2);
        let mut rows = [Row {
            i: 0,
            j: 1,
            nx: 1.0,
            ny: 0.0,
            mu,
            inv_mu: 1.0 / mu,
            b: 1.0,
            p: 0.0,
        }];
        let body = |vx, m: f64| Body {
            vx,
            vy: 0.0,
            inv_mass: 1.0 / m,
            pad: 0.0,
        };
        let mut b = [body(1.0, m1), body(-1.0, m2)];
        let s = solve(&mut rows, &mut b, 1.0, 1e-12, 10);
        assert!(s.converged);
        assert!((rows[0].p - mu * 3.0).abs() < 1e-15);
        assert!((b[1].vx - b[0].vx - 1.0).abs() < 1e-15);
        assert!(
            (m1 * b[0].vx + m2 * b[1].vx - (1.0 - 3.0)).abs() < 1e-15,
            "momentum"
        );
    }
}
