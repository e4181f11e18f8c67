//! A sink that keeps the per-step observables the error study and the stability suite compare,
//! with the definitions of docs/observables.md (so that they mean what `grainflow analyze`
//! reports): p^s = (Σ^s_xx + Σ^s_yy)/2 and s^s = Σ^s_xy (Eq. 3, the simulator's online values,
//! which the analysis reproduces bit for bit), p^bc (Eq. 4), δv² = (1/N) Σ |v − γ̇(y − L_y/2) x̂|²
//! (number mean, both components) and ω = 2 N_new / (N Δt) with N_new the pairs active at a
//! step and not at the previous one.

use grainflow_analysis::stats::{Blocked, blocking};
use grainflow_sim::{ResolvedScene, StepView};

/// Names of the compared observables, in [`Probe::series`] order.
pub const OBSERVABLES: [&str; 5] = ["p_s", "s_s", "p_bc", "dv2", "omega"];

/// Collects the series from step `from` on, and the solver statistics of every step.
pub struct Probe {
    from: u64,
    n: f64,
    ly: f64,
    shear_rate: f64,
    dt: f64,
    prev: Vec<(u32, u32)>,
    cur: Vec<(u32, u32)>,
    have_prev: bool,
    /// p^s, s^s, p^bc, δv², ω per measured step.
    pub series: [Vec<f64>; 5],
    /// Steps seen (all, warm-up included).
    pub steps: u64,
    /// Steps measured (from `from` on).
    pub measured: u64,
    /// Sweeps over the measured steps.
    pub sweeps: u64,
    /// Steps whose solver did not converge (all steps).
    pub unconverged: u64,
    /// Largest end-of-step overlap, in σ (all steps).
    pub max_overlap: f64,
    /// Whether any recorded number was not finite.
    pub non_finite: bool,
}

impl Probe {
    /// A probe for `scene` measuring from step index `from` (≥ 1) on.
    pub fn new(scene: &ResolvedScene, from: u64) -> Probe {
        Probe {
            from,
            n: scene.grain_count() as f64,
            ly: scene.box_y,
            shear_rate: scene.shear_rate,
            dt: scene.dt,
            prev: Vec::new(),
            cur: Vec::new(),
            have_prev: false,
            series: Default::default(),
            steps: 0,
            measured: 0,
            sweeps: 0,
            unconverged: 0,
            max_overlap: 0.0,
            non_finite: false,
        }
    }

    /// Takes one step.
    pub fn observe(&mut self, s: &StepView<'_>) {
        self.steps += 1;
        let st = s.solver;
        if !st.converged {
            self.unconverged += 1;
        }
        self.max_overlap = self.max_overlap.max(st.max_overlap);
        let c = &s.contacts;
        self.cur.clear();
        self.cur
            .extend(c.i.iter().copied().zip(c.j.iter().copied()));
        let new = count_new(&self.prev, &self.cur);
        let measuring = s.step >= self.from && self.have_prev;
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.have_prev = true;
        let g = &s.grains;
        let d = s.diagnostics;
        let finite =
            g.x.iter()
                .chain(g.y)
                .chain(g.vx)
                .chain(g.vy)
                .chain(c.impulse)
                .all(|v| v.is_finite())
                && [
                    d.static_xx,
                    d.static_xy,
                    d.static_yy,
                    d.collisional_xx,
                    d.collisional_yy,
                ]
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            self.non_finite = true;
        }
        if !measuring {
            return;
        }
        self.measured += 1;
        self.sweeps += u64::from(st.sweeps);
        let h = 0.5 * self.ly;
        let mut sum = 0.0;
        for k in 0..g.x.len() {
            let ux = g.vx[k] - self.shear_rate * (g.y[k] - h);
            sum += ux * ux + g.vy[k] * g.vy[k];
        }
        let values = [
            0.5 * (d.static_xx + d.static_yy),
            d.static_xy,
            0.5 * (d.collisional_xx + d.collisional_yy),
            sum / self.n,
            2.0 * new as f64 / (self.n * self.dt),
        ];
        for (col, v) in self.series.iter_mut().zip(values) {
            col.push(v);
        }
    }

    /// Steady-state mean and blocking error of each observable (None without measured steps).
    pub fn means(&self) -> Vec<Option<Blocked>> {
        self.series.iter().map(|x| blocking(x)).collect()
    }
}

/// Pairs of `cur` not in `prev` (both sorted by (i, j)).
fn count_new(prev: &[(u32, u32)], cur: &[(u32, u32)]) -> usize {
    let (mut a, mut new) = (0, 0);
    for p in cur {
        while a < prev.len() && prev[a] < *p {
            a += 1;
        }
        if a >= prev.len() || prev[a] != *p {
            new += 1;
        }
    }
    new
}

#[cfg(test)]
mod tests {
    use super::count_new;

    #[test]
    fn new_pairs_are_those_absent_before() {
        let prev = [(0, 1), (0, 3), (2, 5)];
        let cur = [(0, 1), (0, 2), (2, 5), (3, 4)];
        assert_eq!(count_new(&prev, &cur), 2);
        assert_eq!(count_new(&[], &cur), 4);
        assert_eq!(count_new(&cur, &[]), 0);
    }
}
