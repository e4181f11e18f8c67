//! `grainflow bench error`: speed against error (issue 6, extended in issue 12).
//!
//! For three reference scenes (N = 1000 bidisperse: "dilute" ν = 0.7, e = 0.92, "dense"
//! ν = 0.8, e = 0 and "dense-elastic" ν = 0.8, e = 0.9) and a grid of Δt·γ̇ × solver tolerance,
//! every point starts from the same packing (same seed), is sheared over a warm-up strain at
//! its own settings, and its measured strain is recorded and analysed from the recording
//! (`recorded::simulate_and_analyse`): wall seconds per unit strain (simulation + recording),
//! sweeps per step, and the steady-state p^s, s^s, δv², the collision-episode p^bc, ω and
//! p^kt/p^bc, and for comparison the old per-step p^bc and ω (docs/observables.md), with the
//! analysis's error bars. Each mean is compared with the reference point of its scene (small
//! Δt, tight tolerance): relative error and its statistical uncertainty √(σ² + σ_ref²)/|ref|.
//! A difference within twice that uncertainty is *not resolved* and printed in parentheses.

use std::time::Instant;

use std::collections::BTreeMap;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::Ctx;
use super::plot::{self, Series};
use super::recorded::{Val, simulate_and_analyse};
use super::report::{self, Spec, Table, sig};

/// What an observable's error means for the choice of Δt and tolerance.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Depends on the configuration and velocities only.
    Configurational,
    /// Counted per collision episode: converges in Δt.
    Episode,
    /// The old per-step definitions: grow without bound in dense flow as Δt → 0; shown for
    /// comparison, never part of a recommendation.
    PerStep,
}

/// The compared observables: summary name, column label, kind.
const COMPARED: [(&str, &str, Kind); 8] = [
    ("p_s", "p^s", Kind::Configurational),
    ("s_s", "s^s", Kind::Configurational),
    ("dv2", "δv²", Kind::Configurational),
    ("p_bc", "p^bc", Kind::Episode),
    ("omega", "ω", Kind::Episode),
    ("p_kt_over_p_bc", "p^kt/p^bc", Kind::Episode),
    ("p_bc_steps", "p^bc per step", Kind::PerStep),
    ("omega_steps", "ω per step", Kind::PerStep),
];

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
    /// Wall seconds per unit strain over the measured strain (simulation + recording).
    seconds_per_strain: f64,
    sweeps_per_step: f64,
    unconverged_fraction: f64,
    max_overlap: f64,
    /// Value and error per compared observable (empty if the run failed).
    values: BTreeMap<String, Val>,
    /// Wall seconds of the analysis of the recording.
    analyse_seconds: f64,
    /// Why the run stopped early, if it did.
    failure: Option<String>,
}

fn run_point(n: usize, s: &SceneDef, dt: f64, tol: f64) -> Result<Outcome> {
    let mut spec = Spec::sheared(n, s.nu, s.e, dt, s.warmup + s.strain);
    spec.tolerance = tol;
    let names: Vec<&str> = COMPARED.iter().map(|c| c.0).collect();
    let m = simulate_and_analyse(&spec, s.warmup, &names)?;
    let p = &m.probe;
    let measured_strain = p.measured as f64 * dt;
    Ok(Outcome {
        scene: s.name.clone(),
        dt,
        tolerance: tol,
        seconds_per_strain: m.seconds / measured_strain.max(f64::MIN_POSITIVE),
        sweeps_per_step: p.sweeps as f64 / p.measured.max(1) as f64,
        unconverged_fraction: p.unconverged as f64 / p.steps.max(1) as f64,
        max_overlap: p.max_overlap,
        values: m.values,
        analyse_seconds: m.analyse_seconds,
        failure: m.failure,
    })
}

fn scene(name: &str, nu: f64, e: f64, warmup: f64, strain: f64) -> SceneDef {
    SceneDef {
        name: name.into(),
        nu,
        e,
        warmup,
        strain,
    }
}

