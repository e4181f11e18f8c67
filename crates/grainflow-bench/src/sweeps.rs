//! `grainflow bench sweeps`: what each sweep of the normal-impulse solve buys, and which
//! variant of the sweep needs fewer of them for the same accuracy (issue 13, goal 3).
//!
//! `kernel` times one sweep; this study counts sweeps. For each scene a steady-state run is
//! stepped as usual, and at regularly spaced steps the engine's own solver problem of that step
//! is taken out: the rows in colour order with their warm-start impulses and the free
//! velocities with the warm start applied, exactly what `World::step` hands
//! [`grainflow_sim::solver::solve`] (a copy of the world stepped with zero sweeps leaves both
//! behind, as `solver_rows` and `solver_bodies`). Each method then solves that problem at a ladder of tolerances, and its solution is
//! compared with the same problem solved to a quad-norm residual of 10⁻¹². Per step:
//!
//! - **p error**: |p − p_ref| / p_ref, p = ½ tr Σ^s of the step's impulses (Eq. 3);
//! - **s error**: |s − s_ref| / p_ref, s = −Σ^s_xy (scaled by p, since a step's s can be near 0);
//! - **v error**: (Σ m |v − v_ref|²)^½ / (2 E_fluct)^½, the velocity error against the step's
//!   fluctuating velocity.
//!
//! The residual a method stops at is not comparable between methods (over-relaxation scales
//! every correction by ω), so methods are compared at **matched error**: the loosest tolerance
//! of the ladder at which all three mean errors are no larger than those of the engine's
//! default (Gauss–Seidel in colour order, ω = 1, tolerance 10⁻⁴), and the sweeps it needs
//! there. A method matching the default's per-step errors at fewer sweeps solves every step at
//! least as accurately for less work; whether the default's own accuracy is enough for the
//! observables of a whole run is the second stage's question (below). Every sweep of every
//! method is one pass over the rows with the same update, so sweeps are the cost.
//!
//! As a check of the extraction, the bench's Gauss–Seidel at 10⁻⁴ must reproduce the engine's
//! own step bit for bit (the report counts the steps where it does).
//!
//! A second stage runs what the engine offers (`solver.relaxation`, a fixed ω, and
//! `solver.relaxation_rule = "adaptive"`, the refined adaptive rule of the first stage with
//! delay 3) as a user would: whole runs simulated, recorded and analysed at ν = 0.8, e = 0 and
//! ν = 0.82, e = 0.5 (dense) and ν = 0.7, e = 0.9 (collisional), four seeds, with the default,
//! the default method at tolerance 10⁻⁶, ω = 1.6 and the adaptive rule each at the default
//! tolerance and at 5·10⁻⁴; it
//! reports the cost per unit strain and every goal observable of the accuracy study against
//! the default's, with errors.

use std::collections::BTreeMap;

use anyhow::{Result, bail};
use grainflow_analysis::combine::replica_mean;
use grainflow_sim::World;
use grainflow_sim::solver::{self, Body, Row, quad_norm, solve, sweep};
use serde::{Deserialize, Serialize};

use super::accuracy::{EXTRA, GOAL};
use super::recorded::{Val, deviation, deviation_cell, simulate_and_analyse};
use super::report::{self, Spec, Table, sig};
use super::{Ctx, parallel_map};

/// The tolerances each method is run at, loosest first.
const TOLERANCES: [f64; 10] = [1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6];
/// The engine's default tolerance (`solver.tolerance`), the accuracy to match.
const DEFAULT_TOLERANCE: f64 = 1e-4;
/// The reference solve: quad-norm residual and its sweep limit.
const REFERENCE_TOLERANCE: f64 = 1e-12;
const REFERENCE_MAX_SWEEPS: u32 = 400_000;
/// Sweep limit of every compared solve (far above what any converging method needs).
const MAX_SWEEPS: u32 = 100_000;

/// Order in which a method visits the rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
enum Order {
    /// The engine's colour order.
    Colour,
    /// Sorted by pair (i, j), the order before colouring.
    Pair,
}

