//! The Contact Dynamics engine: Moreau–Jean time stepping (θ = ½) of rigid frictionless disks
//! with a non-linear Gauss–Seidel solver for the normal impulses (Newton restitution per
//! contact) in a Lees–Edwards box.
//!
//! One step n → n+1 (Δt, δ(t) = (γ̇ L_y t) mod L_x; with fixed stepping t_n = n Δt computed
//! from n, with adaptive stepping Δt = min(dt, max_approach / v_max) from the state and
//! t_{n+1} = t_n + Δt accumulated):
//! 1. mid-step configuration q_m = q_n + Δt/2 · v_n (not wrapped), offset δ_m = δ(t_n + Δt/2);
//! 2. contact detection on q_m: every pair with gap g_m = |r_j' − r_i| − (D_i + D_j)/2 ≤ 0
//!    enters the system (overlap activation), or every pair with g_m ≤ a margin that covers
//!    any pair able to touch before the end of the step (predictive activation), sorted by
//!    (i, j);
//! 3. impact law per contact, u = (v_j' − v_i)·n̂, u⁻ from v_n: for g_m ≤ 0
//!    u⁺ + e·min(u⁻, 0) ≥ 0 ⊥ P ≥ 0 (a separating contact, u⁻ > 0, is only kept from
//!    approaching: target u⁺ ≥ 0); predictive pairs with g_m > 0: Newton u⁺ ≥ −e u⁻ if the free
//!    flight reaches contact (g_m + Δt/2 · u⁻ ≤ 0), otherwise the end-of-step gap condition
//!    u⁺ ≥ −g_m/(Δt/2) (no restitution in the step a neighbour pushes it into contact);
//! 4. NLGS sweeps P ← max(0, P + ω μ (b − u)) with b the target above, μ the reduced mass,
//!    warm-started from the previous step's impulses of the same pairs, until the "quad" norm
//!    r = sqrt(Σ ΔP²/μ / Σ P²/μ) < tolerance or `max_sweeps`;
//! 5. v_{n+1} = v_n + Σ impulses / m, q_{n+1} = q_m + Δt/2 · v_{n+1}, wrapped with δ(t_{n+1})
//!    (a grain crossing the top moves by −δ in x and −γ̇ L_y in v_x).
//!
//! The state between steps is exactly (n, t_n, x, y, v_x, v_y, impulses of the active
//! contacts), t_n being n·dt with fixed stepping: everything else is rebuilt from it, so a
//! recording is its own checkpoint.

use grainflow_format::kinematics::{self, ContactGeometry};

use crate::contact::ContactSet;
use crate::lees_edwards::{CellList, ClosePair, LeesEdwardsBox, PairVector};
use crate::neighbours::{NeighbourList, SearchInput};
use crate::packing::{self, PackingError};
use crate::parallel::{self, OrderScratch, Plan, Pool};
use crate::rng::Rng;
use crate::scene::{Activation, ResolvedScene, SceneError, Stepping};
use crate::sink::{ContactsView, Diagnostics, GrainsView, SolverStats, StepView};
use crate::solver::{self, Body, Colouring, Controller, RelaxationRule, Row};

/// Random stream of the initial positions.
const STREAM_POSITIONS: u64 = 1;
/// Random stream of the initial velocities.
const STREAM_VELOCITIES: u64 = 2;

/// Errors of the engine.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Invalid scene.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The initial configuration could not be generated.
    #[error(transparent)]
    Packing(#[from] PackingError),
    /// A state given to [`World::from_state`] is inconsistent with the scene.
    #[error("invalid state: {0}")]
    State(String),
    /// A non-finite number appeared (blow-up).
    #[error("step {step}: non-finite {what} (the time step is probably far too large)")]
    NonFinite {
        /// Step at which it was detected.
        step: u64,
        /// Which quantity.
        what: &'static str,
    },
}

