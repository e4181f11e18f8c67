//! `grainflow bench accuracy`: at which Δt·γ̇ each scene of the paper's range reaches 2 %
//! (issue 11, item 6).
//!
//! ν ∈ {0.7, 0.8, 0.82} × e ∈ {0, 0.5, 0.9}, N = 400 bidisperse 1:1.4, tolerance 10⁻⁴,
//! Δt·γ̇ ∈ {10⁻³, 3·10⁻⁴, 10⁻⁴, 3·10⁻⁵}, both contact activation laws (`overlap`, the default,
//! and `predictive`; docs/simulator.md) and the default law with the adaptive relaxation rule,
//! three independent initial packings (seeds) per point.
//! Every deviation is from the default law at the smallest Δt. Each run is warmed up in memory, then
//! recorded and analysed from the recording with the default options, as `simulate` +
//! `analyze` do (`recorded::simulate_and_analyse`). The observables are the goal's: T = δv²,
//! p^s, s^s, and the episode ω, p^bc, s^bc, plus p^kt/p^bc and ω at ε = 10⁻⁴ and 10⁻² σ.
//!
//! **Errors from seeds.** A point's value is the mean over its seeds; its error is the larger
//! of the seeds' standard deviation / √k and the runs' own error bars (blocking, jackknife)
//! combined / √k, so that neither a lucky small spread of three seeds nor slow fluctuations
//! that one run's blocking misses make it optimistic. A deviation from the reference (the
//! smallest Δt) is **within** 2 % when |dev| + 2·unc ≤ 2 %, **beyond** when |dev| − 2·unc > 2 %,
//! and **unresolved** otherwise (the statistics cannot tell at this resolution).
//!
//! Why N = 400: the time-step error is a property of single collisions and of the few grains
//! around them (a pair that closes within one step), not of the box, and 400 grains keep the
//! Δt·γ̇ = 3·10⁻⁵ reference runs within minutes. The convergence in N is another question
//! (issue 12's finite-size check).

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::Ctx;
use super::plot::{self, Series};
use grainflow_analysis::combine::replica_mean;

use super::recorded::{self, Val, simulate_and_analyse, value_note};
use super::report::{self, Spec, Table, sig};

/// The accuracy target of issue 11 (relative deviation from the Δt → 0 limit).
const TARGET: f64 = 0.02;

/// Observables of the goal: (summary name, label).
pub(crate) const GOAL: [(&str, &str); 6] = [
    ("dv2", "T = δv²"),
    ("p_s", "p^s"),
    ("s_s", "s^s"),
    ("omega", "ω"),
    ("p_bc", "p^bc"),
    ("s_bc", "s^bc"),
];

/// Shown besides the goal, not part of it.
pub(crate) const EXTRA: [(&str, &str); 3] = [
    ("p_kt_over_p_bc", "p^kt/p^bc"),
    ("omega_eps_1e_4", "ω (ε = 10⁻⁴ σ)"),
    ("omega_eps_1e_2", "ω (ε = 10⁻² σ)"),
];

/// The episode thresholds of the ω columns, for the resolution plot: (name, ε in σ).
const OMEGAS: [(&str, f64); 3] = [
    ("omega_eps_1e_4", 1e-4),
    ("omega", 1e-3),
    ("omega_eps_1e_2", 1e-2),
];

/// The solver variants compared ("laws"): the contact activation laws with the fixed
/// relaxation rule (ω = 1, Gauss–Seidel: the engine's default until 2026-12-21), the first the
/// default law and the reference's, then the default law with the adaptive relaxation rule
/// (`solver.relaxation_rule = "adaptive"`, the default since; docs/simulator.md "Solver"). The
/// rule is named in every variant, so that runs reused from an earlier report mean the same.
const LAWS: [&str; 3] = ["overlap", "predictive", ADAPTIVE_LAW];
/// The name of the default activation law with the adaptive relaxation rule.
const ADAPTIVE_LAW: &str = "overlap, adaptive ω";

