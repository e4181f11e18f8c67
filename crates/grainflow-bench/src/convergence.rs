//! `grainflow bench convergence`: every paper observable against Δt·γ̇ (issue 12).
//!
//! ν = 0.8, e ∈ {0, 0.9}, N = 400 bidisperse 1:1.4 (like `scenes/paper_e0_nu080.toml`),
//! tolerance 10⁻⁶, seed 1; Δt·γ̇ from 3·10⁻³ to 10⁻⁵. Each run is warmed up in memory, then its
//! measured strain is recorded to a temporary MCAP file and analysed from it with the default
//! options (`recorded::simulate_and_analyse`), as `grainflow simulate` + `grainflow analyze` do.
//! The report puts the collision-episode definitions (`omega`, `p_bc`, ...) beside the old
//! per-step ones (`omega_steps`, `p_bc_steps`, ...) and gives every value's deviation from the
//! smallest Δt of its restitution.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::Ctx;
use super::plot::{self, Series};
use super::recorded::{Val, deviation, deviation_cell, simulate_and_analyse, value_note};
use super::report::{self, Spec, Table, sig};

/// Collision-based observables: (episode definition, per-step definition, label).
const PAIRS: [(&str, &str, &str); 5] = [
    (
        "omega",
        "omega_steps",
        "ω (collisions per grain and unit time)",
    ),
    ("p_bc", "p_bc_steps", "p^bc (binary-collision pressure)"),
    ("s_bc", "s_bc_steps", "s^bc (binary-collision shear stress)"),
    ("chi", "chi_steps", "χ (Eq. 6)"),
    ("p_kt", "p_kt_steps", "p^kt (Eq. 5)"),
];

/// Episode-based observables without a per-step twin in the summary.
const EPISODE_ONLY: [(&str, &str); 7] = [
    ("p_kt_over_p_bc", "p^kt/p^bc"),
    ("p_s_over_p_bc", "p^s/p^bc"),
    ("vcorr", "vcorr"),
    ("omega_eps_1e_4", "ω (ε = 10⁻⁴)"),
    ("omega_eps_1e_2", "ω (ε = 10⁻²)"),
    ("cluster_mean", "⟨N_cl⟩"),
    ("cluster_mean_w", "⟨N_cl⟩_w"),
];

/// Observables that do not depend on how collisions are counted.
const DYNAMICS: [(&str, &str); 8] = [
    ("p_s", "p^s"),
    ("s_s", "s^s"),
    ("dv2", "δv² (T)"),
    ("p_star", "p*"),
    ("p_k", "p^k"),
    ("mean_l", "⟨ℓ⟩"),
    ("mean_l_abs", "⟨ℓ⟩_abs"),
    ("tail_length", "tail length"),
];

/// The plotted observables: (name, legend, per-step definition).
const PLOTTED: [(&str, &str, bool); 8] = [
    ("omega", "ω (episodes)", false),
    ("omega_steps", "ω_steps (per step)", true),
    ("p_bc", "p^bc (episodes)", false),
    ("p_bc_steps", "p^bc_steps (per step)", true),
    ("p_kt_over_p_bc", "p^kt/p^bc (episodes)", false),
    ("dv2", "T = δv²", false),
    ("p_s", "p^s", false),
    ("s_s", "s^s", false),
];

fn names() -> Vec<&'static str> {
    let mut v: Vec<&str> = PAIRS.iter().flat_map(|p| [p.0, p.1]).collect();
    v.extend(EPISODE_ONLY.iter().map(|p| p.0));
    v.extend(DYNAMICS.iter().map(|p| p.0));
    v.push("omega_eps_1e_3");
    v
}

/// One run of the study.
#[derive(Serialize, Deserialize)]
struct Run {
    e: f64,
    dt: f64,
    /// Seed of the initial packing (1 on the Δt grid).
    #[serde(default = "seed_one")]
    seed: u64,
    warmup: f64,
    strain: f64,
    /// Wall seconds of simulating + recording the measured strain.
    seconds: f64,
    analyse_seconds: f64,
    bytes: u64,
    steps_analysed: u64,
    sweeps_per_step: f64,
    unconverged_fraction: f64,
    max_overlap: f64,
    values: BTreeMap<String, Val>,
    warnings: Vec<String>,
    failure: Option<String>,
}