/// The simulated system and its reusable buffers.
#[derive(Clone, Debug)]
pub struct World {
    bx: LeesEdwardsBox,
    diameter: Vec<f64>,
    inv_mass: Vec<f64>,
    mass: Vec<f64>,
    dmax: f64,
    restitution: f64,
    /// The scene's Δt (every step's with fixed stepping, the largest with adaptive stepping).
    dt: f64,
    stepping: Stepping,
    activation: Activation,
    /// End time of an adaptive run (its last step is shortened to end there).
    end_time: f64,
    tolerance: f64,
    max_sweeps: u32,
    relaxation: f64,
    relaxation_rule: RelaxationRule,
    step: u64,
    /// t_n: n·dt with fixed stepping (computed from the index), accumulated with adaptive.
    time: f64,
    /// Δt of the step that produced the current state (0 before the first step).
    last_dt: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    // Buffers.
    xm: Vec<f64>,
    ym: Vec<f64>,
    /// The contact search ([`crate::neighbours`]).
    neighbours: NeighbourList,
    /// The cell list of the grains' spatial order (large systems, [`crate::parallel`]).
    cells: CellList,
    /// The step's pairs within contact range, in (i, j) order.
    candidates: Vec<ClosePair>,
    system: ContactSet,
    colouring: Colouring,
    /// Phases of the parallel solve (systems of at least [`parallel::PARALLEL_MIN_ROWS`] rows).
    plan: Plan,
    /// Solver threads (changes no bit of the result, [`crate::parallel`]).
    threads: usize,
    /// Body index of each grain in a parallel solve (its rank in the cell list); empty when
    /// the last step solved sequentially (body index = grain).
    rank: Vec<u32>,
    /// Scratch of [`parallel::order_by_key`].
    order_scratch: OrderScratch,
    /// The solver threads' pool (not shared with clones).
    pool: Pool,
    /// Wall time spent in the sweeps since the world was made (benchmarks).
    solve_time: std::time::Duration,
    rows: Vec<Row>,
    bodies: Vec<Body>,
    /// Active contacts of the last step (recorded; warm start of the next step).
    active: ContactSet,
    stats: SolverStats,
    diagnostics: Diagnostics,
}

impl World {
    /// A fresh world: random overlap-free configuration, affine velocities plus thermal noise.
    pub fn new(scene: &ResolvedScene) -> Result<World, SimError> {
        let mut rng = Rng::new(scene.seed, STREAM_POSITIONS);
        let class = scene.distribution.exchange_classes(&scene.diameter);
        let (x, y) = packing::random_configuration(
            &scene.diameter,
            &class,
            scene.box_x,
            scene.box_y,
            scene.packing_fraction,
            scene.distribution.generator_limit(),
            scene.placement,
            &mut rng,
        )?;
        let (vx, vy) = initial_velocities(scene, &y);
        World::from_state(scene, 0, 0.0, x, y, vx, vy, &[])
    }