/// One way of sweeping.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Method {
    name: String,
    /// Relaxation factor ω of the update P ← max(0, P + ω μ (b′ − u)).
    omega: f64,
    /// Forward then backward over the rows (symmetric Gauss–Seidel; two sweeps per pass).
    symmetric: bool,
    order: Order,
    /// Rows of isolated pairs (both grains in no other row) updated with ω = 1, which solves
    /// them exactly in one sweep; ω only on the rows of clusters. Folded into the rows as
    /// μ ← ω μ, the same arithmetic as the update's ω μ (b′ − u).
    isolated_exact: bool,
    /// Sweeps at ω = 1 before switching to ω (small clusters, which Gauss–Seidel solves in a
    /// few sweeps and over-relaxation overshoots, are done by then).
    delay: u32,
    /// After `delay` sweeps at ω = `omega` = 1, take ω from the observed convergence: ω = 2 / (1 + √(1 − ρ)), ρ the ratio of the last two residuals (Young's optimal
    /// SOR factor, ρ standing for the Gauss–Seidel spectral radius ρ_J²), at most 1.9.
    adaptive: bool,
    /// Adaptive only: every `delay` sweeps after the switch, re-estimate ρ_J² from the SOR
    /// rate λ (the ratio of the last two residuals) by (λ + ω − 1)² = λ ω² ρ_J² and raise ω to
    /// Young's value for it (never lower: an underestimate of ω only converges more slowly;
    /// Hageman and Young's adaptive SOR).
    refine: bool,
}

fn methods() -> Vec<Method> {
    let m = |name: String, omega, symmetric, order| Method {
        name,
        omega,
        symmetric,
        order,
        isolated_exact: false,
        delay: 0,
        adaptive: false,
        refine: false,
    };
    let mut v = vec![m(
        "Gauss–Seidel, colour order (engine)".into(),
        1.0,
        false,
        Order::Colour,
    )];
    for w in [1.2, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9] {
        v.push(m(format!("SOR ω = {w}"), w, false, Order::Colour));
    }
    for w in [1.5, 1.6, 1.7] {
        v.push(Method {
            isolated_exact: true,
            ..m(
                format!("SOR ω = {w}, isolated pairs ω = 1"),
                w,
                false,
                Order::Colour,
            )
        });
    }
    for (delay, w) in [(3, 1.5), (3, 1.6), (3, 1.7), (6, 1.7)] {
        v.push(Method {
            delay,
            ..m(
                format!("ω = 1 for {delay} sweeps, then SOR ω = {w}"),
                w,
                false,
                Order::Colour,
            )
        });
    }
    for delay in [3, 5, 8] {
        v.push(Method {
            delay,
            adaptive: true,
            ..m(
                format!(
                    "adaptive: ω = 1 for {delay} sweeps, then Young's ω from their convergence"
                ),
                1.0,
                false,
                Order::Colour,
            )
        });
    }
    for delay in [3, 5] {
        v.push(Method {
            delay,
            adaptive: true,
            refine: true,
            ..m(
                format!(
                    "adaptive, refined: as above, ω raised every {delay} sweeps from the SOR rate"
                ),
                1.0,
                false,
                Order::Colour,
            )
        });
    }
    for w in [1.0, 1.3, 1.5] {
        v.push(m(format!("symmetric SOR ω = {w}"), w, true, Order::Colour));
    }
    v.push(m(
        "Gauss–Seidel, (i, j) order".into(),
        1.0,
        false,
        Order::Pair,
    ));
    v
}

/// Mean outcome of one method at one tolerance over the sampled steps.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Level {
    tolerance: f64,
    sweeps: f64,
    /// Steps that hit the sweep limit.
    unconverged: u32,
    err_p: f64,
    err_s: f64,
    err_v: f64,
    /// Steps at which an adaptive method switched to its ω, and the mean of that ω (0 if
    /// none).
    switched: u32,
    omega_mean: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct MethodResult {
    method: Method,
    levels: Vec<Level>,
}

/// One scene of the study.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct SceneResult {
    n: usize,
    nu: f64,
    e: f64,
    dt: f64,
    warmup_strain: f64,
    samples: usize,
    /// Mean number of solver rows (candidate contacts) per sampled step.
    rows: f64,
    /// Sampled steps where the bench's Gauss–Seidel at 10⁻⁴ equals the engine's step bit for bit.
    engine_bitwise: usize,
    reference_sweeps: f64,
    reference_max_residual: f64,
    methods: Vec<MethodResult>,
}