/// Sets the solver settings of `law` (one of [`LAWS`]) on `spec`.
fn apply_law(spec: &mut Spec, law: &'static str) {
    if law == ADAPTIVE_LAW {
        spec.activation = Some(LAWS[0]);
        spec.relaxation_rule = Some("adaptive");
    } else {
        spec.activation = Some(law);
        spec.relaxation_rule = Some("fixed");
    }
}

fn default_law() -> String {
    LAWS[0].to_owned()
}

/// One run.
#[derive(Serialize, Deserialize)]
struct Run {
    /// `solver.activation`.
    #[serde(default = "default_law")]
    law: String,
    nu: f64,
    e: f64,
    dt: f64,
    seed: u64,
    warmup: f64,
    strain: f64,
    seconds: f64,
    analyse_seconds: f64,
    sweeps_per_step: f64,
    unconverged_fraction: f64,
    max_overlap: f64,
    values: BTreeMap<String, Val>,
    warnings: Vec<String>,
    failure: Option<String>,
}

/// Everything the report is drawn from (`accuracy.json`).
#[derive(Serialize, Deserialize)]
struct Study {
    header: String,
    quick: bool,
    n: usize,
    tolerance: f64,
    jobs: usize,
    wall: f64,
    load_end: f64,
    runs: Vec<Run>,
    /// With `--reuse`: how many runs were taken from the earlier report, and its header line
    /// (its date and machine), so that the report says which runs are not from this run.
    #[serde(default)]
    reused: Option<String>,
}

/// The grid: (ν list, e list, Δt list, seeds, N, warm-up strain, measured strain) and the
/// refinement Δt.
struct Grid {
    nus: Vec<f64>,
    es: Vec<f64>,
    dts: Vec<f64>,
    seeds: Vec<u64>,
    n: usize,
    warmup: f64,
    strain: f64,
    /// Stage 2: the default law at this Δt for every scene whose deviation at the
    /// next-to-smallest grid Δt is beyond the target in a goal observable (then the grid's
    /// smallest Δt may not be the limit either); it becomes that scene's reference.
    refine_dt: f64,
}

fn grid(quick: bool) -> Grid {
    if quick {
        Grid {
            nus: vec![0.8],
            es: vec![0.0, 0.9],
            dts: vec![1e-3, 3e-4],
            seeds: vec![1, 2],
            n: 100,
            warmup: 0.05,
            strain: 0.1,
            refine_dt: 1e-4,
        }
    } else {
        Grid {
            nus: vec![0.7, 0.8, 0.82],
            es: vec![0.0, 0.5, 0.9],
            dts: vec![1e-3, 3e-4, 1e-4, 3e-5],
            seeds: vec![1, 2, 3],
            n: 400,
            warmup: 1.0,
            strain: 3.0,
            refine_dt: 1e-5,
        }
    }
}