    /// A world in a given state after step `step` at time `time`: positions, velocities and
    /// the impulses of the contacts active in that step (warm start), keyed by pair (i, j).
    ///
    /// `time` is the recorded step's `time`. With fixed stepping it must be n·dt bit for bit
    /// (it is computed from the index anyway); with adaptive stepping it is part of the state,
    /// since t_n = Σ Δt_k depends on the history.
    #[allow(clippy::too_many_arguments)] // the state between steps, field by field
    pub fn from_state(
        scene: &ResolvedScene,
        step: u64,
        time: f64,
        x: Vec<f64>,
        y: Vec<f64>,
        vx: Vec<f64>,
        vy: Vec<f64>,
        warm_start: &[(u32, u32, f64)],
    ) -> Result<World, SimError> {
        let n = scene.grain_count();
        if [x.len(), y.len(), vx.len(), vy.len()]
            .iter()
            .any(|&l| l != n)
        {
            return Err(SimError::State(format!(
                "state arrays must have {n} entries (one per grain)"
            )));
        }
        if x.iter()
            .chain(&y)
            .chain(&vx)
            .chain(&vy)
            .any(|v| !v.is_finite())
        {
            return Err(SimError::State("non-finite position or velocity".into()));
        }
        if x.iter().any(|&v| !(0.0..scene.box_x).contains(&v))
            || y.iter().any(|&v| !(0.0..scene.box_y).contains(&v))
        {
            return Err(SimError::State(
                "positions must lie in the primary cell [0, Lx) × [0, Ly)".into(),
            ));
        }
        match scene.stepping {
            Stepping::Fixed => {
                let t = step as f64 * scene.dt;
                if time.to_bits() != t.to_bits() {
                    return Err(SimError::State(format!(
                        "time {time} of step {step} is not step · dt = {t} (fixed stepping)"
                    )));
                }
            }
            Stepping::Adaptive { .. } => {
                if !(time.is_finite() && time >= 0.0) {
                    return Err(SimError::State(format!(
                        "time {time} must be finite and ≥ 0"
                    )));
                }
            }
        }
        let mut active = ContactSet::default();
        let mut ws: Vec<(u32, u32, f64)> = warm_start.to_vec();
        ws.sort_by_key(|a| (a.0, a.1));
        for w in ws.windows(2) {
            if (w[0].0, w[0].1) == (w[1].0, w[1].1) {
                return Err(SimError::State(format!(
                    "warm start lists pair ({}, {}) twice",
                    w[0].0, w[0].1
                )));
            }
        }
        for &(i, j, p) in &ws {
            if i >= j || j as usize >= n || !(p.is_finite() && p >= 0.0) {
                return Err(SimError::State(format!(
                    "bad warm-start entry ({i}, {j}, {p})"
                )));
            }
            active.i.push(i);
            active.j.push(j);
            active.impulse.push(p);
        }
        let bx = LeesEdwardsBox {
            lx: scene.box_x,
            ly: scene.box_y,
            shear_rate: scene.shear_rate,
        };
        let mut w = World {
            bx,
            diameter: scene.diameter.clone(),
            inv_mass: scene.mass.iter().map(|m| 1.0 / m).collect(),
            mass: scene.mass.clone(),
            dmax: scene.max_diameter(),
            restitution: scene.restitution,
            dt: scene.dt,
            stepping: scene.stepping,
            activation: scene.solver.activation,
            end_time: scene.end_time,
            tolerance: scene.solver.tolerance,
            max_sweeps: scene.solver.max_sweeps,
            relaxation: scene.solver.relaxation,
            relaxation_rule: scene.solver.relaxation_rule,
            step,
            time,
            last_dt: 0.0,
            x,
            y,
            vx,
            vy,
            xm: vec![0.0; n],
            ym: vec![0.0; n],
            neighbours: NeighbourList::default(),
            order_scratch: OrderScratch::default(),
            cells: CellList::default(),
            candidates: Vec::new(),
            system: ContactSet::default(),
            colouring: Colouring::default(),
            plan: Plan::default(),
            threads: parallel::threads(),
            rank: Vec::new(),
            pool: Pool::default(),
            solve_time: std::time::Duration::ZERO,
            rows: Vec::new(),
            bodies: Vec::new(),
            active,
            stats: SolverStats {
                converged: true,
                ..SolverStats::default()
            },
            diagnostics: Diagnostics::default(),
        };
        w.diagnostics.kinetic_energy = w.fluctuating_kinetic_energy();
        Ok(w)
    }

