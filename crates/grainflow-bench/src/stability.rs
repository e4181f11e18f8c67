//! `grainflow bench stability`: the hard cases of rigid-grain solvers, run long (the quick
//! versions with asserted bounds are `crates/grainflow-sim/tests/hard_cases.rs`).
//!
//! For each case: the fraction of steps whose solver converged, the largest end-of-step overlap,
//! an energy or temperature drift where one applies, whether anything non-finite appeared
//! (never allowed), and, for every case, the steps in which a grain with at least two contacts
//! crossed the sheared boundary (and the largest overlap in those steps).

use std::time::Instant;

use anyhow::Result;
use grainflow_sim::{FnSink, StepView, World, run_scene};

use super::Ctx;
use super::report::{self, Spec, Table, sig};

/// What drift a case reports.
#[derive(Clone, Copy, PartialEq)]
enum Drift {
    /// Elastic unsheared: relative change of the kinetic energy over the run.
    Energy,
    /// Sheared: δv² of the last tenth against the second tenth (a steady state gives ≈ 0).
    Temperature,
}

struct Case {
    name: &'static str,
    spec: Spec,
    drift: Drift,
}

#[derive(Default)]
struct Outcome {
    steps: u64,
    converged: u64,
    max_overlap: f64,
    non_finite: bool,
    drift: Option<f64>,
    /// Steps with a grain of ≥ 2 contacts crossing the sheared boundary.
    cluster_crossings: u64,
    crossing_overlap: f64,
    wall: f64,
    /// Step index of the first step that did not converge.
    first_unconverged: Option<u64>,
    failure: Option<String>,
    wraps: f64,
}

fn cases(quick: bool) -> Vec<Case> {
    let n = if quick { 200 } else { 1000 };
    let s = if quick { 0.1 } else { 3.0 };
    let sheared = |nu, e, dt, strain| Spec::sheared(n, nu, e, dt, strain);
    let mut poly = sheared(0.8, 0.5, 1e-3, s);
    poly.grains = "distribution = \"polydisperse\"\npolydispersity = 0.5".into();
    let mut elastic_box = sheared(0.8, 1.0, 1e-3, if quick { 0.2 } else { 5.0 });
    elastic_box.shear_rate = 0.0;
    elastic_box.initial_temperature = 1.0;
    let mut elastic_fixed = sheared(0.8, 1.0, 1e-3, s);
    elastic_fixed.stepping = Some("fixed");
    let mut long = Spec::sheared(100, 0.7, 0.9, 1e-3, if quick { 20.0 } else { 2000.0 });
    long.seed = 3;
    vec![
        Case {
            name: "e = 0, ν = 0.82",
            spec: sheared(0.82, 0.0, 1e-3, s),
            drift: Drift::Temperature,
        },
        Case {
            name: "e = 0, ν = 0.83",
            spec: sheared(0.83, 0.0, 1e-3, s),
            drift: Drift::Temperature,
        },
        Case {
            name: "large Δt·γ̇ = 10⁻², ν = 0.8, e = 0.5",
            spec: sheared(0.8, 0.5, 1e-2, s),
            drift: Drift::Temperature,
        },
        Case {
            name: "large Δt·γ̇ = 3·10⁻², ν = 0.8, e = 0.5",
            spec: sheared(0.8, 0.5, 3e-2, s),
            drift: Drift::Temperature,
        },
        Case {
            name: "e = 1, ν = 0.8, sheared, fixed Δt",
            spec: elastic_fixed,
            drift: Drift::Temperature,
        },
        Case {
            name: "e = 1, ν = 0.8, sheared, adaptive Δt (its default)",
            spec: sheared(0.8, 1.0, 1e-3, s),
            drift: Drift::Temperature,
        },
        Case {
            name: "e = 1, ν = 0.8, unsheared box, T₀ = 1",
            spec: elastic_box,
            drift: Drift::Energy,
        },
        Case {
            name: "polydisperse, diameter ratio 3, ν = 0.8, e = 0.5",
            spec: poly,
            drift: Drift::Temperature,
        },
        Case {
            name: "long strain (N = 100, ν = 0.7, e = 0.9)",
            spec: long,
            drift: Drift::Temperature,
        },
    ]
}