/// A run to make: (law, ν, e, Δt·γ̇, seed).
type Point = (&'static str, f64, f64, f64, u64);

/// Runs the study and writes `accuracy.md`, `accuracy.json` and `accuracy.png`. With `reuse`,
/// the runs of an `accuracy.json` already in `--out` whose settings equal a point's are taken
/// from it instead of being simulated again.
pub fn run(ctx: &Ctx, reuse: bool) -> Result<()> {
    let g = grid(ctx.quick);
    let tolerance = 1e-4;
    let command = ctx.command(if reuse {
        "accuracy --reuse"
    } else {
        "accuracy"
    });
    let header = report::header(
        "Accuracy against Δt·γ̇ across the paper's range",
        &command,
        ctx.quick,
    );
    let mut earlier_header = String::new();
    let mut earlier: Vec<Run> = if reuse && ctx.out.join("accuracy.json").exists() {
        let s: Study = report::read_data(&ctx.out, "accuracy.json", "accuracy")?;
        if s.n == g.n && s.tolerance == tolerance {
            earlier_header = s
                .header
                .lines()
                .find(|l| l.starts_with("Generated by"))
                .unwrap_or_default()
                .to_owned();
            s.runs
        } else {
            Vec::new()
        }
    } else {
        Vec::new()
    };
    let earlier_count = earlier.len();
    let t0 = Instant::now();
    let mut points: Vec<Point> = Vec::new();
    for &nu in &g.nus {
        for &e in &g.es {
            for &dt in &g.dts {
                for &seed in &g.seeds {
                    for law in LAWS {
                        points.push((law, nu, e, dt, seed));
                    }
                }
            }
        }
    }
    let mut runs = make(ctx, &g, tolerance, &points, &mut earlier, t0)?;
    // Stage 2: refine the reference where the grid's smallest Δt may not be the limit.
    let stage1 = Study {
        reused: None,
        header: String::new(),
        quick: ctx.quick,
        n: g.n,
        tolerance,
        jobs: ctx.jobs,
        wall: 0.0,
        load_end: 0.0,
        runs,
    };
    let mut refine: Vec<Point> = Vec::new();
    for (nu, e) in scenes(&stage1) {
        let dts = scene_dts(&stage1, LAWS[0], nu, e);
        let Some(&next) = dts.iter().rev().nth(1) else {
            continue;
        };
        let beyond = GOAL.iter().any(|(name, _)| {
            scene_deviation(&stage1, LAWS[0], nu, e, next, name).map(|(r, u)| verdict(r, u))
                == Some(Verdict::Beyond)
        });
        if beyond {
            refine.extend(
                g.seeds
                    .iter()
                    .map(|&seed| (LAWS[0], nu, e, g.refine_dt, seed)),
            );
        }
    }
    if !refine.is_empty() {
        errln!(
            "refining the reference of {} scene(s) at Δt·γ̇ = {:e}",
            refine.len() / g.seeds.len(),
            g.refine_dt
        );
    }
    runs = stage1.runs;
    runs.extend(make(ctx, &g, tolerance, &refine, &mut earlier, t0)?);
    runs.sort_by(|a, b| {
        a.law
            .cmp(&b.law)
            .then(a.nu.total_cmp(&b.nu))
            .then(a.e.total_cmp(&b.e))
            .then(b.dt.total_cmp(&a.dt))
            .then(a.seed.cmp(&b.seed))
    });
    let reused = earlier_count - earlier.len();
    let study = Study {
        header,
        quick: ctx.quick,
        n: g.n,
        tolerance,
        jobs: ctx.jobs,
        wall: t0.elapsed().as_secs_f64(),
        load_end: report::load_average(),
        reused: (reused > 0).then(|| {
            format!(
                "{reused} of the {} runs were taken from the accuracy.json of an earlier run \
                 (`--reuse`), whose header read: \"{earlier_header}\" The wall time below is \
                 this run's only, and costs (s / strain) of runs from different days or \
                 machines are not comparable.",
                runs.len()
            )
        }),
        runs,
    };
    report::write(
        &ctx.out,
        "accuracy.json",
        &serde_json::to_string_pretty(&study)?,
    )?;
    render(ctx, &study)
}

/// Simulates and analyses `points` on the worker threads (longest first), taking a run from
/// `earlier` instead where one has the point's settings.
fn make(
    ctx: &Ctx,
    g: &Grid,
    tolerance: f64,
    points: &[Point],
    earlier: &mut Vec<Run>,
    t0: Instant,
) -> Result<Vec<Run>> {
    let mut out = Vec::new();
    let mut todo = Vec::new();
    for &p in points {
        let (law, nu, e, dt, seed) = p;
        match earlier.iter().position(|r| {
            r.law == law
                && (r.nu, r.e, r.dt, r.seed) == (nu, e, dt, seed)
                && (r.warmup, r.strain) == (g.warmup, g.strain)
        }) {
            Some(k) => out.push(earlier.swap_remove(k)),
            None => todo.push(p),
        }
    }
    if !out.is_empty() {
        errln!("reused {} run(s) of the earlier accuracy.json", out.len());
    }
    // Longest first (smallest Δt, densest), so that the workers finish together.
    todo.sort_by(|a, b| a.3.total_cmp(&b.3).then(b.1.total_cmp(&a.1)));
    let names: Vec<&str> = GOAL.iter().chain(EXTRA.iter()).map(|p| p.0).collect();
    let made = super::parallel_map(ctx.jobs, &todo, |&(law, nu, e, dt, seed)| {
        let mut spec = Spec::sheared(g.n, nu, e, dt, g.warmup + g.strain);
        spec.tolerance = tolerance;
        spec.seed = seed;
        apply_law(&mut spec, law);
        let m = simulate_and_analyse(&spec, g.warmup, &names)?;
        let run = Run {
            law: law.to_owned(),
            nu,
            e,
            dt,
            seed,
            warmup: g.warmup,
            strain: g.strain,
            seconds: m.seconds,
            analyse_seconds: m.analyse_seconds,
            sweeps_per_step: m.sweeps_per_step(),
            unconverged_fraction: m.unconverged_fraction(),
            max_overlap: m.probe.max_overlap,
            values: m.values,
            warnings: m.warnings,
            failure: m.failure,
        };
        errln!(
            "[{:>5.0} s] {law}, ν = {nu}, e = {e}, Δt·γ̇ = {dt:e}, seed {seed}: {:.0} s + {:.0} s, T = {}, ω = {}{}",
            t0.elapsed().as_secs_f64(),
            run.seconds,
            run.analyse_seconds,
            value_note(&run.values, "dv2"),
            value_note(&run.values, "omega"),
            report::failure_note(run.failure.as_deref())
        );
        Ok::<_, anyhow::Error>(run)
    });
    for r in made {
        out.push(r?);
    }
    Ok(out)
}

/// Re-draws `accuracy.md` and `accuracy.png` from the `accuracy.json` of an earlier run.
pub fn render_from_data(ctx: &Ctx) -> Result<()> {
    let study: Study = report::read_data(&ctx.out, "accuracy.json", "accuracy")?;
    render(ctx, &study)
}

/// A point's value over its seeds: mean and error (see the module docs), and the seed count.
#[derive(Clone, Copy)]
struct SeedMean {
    mean: f64,
    error: f64,
    seeds: usize,
}

/// The seed mean of `name` over `runs` (the finished runs of one scene and Δt), by the
/// replica rule of the point tables (`grainflow_analysis::combine::replica_mean`); None when no
/// run has a value.
fn seed_mean(runs: &[&Run], name: &str) -> Option<SeedMean> {
    let vals: Vec<(f64, Option<f64>)> = runs
        .iter()
        .filter(|r| r.failure.is_none())
        .filter_map(|r| r.values.get(name).copied())
        .filter_map(|v| Some((v.value?, v.error)))
        .collect();
    let (mean, error) = replica_mean(&vals);
    Some(SeedMean {
        mean: mean?,
        // One run without an error bar: no error to add.
        error: error.unwrap_or(0.0),
        seeds: vals.len(),
    })
}

/// Relative deviation of `x` from `reference` and its uncertainty ([`recorded::deviation`]).
fn deviation(x: SeedMean, reference: SeedMean) -> Option<(f64, f64)> {
    let val = |m: SeedMean| Val {
        value: Some(m.mean),
        error: Some(m.error),
    };
    let (rel, unc) = recorded::deviation(val(x), val(reference))?;
    Some((rel, unc.unwrap_or(0.0)))
}

/// How a deviation stands against the target.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Verdict {
    /// |dev| + 2·unc ≤ target.
    Within,
    /// |dev| − 2·unc > target.
    Beyond,
    /// Neither: the statistics cannot tell.
    Unresolved,
}

