//! `grainflow bench error`: speed against error (issue 6).
//!
//! For two reference scenes (N = 1000 bidisperse: "dilute" ν = 0.7, e = 0.92 and "dense"
//! ν = 0.8, e = 0) and a grid of Δt·γ̇ × solver tolerance, every point starts from the same
//! packing (same seed), is sheared over a warm-up strain at its own settings, and is then
//! measured over a fixed strain: wall seconds per unit strain, sweeps per step, and the
//! steady-state p^s, s^s, p^bc, δv² and ω (docs/observables.md) with blocking error bars. Each
//! mean is compared with the reference point of its scene (smallest Δt, tightest tolerance):
//! relative error and its statistical uncertainty √(σ² + σ_ref²)/|ref|. A difference within
//! twice that uncertainty is *not resolved* and printed in parentheses.

use std::time::Instant;

use anyhow::{Context, Result};
use grainflow_analysis::stats::Blocked;
use grainflow_sim::{FnSink, World, run_until};
use serde::{Deserialize, Serialize};

use super::Ctx;
use super::plot::{self, Series};
use super::probe::{OBSERVABLES, Probe};
use super::report::{self, Spec, Table, sig};

/// The observables that depend on the configuration and velocities only (not on how
/// collisions are counted per step): their recommendation is given separately.
const CONFIGURATIONAL: [&str; 3] = ["p_s", "s_s", "dv2"];

/// One reference scene of the study.
#[derive(Clone, Serialize, Deserialize)]
struct SceneDef {
    name: String,
    nu: f64,
    e: f64,
    warmup: f64,
    strain: f64,
}

/// One grid point's result.
#[derive(Serialize, Deserialize)]
struct Outcome {
    scene: String,
    dt: f64,
    tolerance: f64,
    /// Wall seconds per unit strain over the measured strain.
    seconds_per_strain: f64,
    sweeps_per_step: f64,
    unconverged_fraction: f64,
    max_overlap: f64,
    /// Mean and blocking error per observable (OBSERVABLES order); None if the run failed.
    means: Vec<Option<(f64, f64)>>,
    /// Why the run stopped early, if it did.
    failure: Option<String>,
}