fn run_case(c: &Case) -> Result<Outcome> {
    let scene = c.spec.resolve()?;
    let mut world = World::new(&scene)?;
    let n = scene.grain_count();
    let (ly, g) = (scene.box_y, scene.shear_rate);
    let mut o = Outcome::default();
    let mut prev_y: Vec<f64> = world.view().grains.y.to_vec();
    let e0 = world.fluctuating_kinetic_energy();
    let mut last_ke = e0;
    let mut degree = vec![0u32; n];
    let mut tenths = [(0.0, 0u64); 10];
    // Tenths of the run by time (fixed and adaptive steps alike).
    let end = scene.end_time;
    let t0 = Instant::now();
    let r = run_scene(
        &mut world,
        &scene,
        &mut FnSink(|s: &StepView<'_>| {
            o.steps += 1;
            o.converged += u64::from(s.solver.converged);
            if !s.solver.converged && o.first_unconverged.is_none() {
                o.first_unconverged = Some(s.step);
            }
            o.max_overlap = o.max_overlap.max(s.solver.max_overlap);
            let gr = &s.grains;
            if !(gr
                .x
                .iter()
                .chain(gr.y)
                .chain(gr.vx)
                .chain(gr.vy)
                .all(|v| v.is_finite())
                && s.contacts.impulse.iter().all(|v| v.is_finite()))
            {
                o.non_finite = true;
            }
            degree.iter_mut().for_each(|d| *d = 0);
            for (&i, &j) in s.contacts.i.iter().zip(s.contacts.j) {
                degree[i as usize] += 1;
                degree[j as usize] += 1;
            }
            let crossing = (0..n).any(|k| degree[k] >= 2 && (gr.y[k] - prev_y[k]).abs() > 0.5 * ly);
            if crossing {
                o.cluster_crossings += 1;
                o.crossing_overlap = o.crossing_overlap.max(s.solver.max_overlap);
            }
            prev_y.copy_from_slice(gr.y);
            let h = 0.5 * ly;
            let dv2 = (0..n)
                .map(|k| (gr.vx[k] - g * (gr.y[k] - h)).powi(2) + gr.vy[k].powi(2))
                .sum::<f64>()
                / n as f64;
            let b = ((s.time / end * 10.0).ceil() as usize).clamp(1, 10) - 1;
            tenths[b].0 += dv2;
            tenths[b].1 += 1;
            last_ke = s.diagnostics.kinetic_energy;
        }),
        None,
    );
    o.wall = t0.elapsed().as_secs_f64();
    if let Err(e) = r {
        o.failure = Some(e.to_string());
    }
    o.wraps = (g * scene.box_y * end) / scene.box_x;
    o.drift = Some(match c.drift {
        Drift::Energy => (last_ke - e0) / e0,
        Drift::Temperature => {
            let m = |k: usize| tenths[k].0 / tenths[k].1.max(1) as f64;
            (m(9) - m(1)) / m(1)
        }
    });
    Ok(o)
}

/// Runs the suite and writes `stability.md`.
pub fn run(ctx: &Ctx, relaxation_rule: Option<&'static str>) -> Result<()> {
    let mut cases = cases(ctx.quick);
    for c in &mut cases {
        c.spec.relaxation_rule = relaxation_rule;
    }
    let t0 = Instant::now();
    let outcomes = super::parallel_map(ctx.jobs, &cases, |c| {
        let r = run_case(c);
        errln!(
            "stability: {} done ({:.0} s)",
            c.name,
            t0.elapsed().as_secs_f64()
        );
        r
    });
    let mut md = report::header(
        "Stability on hard cases",
        &format!(
            "grainflow bench stability{}{}",
            if ctx.quick { " --quick" } else { "" },
            relaxation_rule.map_or(String::new(), |r| format!(" --relaxation-rule {r}"))
        ),
        ctx.quick,
    );
    md.push_str(&format!(
        "Relaxation rule: {}. ",
        relaxation_rule.map_or("the scene default".to_owned(), |r| format!(
            "`{r}` in every case"
        ))
    ));
    md.push_str(
        "Tolerance 10⁻⁴ (the default), at most 5000 sweeps per step, bidisperse 1.4 unless stated. Drift: for \
         the unsheared elastic box, the relative change of the kinetic energy over the run \
         (exactly conserved by the continuous dynamics); for sheared cases, the relative change \
         of δv² between the second and the last tenth of the run (≈ 0 in a steady state, growing \
         for e = 1 where nothing dissipates the shear heating). Cluster crossings: steps in \
         which a grain with ≥ 2 contacts crossed the sheared boundary.\n\n",
    );
    let mut t = Table::new(&[
        "case",
        "N",
        "strain (time)",
        "offset wraps",
        "steps",
        "converged",
        "first unconverged at strain (time)",
        "max overlap (σ)",
        "drift",
        "non-finite",
        "cluster crossings (max overlap there)",
        "wall (s)",
    ]);
    for (c, r) in cases.iter().zip(outcomes) {
        let o = r?;
        t.row(vec![
            c.name.into(),
            c.spec.n.to_string(),
            sig(c.spec.length, 3),
            sig(o.wraps, 3),
            o.steps.to_string(),
            format!(
                "{:.2} %",
                100.0 * o.converged as f64 / o.steps.max(1) as f64
            ),
            o.first_unconverged
                .map_or("—".into(), |k| sig(k as f64 * c.spec.dt, 3)),
            sig(o.max_overlap, 2),
            o.drift.map_or("—".into(), |d| {
                if d.abs() < 10.0 {
                    format!("{:+.2} %", 100.0 * d)
                } else {
                    format!("× {}", sig(1.0 + d, 2))
                }
            }),
            if o.non_finite || o.failure.is_some() {
                format!("**yes** {}", o.failure.unwrap_or_default())
            } else {
                "no".into()
            },
            format!("{} ({})", o.cluster_crossings, sig(o.crossing_overlap, 2)),
            sig(o.wall, 3),
        ]);
    }
    md.push_str(&t.markdown());
    report::write(&ctx.out, "stability.md", &md)?;
    Ok(())
}