/// One run of the second stage: a whole simulation with one solver setting, recorded and
/// analysed as a user's run is.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct LongRun {
    n: usize,
    nu: f64,
    e: f64,
    dt: f64,
    seed: u64,
    variant: String,
    relaxation: f64,
    /// `solver.relaxation_rule` (absent in data of runs before the rule existed: fixed).
    #[serde(default)]
    relaxation_rule: Option<String>,
    tolerance: f64,
    warmup_strain: f64,
    strain: f64,
    /// Wall seconds of the measured strain (simulation + recording).
    seconds: f64,
    sweeps_per_step: f64,
    values: BTreeMap<String, Val>,
    failure: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Study {
    /// The report's header (command, machine, date, load) as of the run, kept for
    /// `--from-data`.
    header: String,
    scenes: Vec<SceneResult>,
    long: Vec<LongRun>,
}

/// The observables the second stage compares (summary names, labels): the accuracy study's
/// goal observables and p^kt/p^bc.
fn observables() -> Vec<(&'static str, &'static str)> {
    GOAL.iter().chain(&EXTRA[..1]).copied().collect()
}

/// The solver settings of the second stage: (label, ω, tolerance, relaxation rule); the first
/// is Gauss–Seidel, the baseline (the default until 2026-12-21), the second a tighter solve of
/// the same method (how far the baseline itself is from the converged dynamics). ω is the
/// fixed rule's (unset with the adaptive rule).
const VARIANTS: [(&str, f64, f64, Option<&str>); 6] = [
    (
        "Gauss–Seidel, tolerance 10⁻⁴ (the default until 2026-12-21)",
        1.0,
        1e-4,
        None,
    ),
    ("Gauss–Seidel, tolerance 10⁻⁶ (tight)", 1.0, 1e-6, None),
    ("SOR ω = 1.6, tolerance 10⁻⁴", 1.6, 1e-4, None),
    ("SOR ω = 1.6, tolerance 5·10⁻⁴", 1.6, 5e-4, None),
    (
        "adaptive rule (`relaxation_rule = \"adaptive\"`, the default), tolerance 10⁻⁴",
        1.0,
        1e-4,
        Some("adaptive"),
    ),
    (
        "adaptive rule, tolerance 5·10⁻⁴",
        1.0,
        5e-4,
        Some("adaptive"),
    ),
];

/// The second stage: whole runs at ν = 0.8, e = 0 and ν = 0.82, e = 0.5 (dense) and ν = 0.7,
/// e = 0.9 (collisional), every variant for every seed, one after the other (so that the
/// machine's drift touches all variants alike).
fn long_runs(quick: bool) -> Result<Vec<LongRun>> {
    let n = if quick { 300 } else { 1000 };
    let scenes: &[(f64, f64)] = if quick {
        &[(0.8, 0.0)]
    } else {
        &[(0.8, 0.0), (0.82, 0.5), (0.7, 0.9)]
    };
    let seeds: &[u64] = if quick { &[1] } else { &[1, 2, 3, 4] };
    let (warmup, strain) = if quick { (0.3, 0.5) } else { (2.0, 8.0) };
    let names: Vec<&str> = observables().iter().map(|o| o.0).collect();
    let mut out = Vec::new();
    for &seed in seeds {
        for &(nu, e) in scenes {
            for (variant, w, tol, rule) in VARIANTS {
                let mut spec = Spec::sheared(n, nu, e, 1e-3, warmup + strain);
                spec.seed = seed;
                spec.tolerance = tol;
                spec.relaxation = rule.is_none().then_some(w);
                spec.relaxation_rule = rule;
                let m = simulate_and_analyse(&spec, warmup, &names)?;
                errln!(
                    "sweeps, whole runs: ν {nu} e {e} seed {seed} {variant}: {:.2} s/strain, {:.1} sweeps/step{}",
                    m.seconds / strain,
                    m.sweeps_per_step(),
                    report::failure_note(m.failure.as_deref())
                );
                out.push(LongRun {
                    n,
                    nu,
                    e,
                    dt: spec.dt,
                    seed,
                    variant: variant.to_owned(),
                    relaxation: w,
                    relaxation_rule: rule.map(str::to_owned),
                    tolerance: tol,
                    warmup_strain: warmup,
                    strain,
                    seconds: m.seconds,
                    sweeps_per_step: m.sweeps_per_step(),
                    values: m.values,
                    failure: m.failure,
                });
            }
        }
    }
    Ok(out)
}

/// The seed mean of `name` over `runs` by the replica rule of the point tables
/// ([`replica_mean`]: the larger of the seeds' spread and their own errors); undefined if any
/// run lacks the value.
fn seed_mean(runs: &[&LongRun], name: &str) -> Val {
    let vals: Option<Vec<(f64, Option<f64>)>> = runs
        .iter()
        .map(|r| {
            let v = r.values.get(name)?;
            Some((v.value?, v.error))
        })
        .collect();
    let (value, error) = vals.map_or((None, None), |v| replica_mean(&v));
    Val { value, error }
}