fn verdict(rel: f64, unc: f64) -> Verdict {
    if rel.abs() + 2.0 * unc <= TARGET {
        Verdict::Within
    } else if rel.abs() - 2.0 * unc > TARGET {
        Verdict::Beyond
    } else {
        Verdict::Unresolved
    }
}

/// `+1.2 ± 0.4`, bold when beyond the target, in parentheses when unresolved.
fn dev_cell(d: Option<(f64, f64)>) -> String {
    match d {
        None => "—".into(),
        Some((rel, unc)) => {
            let s = format!("{:+.1} ± {:.1}", 100.0 * rel, 100.0 * unc);
            match verdict(rel, unc) {
                Verdict::Within => s,
                Verdict::Beyond => format!("**{s}**"),
                Verdict::Unresolved => format!("({s})"),
            }
        }
    }
}

/// The scenes (ν, e) of the study, in order.
fn scenes(study: &Study) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = study.runs.iter().map(|r| (r.nu, r.e)).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    v.dedup();
    v
}

/// The Δt of the runs `keep` selects, largest first.
fn dts_of(study: &Study, keep: impl Fn(&Run) -> bool) -> Vec<f64> {
    let mut v: Vec<f64> = study
        .runs
        .iter()
        .filter(|r| keep(r))
        .map(|r| r.dt)
        .collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v.dedup();
    v
}