fn seed_one() -> u64 {
    1
}

/// Everything the report is drawn from (`convergence.json`).
#[derive(Serialize, Deserialize)]
struct Study {
    header: String,
    quick: bool,
    n: usize,
    nu: f64,
    tolerance: f64,
    seed: u64,
    jobs: usize,
    wall: f64,
    load_end: f64,
    runs: Vec<Run>,
}

/// Measured strain of every run: at N = 400 even Δt·γ̇ = 10⁻⁵ (400 000 recorded steps) takes
/// a few minutes to simulate and analyse, so the smallest Δt, the reference, gets the same
/// statistics as the others.
const MEASURED_STRAIN: f64 = 4.0;

/// Seeds besides 1, run at one Δt for the sample-to-sample spread.
const SEEDS: [u64; 3] = [2, 3, 4];

/// Observables of the seed table.
const SEED_TABLE: [(&str, &str); 8] = [
    ("omega", "ω"),
    ("omega_steps", "ω per step"),
    ("p_bc", "p^bc"),
    ("p_kt_over_p_bc", "p^kt/p^bc"),
    ("p_s", "p^s"),
    ("s_s", "s^s"),
    ("dv2", "δv²"),
    ("vcorr", "vcorr"),
];

/// Runs the study and writes `convergence.md`, `convergence.json` and `convergence.png`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let (n, tolerance, restitutions, dts, warmup): (usize, f64, Vec<f64>, Vec<f64>, f64) =
        if ctx.quick {
            (100, 1e-6, vec![0.0, 0.9], vec![3e-3, 1e-3, 3e-4], 0.05)
        } else {
            (
                400,
                1e-6,
                vec![0.0, 0.9],
                vec![3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5],
                1.0,
            )
        };
    let strain = |_dt: f64| if ctx.quick { 0.1 } else { MEASURED_STRAIN };
    let nu = 0.8;
    // The Δt grid at seed 1, and other initial packings (seeds) at two Δt: the
    // sample-to-sample spread that the blocking error bars of one run may not show, and a
    // comparison of seed means that does not rest on one reference run.
    let seed_dts = if ctx.quick {
        [1e-3, 3e-4]
    } else {
        [1e-4, 1e-5]
    };
    let mut points: Vec<(f64, f64, u64)> = Vec::new();
    for &e in &restitutions {
        for &dt in &dts {
            points.push((e, dt, 1));
        }
        for seed in SEEDS {
            for dt in seed_dts {
                points.push((e, dt, seed));
            }
        }
    }
    // Longest first, so that the workers finish together.
    points
        .sort_by(|a, b| ((warmup + strain(b.1)) / b.1).total_cmp(&((warmup + strain(a.1)) / a.1)));
    let header = report::header(
        "Convergence of the observables in Δt·γ̇",
        &ctx.command("convergence"),
        ctx.quick,
    );
    let names = names();
    let t0 = Instant::now();
    let runs = super::parallel_map(ctx.jobs, &points, |&(e, dt, seed)| {
        let mut spec = Spec::sheared(n, nu, e, dt, warmup + strain(dt));
        spec.tolerance = tolerance;
        spec.seed = seed;
        spec.max_sweeps = 10_000;
        let m = simulate_and_analyse(&spec, warmup, &names)?;
        let run = Run {
            e,
            dt,
            seed,
            warmup,
            strain: strain(dt),
            seconds: m.seconds,
            analyse_seconds: m.analyse_seconds,
            bytes: m.bytes,
            steps_analysed: m.steps_analysed,
            sweeps_per_step: m.sweeps_per_step(),
            unconverged_fraction: m.unconverged_fraction(),
            max_overlap: m.probe.max_overlap,
            values: m.values,
            warnings: m.warnings,
            failure: m.failure,
        };
        errln!(
            "[{:>5.0} s] e = {e}, Δt·γ̇ = {dt:e}, seed {seed}: {:.0} s simulate + record, {:.0} s analyse, \
             ω = {}, ω_steps = {}{}",
            t0.elapsed().as_secs_f64(),
            run.seconds,
            run.analyse_seconds,
            value_note(&run.values, "omega"),
            value_note(&run.values, "omega_steps"),
            report::failure_note(run.failure.as_deref())
        );
        Ok::<_, anyhow::Error>(run)
    });
    let mut runs = runs.into_iter().collect::<Result<Vec<Run>>>()?;
    runs.sort_by(|a, b| {
        a.e.total_cmp(&b.e)
            .then(a.seed.cmp(&b.seed))
            .then(b.dt.total_cmp(&a.dt))
    });
    let study = Study {
        header,
        quick: ctx.quick,
        n,
        nu,
        tolerance,
        seed: 1,
        jobs: ctx.jobs,
        wall: t0.elapsed().as_secs_f64(),
        load_end: report::load_average(),
        runs,
    };
    report::write(
        &ctx.out,
        "convergence.json",
        &serde_json::to_string_pretty(&study)?,
    )?;
    render(ctx, &study)
}

