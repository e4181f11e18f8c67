//! Simple shear with Lees–Edwards boundaries: linear mean velocity profile with slope γ̇
//! across the whole box (next to the sheared boundary included), conservation of the
//! co-moving momentum, the energy balance of elastic shear, and γ̇-homogeneity.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_format::StepView;

use grainflow_sim::{FnSink, MemorySink, World, emit_current, run_until};

#[test]
fn velocity_profile_is_linear_and_comoving_momentum_is_conserved() {
    // N = 200, ν = 0.6, e = 0.92, T₀ = 0.1 (γ̇σ)², 2 strain warm-up then 10 strain averaged,
    // in four independent runs (seeds 1–4). One run is not enough: the box carries a
    // long-wavelength shear mode (the known instability of uniform shear in inelastic flows,
    // a cos(2πy/L_y)-like deviation with an arbitrary phase that persists over many strain),
    // which is physics, not a boundary artefact. Measured over 10 strain for seeds 1–12 with
    // each relaxation rule (2026-12-21): the largest bin deviation of one run is 0.17–0.41 γ̇σ
    // (mean 0.28, the same under both rules), that of the mean of four runs 0.08–0.21 γ̇σ
    // (six groups). Its error is the spread of the four runs' means (independent samples).
    let g = 1.0;
    let nbins = 8;
    let seeds = [1u64, 2, 3, 4];
    let mut run_means: Vec<Vec<f64>> = Vec::new();
    let mut ly = 0.0;
    for seed in seeds {
        let scene = common::scene(&format!(
            "seed = {seed}\n[grains]\ncount = 200\n[flow]\npacking_fraction = 0.6\nrestitution = 0.92\n\
             initial_temperature = 0.1\n[time]\ndt = 1e-3\nstrain = 12.0\nwarmup_strain = 2.0\n"
        ));
        ly = scene.box_y;
        let m = scene.mass.clone();
        let mtot: f64 = m.iter().sum();
        let mut sum_v = vec![0.0; nbins];
        let mut cnt = vec![0.0; nbins];
        let mut max_p: f64 = 0.0;
        let mut w = World::new(&scene).unwrap();
        let warm = scene.warmup_steps;
        let mut sink = FnSink(|s: &grainflow_sim::StepView<'_>| {
            // Co-moving momentum Σ m (v − γ̇ (y − L_y/2) x̂): zero initially, conserved exactly
            // by the impulses (equal and opposite), by free flight (d/dt = −γ̇ Σ m v_y = 0) and
            // by the boundary crossings (v_x and y shift together). Rounding only:
            // |P|/(M γ̇ L_y) < 10⁻¹².
            let (mut px, mut py) = (0.0, 0.0);
            for k in 0..m.len() {
                px += m[k] * (s.grains.vx[k] - g * (s.grains.y[k] - 0.5 * ly));
                py += m[k] * s.grains.vy[k];
            }
            max_p = max_p.max(px.abs().max(py.abs()) / (mtot * g * ly));
            if s.step >= warm && s.step.is_multiple_of(10) {
                for k in 0..m.len() {
                    let b = ((s.grains.y[k] / ly * nbins as f64) as usize).min(nbins - 1);
                    sum_v[b] += s.grains.vx[k];
                    cnt[b] += 1.0;
                }
            }
        });
        run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
        assert!(
            max_p < 1e-12,
            "seed {seed}: co-moving momentum drifted: {max_p:e}"
        );
        run_means.push((0..nbins).map(|b| sum_v[b] / cnt[b]).collect());
    }
    let n = run_means.len() as f64;
    let yc: Vec<f64> = (0..nbins)
        .map(|b| (b as f64 + 0.5) * ly / nbins as f64)
        .collect();
    let v: Vec<f64> = (0..nbins)
        .map(|b| run_means.iter().map(|r| r[b]).sum::<f64>() / n)
        .collect();
    let se: Vec<f64> = (0..nbins)
        .map(|b| {
            let var = run_means.iter().map(|r| (r[b] - v[b]).powi(2)).sum::<f64>() / (n - 1.0);
            (var / n).sqrt()
        })
        .collect();
    let (slope, intercept) = common::fit_line(&yc, &v);
    eprintln!(
        "profile {v:?}\nstd errors {se:?}\nslope {slope}, intercept {intercept} (affine: {})",
        -0.5 * g * ly
    );
    // Each bin of the four-run mean must agree with the affine profile within 0.3 γ̇σ (2 % of
    // γ̇ L_y = 14 σ; the four-run means measured stay within 0.21), the end bins next to the
    // sheared boundary held to the same bound; the fitted slope must be γ̇ within 3 %. A
    // boundary that shifted the velocity of a crossing grain wrongly would break both.
    assert!((slope / g - 1.0).abs() < 0.03, "slope {slope}");
    for b in 0..nbins {
        let affine = g * (yc[b] - 0.5 * ly);
        let dev = (v[b] - affine).abs();
        assert!(
            dev < 0.3 * g,
            "bin {b}: ⟨v_x⟩ = {}, affine {affine}, s.e. {}",
            v[b],
            se[b]
        );
    }
}

