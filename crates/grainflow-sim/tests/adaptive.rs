//! Adaptive time stepping (`time.stepping = "adaptive"`): an elastic sheared flow, which heats
//! without bound and defeats any fixed Δt, stays converged with bounded overlaps and obeys the
//! work–energy balance with the recorded Δt_n; restarting from any recorded step (time
//! included) or from a killed recording reproduces the uninterrupted run bit for bit.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_format::{Recording, StepRange, StepView, bitwise_eq};
use grainflow_sim::record::{record_to_file, resume};
use grainflow_sim::{FnSink, MemorySink, OwnedStep, World, emit_current, run_scene};
use prost::Message;

/// e = 1 under shear from rest-like initial noise: no dissipation, so the shear heats the
/// flow without bound (δv² grows by orders of magnitude over a few strain).
fn elastic(stepping: &str, strain: f64) -> String {
    format!(
        "seed = 11\n[grains]\ncount = 150\n[flow]\npacking_fraction = 0.75\nrestitution = 1.0\n\
         initial_temperature = 0.5\n[time]\ndt = 1e-3\nstrain = {strain}\n{stepping}\n\
         [solver]\ntolerance = 1e-9\nmax_sweeps = 20000\n[record]\nflush_every_steps = 40\n"
    )
}

const ADAPTIVE: &str = "stepping = \"adaptive\"";

/// The work–energy balance closes only as far as the step resolves the collisions: with the
/// default bound (max_approach = 0.005 σ) ΔE/work − 1 was 0.3–5.5 % over seeds 11–14 and both
/// placements, with 0.002 σ 0.05 % and 0.12 % (seeds 12 and 14), with 0.001 σ 0.01 % and
/// 0.02 % (measured 2026-12-21). So this test runs at 0.002 σ with a 0.5 % bound.
const ADAPTIVE_FINE: &str = "stepping = \"adaptive\"\nmax_approach = 0.002";

#[test]
fn adaptive_steps_keep_elastic_shear_converged_and_balance_the_work() {
    let strain = 3.0;
    let scene = common::scene(&elastic(ADAPTIVE_FINE, strain));
    let mut w = World::new(&scene).unwrap();
    let g = scene.shear_rate;
    let area = scene.box_x * scene.box_y;
    let (ly, m) = (scene.box_y, scene.mass.clone());
    let kin_xy = |vx: &[f64], vy: &[f64], y: &[f64]| -> f64 {
        (0..m.len())
            .map(|k| m[k] * (vx[k] - g * (y[k] - 0.5 * ly)) * vy[k])
            .sum::<f64>()
            / area
    };
    let e0 = w.fluctuating_kinetic_energy();
    let v = w.view();
    let mut prev_kin = kin_xy(v.grains.vx, v.grains.vy, v.grains.y);
    let (mut work, mut e_end, mut t_sum) = (0.0, e0, 0.0);
    let (mut dt_min, mut unconverged, mut max_ov, mut steps) = (f64::INFINITY, 0, 0.0f64, 0u64);
    let mut prev_t = 0.0;
    let mut sink = FnSink(|s: &grainflow_sim::StepView<'_>| {
        let dt = s.dt;
        assert!(dt > 0.0 && dt <= scene.dt, "step {}: Δt_n = {dt}", s.step);
        // The recorded time is the accumulated sum of the recorded steps.
        t_sum += dt;
        assert!((s.time - prev_t - dt).abs() <= 1e-15 * s.time.max(1.0));
        prev_t = s.time;
        let kin = kin_xy(s.grains.vx, s.grains.vy, s.grains.y);
        work += -g * area * dt * (0.5 * (kin + prev_kin) + s.diagnostics.static_xy);
        prev_kin = kin;
        e_end = s.diagnostics.kinetic_energy;
        dt_min = dt_min.min(dt);
        unconverged += u64::from(!s.solver.converged);
        max_ov = max_ov.max(s.solver.max_overlap);
        steps += 1;
    });
    run_scene(&mut w, &scene, &mut sink, None).unwrap();
    let de = e_end - e0;
    eprintln!(
        "adaptive: {steps} steps, Δt_min = {dt_min:.3e}, E {e0:.3e} → {e_end:.3e}, ΔE/work = {}, max overlap {max_ov:.3e}, unconverged {unconverged}",
        de / work
    );
    // It ends exactly at the end time, and the flow really heated far beyond where a fixed
    // Δt γ̇ = 10⁻³ stays accurate (so the adaptive bound did the work).
    assert_eq!(w.time(), strain / g);
    assert!((t_sum - strain).abs() < 1e-9);
    assert!(
        e_end > 100.0 * e0,
        "elastic shear must heat: {e0} → {e_end}"
    );
    assert!(dt_min < 0.2 * scene.dt, "Δt never shrank: {dt_min}");
    assert_eq!(unconverged, 0, "every step converges");
    // Per step a touching pair approaches by at most max_approach = 0.005 σ, so an overlap
    // is of that order (a few of them can add up in a multi-contact step).
    assert!(max_ov < 0.02, "max overlap {max_ov} σ");
    // Work–energy balance (e = 1: impulses do no work), with the recorded Δt_n in the
    // quadrature: within 0.5 % at this step bound (above, `ADAPTIVE_FINE`).
    assert!(
        (de / work - 1.0).abs() < 0.005,
        "ΔE = {de}, work of the shear stress = {work}"
    );
}

