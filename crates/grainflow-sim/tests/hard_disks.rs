//! Elastic hard disks (e = 1, γ̇ = 0) at fluid densities: the pressure from the time-averaged
//! contact impulses plus the kinetic pressure against Henderson's equation of state, and the
//! kinetic-energy error of the time stepping shrinking with Δt.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_sim::{FnSink, World, run_until};

fn elastic_box(
    n: usize,
    nu: f64,
    dt: f64,
    duration: f64,
    seed: u64,
) -> grainflow_sim::ResolvedScene {
    common::scene(&format!(
        "seed = {seed}\n[grains]\ncount = {n}\ndistribution = \"monodisperse\"\n\
         [flow]\npacking_fraction = {nu}\nrestitution = 1.0\nshear_rate = 0.0\ninitial_temperature = 1.0\n\
         [time]\ndt = {dt}\nduration = {duration}\n[solver]\ntolerance = 1e-9\nmax_sweeps = 10000\n"
    ))
}

/// Henderson's equation of state for hard disks, Z = pA/(N kT).
fn henderson(nu: f64) -> f64 {
    (1.0 + nu * nu / 8.0) / ((1.0 - nu) * (1.0 - nu))
}

#[test]
fn pressure_matches_henderson_equation_of_state() {
    // In 2D, kT = ⟨½ m |v|²⟩ per grain (two quadratic degrees of freedom) and the ideal part
    // is p_kin A = Σ ½ m |v|²; the collisional part is the virial of the impulses,
    // p_coll = (Σ^s_xx + Σ^s_yy)/2 with Σ^s from F = P/Δt (paper Eq. 3), time-averaged.
    // Z = 1 + ⟨p_coll⟩ A / ⟨Σ ½ m v²⟩.
    //
    // Tolerance 3 %: (i) statistics: N = 256 over 20 time units at T = 1 is ≈ 1.3·10⁴
    // collisions at ν = 0.5 (≈ 4·10³ at ν = 0.3); the virial per collision has a relative
    // spread ≈ 0.7, so the standard error is ≈ 0.6 % (1.1 % at 0.3), and ~3σ ≈ 2-3 %;
    // (ii) Δt: collisions are resolved at overlaps up to Δt|u| = 10⁻³σ, shrinking the
    // effective diameter by ~3·10⁻⁴σ, a bias of −(d ln Z/d ln σ)·3·10⁻⁴ ≈ −0.1 %;
    // (iii) Henderson is itself within ~0.5 % of simulation data for ν ≤ 0.65, and the
    // finite-N correction at N = 256 is O(1/N).
    for nu in [0.3, 0.5] {
        let scene = elastic_box(256, nu, 1e-3, 22.0, 11);
        let mut w = World::new(&scene).unwrap();
        let warm = 2000u64; // 2 time units ≈ 10 collisions per grain at ν = 0.5
        run_until(&mut w, warm, 0, &mut grainflow_sim::NullSink, None).unwrap();
        let area = scene.box_x * scene.box_y;
        let m = scene.mass.clone();
        let (mut sum_pc, mut sum_ke, mut count) = (0.0, 0.0, 0u64);
        let mut sink = FnSink(|s: &grainflow_sim::StepView<'_>| {
            sum_pc += 0.5 * (s.diagnostics.static_xx + s.diagnostics.static_yy);
            let ke: f64 = (0..m.len())
                .map(|k| 0.5 * m[k] * (s.grains.vx[k].powi(2) + s.grains.vy[k].powi(2)))
                .sum();
            sum_ke += ke;
            count += 1;
            assert!(s.solver.converged);
        });
        run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
        let (pc, ke) = (sum_pc / count as f64, sum_ke / count as f64);
        let z = 1.0 + pc * area / ke;
        let zh = henderson(nu);
        eprintln!(
            "ν = {nu}: Z = {z:.4}, Henderson {zh:.4}, relative {:+.2} %",
            100.0 * (z / zh - 1.0)
        );
        assert!(
            (z / zh - 1.0).abs() < 0.03,
            "ν = {nu}: Z = {z}, Henderson {zh}"
        );
    }
}

#[test]
fn kinetic_energy_is_conserved_and_collision_overlap_shrinks_with_dt() {
    // Moreau's impact law with e = 1 conserves energy exactly, multi-contact steps included:
    // over one step ΔE = Σ_c P_c (u⁺_c + u⁻_c)/2, and every contact with P_c > 0 satisfies
    // u⁺_c = −u⁻_c (complementarity). So the only energy error is rounding plus the solver
    // tolerance (10⁻⁹ relative per impulse): we require |E_end − E_0|/E_0 < 10⁻⁸ at every Δt
    // (measured ≈ 10⁻¹⁰), and that the accumulated Σ_n |E_{n+1} − E_n| stays at that level.
    //
    // What the time step does change is where collisions are resolved: at the mid-step
    // configuration, overlapped by a uniformly distributed fraction of Δt |u_n|, so the mean
    // overlap of colliding pairs is ∝ Δt. We require the ratio of mean collision overlaps
    // between Δt = 4·10⁻³ and 10⁻³ to be 4 within 15 % (≈ 10³ collisions each: the relative
    // standard error of the mean of a uniform-times-speed variable is ≈ 0.7/√10³ ≈ 2 %).
    let mut overlaps = Vec::new();
    for dt in [4e-3, 2e-3, 1e-3] {
        let scene = elastic_box(200, 0.5, dt, 2.0, 5);
        let mut w = World::new(&scene).unwrap();
        let e0 = w.fluctuating_kinetic_energy();
        let mut prev = e0;
        let mut abs_err = 0.0;
        let (mut sum_ov, mut n_ov) = (0.0, 0u64);
        let mut sink = FnSink(|s: &grainflow_sim::StepView<'_>| {
            abs_err += (s.diagnostics.kinetic_energy - prev).abs();
            prev = s.diagnostics.kinetic_energy;
            for &g in s.contacts.gap {
                sum_ov += (-g).max(0.0);
                n_ov += 1;
            }
        });
        run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
        let drift = (prev - e0).abs() / e0;
        let mean_ov = sum_ov / n_ov as f64;
        eprintln!(
            "Δt = {dt}: net drift {drift:.3e}, Σ|ΔE|/E0 = {:.3e}, {n_ov} collisions, mean collision overlap {mean_ov:.3e} σ",
            abs_err / e0
        );
        assert!(
            drift < 1e-8 && abs_err / e0 < 1e-8,
            "Δt = {dt}: energy drift {drift}"
        );
        overlaps.push(mean_ov);
    }
    let ratio = overlaps[0] / overlaps[2];
    assert!(
        (ratio / 4.0 - 1.0).abs() < 0.15,
        "overlap ratio {ratio} ({overlaps:?})"
    );
    assert!(overlaps[0] > overlaps[1] && overlaps[1] > overlaps[2]);
}