fn render_long(long: &[LongRun]) -> String {
    let mut md = String::from(
        "\n## Whole runs: cost and observables\n\nEach scene simulated, recorded and \
         analysed as a user's run (`simulate_and_analyse`, N and strain below, Δt·γ̇ = 10⁻³) with \
         each solver setting, for each seed; the variants of one seed ran one after the \
         other. Cost: wall seconds per unit strain of simulation + recording, summed over the \
         seeds, and its ratio to the first row's (Gauss–Seidel). Observables: the seed mean of each against the \
         first row's, relative difference ± its statistical uncertainty (blocking errors of both, \
         combined); in parentheses when within twice that (not resolved).\n\n",
    );
    let mut head = vec!["scene", "solver", "s / strain", "× faster", "sweeps / step"];
    let obs = observables();
    head.extend(obs.iter().map(|o| o.1));
    let mut t = Table::new(&head);
    let mut scenes: Vec<(f64, f64)> = Vec::new();
    for r in long {
        if !scenes.contains(&(r.nu, r.e)) {
            scenes.push((r.nu, r.e));
        }
    }
    for (nu, e) in scenes {
        let of = |variant: &str| -> Vec<&LongRun> {
            long.iter()
                .filter(|r| r.nu == nu && r.e == e && r.variant == variant)
                .collect()
        };
        let base = of(VARIANTS[0].0);
        let secs = |runs: &[&LongRun]| runs.iter().map(|r| r.seconds / r.strain).sum::<f64>();
        for (variant, _, _, _) in VARIANTS {
            let runs = of(variant);
            if runs.is_empty() {
                continue;
            }
            let mut row = vec![
                format!(
                    "ν {nu}, e {e} (N {}, {} + {} strain, {} seed(s))",
                    runs[0].n,
                    runs[0].warmup_strain,
                    runs[0].strain,
                    runs.len()
                ),
                variant.to_owned(),
                sig(secs(&runs) / runs.len() as f64, 3),
                sig(secs(&base) / secs(&runs), 3),
                sig(
                    runs.iter().map(|r| r.sweeps_per_step).sum::<f64>() / runs.len() as f64,
                    3,
                ),
            ];
            for &(name, _) in &obs {
                let v = seed_mean(&runs, name);
                row.push(if variant == VARIANTS[0].0 {
                    v.value.map_or("—".into(), |x| {
                        format!("{} ± {}", sig(x, 3), sig(v.error.unwrap_or(f64::NAN), 2))
                    })
                } else {
                    deviation_cell(deviation(v, seed_mean(&base, name)))
                });
            }
            t.row(row);
        }
    }
    md.push_str(&t.markdown());
    md.push_str(
        "\nThe first row (Gauss–Seidel, the baseline) gives the values (seed mean ± error); the others their relative \
         difference from it.\n",
    );
    md
}

/// One step's solver problem.
struct Problem {
    rows: Vec<Row>,
    bodies: Vec<Body>,
}

/// What the errors are measured on: the step's static stress and final velocities.
struct Outcome {
    p: f64,
    s: f64,
    v: Vec<(f64, f64)>,
}

fn outcome(rows: &[Row], bodies: &[Body], diameter: &[f64]) -> Outcome {
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for r in rows {
        let f = 0.5 * (diameter[r.i as usize] + diameter[r.j as usize]) * r.p;
        sxx += f * r.nx * r.nx;
        sxy += f * r.nx * r.ny;
        syy += f * r.ny * r.ny;
    }
    Outcome {
        p: 0.5 * (sxx + syy),
        s: -sxy,
        v: bodies.iter().map(|b| (b.vx, b.vy)).collect(),
    }
}

/// The engine's [`sweep`] visiting the rows backwards (the rows reversed around it: this
/// study counts sweeps, it does not time them).
fn sweep_backward(rows: &mut [Row], bodies: &mut [Body], omega: f64) -> (f64, f64) {
    rows.reverse();
    let sums = sweep(rows, bodies, omega);
    rows.reverse();
    sums
}

/// A method's solution of one step's problem.
struct Solved {
    sweeps: u32,
    converged: bool,
    /// The ω an adaptive method switched to (None: it converged before switching, or the
    /// method is not adaptive).
    omega: Option<f64>,
    rows: Vec<Row>,
    bodies: Vec<Body>,
}