/// The Δt of the study, largest first.
fn dts(study: &Study) -> Vec<f64> {
    dts_of(study, |_| true)
}

/// The laws of the study, the default first.
fn laws(study: &Study) -> Vec<&'static str> {
    LAWS.iter()
        .copied()
        .filter(|l| study.runs.iter().any(|r| r.law == *l))
        .collect()
}

fn runs_of<'a>(study: &'a Study, law: &str, nu: f64, e: f64, dt: f64) -> Vec<&'a Run> {
    study
        .runs
        .iter()
        .filter(|r| r.law == law && r.nu == nu && r.e == e && r.dt == dt)
        .collect()
}

/// The Δt of `law` with runs of the scene (ν, e), largest first.
fn scene_dts(study: &Study, law: &str, nu: f64, e: f64) -> Vec<f64> {
    dts_of(study, |r| r.law == law && r.nu == nu && r.e == e)
}

/// The reference Δt of a scene: the smallest Δt of the default law.
fn reference_dt(study: &Study, nu: f64, e: f64) -> Option<f64> {
    scene_dts(study, LAWS[0], nu, e).last().copied()
}

/// The Δt of `law` compared with the scene's reference, largest first.
fn compared_dts(study: &Study, law: &str, nu: f64, e: f64) -> Vec<f64> {
    let reference = reference_dt(study, nu, e);
    scene_dts(study, law, nu, e)
        .into_iter()
        .filter(|&dt| !(law == LAWS[0] && Some(dt) == reference))
        .collect()
}

/// The Δt columns of `law` in the tables: every Δt it has in the study, largest first.
fn law_dts(study: &Study, law: &str) -> Vec<f64> {
    dts_of(study, |r| r.law == law)
}

/// Deviation of `name` of `law` at `dt` from the scene's reference (the default law at its
/// smallest Δt); None at the reference itself.
fn scene_deviation(
    study: &Study,
    law: &str,
    nu: f64,
    e: f64,
    dt: f64,
    name: &str,
) -> Option<(f64, f64)> {
    let reference = reference_dt(study, nu, e)?;
    if law == LAWS[0] && dt == reference {
        return None;
    }
    deviation(
        seed_mean(&runs_of(study, law, nu, e, dt), name)?,
        seed_mean(&runs_of(study, LAWS[0], nu, e, reference), name)?,
    )
}

/// The largest Δt of `law` from which on (it and every smaller compared Δt) no goal
/// observable is `Beyond` (with `certified`: every one is `Within`); None if not even the
/// smallest compared Δt qualifies.
fn dt_for_target(study: &Study, law: &str, nu: f64, e: f64, certified: bool) -> Option<f64> {
    let mut from = None;
    for &dt in compared_dts(study, law, nu, e).iter().rev() {
        let ok = GOAL.iter().all(|(name, _)| {
            match scene_deviation(study, law, nu, e, dt, name).map(|(r, u)| verdict(r, u)) {
                Some(Verdict::Within) => true,
                Some(Verdict::Unresolved) => !certified,
                Some(Verdict::Beyond) | None => false,
            }
        });
        if !ok {
            break;
        }
        from = Some(dt);
    }
    from
}

fn dt_label(dt: Option<f64>, smallest: f64) -> String {
    dt.map_or_else(|| format!("< {smallest:e}"), |d| format!("{d:e}"))
}

/// Mean wall seconds per unit strain of simulating + recording the finished runs of a point.
fn cost(study: &Study, law: &str, nu: f64, e: f64, dt: f64) -> String {
    let s: Vec<f64> = runs_of(study, law, nu, e, dt)
        .iter()
        .filter(|r| r.failure.is_none())
        .map(|r| r.seconds / r.strain)
        .collect();
    if s.is_empty() {
        "—".to_string()
    } else {
        sig(s.iter().sum::<f64>() / s.len() as f64, 2)
    }
}