/// Runs the study and writes `error.md`, `error.json` and `error.png`.
pub fn run(ctx: &Ctx) -> Result<()> {
    // The grid, and the reference point (Δt·γ̇, tolerance) of every scene.
    #[allow(clippy::type_complexity)]
    let (n, scenes, dts, tols, reference): (
        usize,
        Vec<SceneDef>,
        Vec<f64>,
        Vec<f64>,
        (f64, f64),
    ) = if ctx.quick {
        (
            200,
            vec![
                scene("dilute", 0.7, 0.92, 0.1, 0.2),
                scene("dense", 0.8, 0.0, 0.1, 0.2),
                scene("dense-elastic", 0.8, 0.9, 0.1, 0.2),
            ],
            vec![1e-2, 3e-3],
            vec![1e-2, 1e-6],
            (1e-3, 1e-8),
        )
    } else {
        // Issue 6's grid without tolerance 10⁻⁸ (no resolved difference from 10⁻⁶ there)
        // and with 10 instead of 20 measured strain in the dilute scene: every point is now
        // recorded and analysed, and the 10⁻⁵ reference of the dilute scene alone writes
        // ≈ 10⁶ steps.
        (
            1000,
            vec![
                scene("dilute", 0.7, 0.92, 2.0, 10.0),
                scene("dense", 0.8, 0.0, 1.0, 5.0),
                scene("dense-elastic", 0.8, 0.9, 1.0, 5.0),
            ],
            vec![1e-2, 3e-3, 1e-3, 3e-4, 1e-4],
            vec![1e-2, 1e-4, 1e-6],
            (1e-5, 1e-8),
        )
    };
    let (dt_ref, tol_ref) = reference;
    let mut points: Vec<(usize, f64, f64)> = Vec::new();
    for (k, _) in scenes.iter().enumerate() {
        for &dt in &dts {
            for &tol in &tols {
                points.push((k, dt, tol));
            }
        }
        points.push((k, dt_ref, tol_ref));
    }
    // Longest first (≈ steps × sweeps), so that the workers finish together.
    points.sort_by(|a, b| {
        let cost = |p: &(usize, f64, f64)| {
            (scenes[p.0].warmup + scenes[p.0].strain) / p.1 * (1.0 - p.2.log10())
        };
        cost(b).total_cmp(&cost(a))
    });
    let started = report::header("Speed against error", &ctx.command("error"), ctx.quick);
    let t0 = Instant::now();
    let runs = super::parallel_map(ctx.jobs, &points, |&(s, dt, tol)| {
        let o = run_point(n, &scenes[s], dt, tol)?;
        errln!(
            "[{:>5.0} s] {} Δt·γ̇ = {dt:e}, tol = {tol:e}: {:.2} s/strain, {:.1} sweeps/step{}",
            t0.elapsed().as_secs_f64(),
            o.scene,
            o.seconds_per_strain,
            o.sweeps_per_step,
            report::failure_note(o.failure.as_deref())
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
        load_end: report::load_average(),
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
    /// 1-minute load average when the study ended.
    load_end: f64,
    results: Vec<Outcome>,
}

/// Re-draws `error.md` and `error.png` from the `error.json` of an earlier run in `--out`.
pub fn render_from_data(ctx: &Ctx) -> Result<()> {
    let study: Study = report::read_data(&ctx.out, "error.json", "error")?;
    render(ctx, &study)
}

/// A point's comparison with its reference.
struct Compared<'a> {
    o: &'a Outcome,
    /// Per COMPARED observable: (relative error, uncertainty), None where undefined.
    errors: Vec<Option<(f64, f64)>>,
}

impl Compared<'_> {
    /// Largest |error| over the observables of `kinds`, resolved ones only (> 2σ) or all.
    fn worst(&self, kinds: &[Kind], resolved_only: bool) -> (f64, &'static str) {
        let mut w = (0.0, "—");
        for (k, e) in self.errors.iter().enumerate() {
            let Some((rel, unc)) = e else { continue };
            if !kinds.contains(&COMPARED[k].2) || (resolved_only && rel.abs() <= 2.0 * unc) {
                continue;
            }
            if rel.abs() > w.0 {
                w = (rel.abs(), COMPARED[k].1);
            }
        }
        w
    }
}

const CFG: [Kind; 1] = [Kind::Configurational];
const CFG_EPISODE: [Kind; 2] = [Kind::Configurational, Kind::Episode];

fn render(ctx: &Ctx, study: &Study) -> Result<()> {
    let Study {
        header,
        n,
        scenes,
        dt_ref,
        tol_ref,
        jobs,
        wall,
        load_end,
        results,
    } = study;
    let (n, dt_ref, tol_ref) = (*n, *dt_ref, *tol_ref);
    let mut grid_dts: Vec<f64> = results
        .iter()
        .filter(|o| !(o.dt == dt_ref && o.tolerance == tol_ref))
        .map(|o| o.dt)
        .collect();
    grid_dts.sort_by(|a, b| b.total_cmp(a));
    grid_dts.dedup();
    let mut grid_tols: Vec<f64> = results
        .iter()
        .filter(|o| !(o.dt == dt_ref && o.tolerance == tol_ref))
        .map(|o| o.tolerance)
        .collect();
    grid_tols.sort_by(|a, b| b.total_cmp(a));
    grid_tols.dedup();
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut md = header.clone();
    md.push_str(&format!(
        "N = {n}, bidisperse (diameter ratio 1.4, 50:50), γ̇ = 1, seed 1 for every point (same \
         initial packing). Grid: Δt·γ̇ ∈ {{{}}} × tolerance ∈ {{{}}}, plus the reference point \
         Δt·γ̇ = {dt_ref:e}, tolerance {tol_ref:e} of each scene. Each point is sheared over a \
         warm-up strain at its own settings (in memory), then its measured strain is recorded \
         (every step, default writer options, to a temporary file) and analysed from the \
         recording with the default options of `grainflow analyze` (collision episodes at \
         ε = 10⁻³ σ). Errors are relative to the reference point; ± is the statistical \
         uncertainty √(σ² + σ_ref²)/|ref| from the analysis's error bars; a value in parentheses \
         is within 2 × that uncertainty, i.e. not resolved. p^s, s^s, δv² are configurational; \
         p^bc, ω, p^kt/p^bc are counted per collision episode; *p^bc per step* and *ω per step* \
         are the old definitions (`p_bc_steps`, `omega_steps`), which grow without bound as \
         Δt → 0 in dense flow: shown for comparison, left out of every maximum and \
         recommendation. Cost is wall seconds per unit strain of the measured part, simulation \
         and recording (writer thread) together, one simulation thread per run, {jobs} runs at \
         once (the study of issue 6 timed the simulation without recording). Total wall time \
         of the study: {wall:.0} s; 1-minute load average {} at the end.\n\n",
        list(&grid_dts),
        list(&grid_tols),
        sig(*load_end, 2),
    ));
    if !header.contains("--quick") {
        md.push_str(
            "The grid is issue 6's (Δt·γ̇ ∈ {10⁻², 3·10⁻³, 10⁻³, 3·10⁻⁴, 10⁻⁴} × tolerance \
             ∈ {10⁻², 10⁻⁴, 10⁻⁶, 10⁻⁸} against Δt·γ̇ = 10⁻⁵, 20 / 5 strain measured) without \
             tolerance 10⁻⁸ and with 10 measured strain in the dilute scene, for time and disk: \
             each point is now recorded and analysed. `convergence.md` resolves the \
             Δt-dependence of every observable from 3·10⁻³ to 10⁻⁵ at ν = 0.8 (N = 400).\n\n",
        );
    }
    let mut plot_series = Vec::new();
    let mut recommend = String::new();
    let mut defaults = String::new();
    for (scene_index, s) in scenes.iter().enumerate() {
        let rows: Vec<&Outcome> = results.iter().filter(|o| o.scene == s.name).collect();
        let Some(reference) = rows
            .iter()
            .copied()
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
            "Δt·γ̇".to_owned(),
            "tolerance".into(),
            "s / strain".into(),
            "sweeps / step".into(),
            "unconverged".into(),
            "max overlap (σ)".into(),
        ];
        head.extend(COMPARED.iter().map(|c| format!("{} error", c.1)));
        head.push("max resolved \\|error\\| (p^s … p^kt/p^bc)".into());
        let head: Vec<&str> = head.iter().map(String::as_str).collect();
        let mut t = Table::new(&head);
        let mut compared = Vec::new();
        for &o in &rows {
            let mut cells = vec![
                format!("{:e}", o.dt),
                format!("{:e}", o.tolerance),
                sig(o.seconds_per_strain, 3),
                sig(o.sweeps_per_step, 3),
                format!("{:.1} %", 100.0 * o.unconverged_fraction),
                sig(o.max_overlap, 2),
            ];
            let is_ref = std::ptr::eq(o, reference);
            let mut errors = Vec::new();
            for (name, _, _) in COMPARED {
                let v = o.values.get(name).copied().unwrap_or_default();
                let r = reference.values.get(name).copied().unwrap_or_default();
                if is_ref {
                    cells.push(match (r.value, r.error) {
                        (Some(x), Some(e)) => format!("ref {} ± {}", sig(x, 4), sig(e, 2)),
                        (Some(x), None) => format!("ref {}", sig(x, 4)),
                        _ => "—".into(),
                    });
                    errors.push(None);
                    continue;
                }
                let d = match (v.value, v.error, r.value, r.error) {
                    (Some(m), Some(e), Some(r), Some(er)) if r != 0.0 => {
                        Some(((m - r) / r.abs(), (e * e + er * er).sqrt() / r.abs()))
                    }
                    _ => None,
                };
                cells.push(match d {
                    None => "—".into(),
                    Some((rel, unc)) if rel.abs() > 2.0 * unc => {
                        format!("{:+.2} % ± {:.2}", 100.0 * rel, 100.0 * unc)
                    }
                    Some((rel, unc)) => format!("({:+.2} % ± {:.2})", 100.0 * rel, 100.0 * unc),
                });
                errors.push(d);
            }
            let c = Compared { o, errors };
            cells.push(if o.failure.is_some() {
                "failed".into()
            } else if is_ref {
                "—".into()
            } else {
                let (w, name) = c.worst(&CFG_EPISODE, true);
                if w > 0.0 {
                    format!("{:.2} % ({name})", 100.0 * w)
                } else {
                    "none".into()
                }
            });
            t.row(cells);
            if o.failure.is_none() && !is_ref {
                compared.push(c);
            }
        }
        md.push_str(&t.markdown());
        // Pareto front of the configurational error (resolved or not): points no other point
        // beats in both cost and error.
        let cfg_err = |c: &Compared<'_>| 100.0 * c.worst(&CFG, false).0.max(1e-6);
        let mut front: Vec<(f64, f64)> = compared
            .iter()
            .filter(|p| {
                !compared.iter().any(|q| {
                    q.o.seconds_per_strain < p.o.seconds_per_strain && cfg_err(q) < cfg_err(p)
                })
            })
            .map(|p| (p.o.seconds_per_strain, cfg_err(p)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Recommendations: the cheapest converged point whose resolved errors are all below
        // 1 %, over p^s, s^s, δv² and over those plus the episode observables.
        for (what, kinds) in [
            (
                "p^s, s^s, δv² and the episode p^bc, ω, p^kt/p^bc",
                &CFG_EPISODE[..],
            ),
            ("p^s, s^s and δv²", &CFG[..]),
        ] {
            let best = compared
                .iter()
                .filter(|c| c.worst(kinds, true).0 < 0.01 && c.o.unconverged_fraction == 0.0)
                .min_by(|a, b| a.o.seconds_per_strain.total_cmp(&b.o.seconds_per_strain));
            recommend.push_str(&match best {
                Some(b) => format!(
                    "- {}, {what}: cheapest point with every resolved error below 1 % and every \
                     step converged: Δt·γ̇ = {:e}, tolerance {:e} ({} s per unit strain; the \
                     reference costs {}).\n",
                    s.name,
                    b.o.dt,
                    b.o.tolerance,
                    sig(b.o.seconds_per_strain, 3),
                    sig(reference.seconds_per_strain, 3)
                ),
                None => format!(
                    "- {}, {what}: no point of the grid other than the reference has every \
                     resolved error below 1 %.\n",
                    s.name
                ),
            });
        }
        // The shipped defaults.
        match compared
            .iter()
            .find(|c| c.o.dt == 1e-3 && c.o.tolerance == 1e-4)
        {
            Some(c) => {
                let items: Vec<String> = COMPARED
                    .iter()
                    .zip(&c.errors)
                    .filter(|(k, _)| k.2 != Kind::PerStep)
                    .map(|(k, e)| match e {
                        Some((rel, unc)) if rel.abs() > 2.0 * unc => {
                            format!("{} {:+.1} % ± {:.1}", k.1, 100.0 * rel, 100.0 * unc)
                        }
                        Some((rel, unc)) => {
                            format!(
                                "{} ({:+.1} % ± {:.1}, not resolved)",
                                k.1,
                                100.0 * rel,
                                100.0 * unc
                            )
                        }
                        None => format!("{} —", k.1),
                    })
                    .collect();
                let (wc, nc) = c.worst(&CFG, true);
                let (we, ne) = c.worst(&[Kind::Episode], true);
                let verdict = |w: f64, name: &str| {
                    if w == 0.0 {
                        "no resolved error".to_owned()
                    } else {
                        format!(
                            "largest resolved error {:.1} % ({name}): {}",
                            100.0 * w,
                            if w < 0.01 {
                                "within 1 %"
                            } else if w < 0.03 {
                                "1–3 %"
                            } else {
                                "**above 3 %: not converged at the defaults**"
                            }
                        )
                    }
                };
                defaults.push_str(&format!(
                    "- {} (ν = {}, e = {}): {}. Configurational: {}; episode observables: {}.\n",
                    s.name,
                    s.nu,
                    s.e,
                    items.join(", "),
                    verdict(wc, nc),
                    verdict(we, ne)
                ));
            }
            None => defaults.push_str(&format!(
                "- {}: the defaults are not a point of this grid (or failed).\n",
                s.name
            )),
        }
        md.push('\n');
        plot_series.push(Series {
            name: format!("{} (ν = {}, e = {}): all six", s.name, s.nu, s.e),
            points: compared
                .iter()
                .map(|c| {
                    (
                        c.o.seconds_per_strain,
                        100.0 * c.worst(&CFG_EPISODE, false).0.max(1e-6),
                    )
                })
                .collect(),
            line: false,
            hollow: true,
            colour: Some(scene_index),
        });
        plot_series.push(Series {
            name: "p^s, s^s, δv²".into(),
            points: compared
                .iter()
                .map(|c| (c.o.seconds_per_strain, cfg_err(c)))
                .collect(),
            line: false,
            hollow: false,
            colour: Some(scene_index),
        });
        plot_series.push(Series {
            name: "Pareto front of p^s, s^s, δv²".into(),
            points: front,
            line: true,
            hollow: false,
            colour: Some(scene_index),
        });
    }
    md.push_str("## The defaults (Δt·γ̇ = 10⁻³, tolerance 10⁻⁴)\n\n");
    md.push_str(&defaults);
    md.push_str("\n## Choice\n\n");
    md.push_str(&recommend);
    md.push_str(
        "\n![error against cost](error.png)\n\nThe plot shows, per point, the largest relative \
         error (resolved or not, so an upper estimate where the difference is within the \
         statistical noise) against wall seconds per unit strain: hollow circles (\"all six\") over \
         p^s, s^s, δv² and the episode p^bc, ω, p^kt/p^bc, filled over p^s, s^s and δv²; the lines join \
         the Pareto-optimal points of the latter. The per-step definitions are not plotted.\n",
    );
    report::write(&ctx.out, "error.md", &md)?;
    // Legend: one row per scene, in its colour (hollow, filled, front).
    plot::loglog_columns(
        &ctx.out.join("error.png"),
        &format!("Speed against error (N = {n})"),
        "wall seconds per unit strain (simulate + record)",
        "largest relative error (%)",
        &plot_series,
        3,
    )?;
    Ok(())
}