/// The engine's adaptive SOR ([`solver::solve_adaptive`]) with the study's `delay` and
/// `refine`: (sweeps, converged, last ω if it switched from ω = 1).
fn solve_adaptive(
    rows: &mut [Row],
    bodies: &mut [Body],
    delay: u32,
    refine: bool,
    tolerance: f64,
) -> (u32, bool, Option<f64>) {
    let (s, omega) = solver::solve_adaptive(rows, bodies, tolerance, MAX_SWEEPS, delay, refine);
    let switched = s.sweeps > delay || (s.sweeps == delay && !s.converged);
    (s.sweeps, s.converged, switched.then_some(omega))
}

/// Solves `pb` with `m` to `tolerance`.
fn solve_with(m: &Method, pb: &Problem, tolerance: f64) -> Solved {
    let (mut rows, mut bodies) = (pb.rows.clone(), pb.bodies.clone());
    if m.order == Order::Pair {
        rows.sort_by_key(|r| (r.i, r.j));
    }
    let (sweeps, converged, omega) = if m.adaptive {
        solve_adaptive(&mut rows, &mut bodies, m.delay, m.refine, tolerance)
    } else if m.isolated_exact {
        let mut degree = vec![0u32; bodies.len()];
        for r in &rows {
            degree[r.i as usize] += 1;
            degree[r.j as usize] += 1;
        }
        for r in &mut rows {
            if degree[r.i as usize] > 1 || degree[r.j as usize] > 1 {
                r.mu *= m.omega;
            }
        }
        let s = solve(&mut rows, &mut bodies, 1.0, tolerance, MAX_SWEEPS);
        (s.sweeps, s.converged, None)
    } else if m.delay > 0 {
        let first = solve(&mut rows, &mut bodies, 1.0, tolerance, m.delay);
        if first.converged {
            (first.sweeps, true, None)
        } else {
            let s = solve(
                &mut rows,
                &mut bodies,
                m.omega,
                tolerance,
                MAX_SWEEPS - m.delay,
            );
            (first.sweeps + s.sweeps, s.converged, None)
        }
    } else if !m.symmetric {
        let s = solve(&mut rows, &mut bodies, m.omega, tolerance, MAX_SWEEPS);
        (s.sweeps, s.converged, None)
    } else if rows.is_empty() {
        (0, true, None)
    } else {
        let mut sweeps = 0;
        let mut converged = false;
        while sweeps < MAX_SWEEPS {
            let (n1, _) = sweep(&mut rows, &mut bodies, m.omega);
            let (n2, d2) = sweep_backward(&mut rows, &mut bodies, m.omega);
            sweeps += 2;
            if quad_norm((n1 + n2, d2)) < tolerance {
                converged = true;
                break;
            }
        }
        (sweeps, converged, None)
    };
    Solved {
        sweeps,
        converged,
        omega,
        rows,
        bodies,
    }
}