fn render(ctx: &Ctx, study: &Study) -> Result<()> {
    let mut md = study.header.clone();
    if let Some(note) = &study.reused {
        md.push_str(&format!("**Reused runs.** {note}\n\n"));
    }
    let dts = dts(study);
    let laws = laws(study);
    let scenes = scenes(study);
    // The grid's smallest Δt (every scene's reference unless refined) and the one above it.
    let grid_dts = law_dts(study, LAWS[1]);
    let reference = grid_dts.last().copied().unwrap_or(f64::NAN);
    let next = grid_dts.iter().rev().nth(1).copied().unwrap_or(f64::NAN);
    let largest = dts.first().copied().unwrap_or(f64::NAN);
    let refined: Vec<String> = scenes
        .iter()
        .filter_map(|&(nu, e)| {
            reference_dt(study, nu, e)
                .filter(|&r| r < reference)
                .map(|r| format!("ν = {nu}, e = {e} (at {r:e})"))
        })
        .collect();
    let warmup = study.runs.first().map_or(0.0, |r| r.warmup);
    let strain = study.runs.first().map_or(0.0, |r| r.strain);
    let seeds = {
        let mut v: Vec<u64> = study.runs.iter().map(|r| r.seed).collect();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    let pct = 100.0 * TARGET;
    md.push_str(&format!(
        "N = {}, bidisperse (diameter ratio 1.4, 50:50), γ̇ = 1, tolerance {:e}, contact \
         activation `{}` (the default) and `{}`, and `{}` (the default law with \
         `solver.relaxation_rule = \"adaptive\"`), {seeds} independent initial packings (seeds) \
         per point, {warmup} strain of warm-up in memory, then {strain} strain recorded (every \
         step) and analysed from the recording with the default options of `grainflow \
         analyze` (collision episodes at ε = 10⁻³ σ). Wall time of the study: {:.0} s on {} \
         threads; 1-minute load average {} at the end.\n\n\
         **Reading the tables.** A value is the mean over the seeds; its error is the larger of \
         the seeds' standard deviation / √k and the runs' own error bars / √k. Deviations are \
         from the scene's reference, the default law at its smallest Δt·γ̇ ({reference:e}; \
         {}), in %, ± their uncertainty: plain when **within** {pct:.0} % (|dev| + 2·unc ≤ \
         {pct:.0} %), **bold** when beyond it (|dev| − 2·unc > {pct:.0} %), in parentheses \
         when the statistics cannot tell. If the error is first order in Δt, a reference at \
         {reference:e} is itself off the Δt → 0 limit by about {:.2} × the deviation at \
         {next:e}; where that deviation is beyond {pct:.0} % the scene was refined (a second \
         stage at a smaller Δt, which then is its reference). The other law at {reference:e} \
         shows how far two consistent discretisations still differ there.\n\n",
        study.n,
        study.tolerance,
        LAWS[0],
        LAWS[1],
        LAWS[2],
        study.wall,
        study.jobs,
        sig(study.load_end, 2),
        if refined.is_empty() {
            "no scene refined".to_string()
        } else {
            format!("refined: {}", refined.join(", "))
        },
        reference / (next - reference),
    ));

    // The answer first.
    md.push_str(&format!(
        "## At which Δt·γ̇ each scene reaches {pct:.0} %\n\n\
         Over the goal's observables (T, p^s, s^s, ω, p^bc, s^bc): *not shown beyond* = the \
         largest Δt·γ̇ from which on no deviation is beyond {pct:.0} %; \"< X\" = not reached \
         down to X. *Beyond at {largest:e}*: the observables shown beyond {pct:.0} % there. The \
         cost is wall seconds per unit strain of simulating + recording at N = {} (one thread, \
         {} runs at once), mean over seeds.\n\n",
        study.n, study.jobs,
    ));
    let mut head: Vec<String> = vec!["ν".into(), "e".into()];
    for law in &laws {
        head.push(format!("{law}: not shown beyond from Δt·γ̇ ≤"));
        head.push(format!("{law}: beyond at {largest:e}"));
        head.push(format!("{law}: s / strain at {largest:e}"));
    }
    head.push(format!("{}: s / strain where not shown beyond", LAWS[0]));
    let head_refs: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut t = Table::new(&head_refs);
    let mut certified_any = false;
    for &(nu, e) in &scenes {
        let mut row = vec![format!("{nu}"), format!("{e}")];
        for law in &laws {
            let smallest = compared_dts(study, law, nu, e)
                .last()
                .copied()
                .unwrap_or(f64::NAN);
            row.push(dt_label(dt_for_target(study, law, nu, e, false), smallest));
            certified_any |= dt_for_target(study, law, nu, e, true).is_some();
            let beyond: Vec<&str> = GOAL
                .iter()
                .filter(|(name, _)| {
                    scene_deviation(study, law, nu, e, largest, name).map(|(r, u)| verdict(r, u))
                        == Some(Verdict::Beyond)
                })
                .map(|p| p.1)
                .collect();
            row.push(if beyond.is_empty() {
                "none".into()
            } else {
                beyond.join(", ")
            });
            row.push(cost(study, law, nu, e, largest));
        }
        let loose = dt_for_target(study, LAWS[0], nu, e, false);
        row.push(match loose {
            Some(dt) => cost(study, LAWS[0], nu, e, dt),
            None => "—".into(),
        });
        t.row(row);
    }
    md.push_str(&t.markdown());
    md.push_str(&format!(
        "\n{}\n",
        if certified_any {
            format!("Some points are *shown within* {pct:.0} % at every smaller Δt (all goal deviations plain in the tables below).")
        } else {
            format!(
                "No scene is *shown within* {pct:.0} % (|dev| + 2·unc ≤ {pct:.0} % for every goal \
                 observable) at any Δt of this study: the seed-mean errors (tables below) are \
                 too large for that; \"not shown beyond\" is the honest reading."
            )
        }
    ));

    // Per observable: deviation against Δt and law, one row per scene.
    for (name, label) in GOAL.iter().chain(EXTRA.iter()) {
        let in_goal = GOAL.iter().any(|g| g.0 == *name);
        md.push_str(&format!(
            "\n## {label}{}\n\n",
            if in_goal { "" } else { " (not in the goal)" }
        ));
        let mut head: Vec<String> = vec![
            "ν".into(),
            "e".into(),
            format!("reference value ({} at Δt·γ̇)", LAWS[0]),
        ];
        for law in &laws {
            head.extend(law_dts(study, law).iter().map(|d| format!("{law} {d:e}")));
        }
        let head_refs: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = Table::new(&head_refs);
        for &(nu, e) in &scenes {
            let r = reference_dt(study, nu, e).unwrap_or(f64::NAN);
            let refv = seed_mean(&runs_of(study, LAWS[0], nu, e, r), name);
            let mut row = vec![
                format!("{nu}"),
                format!("{e}"),
                refv.map_or("—".into(), |m| {
                    format!(
                        "{} ± {} ({} seeds, {r:e})",
                        sig(m.mean, 3),
                        sig(m.error, 2),
                        m.seeds
                    )
                }),
            ];
            for law in &laws {
                for dt in law_dts(study, law) {
                    row.push(if *law == LAWS[0] && dt == r {
                        "ref".into()
                    } else {
                        dev_cell(scene_deviation(study, law, nu, e, dt, name))
                    });
                }
            }
            t.row(row);
        }
        md.push_str(&t.markdown());
    }

    // The ω resolution test.
    md.push_str(
        "\n## Is the error of ω set by the step's displacement relative to ε?\n\n\
         The episode rule sees a separation only in the recorded end-of-step states, so one \
         might expect the error of ω to depend on how far a step moves a pair compared with ε. \
         The plot puts |ω(Δt) − ω(ref)| / ω(ref) of the default law, all scenes and the three \
         thresholds against √(2T)·Δt / ε (√(2T): the rms relative velocity of two grains, T \
         per grain and component at the reference); hollow markers are within twice their \
         uncertainty. Were that displacement what sets the error, the points of different ε \
         and scenes would fall on one curve.\n\n\
         ![accuracy](accuracy.png)\n",
    );

    // Runs.
    md.push_str("\n## Runs\n\n");
    let mut t = Table::new(&[
        "law",
        "ν",
        "e",
        "Δt·γ̇",
        "seed",
        "sweeps / step",
        "unconverged steps",
        "max overlap (σ)",
        "simulate + record (s)",
        "analyse (s)",
        "failure",
    ]);
    for r in &study.runs {
        t.row(vec![
            r.law.clone(),
            format!("{}", r.nu),
            format!("{}", r.e),
            format!("{:e}", r.dt),
            r.seed.to_string(),
            sig(r.sweeps_per_step, 3),
            format!("{:.2} %", 100.0 * r.unconverged_fraction),
            sig(r.max_overlap, 2),
            sig(r.seconds, 3),
            sig(r.analyse_seconds, 3),
            r.failure.clone().unwrap_or_default(),
        ]);
    }
    md.push_str(&t.markdown());
    report::write(&ctx.out, "accuracy.md", &md)?;

    // Plot: ω deviation against the step's displacement in units of ε (default law).
    let mut series = Vec::new();
    for (k, &(name, eps)) in OMEGAS.iter().enumerate() {
        let (mut resolved, mut unresolved) = (Vec::new(), Vec::new());
        for &(nu, e) in &scenes {
            let Some(r) = reference_dt(study, nu, e) else {
                continue;
            };
            let Some(t_ref) = seed_mean(&runs_of(study, LAWS[0], nu, e, r), "dv2") else {
                continue;
            };
            for &dt in &compared_dts(study, LAWS[0], nu, e) {
                if let Some((rel, unc)) = scene_deviation(study, LAWS[0], nu, e, dt, name) {
                    let x = (2.0 * t_ref.mean).sqrt() * dt / eps;
                    let y = rel.abs().max(1e-4);
                    if rel.abs() > 2.0 * unc {
                        resolved.push((x, y));
                    } else {
                        unresolved.push((x, y));
                    }
                }
            }
        }
        series.push(Series {
            name: format!("ε = {eps:e} σ"),
            points: resolved,
            line: false,
            hollow: false,
            colour: Some(k),
        });
        series.push(Series {
            name: format!("ε = {eps:e} σ, within 2 unc"),
            points: unresolved,
            line: false,
            hollow: true,
            colour: Some(k),
        });
    }
    plot::loglog(
        &ctx.out.join("accuracy.png"),
        &format!(
            "Episode ω ({} law): error against the step's relative displacement (N = {})",
            LAWS[0], study.n
        ),
        "√(2T)·Δt / ε",
        "|ω(Δt) − ω(ref)| / ω(ref)",
        &series,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts() {
        assert_eq!(verdict(0.01, 0.004), Verdict::Within);
        assert_eq!(verdict(-0.05, 0.01), Verdict::Beyond);
        assert_eq!(verdict(0.03, 0.01), Verdict::Unresolved);
    }

    #[test]
    fn seed_mean_takes_the_larger_error() {
        let run = |x: f64, err: f64| Run {
            law: default_law(),
            nu: 0.8,
            e: 0.0,
            dt: 1e-3,
            seed: 1,
            warmup: 0.0,
            strain: 1.0,
            seconds: 1.0,
            analyse_seconds: 1.0,
            sweeps_per_step: 1.0,
            unconverged_fraction: 0.0,
            max_overlap: 0.0,
            values: [(
                "dv2".to_string(),
                Val {
                    value: Some(x),
                    error: Some(err),
                },
            )]
            .into(),
            warnings: vec![],
            failure: None,
        };
        // Spread 1 (sd of 1, 2, 3), own errors 0.1: the spread wins.
        let rs = [run(1.0, 0.1), run(2.0, 0.1), run(3.0, 0.1)];
        let m = seed_mean(&rs.iter().collect::<Vec<_>>(), "dv2").unwrap();
        assert_eq!(m.mean, 2.0);
        assert!((m.error - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        // Identical values, own errors 0.3: the own errors win.
        let rs = [run(2.0, 0.3), run(2.0, 0.3)];
        let m = seed_mean(&rs.iter().collect::<Vec<_>>(), "dv2").unwrap();
        assert!((m.error - 0.3 / 2f64.sqrt()).abs() < 1e-12);
    }
}