/// Re-draws `convergence.md` and `convergence.png` from the `convergence.json` of an earlier
/// run in `--out`.
pub fn render_from_data(ctx: &Ctx) -> Result<()> {
    let study: Study = report::read_data(&ctx.out, "convergence.json", "convergence")?;
    render(ctx, &study)
}

fn val(r: &Run, name: &str) -> Val {
    r.values.get(name).copied().unwrap_or_default()
}

/// `12.3 ± 0.4`.
fn value_cell(v: Val) -> String {
    match (v.value, v.error) {
        (Some(x), Some(e)) => format!("{} ± {}", sig(x, 3), sig(e, 2)),
        (Some(x), None) => sig(x, 3),
        _ => "—".into(),
    }
}

/// Δt as `3e-3`.
fn dt_cell(dt: f64) -> String {
    format!("{dt:e}")
}

/// The largest Δt from which on (it and every smaller Δt) the deviation from the reference is
/// within twice its uncertainty; None if the first Δt above the reference is already off, or
/// an error bar is missing.
fn converged_from(rows: &[&Run], name: &str) -> Option<f64> {
    let reference = val(rows.last()?, name);
    let mut from = None;
    for r in rows.iter().rev().skip(1) {
        match deviation(val(r, name), reference) {
            Some((rel, Some(unc))) if rel.abs() <= 2.0 * unc => from = Some(r.dt),
            _ => break,
        }
    }
    from
}