#[test]
fn a_fixed_step_fails_where_the_adaptive_step_holds() {
    // The same scene with the fixed Δt γ̇ = 10⁻³ (what the adaptive test guards against): it
    // stops converging or overlaps grossly once δv² has grown.
    let scene = common::scene(&elastic("stepping = \"fixed\"", 3.0));
    let mut w = World::new(&scene).unwrap();
    let mut sink = MemorySink::with_stride(u64::MAX);
    let r = run_scene(&mut w, &scene, &mut sink, None);
    let unconverged = sink.solver.iter().filter(|s| !s.converged).count();
    let max_ov = sink
        .solver
        .iter()
        .map(|s| s.max_overlap)
        .fold(0.0, f64::max);
    eprintln!("fixed: {unconverged} unconverged steps, max overlap {max_ov:.3e}, {r:?}");
    assert!(
        r.is_err() || unconverged > 0 || max_ov > 0.02,
        "the fixed step held (unconverged {unconverged}, overlap {max_ov})"
    );
}

fn full_run(scene: &grainflow_sim::ResolvedScene) -> Vec<OwnedStep> {
    let mut w = World::new(scene).unwrap();
    let mut sink = MemorySink::new();
    emit_current(&w, &mut sink).unwrap();
    run_scene(&mut w, scene, &mut sink, None).unwrap();
    sink.steps
}

#[test]
fn adaptive_runs_are_deterministic_and_restart_bit_for_bit() {
    let scene = common::scene(&elastic(ADAPTIVE, 1.5));
    let a = full_run(&scene);
    let b = full_run(&scene);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(bitwise_eq(x, y), "step {} differs between two runs", x.step);
    }
    let n = a.len() - 1;
    // The steps really vary (otherwise t_n = n·Δt and the test would not need the time).
    let dts: Vec<f64> = a[1..].iter().map(|s| s.dt).collect();
    let (lo, hi) = dts
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &d| (l.min(d), h.max(d)));
    assert!(hi > 1.5 * lo, "Δt_n in [{lo}, {hi}]");
    for k in [1, n / 3, n / 2 + 7, n - 1] {
        let mut w = common::world_from_record(&scene, &a[k]);
        let mut sink = MemorySink::new();
        run_scene(&mut w, &scene, &mut sink, None).unwrap();
        assert_eq!(
            sink.steps.len(),
            n - k,
            "restart at {k}: same number of steps"
        );
        for r in &sink.steps {
            assert!(
                bitwise_eq(r, &a[r.step as usize]),
                "restarted at {k}: step {} differs",
                r.step
            );
        }
    }
    // Restarting with the time of a fixed-step run (n·dt) instead of the accumulated one
    // changes the continuation: the time is part of the state.
    let k = n / 2;
    let s = StepView::of(&a[k]);
    assert_ne!(s.time.to_bits(), (k as f64 * scene.dt).to_bits());
    let mut w = World::from_state(
        &scene,
        k as u64,
        k as f64 * scene.dt,
        s.grains.x.to_vec(),
        s.grains.y.to_vec(),
        s.grains.vx.to_vec(),
        s.grains.vy.to_vec(),
        &[],
    )
    .unwrap();
    w.step().unwrap();
    assert_ne!(
        w.view().lees_edwards_offset.to_bits(),
        a[k + 1].lees_edwards_offset.to_bits()
    );
}

#[test]
fn adaptive_kill_and_resume_equals_uninterrupted() {
    let text = elastic(ADAPTIVE, 1.0);
    let scene = common::scene(&text);
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    record_to_file(&scene, &text, &full, None).unwrap();
    let rec = Recording::open(&full).unwrap();
    // Compact by default: major 2, whose minor 0 includes the adaptive-stepping fields of 1.1;
    // minor 2 for the stratified placement the scene takes by default (2.1 added the relaxation
    // rule, also the default).
    let h = rec.header();
    assert_eq!(
        (h.schema_major, h.schema_minor),
        (grainflow_format::SCHEMA_MAJOR_COMPACT, 2)
    );
    let st = rec.header().scene.clone().unwrap().stepping.unwrap();
    assert_eq!((st.max_approach, st.end_time), (0.005, 1.0));
    let reference: Vec<Vec<u8>> = rec
        .steps(StepRange::all())
        .map(|s| s.unwrap().encode_to_vec())
        .collect();
    drop(rec);
    let bytes = std::fs::read(&full).unwrap();
    for cut in [0.4, 0.85] {
        let part = dir.path().join(format!("part-{cut}.mcap"));
        std::fs::write(&part, &bytes[..(bytes.len() as f64 * cut) as usize]).unwrap();
        let r = resume(&part, None, None).unwrap();
        assert!(r.was_truncated && r.resumed_from > 0);
        let rec = Recording::open(&part).unwrap();
        assert!(rec.truncation().is_none());
        let resumed: Vec<Vec<u8>> = rec
            .steps(StepRange::all())
            .map(|s| s.unwrap().encode_to_vec())
            .collect();
        assert_eq!(resumed.len(), reference.len(), "cut {cut}");
        for (k, (a, b)) in resumed.iter().zip(&reference).enumerate() {
            assert!(
                a == b,
                "cut {cut}: step {k} differs from the uninterrupted run"
            );
        }
    }
}