/// The study of one scene.
fn study_scene(spec: &Spec, warmup: f64, window: f64, samples: usize) -> Result<SceneResult> {
    // The trajectory sampled is Gauss–Seidel's (the fixed rule, ω = 1, named in the scene as
    // `bench accuracy` names it): the methods are compared on its problems, and its own solve
    // must reproduce the engine's impulses bit for bit (checked below). The engine's default
    // is the adaptive rule since 2026-12-21.
    let scene = Spec {
        relaxation_rule: Some("fixed"),
        ..spec.clone()
    }
    .resolve()?;
    let mut world = World::new(&scene)?;
    let warm_steps = (warmup / spec.dt).round() as u64;
    for _ in 0..warm_steps {
        world.step()?;
    }
    let every = ((window / spec.dt).round() as u64 / samples as u64).max(1);
    let diameter = world.diameter().to_vec();
    let mass = world.mass().to_vec();
    let ms = methods();
    let mut acc: Vec<Vec<Level>> = ms
        .iter()
        .map(|_| {
            TOLERANCES
                .iter()
                .map(|&tolerance| Level {
                    tolerance,
                    ..Level::default()
                })
                .collect()
        })
        .collect();
    let (mut rows_sum, mut bitwise, mut ref_sweeps, mut ref_res) = (0.0, 0, 0.0, 0.0f64);
    for _ in 0..samples {
        for _ in 1..every {
            world.step()?;
        }
        // The problem: a copy stepped with zero sweeps keeps the rows' warm-start impulses and
        // the bodies' free velocities (the solver's input, copied back unchanged).
        let mut probe = world.clone();
        probe.set_solver(DEFAULT_TOLERANCE, 0, 1.0);
        probe.step()?;
        let pb = Problem {
            rows: probe.solver_rows().to_vec(),
            bodies: if probe.solver_rows().is_empty() {
                Vec::new()
            } else {
                probe.solver_bodies().to_vec()
            },
        };
        drop(probe);
        // The engine's own step of the same state (the run continues from it).
        world.step()?;
        let e_fluct = world.diagnostics().kinetic_energy;
        rows_sum += pb.rows.len() as f64;
        let mine = solve_with(&ms[0], &pb, DEFAULT_TOLERANCE).rows;
        if mine.len() == world.solver_rows().len()
            && mine
                .iter()
                .zip(world.solver_rows())
                .all(|(a, b)| a.p.to_bits() == b.p.to_bits())
        {
            bitwise += 1;
        }
        let (mut rr, mut rb) = (pb.rows.clone(), pb.bodies.clone());
        let rs = solve(
            &mut rr,
            &mut rb,
            1.0,
            REFERENCE_TOLERANCE,
            REFERENCE_MAX_SWEEPS,
        );
        ref_sweeps += f64::from(rs.sweeps);
        ref_res = ref_res.max(rs.residual);
        let reference = outcome(&rr, &rb, &diameter);
        for (m, levels) in ms.iter().zip(acc.iter_mut()) {
            for level in levels {
                let Solved {
                    sweeps,
                    converged,
                    omega,
                    rows,
                    bodies,
                } = solve_with(m, &pb, level.tolerance);
                if let Some(w) = omega {
                    level.switched += 1;
                    level.omega_mean += w;
                }
                let o = outcome(&rows, &bodies, &diameter);
                let dv2: f64 =
                    o.v.iter()
                        .zip(&reference.v)
                        .zip(&mass)
                        .map(|((a, b), m)| m * ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)))
                        .sum();
                level.sweeps += f64::from(sweeps);
                level.unconverged += u32::from(!converged);
                if reference.p > 0.0 {
                    level.err_p += (o.p - reference.p).abs() / reference.p;
                    level.err_s += (o.s - reference.s).abs() / reference.p;
                }
                if e_fluct > 0.0 {
                    level.err_v += (dv2 / (2.0 * e_fluct)).sqrt();
                }
            }
        }
    }
    let k = samples as f64;
    let methods = ms
        .into_iter()
        .zip(acc)
        .map(|(method, levels)| MethodResult {
            method,
            levels: levels
                .into_iter()
                .map(|l| Level {
                    sweeps: l.sweeps / k,
                    err_p: l.err_p / k,
                    err_s: l.err_s / k,
                    err_v: l.err_v / k,
                    omega_mean: if l.switched > 0 {
                        l.omega_mean / f64::from(l.switched)
                    } else {
                        0.0
                    },
                    ..l
                })
                .collect(),
        })
        .collect();
    Ok(SceneResult {
        n: spec.n,
        nu: spec.nu,
        e: spec.e,
        dt: spec.dt,
        warmup_strain: warmup,
        samples,
        rows: rows_sum / k,
        engine_bitwise: bitwise,
        reference_sweeps: ref_sweeps / k,
        reference_max_residual: ref_res,
        methods,
    })
}

/// The engine default's level (the accuracy to match) of a scene.
fn default_level(s: &SceneResult) -> &Level {
    s.methods[0]
        .levels
        .iter()
        .find(|l| l.tolerance == DEFAULT_TOLERANCE)
        .expect("the ladder holds the default tolerance")
}

/// The loosest level of `m` whose three mean errors are within those of `target`, and
/// sweeps(target) / sweeps(level).
fn matched<'a>(m: &'a MethodResult, target: &Level) -> Option<(&'a Level, f64)> {
    m.levels
        .iter()
        .find(|l| {
            l.unconverged == 0
                && l.err_p <= target.err_p
                && l.err_s <= target.err_s
                && l.err_v <= target.err_v
        })
        .map(|l| (l, target.sweeps / l.sweeps.max(f64::MIN_POSITIVE)))
}