fn render(ctx: &Ctx, study: &Study) -> Result<()> {
    let mut md = study.header.clone();
    // The Δt grid (seed 1); the other seeds only in their own section.
    let all_runs = &study.runs;
    let grid: Vec<&Run> = all_runs.iter().filter(|r| r.seed == 1).collect();
    let seeded: Vec<&Run> = all_runs.iter().filter(|r| r.seed != 1).collect();
    let restitutions: Vec<f64> = {
        let mut v: Vec<f64> = grid.iter().copied().map(|r| r.e).collect();
        v.dedup();
        v
    };
    let dts: Vec<f64> = {
        let mut v: Vec<f64> = grid.iter().copied().map(|r| r.dt).collect();
        v.sort_by(|a, b| b.total_cmp(a));
        v.dedup();
        v
    };
    let dt_min = dts.last().copied().unwrap_or(f64::NAN);
    let warmup = study.runs.first().map_or(0.0, |r| r.warmup);
    let strains: Vec<String> = dts
        .iter()
        .filter_map(|&dt| grid.iter().copied().find(|r| r.dt == dt))
        .map(|r| format!("{} at {}", r.strain, dt_cell(r.dt)))
        .collect();
    md.push_str(&format!(
        "N = {}, ν = {}, bidisperse (diameter ratio 1.4, 50:50, as `scenes/paper_e0_nu080.toml`), \
         γ̇ = 1, solver tolerance {:e} (at most 10 000 sweeps), seed {} for every run (same \
         initial packing). Each run is sheared over {warmup} strain of warm-up in memory, then \
         the measured strain ({}) is recorded to a temporary MCAP file (every step, default \
         writer options), analysed from it by `analyze_run` with the default options (as \
         `grainflow analyze` does; episode threshold ε = 10⁻³ σ) and deleted. Errors are the \
         analysis's (blocking for means, jackknife for derived values). Deviations are relative \
         to the smallest Δt·γ̇ = {} of the same restitution, ± √(σ² + σ_ref²)/|ref|; in \
         parentheses when within twice that (not resolved). Blocking errors have looked \
         optimistic by up to ≈ 2× in `error.md`: read a deviation of less than ≈ 4σ as \
         marginal. {} runs at once, one thread each; total wall time {:.0} s; 1-minute load \
         average {} at the end.\n\n",
        study.n,
        study.nu,
        study.tolerance,
        study.seed,
        strains.join(", "),
        dt_cell(dt_min),
        study.jobs,
        study.wall,
        sig(study.load_end, 2),
    ));
    if study.quick {
        md.push_str(&format!(
            "**`--quick`: N = {} and {} strain per run; these numbers only show that the command \
             works and are not for publication.**\n\n",
            study.n,
            study.runs.first().map_or(0.0, |r| r.strain)
        ));
    }

    // Runs.
    md.push_str("## Runs\n\n");
    let mut t = Table::new(&[
        "e",
        "Δt·γ̇",
        "seed",
        "measured strain",
        "steps analysed",
        "sweeps / step",
        "unconverged steps",
        "max overlap (σ)",
        "simulate + record (s)",
        "analyse (s)",
        "recording (MB)",
        "analysis warnings",
    ]);
    for r in all_runs {
        t.row(vec![
            format!("{}", r.e),
            dt_cell(r.dt),
            format!("{}", r.seed),
            format!("{}", r.strain),
            format!("{}", r.steps_analysed),
            sig(r.sweeps_per_step, 3),
            format!("{:.2} %", 100.0 * r.unconverged_fraction),
            sig(r.max_overlap, 2),
            sig(r.seconds, 3),
            sig(r.analyse_seconds, 3),
            sig(r.bytes as f64 / 1e6, 3),
            match (&r.failure, r.warnings.len()) {
                (Some(f), _) => format!("FAILED: {}", f.replace('|', "/")),
                (None, k) => format!("{k}"),
            },
        ]);
    }
    md.push_str(&t.markdown());
    md.push('\n');
    let warned: Vec<&Run> = study
        .runs
        .iter()
        .filter(|r| !r.warnings.is_empty())
        .collect();
    if !warned.is_empty() {
        md.push_str(
            "Warnings of the analysis (error bars they flag are lower bounds):

",
        );
        for r in warned {
            md.push_str(&format!(
                "- e = {}, Δt·γ̇ = {}, seed {}: {}\n",
                r.e,
                dt_cell(r.dt),
                r.seed,
                r.warnings.join("; ")
            ));
        }
        md.push('\n');
    }

    // Summary: deviation at each Δt and where each observable is converged.
    md.push_str(&format!(
        "## Summary\n\nDeviation from Δt·γ̇ = {} per observable and restitution, and the largest \
         Δt·γ̇ from which on every deviation is within 2σ (\"never\": already resolved at the \
         next-to-smallest Δt). Episode definitions first, the old per-step ones marked \
         *per step*.{}\n\n",
        dt_cell(dt_min),
        match seed_spread_ratio(&grid, &seeded) {
            Some((k, name, e, dt)) => format!(
                " **The 2σ criterion uses one run's error bars, which are optimistic here:** over \
                 four initial packings (section \"Spread over initial packings\") the standard \
                 deviation is up to {k:.1} × the mean error bar ({name} at e = {e}, Δt·γ̇ = {}), \
                 so a \"never\" can be a fluctuation of the reference run rather than a Δt \
                 effect; the seed means compared there do not have that problem.",
                dt_cell(dt)
            ),
            None => String::new(),
        }
    ));
    let mut head: Vec<String> = vec!["observable".into(), "e".into()];
    head.extend(
        dts.iter()
            .take(dts.len().saturating_sub(1))
            .map(|d| dt_cell(*d)),
    );
    head.push(format!("value at {}", dt_cell(dt_min)));
    head.push("within 2σ from Δt·γ̇ ≤".into());
    let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut summary = Table::new(&head_ref);
    let mut summary_rows: Vec<(String, &str)> = Vec::new();
    for (new, old, label) in PAIRS {
        let short = label.split(' ').next().unwrap_or(label);
        summary_rows.push((format!("{short} (episodes)"), new));
        summary_rows.push((format!("{short} *per step*"), old));
    }
    for (name, label) in EPISODE_ONLY.iter().chain(DYNAMICS.iter()) {
        summary_rows.push(((*label).to_owned(), name));
    }
    for (label, name) in &summary_rows {
        for &e in &restitutions {
            let rows: Vec<&Run> = grid.iter().copied().filter(|r| r.e == e).collect();
            let Some(reference) = rows.last() else {
                continue;
            };
            let rv = val(reference, name);
            let mut cells = vec![label.clone(), format!("{e}")];
            for r in rows.iter().take(rows.len() - 1) {
                cells.push(deviation_cell(deviation(val(r, name), rv)));
            }
            cells.push(value_cell(rv));
            cells.push(match (rv.value, converged_from(&rows, name)) {
                (None, _) => "—".into(),
                (Some(_), Some(d)) => dt_cell(d),
                (Some(_), None) => "never".into(),
            });
            summary.row(cells);
        }
    }
    md.push_str(&summary.markdown());
    md.push('\n');

    // Per restitution: values side by side.
    let mut panels = Vec::new();
    for &e in &restitutions {
        let rows: Vec<&Run> = grid.iter().copied().filter(|r| r.e == e).collect();
        let Some(reference) = rows.last().copied() else {
            continue;
        };
        md.push_str(&format!(
            "## e = {e}\n\n### Collision-based observables: episodes (new) and per step (old)\n\n\
             Value ± error (deviation from Δt·γ̇ = {}).\n\n",
            dt_cell(reference.dt)
        ));
        let mut head = vec!["Δt·γ̇".to_owned()];
        for (_, _, label) in PAIRS {
            let short = label.split(' ').next().unwrap_or(label);
            head.push(format!("{short} episodes"));
            head.push(format!("{short} per step"));
        }
        let head_ref: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = Table::new(&head_ref);
        let cell = |r: &Run, name: &str| {
            let v = val(r, name);
            if std::ptr::eq(r, reference) {
                format!("{} (ref)", value_cell(v))
            } else {
                format!(
                    "{} ({})",
                    value_cell(v),
                    deviation_cell(deviation(v, val(reference, name)))
                        .trim_start_matches('(')
                        .trim_end_matches(')')
                )
            }
        };
        for r in &rows {
            let mut cells = vec![dt_cell(r.dt)];
            for (new, old, _) in PAIRS {
                cells.push(cell(r, new));
                cells.push(cell(r, old));
            }
            t.row(cells);
        }
        md.push_str(&t.markdown());
        // The old ratios from the per-step means (value only: the two means are correlated).
        md.push_str(
            "\nThe same ratios from the per-step definitions (value only; the two means are \
             correlated, so no error bar is formed here):\n\n",
        );
        let mut t = Table::new(&[
            "Δt·γ̇",
            "p^kt/p^bc episodes",
            "p^kt_steps/p^bc_steps",
            "p^s/p^bc episodes",
            "p^s/p^bc_steps",
        ]);
        let ratio = |r: &Run, a: &str, b: &str| match (val(r, a).value, val(r, b).value) {
            (Some(x), Some(y)) if y != 0.0 => sig(x / y, 3),
            _ => "—".into(),
        };
        for r in &rows {
            t.row(vec![
                dt_cell(r.dt),
                cell(r, "p_kt_over_p_bc"),
                ratio(r, "p_kt_steps", "p_bc_steps"),
                cell(r, "p_s_over_p_bc"),
                ratio(r, "p_s", "p_bc_steps"),
            ]);
        }
        md.push_str(&t.markdown());
        for (title, list) in [
            (
                "Other episode-based observables",
                &EPISODE_ONLY[2..] as &[(&str, &str)],
            ),
            (
                "Dynamics and force correlation (independent of the collision count)",
                &DYNAMICS[..],
            ),
        ] {
            md.push_str(&format!("\n### {title}\n\n"));
            let mut head = vec!["Δt·γ̇"];
            head.extend(list.iter().map(|p| p.1));
            let mut t = Table::new(&head);
            for r in &rows {
                let mut cells = vec![dt_cell(r.dt)];
                cells.extend(list.iter().map(|p| cell(r, p.0)));
                t.row(cells);
            }
            md.push_str(&t.markdown());
        }
        md.push('\n');
        let series: Vec<Series> = PLOTTED
            .iter()
            .map(|&(name, legend, per_step)| Series {
                name: legend.to_owned(),
                points: rows
                    .iter()
                    .filter(|r| !std::ptr::eq(**r, reference))
                    .filter_map(|r| {
                        deviation(val(r, name), val(reference, name))
                            .map(|(rel, _)| (r.dt, rel.abs()))
                    })
                    .collect(),
                line: true,
                hollow: per_step,
                colour: None,
            })
            .collect();
        panels.push((format!("ν = {}, e = {e}", study.nu), series));
    }
    md.push_str(&seed_section(&grid, &seeded, &restitutions));
    md.push_str(&format!(
        "## Plot\n\n![convergence](convergence.png)\n\n|X(Δt) − X(Δt_min)| / |X(Δt_min)| against \
         Δt·γ̇ (Δt_min = {}), log–log, one panel per restitution; hollow markers: the old \
         per-step definitions. A point at the level of its error (tables above) is noise, not \
         a trend.\n",
        dt_cell(dt_min)
    ));
    report::write(&ctx.out, "convergence.md", &md)?;
    plot::loglog_panels(
        &ctx.out.join("convergence.png"),
        &format!(
            "Relative deviation from Δt·γ̇ = {} (N = {}, tolerance {:e})",
            dt_cell(dt_min),
            study.n,
            study.tolerance
        ),
        "Δt·γ̇",
        "|X(Δt) − X(Δt_min)| / |X(Δt_min)|",
        &panels,
    )
    .context("convergence plot")?;
    Ok(())
}