    /// Index of the last completed step (0 = initial state).
    pub fn step_index(&self) -> u64 {
        self.step
    }
    /// Time t_n of the current state (n·Δt with fixed stepping).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Δt of the step that produced the current state (0 before the first step).
    pub fn last_dt(&self) -> f64 {
        self.last_dt
    }
    /// Whether the run of the scene this world was made from is complete: step
    /// `total_steps` reached (fixed stepping) or the end time (adaptive).
    pub fn finished(&self, total_steps: u64) -> bool {
        match self.stepping {
            Stepping::Fixed => self.step >= total_steps,
            Stepping::Adaptive { .. } => self.time >= self.end_time,
        }
    }
    /// The box.
    pub fn lees_edwards_box(&self) -> LeesEdwardsBox {
        self.bx
    }
    /// The scene's time step Δt (the largest step with adaptive stepping).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Masses.
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }
    /// Diameters.
    pub fn diameter(&self) -> &[f64] {
        &self.diameter
    }
    /// Statistics of the last step.
    pub fn solver_stats(&self) -> SolverStats {
        self.stats
    }
    /// Diagnostics of the last step.
    pub fn diagnostics(&self) -> Diagnostics {
        self.diagnostics
    }
    /// Warm-start impulses the next step will use, (i, j, P) sorted by (i, j).
    pub fn warm_start(&self) -> Vec<(u32, u32, f64)> {
        (0..self.active.len())
            .map(|k| (self.active.i[k], self.active.j[k], self.active.impulse[k]))
            .collect()
    }

    /// The last step's solver rows in the order the sweeps visited them (colour order), with
    /// their final impulses (benchmarks of the contact update; see [`crate::solver`]).
    pub fn solver_rows(&self) -> &[Row] {
        &self.rows
    }

    /// The phases of the last step's parallel solve; `None` if the last step's system was below
    /// [`parallel::PARALLEL_MIN_ROWS`] rows (solved sequentially).
    pub fn solver_plan(&self) -> Option<&Plan> {
        (self.rows.len() >= parallel::PARALLEL_MIN_ROWS).then_some(&self.plan)
    }

    /// The last step's solver bodies (velocities as the sweeps left them, before the
    /// end-of-step wrap shifts the velocity of a grain crossing the sheared boundary), index =
    /// grain, or the grain's spatial rank when the step solved in parallel
    /// ([`solver_plan`](Self::solver_plan) is `Some`; the rows index the same way); stale when
    /// the last step had no solver rows (benchmarks of the solver).
    pub fn solver_bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Overrides the solver settings (tests and benchmarks): a fixed ω = `relaxation`.
    pub fn set_solver(&mut self, tolerance: f64, max_sweeps: u32, relaxation: f64) {
        self.tolerance = tolerance;
        self.max_sweeps = max_sweeps;
        self.relaxation = relaxation;
        self.relaxation_rule = RelaxationRule::Fixed;
    }

    /// Overrides the relaxation rule (tests and benchmarks; [`set_solver`](Self::set_solver)
    /// sets the fixed rule).
    pub fn set_relaxation_rule(&mut self, rule: RelaxationRule) {
        self.relaxation_rule = rule;
    }

    /// Sets the solver threads (at least 1; new worlds take [`parallel::threads`]). The result
    /// is the same bits whatever the count ([`crate::parallel`]).
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Solver threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Searches from scratch of the contact search since this world was made (the steps
    /// between them reuse its Verlet list, [`crate::neighbours`]).
    pub fn search_builds(&self) -> u64 {
        self.neighbours.builds()
    }

    /// Wall time spent in the sweeps (the solve of step 4) since this world was made or
    /// cloned (a clone carries the sum on): the part of a step the solver threads share
    /// (`grainflow bench parallel`).
    pub fn solve_time(&self) -> std::time::Duration {
        self.solve_time
    }

    /// The current state and the last step's contacts, as handed to sinks.
    pub fn view(&self) -> StepView<'_> {
        let a = &self.active;
        // Right after `from_state` with a warm start, only (i, j, P) are known; they are not a
        // step record, so report no contacts until a step has run.
        let k = if a.nx.len() == a.len() { a.len() } else { 0 };
        let t = self.time();
        StepView {
            step: self.step,
            time: t,
            dt: match self.stepping {
                Stepping::Fixed => 0.0,
                Stepping::Adaptive { .. } => self.last_dt,
            },
            strain: self.bx.shear_rate * t,
            lees_edwards_offset: self.bx.offset(t),
            grains: GrainsView {
                x: &self.x,
                y: &self.y,
                vx: &self.vx,
                vy: &self.vy,
            },
            contacts: ContactsView {
                i: &a.i[..k],
                j: &a.j[..k],
                nx: &a.nx[..k],
                ny: &a.ny[..k],
                gap: &a.gap[..k],
                impulse: &a.impulse[..k],
                normal_velocity_pre: &a.normal_velocity_pre[..k],
                image_x: &a.image_x[..k],
                image_y: &a.image_y[..k],
            },
            solver: self.stats,
            diagnostics: self.diagnostics,
        }
    }

    /// Fluctuating kinetic energy ½ Σ m |v − γ̇ (y − L_y/2) x̂|² of the current state.
    pub fn fluctuating_kinetic_energy(&self) -> f64 {
        let mut e = 0.0;
        for k in 0..self.x.len() {
            let ux = self.vx[k] - self.bx.affine_vx(self.y[k]);
            e += self.mass[k] * (ux * ux + self.vy[k] * self.vy[k]);
        }
        0.5 * e
    }

    /// Largest fluctuating speed max_k |v_k − γ̇ (y_k − L_y/2) x̂| of the current state.
    fn max_fluctuating_speed(&self) -> f64 {
        let mut m2 = 0.0f64;
        for k in 0..self.x.len() {
            let ux = self.vx[k] - self.bx.affine_vx(self.y[k]);
            m2 = m2.max(ux * ux + self.vy[k] * self.vy[k]);
        }
        m2.sqrt()
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<(), SimError> {
        let n = self.x.len();
        let step = self.step;
        let predictive = self.activation == Activation::Predictive;
        // Upper bound of the normal relative speed of any pair closer than dmax + margin:
        // two fluctuating speeds plus the affine shear across the pair (v_max of the adaptive
        // step, and the margin of predictive activation).
        let v_fluct = match (self.stepping, predictive) {
            (Stepping::Fixed, false) => 0.0,
            _ => self.max_fluctuating_speed(),
        };
        let g = self.bx.shear_rate;
        let (dt, t_mid, t_end) = match self.stepping {
            // Fixed: from the index, never accumulated (the bits of every older recording).
            Stepping::Fixed => {
                let (t_mid, t_end) = kinematics::fixed_step_times(step, self.dt);
                (self.dt, t_mid, t_end)
            }
            Stepping::Adaptive { max_approach } => {
                let v_max = 2.0 * v_fluct + g * self.dmax;
                let mut h = self.dt;
                if v_max * h > max_approach {
                    h = max_approach / v_max;
                }
                let t = self.time;
                let rest = self.end_time - t;
                // The last step ends exactly at the end time (not one rounding short of it).
                if rest > 0.0 && rest <= h {
                    (rest, t + 0.5 * rest, self.end_time)
                } else {
                    (h, t + 0.5 * h, t + h)
                }
            }
        };
        let half = 0.5 * dt;
        let delta_mid = self.bx.offset(t_mid);
        let delta_end = self.bx.offset(t_end);
        let u_image = self.bx.image_velocity();
        // Predictive activation: every pair whose free flight can reach contact by the end of
        // the step has g_m ≤ Δt/2 |u⁻| ≤ Δt/2 (2 v_fluct + γ̇ (D_max + m)), solved for the
        // margin m (Δt γ̇ ≤ 1, so the denominator is ≥ 1/2).
        let margin = if predictive {
            half * (2.0 * v_fluct + g * self.dmax) / (1.0 - half * g)
        } else {
            0.0
        };

        // 1. Mid-step configuration.
        for k in 0..n {
            self.xm[k] = kinematics::mid_step(self.x[k], half, self.vx[k]);
            self.ym[k] = kinematics::mid_step(self.y[k], half, self.vy[k]);
        }

        // 2. Contact detection at q_m: every pair within (D_i + D_j)/2 + margin, in (i, j)
        // order (from the state alone, not from the list's history: crate::neighbours).
        self.neighbours.close_pairs(
            &self.bx,
            &SearchInput {
                xm: &self.xm,
                ym: &self.ym,
                diameter: &self.diameter,
                dmax: self.dmax,
                vx: &self.vx,
                vy: &self.vy,
                y: &self.y,
                t_mid,
                delta_mid,
                margin,
            },
            &mut self.candidates,
        );

        // 3. Build the system, with warm start from the previous active contacts (sorted).
        let sys = &mut self.system;
        sys.clear();
        let prev = &self.active;
        let mut k_prev = 0;
        let e = self.restitution;
        for c in &self.candidates {
            let (i, j) = (c.i as usize, c.j as usize);
            // The recording's contact geometry (compact recordings derive it with the same
            // function from the recorded images).
            let PairVector {
                dx,
                dy,
                image_x,
                image_y,
            } = c.vector;
            let geometry = ContactGeometry::of(dx, dy, self.diameter[i], self.diameter[j]);
            let ContactGeometry { nx, ny, gap } = geometry;
            let svx = f64::from(image_y) * u_image;
            let u =
                geometry.normal_velocity((self.vx[i], self.vy[i]), (self.vx[j], self.vy[j]), svx);
            while k_prev < prev.len() && (prev.i[k_prev], prev.j[k_prev]) < (c.i, c.j) {
                k_prev += 1;
            }
            let warm = if k_prev < prev.len() && (prev.i[k_prev], prev.j[k_prev]) == (c.i, c.j) {
                prev.impulse[k_prev]
            } else {
                0.0
            };
            // Overlapping pairs (every pair of the overlap law): u⁺ ≥ −e min(u⁻, 0).
            // Predictive, g_m > 0: a pair whose free flight reaches contact within the step
            // collides, u⁺ ≥ −e u⁻ (the collision placed at the mid-step nearest to its
            // contact time, so the timing error averages out instead of being a delay of
            // Δt/2 on average); any other pair ("pushed") is only kept from overlapping at the
            // end of the step, g_m + Δt/2 · u⁺ ≥ 0, i.e. u⁺ ≥ −g_m / (Δt/2): an impulse only
            // if its neighbours push it into contact, without restitution in that step (its
            // restitution variants measured worse, docs/bench/stepping.md).
            let pushed = gap > 0.0 && gap + half * u > 0.0;
            let target = if gap <= 0.0 {
                -e * u.min(0.0)
            } else if !pushed {
                -e * u
            } else {
                -gap / half
            };
            sys.i.push(c.i);
            sys.j.push(c.j);
            sys.nx.push(nx);
            sys.ny.push(ny);
            sys.gap.push(gap);
            sys.impulse.push(warm);
            sys.normal_velocity_pre.push(u);
            sys.image_x.push(image_x);
            sys.image_y.push(image_y);
            sys.mu.push(1.0 / (self.inv_mass[i] + self.inv_mass[j]));
            sys.target.push(target);
            sys.svx.push(svx);
        }
        // Free velocity = v_n (no body forces); apply the warm-start impulses.
        for k in 0..sys.len() {
            let p = sys.impulse[k];
            if p != 0.0 {
                let (i, j) = (sys.i[k] as usize, sys.j[k] as usize);
                self.vx[i] -= p * sys.nx[k] * self.inv_mass[i];
                self.vy[i] -= p * sys.ny[k] * self.inv_mass[i];
                self.vx[j] += p * sys.nx[k] * self.inv_mass[j];
                self.vy[j] += p * sys.ny[k] * self.inv_mass[j];
            }
        }

        // 4. Non-linear Gauss–Seidel, rows in colour order (crate::solver).
        self.colouring.build(&sys.i, &sys.j, n);
        // Large systems solve in the grains' spatial order (crate::parallel): grain g is body
        // rank[g], the rank of g in the cell list, and each colour class is ordered by the
        // rank of its contacts' first grain, so that a thread's contiguous share of a class is
        // a band of the box and its bodies mostly stay in that thread's cache. A class is a
        // matching, so neither order changes an impulse or a velocity.
        let spatial = sys.len() >= parallel::PARALLEL_MIN_ROWS;
        self.rank.clear();
        if spatial {
            self.cells
                .build(&self.bx, &self.xm, &self.ym, delta_mid, self.dmax + margin);
            self.rank.resize(n, 0);
            match self.cells.spatial_order() {
                Some(order) => {
                    for (r, &g) in order.iter().enumerate() {
                        self.rank[g as usize] = r as u32;
                    }
                }
                None => self
                    .rank
                    .iter_mut()
                    .enumerate()
                    .for_each(|(g, r)| *r = g as u32),
            }
            let (rank, si) = (&self.rank, &sys.i);
            parallel::order_by_key(
                &mut self.colouring.order,
                &self.colouring.starts,
                |k| rank[si[k as usize] as usize],
                n,
                &mut self.order_scratch,
            );
        }
        let rank = &self.rank;
        let body_of = |g: u32| if spatial { rank[g as usize] } else { g };
        self.rows.clear();
        self.rows.extend(self.colouring.order.iter().map(|&k| {
            let k = k as usize;
            Row {
                i: body_of(sys.i[k]),
                j: body_of(sys.j[k]),
                nx: sys.nx[k],
                ny: sys.ny[k],
                mu: sys.mu[k],
                inv_mu: 1.0 / sys.mu[k],
                b: sys.target[k] - sys.svx[k] * sys.nx[k],
                p: sys.impulse[k],
            }
        }));
        let solver::SolveStats {
            sweeps,
            residual,
            converged,
        } = if self.rows.is_empty() {
            solver::SolveStats {
                sweeps: 0,
                residual: 0.0,
                converged: true,
            }
        } else {
            self.bodies.clear();
            self.bodies.resize(n, Body::default());
            for g in 0..n {
                self.bodies[body_of(g as u32) as usize] = Body {
                    vx: self.vx[g],
                    vy: self.vy[g],
                    inv_mass: self.inv_mass[g],
                    pad: 0.0,
                };
            }
            let ctl = match self.relaxation_rule {
                RelaxationRule::Fixed => {
                    Controller::fixed(self.relaxation, self.tolerance, self.max_sweeps)
                }
                RelaxationRule::Adaptive => Controller::adaptive(
                    self.tolerance,
                    self.max_sweeps,
                    solver::ADAPTIVE_DELAY,
                    true,
                ),
            };
            // Large systems: the phases of the parallel solve, whatever the thread count
            // (they fix how the residual is summed, so the bits).
            let started = std::time::Instant::now();
            let s = if spatial {
                self.plan.build(&self.colouring.starts);
                parallel::solve(
                    &self.plan,
                    &mut self.rows,
                    &mut self.bodies,
                    ctl,
                    self.threads,
                    &mut self.pool,
                )
            } else {
                solver::run(&mut self.rows, &mut self.bodies, ctl)
            }
            .stats();
            self.solve_time += started.elapsed();
            for g in 0..n {
                let b = self.bodies[body_of(g as u32) as usize];
                self.vx[g] = b.vx;
                self.vy[g] = b.vy;
            }
            s
        };
        for (r, &k) in self.rows.iter().zip(&self.colouring.order) {
            sys.impulse[k as usize] = r.p;
        }
        // 5. Positions, then end-of-step overlaps of the active contacts, then wrap.
        for k in 0..n {
            self.x[k] = kinematics::end_of_step(self.xm[k], half, self.vx[k]);
            self.y[k] = kinematics::end_of_step(self.ym[k], half, self.vy[k]);
        }
        let act = &mut self.active;
        act.clear();
        let area = self.bx.lx * self.bx.ly;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
        let (mut max_ov, mut sum_ov) = (0.0f64, 0.0);
        for k in 0..sys.len() {
            let p = sys.impulse[k];
            if p <= 0.0 {
                continue;
            }
            let (i, j) = (sys.i[k] as usize, sys.j[k] as usize);
            let (nx, ny) = (sys.nx[k], sys.ny[k]);
            let dsum = self.diameter[i] + self.diameter[j];
            // Σ^s A = ½ Σ (D_i + D_j) n̂ F, F = P n̂ / Δt.
            let fs = 0.5 * dsum * p / dt;
            sxx += fs * nx * nx;
            sxy += fs * nx * ny;
            syy += fs * ny * ny;
            // Σ^bc A = (1 + e)/(2Δt) Σ μ (D_i + D_j) n̂ n̂ (−u⁻).
            let fc = (1.0 + e) / (2.0 * dt) * sys.mu[k] * dsum * (-sys.normal_velocity_pre[k]);
            cxx += fc * nx * nx;
            cxy += fc * nx * ny;
            cyy += fc * ny * ny;
            let pe = self
                .bx
                .pair_vector(self.x[i], self.y[i], self.x[j], self.y[j], delta_end);
            let ov = (0.5 * dsum - (pe.dx * pe.dx + pe.dy * pe.dy).sqrt()).max(0.0);
            max_ov = max_ov.max(ov);
            sum_ov += ov;
            act.i.push(sys.i[k]);
            act.j.push(sys.j[k]);
            act.nx.push(nx);
            act.ny.push(ny);
            act.gap.push(sys.gap[k]);
            act.impulse.push(p);
            act.normal_velocity_pre.push(sys.normal_velocity_pre[k]);
            act.image_x.push(sys.image_x[k]);
            act.image_y.push(sys.image_y[k]);
        }
        for k in 0..n {
            let w = self.bx.wrap(&mut self.x[k], &mut self.y[k], delta_end);
            if w != 0 {
                self.vx[k] -= f64::from(w) * u_image;
            }
        }
        let n_act = act.len();
        self.stats = SolverStats {
            sweeps,
            residual,
            converged,
            candidates: sys.len() as u32,
            max_overlap: max_ov,
            mean_overlap: if n_act > 0 {
                sum_ov / n_act as f64
            } else {
                0.0
            },
        };
        self.step += 1;
        self.time = t_end;
        self.last_dt = dt;
        let ke = self.fluctuating_kinetic_energy();
        self.diagnostics = Diagnostics {
            static_xx: sxx / area,
            static_xy: sxy / area,
            static_yy: syy / area,
            collisional_xx: cxx / area,
            collisional_xy: cxy / area,
            collisional_yy: cyy / area,
            kinetic_energy: ke,
        };
        if !ke.is_finite() || !residual.is_finite() {
            return Err(SimError::NonFinite {
                step: self.step,
                what: "velocity or impulse",
            });
        }
        if !self.x.iter().sum::<f64>().is_finite() {
            return Err(SimError::NonFinite {
                step: self.step,
                what: "position",
            });
        }
        Ok(())
    }
}