fn render(study: &Study) -> String {
    let mut md = study.header.clone();
    md.push_str(
        "What each NLGS sweep buys, and which sweep needs fewer of them for the same accuracy \
         (issue 13, goal 3). At regularly spaced steps of a steady-state run, the engine's own \
         solver problem of the step (rows in colour order with their warm-start impulses, free \
         velocities) is solved by every method at tolerances 10⁻³ … 10⁻⁶ and compared with the \
         same problem solved to a residual of 10⁻¹². Errors per step, averaged over the \
         sampled steps: **p** = |Δp| / p, **s** = |Δs| / p (static stress of the step's \
         impulses, Eq. 3), **v** = velocity error over the fluctuating velocity, (Σ m|Δv|² / \
         2E)^½. A method is compared at **matched error**: the loosest tolerance at which its \
         three errors are all no larger than those of Gauss–Seidel (the engine's default until 2026-12-21: \
         colour order, ω = 1, tolerance 10⁻⁴); cost = sweeps (every sweep is one pass with the \
         same update; a symmetric pass counts two). Module documentation: \
         crates/grainflow-bench/src/sweeps.rs.\n\n",
    );
    let mut t = Table::new(&[
        "scene",
        "rows",
        "engine sweeps (10⁻⁴)",
        "engine errors p / s / v",
        "best method at matched error",
        "its tolerance",
        "its sweeps",
        "fewer sweeps ×",
        "bit-identical to the engine",
    ]);
    let mut best_speedups = Vec::new();
    for s in &study.scenes {
        let d = default_level(s);
        let best = s
            .methods
            .iter()
            .filter_map(|m| matched(m, d).map(|(l, x)| (m, l, x)))
            // The first of equals: the engine itself where nothing beats it.
            .fold(
                None,
                |best: Option<(&MethodResult, &Level, f64)>, c| match best {
                    Some(b) if b.2 >= c.2 => Some(b),
                    _ => Some(c),
                },
            );
        let (name, tol, sw, x) = match best {
            Some((m, l, x)) => {
                best_speedups.push((x, m.method.name.clone()));
                (
                    m.method.name.clone(),
                    sig(l.tolerance, 2),
                    sig(l.sweeps, 3),
                    sig(x, 3),
                )
            }
            None => ("—".into(), "—".into(), "—".into(), "—".into()),
        };
        t.row(vec![
            format!("ν {}, e {}, Δt·γ̇ {:e}", s.nu, s.e, s.dt),
            sig(s.rows, 3),
            sig(d.sweeps, 3),
            format!(
                "{} / {} / {}",
                sig(d.err_p, 2),
                sig(d.err_s, 2),
                sig(d.err_v, 2)
            ),
            name,
            tol,
            sw,
            x,
            format!("{} of {}", s.engine_bitwise, s.samples),
        ]);
    }
    md.push_str(&t.markdown());
    if let (Some(lo), Some(hi)) = (
        best_speedups.iter().map(|b| b.0).min_by(f64::total_cmp),
        best_speedups.iter().map(|b| b.0).max_by(f64::total_cmp),
    ) {
        md.push_str(&format!(
            "\nBest method per scene: {} … {} × fewer sweeps than Gauss–Seidel (the baseline) at \
             matched per-step error.\n",
            sig(lo, 3),
            sig(hi, 3)
        ));
    }
    md.push_str(&render_long(&study.long));
    // Every method at matched error, per scene.
    md.push_str("\n## Every method at matched error\n\nSweeps at the loosest tolerance matching Gauss–Seidel's errors (× = fewer sweeps than Gauss–Seidel; — = no tolerance down to 10⁻⁶ matches).\n\n");
    let mut head = vec!["method".to_string()];
    head.extend(
        study
            .scenes
            .iter()
            .map(|s| format!("ν {} e {} Δt·γ̇ {:e}", s.nu, s.e, s.dt)),
    );
    let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut t = Table::new(&head_ref);
    if let Some(first) = study.scenes.first() {
        for (k, m) in first.methods.iter().enumerate() {
            let mut row = vec![m.method.name.clone()];
            for s in &study.scenes {
                let d = default_level(s);
                row.push(match matched(&s.methods[k], d) {
                    Some((l, x)) if l.switched > 0 => format!(
                        "{} ({}×, ω̄ {:.2} in {} of {})",
                        sig(l.sweeps, 3),
                        sig(x, 3),
                        l.omega_mean,
                        l.switched,
                        s.samples
                    ),
                    Some((l, x)) => format!("{} ({}×)", sig(l.sweeps, 3), sig(x, 3)),
                    None => "—".into(),
                });
            }
            t.row(row);
        }
    }
    md.push_str(&t.markdown());
    // Sweeps and errors against the tolerance: the engine and the fixed SORs, per scene.
    md.push_str(
        "\n## Sweeps and errors against the tolerance\n\nPer scene, the engine (Gauss–Seidel, \
         ω = 1) and each SOR: mean sweeps and errors p / s / v at each tolerance (data: \
         sweeps.json).\n\n",
    );
    for s in &study.scenes {
        md.push_str(&format!(
            "### ν = {}, e = {}, Δt·γ̇ = {:e}\n\nN = {}, {} sampled steps after {} strain of \
             warm-up, {} rows per step; reference solve {} sweeps on average, largest \
             residual {}.\n\n",
            s.nu,
            s.e,
            s.dt,
            s.n,
            s.samples,
            s.warmup_strain,
            sig(s.rows, 4),
            sig(s.reference_sweeps, 3),
            sig(s.reference_max_residual, 2)
        ));
        let mut head = vec!["tolerance".to_string()];
        let shown: Vec<&MethodResult> = s
            .methods
            .iter()
            .filter(|m| {
                !m.method.symmetric
                    && !m.method.isolated_exact
                    && m.method.delay == 0
                    && m.method.order == Order::Colour
            })
            .collect();
        head.extend(shown.iter().map(|m| format!("ω = {}", m.method.omega)));
        let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = Table::new(&head_ref);
        for (k, &tol) in TOLERANCES.iter().enumerate() {
            let mut row = vec![sig(tol, 2)];
            for m in &shown {
                let l = &m.levels[k];
                row.push(format!(
                    "{}{}: {} / {} / {}",
                    sig(l.sweeps, 3),
                    if l.unconverged > 0 { "*" } else { "" },
                    sig(l.err_p, 2),
                    sig(l.err_s, 2),
                    sig(l.err_v, 2)
                ));
            }
            t.row(row);
        }
        md.push_str(&t.markdown());
        md.push('\n');
    }
    md.push_str("\\* some steps hit the sweep limit of 100 000.\n");
    md
}