/// Mean, standard deviation over seeds and mean own error bar of `name` over `rows`.
fn seed_stats(rows: &[&Run], name: &str) -> Option<(f64, f64, Option<f64>, usize)> {
    let v: Vec<f64> = rows.iter().filter_map(|r| val(r, name).value).collect();
    let errs: Vec<f64> = rows.iter().filter_map(|r| val(r, name).error).collect();
    if v.len() < 2 {
        return None;
    }
    let k = v.len() as f64;
    let mean = v.iter().sum::<f64>() / k;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
    let err = (!errs.is_empty()).then(|| errs.iter().sum::<f64>() / errs.len() as f64);
    Some((mean, sd, err, v.len()))
}

/// The runs of restitution `e` at `dt` over every seed.
fn seed_rows<'a>(grid: &[&'a Run], seeded: &[&'a Run], e: f64, dt: f64) -> Vec<&'a Run> {
    grid.iter()
        .chain(seeded.iter())
        .copied()
        .filter(|r| r.e == e && r.dt == dt)
        .collect()
}

/// The Δt at which other seeds ran, largest first.
fn seeded_dts(seeded: &[&Run]) -> Vec<f64> {
    let mut v: Vec<f64> = seeded.iter().map(|r| r.dt).collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v.dedup();
    v
}

/// Other initial packings: the spread over seeds against the runs' own error bars, and the
/// seed means compared between the seeded Δt.
fn seed_section(grid: &[&Run], seeded: &[&Run], restitutions: &[f64]) -> String {
    let dts = seeded_dts(seeded);
    if dts.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "## Spread over initial packings\n\nThe runs at Δt·γ̇ = {} from seeds 1 (the grid \
         above) and {}: the standard deviation over seeds, against the mean of the runs' own \
         error bars (blocking / jackknife within one run). Were the error bars right, the two would \
         agree (within the ±40 % scatter of a standard deviation from four runs); a spread well \
         above the error bar means that one run's error bar underestimates its uncertainty (slow \
         fluctuations beyond the measured strain), and deviations between Δt in the tables above \
         must then be read against the spread.\n\n",
        dts.iter()
            .map(|d| dt_cell(*d))
            .collect::<Vec<_>>()
            .join(" and "),
        seeded
            .iter()
            .map(|r| r.seed)
            .collect::<std::collections::BTreeSet<_>>()
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    for &e in restitutions {
        for &dt in &dts {
            let rows = seed_rows(grid, seeded, e, dt);
            if rows.len() < 2 {
                continue;
            }
            md.push_str(&format!("### e = {e}, Δt·γ̇ = {}\n\n", dt_cell(dt)));
            let mut head = vec!["seed"];
            head.extend(SEED_TABLE.iter().map(|p| p.1));
            let mut t = Table::new(&head);
            for r in &rows {
                let mut cells = vec![format!("{}", r.seed)];
                cells.extend(SEED_TABLE.iter().map(|p| value_cell(val(r, p.0))));
                t.row(cells);
            }
            let mut mean_row = vec!["mean ± sd over seeds".to_owned()];
            let mut spread = vec!["sd over seeds / mean".to_owned()];
            let mut own = vec!["mean error bar / mean".to_owned()];
            for (name, _) in SEED_TABLE {
                match seed_stats(&rows, name) {
                    Some((mean, sd, err, _)) => {
                        mean_row.push(format!("{} ± {}", sig(mean, 3), sig(sd, 2)));
                        spread.push(format!("{:.1} %", 100.0 * sd / mean.abs()));
                        own.push(err.map_or("—".into(), |err| {
                            format!("{:.1} %", 100.0 * err / mean.abs())
                        }));
                    }
                    None => {
                        mean_row.push("—".into());
                        spread.push("—".into());
                        own.push("—".into());
                    }
                }
            }
            t.row(mean_row);
            t.row(spread);
            t.row(own);
            md.push_str(&t.markdown());
            md.push('\n');
        }
    }
    // Seed means at the larger Δt against those at the smallest: a convergence test that does
    // not rest on one reference run.
    if dts.len() >= 2 {
        let (a, b) = (dts[0], dts[dts.len() - 1]);
        md.push_str(&format!(
            "### Seed means: Δt·γ̇ = {} against {}\n\n(mean(Δt) − mean(Δt_min)) / |mean(Δt_min)| \
             ± √(sd² / k + sd_min² / k_min) / |mean(Δt_min)| from the spread over the k seeds (not \
             from the runs' error bars); in parentheses when within twice that.\n\n",
            dt_cell(a),
            dt_cell(b)
        ));
        let mut head = vec!["e"];
        head.extend(SEED_TABLE.iter().map(|p| p.1));
        let mut t = Table::new(&head);
        for &e in restitutions {
            let (ra, rb) = (seed_rows(grid, seeded, e, a), seed_rows(grid, seeded, e, b));
            let mut cells = vec![format!("{e}")];
            for (name, _) in SEED_TABLE {
                cells.push(match (seed_stats(&ra, name), seed_stats(&rb, name)) {
                    (Some((ma, sa, _, ka)), Some((mb, sb, _, kb))) if mb != 0.0 => {
                        let rel = (ma - mb) / mb.abs();
                        let unc = (sa * sa / ka as f64 + sb * sb / kb as f64).sqrt() / mb.abs();
                        deviation_cell(Some((rel, Some(unc))))
                    }
                    _ => "—".into(),
                });
            }
            t.row(cells);
        }
        md.push_str(&t.markdown());
        md.push('\n');
    }
    md
}

/// The largest ratio (standard deviation over seeds) / (mean error bar) of the seed tables,
/// with its observable, restitution and Δt.
fn seed_spread_ratio(grid: &[&Run], seeded: &[&Run]) -> Option<(f64, &'static str, f64, f64)> {
    let mut best: Option<(f64, &'static str, f64, f64)> = None;
    let mut es: Vec<f64> = seeded.iter().map(|r| r.e).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    for dt in seeded_dts(seeded) {
        for &e in &es {
            let rows = seed_rows(grid, seeded, e, dt);
            for (name, label) in SEED_TABLE {
                if let Some((_, sd, Some(err), _)) = seed_stats(&rows, name)
                    && err > 0.0
                    && best.is_none_or(|b| sd / err > b.0)
                {
                    best = Some((sd / err, label, e, dt));
                }
            }
        }
    }
    best
}