fn run_point(n: usize, s: &SceneDef, dt: f64, tol: f64) -> Result<Outcome> {
    let mut spec = Spec::sheared(n, s.nu, s.e, dt, s.warmup + s.strain);
    spec.tolerance = tol;
    let scene = spec.resolve()?;
    let warm_steps = (s.warmup / dt).round() as u64;
    let mut world = World::new(&scene)?;
    let mut probe = Probe::new(&scene, warm_steps + 1);
    let mut failure = None;
    let mut wall = 0.0;
    {
        let mut sink = FnSink(|v: &grainflow_sim::StepView<'_>| probe.observe(v));
        if let Err(e) = run_until(&mut world, warm_steps, 0, &mut sink, None) {
            failure = Some(format!("warm-up: {e}"));
        } else {
            let t0 = Instant::now();
            if let Err(e) = run_until(&mut world, scene.total_steps, 0, &mut sink, None) {
                failure = Some(format!("{e}"));
            }
            wall = t0.elapsed().as_secs_f64();
        }
    }
    let measured_strain = probe.measured as f64 * dt;
    let means = if failure.is_some() {
        vec![None; OBSERVABLES.len()]
    } else {
        probe
            .means()
            .into_iter()
            .map(|b| b.map(|Blocked { mean, error, .. }| (mean, error)))
            .collect()
    };
    Ok(Outcome {
        scene: s.name.clone(),
        dt,
        tolerance: tol,
        seconds_per_strain: wall / measured_strain.max(f64::MIN_POSITIVE),
        sweeps_per_step: probe.sweeps as f64 / probe.measured.max(1) as f64,
        unconverged_fraction: probe.unconverged as f64 / probe.steps.max(1) as f64,
        max_overlap: probe.max_overlap,
        means,
        failure,
    })
}

/// Runs the study and writes `error.md`, `error.json` and `error.png`.
pub fn run(ctx: &Ctx) -> Result<()> {
    let (n, scenes, dts, tols): (usize, Vec<SceneDef>, Vec<f64>, Vec<f64>) = if ctx.quick {
        (
            200,
            vec![
                SceneDef {
                    name: "dilute".into(),
                    nu: 0.7,
                    e: 0.92,
                    warmup: 0.2,
                    strain: 0.5,
                },
                SceneDef {
                    name: "dense".into(),
                    nu: 0.8,
                    e: 0.0,
                    warmup: 0.2,
                    strain: 0.5,
                },
            ],
            vec![1e-2, 1e-3, 1e-4],
            vec![1e-2, 1e-8],
        )
    } else {
        (
            1000,
            vec![
                SceneDef {
                    name: "dilute".into(),
                    nu: 0.7,
                    e: 0.92,
                    warmup: 2.0,
                    strain: 20.0,
                },
                SceneDef {
                    name: "dense".into(),
                    nu: 0.8,
                    e: 0.0,
                    warmup: 1.0,
                    strain: 5.0,
                },
            ],
            vec![1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 1e-5],
            vec![1e-2, 1e-4, 1e-6, 1e-8],
        )
    };
    let (dt_ref, tol_ref) = (
        dts.iter().copied().fold(f64::INFINITY, f64::min),
        tols.iter().copied().fold(f64::INFINITY, f64::min),
    );
    // The smallest Δt is run at the tightest tolerance only (it is the reference).
    let mut points: Vec<(usize, f64, f64)> = Vec::new();
    for (k, _) in scenes.iter().enumerate() {
        for &dt in &dts {
            for &tol in &tols {
                if dt == dt_ref && tol != tol_ref {
                    continue;
                }
                points.push((k, dt, tol));
            }
        }
    }
    // Longest first (≈ steps × sweeps), so that the workers finish together.
    points.sort_by(|a, b| {
        let cost = |p: &(usize, f64, f64)| {
            (scenes[p.0].warmup + scenes[p.0].strain) / p.1 * (1.0 - p.2.log10())
        };
        cost(b).total_cmp(&cost(a))
    });
    let started = report::header(
        "Speed against error",
        &format!(
            "grainflow bench error{}",
            if ctx.quick { " --quick" } else { "" }
        ),
        ctx.quick,
    );
    let t0 = Instant::now();
    let runs = super::parallel_map(ctx.jobs, &points, |&(s, dt, tol)| {
        let o = run_point(n, &scenes[s], dt, tol)?;
        eprintln!(
            "[{:>5.0} s] {} Δt·γ̇ = {dt:e}, tol = {tol:e}: {:.2} s/strain, {:.1} sweeps/step{}",
            t0.elapsed().as_secs_f64(),
            o.scene,
            o.seconds_per_strain,
            o.sweeps_per_step,
            o.failure
                .as_deref()
                .map(|f| format!(" — FAILED: {f}"))
                .unwrap_or_default()
        );
        Ok::<_, anyhow::Error>(o)
    });
    let mut results = runs.into_iter().collect::<Result<Vec<Outcome>>>()?;
    results.sort_by(|a, b| {
        (&a.scene, -a.dt, -a.tolerance)
            .partial_cmp(&(&b.scene, -b.dt, -b.tolerance))
            .unwrap_or(std::cmp::Ordering::Equal)
    });

    let study = Study {
        header: started,
        n,
        scenes,
        dt_ref,
        tol_ref,
        jobs: ctx.jobs,
        wall: t0.elapsed().as_secs_f64(),
        results,
    };
    report::write(
        &ctx.out,
        "error.json",
        &serde_json::to_string_pretty(&study)?,
    )?;
    render(ctx, &study)
}

/// Everything the report is drawn from (`error.json`).
#[derive(Serialize, Deserialize)]
struct Study {
    header: String,
    n: usize,
    scenes: Vec<SceneDef>,
    dt_ref: f64,
    tol_ref: f64,
    jobs: usize,
    wall: f64,
    results: Vec<Outcome>,
}

/// Re-draws `error.md` and `error.png` from the `error.json` of an earlier run in `--out`.
pub fn render_from_data(ctx: &Ctx) -> Result<()> {
    let p = ctx.out.join("error.json");
    let text = std::fs::read_to_string(&p).with_context(|| {
        format!(
            "cannot read {} (run `grainflow bench error` first)",
            p.display()
        )
    })?;
    let study: Study = serde_json::from_str(&text)
        .with_context(|| format!("{} is not the data of `grainflow bench error`", p.display()))?;
    render(ctx, &study)
}

fn render(ctx: &Ctx, study: &Study) -> Result<()> {
    let Study {
        header,
        n,
        scenes,
        dt_ref,
        tol_ref,
        jobs,
        wall,
        results,
    } = study;
    let (n, dt_ref, tol_ref) = (*n, *dt_ref, *tol_ref);
    let mut md = header.clone();
    md.push_str(&format!(
        "N = {n}, bidisperse (diameter ratio 1.4, 50:50), γ̇ = 1, seed 1 for every point (same \
         initial packing). Each point is sheared over a warm-up strain at its own settings, then \
         measured. Errors are relative to the scene's reference point (Δt·γ̇ = {dt_ref:e}, \
         tolerance {tol_ref:e}); ± is the statistical uncertainty √(σ² + σ_ref²)/|ref| from \
         blocking; a value in parentheses is within 2 × that uncertainty, i.e. not resolved. \
         Cost is wall seconds per unit strain of the measured part (one thread per run, {jobs} runs \
         at once). Total wall time of the study: {wall:.0} s.\n\n"
    ));
    let mut plot_series = Vec::new();
    let mut recommend = String::new();
    for s in scenes {
        let rows: Vec<&Outcome> = results.iter().filter(|o| o.scene == s.name).collect();
        let Some(reference) = rows
            .iter()
            .find(|o| o.dt == dt_ref && o.tolerance == tol_ref && o.failure.is_none())
        else {
            md.push_str(&format!("## {}\n\nThe reference point failed.\n\n", s.name));
            continue;
        };
        md.push_str(&format!(
            "## {} scene: ν = {}, e = {} (warm-up strain {}, measured strain {})\n\n",
            s.name, s.nu, s.e, s.warmup, s.strain
        ));
        let mut head = vec![
            "Δt·γ̇",
            "tolerance",
            "s / strain",
            "sweeps / step",
            "unconverged",
            "max overlap (σ)",
        ];
        head.extend(OBSERVABLES.iter().map(|o| match *o {
            "p_s" => "p^s error",
            "s_s" => "s^s error",
            "p_bc" => "p^bc error",
            "dv2" => "δv² error",
            _ => "ω error",
        }));
        head.push("max resolved |error|");
        let mut t = Table::new(&head);
        let mut front = Vec::new();
        let mut all_pts = Vec::new();
        for o in &rows {
            let mut cells = vec![
                format!("{:e}", o.dt),
                format!("{:e}", o.tolerance),
                sig(o.seconds_per_strain, 3),
                sig(o.sweeps_per_step, 3),
                format!("{:.1} %", 100.0 * o.unconverged_fraction),
                sig(o.max_overlap, 2),
            ];
            let mut worst: f64 = 0.0;
            let mut worst_cfg: f64 = 0.0;
            let mut worst_any: f64 = 0.0;
            let mut worst_any_cfg: f64 = 0.0;
            for (k, m) in o.means.iter().enumerate() {
                let (Some((m, e)), Some((r, er))) = (m, reference.means[k]) else {
                    cells.push("—".into());
                    continue;
                };
                if std::ptr::eq(*o, *reference) {
                    cells.push(format!("ref {} ± {}", sig(r, 4), sig(er, 2)));
                    continue;
                }
                let rel = (m - r) / r.abs();
                let unc = (e * e + er * er).sqrt() / r.abs();
                worst_any = worst_any.max(rel.abs());
                if CONFIGURATIONAL.contains(&OBSERVABLES[k]) {
                    worst_any_cfg = worst_any_cfg.max(rel.abs());
                }
                if rel.abs() > 2.0 * unc {
                    worst = worst.max(rel.abs());
                    if CONFIGURATIONAL.contains(&OBSERVABLES[k]) {
                        worst_cfg = worst_cfg.max(rel.abs());
                    }
                    cells.push(format!("{:+.2} % ± {:.2}", 100.0 * rel, 100.0 * unc));
                } else {
                    cells.push(format!("({:+.2} % ± {:.2})", 100.0 * rel, 100.0 * unc));
                }
            }
            cells.push(if o.failure.is_some() {
                "failed".into()
            } else if std::ptr::eq(*o, *reference) {
                "—".into()
            } else {
                format!("{:.2} %", 100.0 * worst)
            });
            t.row(cells);
            if o.failure.is_none() && !std::ptr::eq(*o, *reference) {
                // Plotted: the largest error, resolved or not (an upper estimate either way).
                all_pts.push((
                    o.seconds_per_strain,
                    100.0 * worst_any.max(1e-4),
                    o,
                    worst,
                    worst_cfg,
                    100.0 * worst_any_cfg.max(1e-4),
                ));
            }
        }
        md.push_str(&t.markdown());
        // Pareto front of the configurational error: points no other point beats in both
        // cost and error.
        for p in &all_pts {
            if !all_pts.iter().any(|q| q.0 < p.0 && q.5 < p.5) {
                front.push((p.0, p.5));
            }
        }
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Recommendations: the cheapest converged point whose resolved errors are all below
        // 1 %, over all five observables and over the configurational ones.
        for (what, pick) in [
            ("all five observables", 3usize),
            ("p^s, s^s and δv²", 4usize),
        ] {
            let best = all_pts
                .iter()
                .filter(|p| {
                    (if pick == 3 { p.3 } else { p.4 }) < 0.01 && p.2.unconverged_fraction == 0.0
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            recommend.push_str(&match best {
                Some(b) => format!(
                    "- {}, {what}: cheapest point with every resolved error below 1 % and every \
                     step converged: Δt·γ̇ = {:e}, tolerance {:e} ({} s per unit strain; the \
                     reference costs {}).\n",
                    s.name,
                    b.2.dt,
                    b.2.tolerance,
                    sig(b.0, 3),
                    sig(reference.seconds_per_strain, 3)
                ),
                None => format!(
                    "- {}, {what}: no point of the grid other than the reference has every \
                     resolved error below 1 %.\n",
                    s.name
                ),
            });
        }
        md.push('\n');
        plot_series.push(Series {
            name: format!("{} (ν = {}, e = {}): all five", s.name, s.nu, s.e),
            points: all_pts.iter().map(|p| (p.0, p.1)).collect(),
            line: false,
            hollow: true,
        });
        plot_series.push(Series {
            name: format!("{}: p^s, s^s, δv²", s.name),
            points: all_pts.iter().map(|p| (p.0, p.5)).collect(),
            line: false,
            hollow: false,
        });
        plot_series.push(Series {
            name: format!("{}: Pareto front of p^s, s^s, δv²", s.name),
            points: front,
            line: true,
            hollow: false,
        });
    }
    md.push_str("## Choice\n\n");
    md.push_str(&recommend);
    md.push_str(
        "\n![error against cost](error.png)\n\nThe plot shows, per point, the largest relative \
         error (resolved or not, so an upper estimate where the difference is within the \
         statistical noise) against wall seconds per unit strain: hollow circles over all five \
         observables, filled over p^s, s^s and δv²; the lines join the Pareto-optimal points of \
         the latter.\n",
    );
    report::write(&ctx.out, "error.md", &md)?;
    plot::loglog(
        &ctx.out.join("error.png"),
        "Speed against error (N = 1000)",
        "wall seconds per unit strain",
        "largest relative error (%)",
        &plot_series,
    )?;
    Ok(())
}