/// The scenes of the study: ν ∈ {0.7, 0.8, 0.82} × e ∈ {0, 0.5, 0.9} at Δt·γ̇ = 10⁻³ (the
/// default) and 10⁻⁴ (where the accuracy study needs it), N = 1000.
fn specs(quick: bool) -> Vec<(Spec, f64, f64, usize)> {
    if quick {
        return [(0.8, 0.0), (0.7, 0.9)]
            .into_iter()
            .map(|(nu, e)| (Spec::sheared(300, nu, e, 1e-3, 1.0), 0.2, 0.06, 30))
            .collect();
    }
    let mut v = Vec::new();
    for dt in [1e-3, 1e-4] {
        for nu in [0.7, 0.8, 0.82] {
            for e in [0.0, 0.5, 0.9] {
                v.push((Spec::sheared(1000, nu, e, dt, 2.0), 1.0, 0.2, 40));
            }
        }
    }
    v
}

/// Runs the study and writes `sweeps.md` and `sweeps.json`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let header = report::header(
        "Sweeps per step at matched accuracy",
        &ctx.command("sweeps"),
        ctx.quick,
    );
    let specs = specs(ctx.quick);
    let results = parallel_map(ctx.jobs, &specs, |(spec, warmup, window, samples)| {
        let r = study_scene(spec, *warmup, *window, *samples);
        errln!(
            "sweeps: ν {} e {} Δt·γ̇ {:e}{}",
            spec.nu,
            spec.e,
            spec.dt,
            report::failure_note(r.as_ref().err().map(ToString::to_string).as_deref())
        );
        r
    });
    let mut scenes = Vec::new();
    for r in results {
        scenes.push(r?);
    }
    if scenes.is_empty() {
        bail!("the sweeps study has no scenes");
    }
    let long = long_runs(ctx.quick)?;
    let study = Study {
        header,
        scenes,
        long,
    };
    // Compact JSON: the per-tolerance levels of 19 methods × 18 scenes are ≈ 0.9 MB even so.
    report::write(&ctx.out, "sweeps.json", &serde_json::to_string(&study)?)?;
    report::write(&ctx.out, "sweeps.md", &render(&study))
}

/// Re-draws `sweeps.md` from the `sweeps.json` of an earlier run.
pub fn render_from_data(ctx: &Ctx) -> Result<()> {
    let study: Study = report::read_data(&ctx.out, "sweeps.json", "sweeps")?;
    report::write(&ctx.out, "sweeps.md", &render(&study))
}