/// Affine shear profile plus thermal noise of granular temperature T₀ = ⟨|δv|²⟩ (exactly, after
/// removing the mean fluctuation momentum: zero total momentum in the co-moving frame).
fn initial_velocities(scene: &ResolvedScene, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = y.len();
    let g = scene.shear_rate;
    let h = 0.5 * scene.box_y;
    let mut nx = vec![0.0; n];
    let mut ny = vec![0.0; n];
    let t0 = scene.initial_temperature;
    if t0 > 0.0 && n >= 2 {
        let mut rng = Rng::new(scene.seed, STREAM_VELOCITIES);
        for k in 0..n {
            nx[k] = rng.normal();
            ny[k] = rng.normal();
        }
        let m = &scene.mass;
        let mtot: f64 = m.iter().sum();
        let px: f64 = (0..n).map(|k| m[k] * nx[k]).sum::<f64>() / mtot;
        let py: f64 = (0..n).map(|k| m[k] * ny[k]).sum::<f64>() / mtot;
        let mut s2 = 0.0;
        for k in 0..n {
            nx[k] -= px;
            ny[k] -= py;
            s2 += nx[k] * nx[k] + ny[k] * ny[k];
        }
        let scale = (t0 * n as f64 / s2).sqrt();
        for k in 0..n {
            nx[k] *= scale;
            ny[k] *= scale;
        }
    }
    let vx = (0..n).map(|k| g * (y[k] - h) + nx[k]).collect();
    (vx, ny)
}