#[test]
fn elastic_shear_heating_balances_the_work_of_the_shear_stress() {
    // With e = 1 the impulses do no work (Moreau's law with e = 1 conserves energy), so the
    // fluctuating kinetic energy grows exactly by the work of the shear stress:
    // dE/dt = −γ̇ A (Σ^kin_xy + Σ^s_xy), Σ^kin_xy = Σ m δv_x δv_y / A (positive in compression).
    // The discrete balance is exact up to O(Δt) in the quadrature of the kinetic term (step-end
    // sampling): we require 2 % over 1 strain at Δt γ̇ = 10⁻³, ν = 0.7, N = 200.
    let g = 1.0;
    let scene = common::scene(
        "seed = 4\n[grains]\ncount = 200\n[flow]\npacking_fraction = 0.7\nrestitution = 1.0\n\
         initial_temperature = 0.5\n[time]\ndt = 1e-3\nstrain = 1.0\nstepping = \"fixed\"\n[solver]\ntolerance = 1e-9\nmax_sweeps = 20000\n",
    );
    let mut w = World::new(&scene).unwrap();
    let area = scene.box_x * scene.box_y;
    let (ly, dt, m) = (scene.box_y, scene.dt, scene.mass.clone());
    let e0 = w.fluctuating_kinetic_energy();
    let kin_xy = |vx: &[f64], vy: &[f64], y: &[f64]| -> f64 {
        (0..m.len())
            .map(|k| m[k] * (vx[k] - g * (y[k] - 0.5 * ly)) * vy[k])
            .sum::<f64>()
            / area
    };
    let v = w.view();
    let mut prev_kin = kin_xy(v.grains.vx, v.grains.vy, v.grains.y);
    let (mut work, mut e_end) = (0.0, e0);
    let mut sink = FnSink(|s: &grainflow_sim::StepView<'_>| {
        let kin = kin_xy(s.grains.vx, s.grains.vy, s.grains.y);
        // Trapezoid for the kinetic part; the static part is the step's impulse, exact.
        work += -g * area * dt * (0.5 * (kin + prev_kin) + s.diagnostics.static_xy);
        prev_kin = kin;
        e_end = s.diagnostics.kinetic_energy;
        assert!(s.solver.converged);
    });
    run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let de = e_end - e0;
    eprintln!("ΔE = {de}, work = {work}, E0 = {e0}");
    assert!(de > 0.0, "elastic shear must heat");
    assert!(
        (de / work - 1.0).abs() < 0.02,
        "ΔE = {de}, work of the shear stress = {work}"
    );
}

#[test]
fn scaling_the_shear_rate_changes_only_the_units() {
    // γ̇ → 2γ̇ with Δt·γ̇ and T₀/γ̇² fixed: every velocity and impulse doubles exactly (a power
    // of two), every position and sweep count is bitwise identical — the convergence norm is
    // relative and homogeneous in γ̇.
    let text = |g: f64, t0: f64| {
        format!(
            "seed = 8\n[grains]\ncount = 150\n[flow]\npacking_fraction = 0.78\nrestitution = 0.3\n\
             shear_rate = {g}\ninitial_temperature = {t0}\n[time]\ndt = 1e-3\nstrain = 0.3\n"
        )
    };
    let run = |g: f64, t0: f64| {
        let s = common::scene(&text(g, t0));
        let mut w = World::new(&s).unwrap();
        let mut sink = MemorySink::with_stride(50);
        emit_current(&w, &mut sink).unwrap();
        run_until(&mut w, s.total_steps, 0, &mut sink, None).unwrap();
        sink
    };
    let (a, b) = (run(1.0, 0.2), run(2.0, 0.8));
    assert_eq!(a.solver.len(), b.solver.len());
    for (sa, sb) in a.solver.iter().zip(&b.solver) {
        assert_eq!(sa.sweeps, sb.sweeps);
        assert_eq!(sa.residual.to_bits(), sb.residual.to_bits());
    }
    let mut contacts = 0;
    for (sa, sb) in a.steps.iter().zip(&b.steps) {
        let (sa, sb) = (StepView::of(sa), StepView::of(sb));
        for k in 0..sa.grains.x.len() {
            assert_eq!(sa.grains.x[k].to_bits(), sb.grains.x[k].to_bits());
            assert_eq!(sa.grains.y[k].to_bits(), sb.grains.y[k].to_bits());
            assert_eq!((2.0 * sa.grains.vx[k]).to_bits(), sb.grains.vx[k].to_bits());
            assert_eq!((2.0 * sa.grains.vy[k]).to_bits(), sb.grains.vy[k].to_bits());
        }
        for k in 0..sa.contacts.impulse.len() {
            assert_eq!(
                (2.0 * sa.contacts.impulse[k]).to_bits(),
                sb.contacts.impulse[k].to_bits()
            );
        }
        contacts += sa.contacts.impulse.len();
    }
    assert!(contacts > 100);
}
