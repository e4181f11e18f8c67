//! Hard cases: inelastic dense shear (ν = 0.82 and 0.83), a deliberately large time step,
//! elastic dense shear, strongly polydisperse grains (diameter ratio 3), strains large enough
//! for the Lees–Edwards offset to have wrapped thousands of times, and a multi-contact cluster
//! crossing the sheared boundary. The long versions are `grainflow bench stability`.

#![allow(clippy::needless_range_loop)] // struct-of-arrays indexing reads better by index

mod common;

use grainflow_sim::{MemorySink, World, run_until};

fn stats(sink: &MemorySink) -> (usize, f64, f64, f64) {
    let unconverged = sink.solver.iter().filter(|s| !s.converged).count();
    let max_ov = sink
        .solver
        .iter()
        .map(|s| s.max_overlap)
        .fold(0.0, f64::max);
    let mean_sweeps =
        sink.solver.iter().map(|s| f64::from(s.sweeps)).sum::<f64>() / sink.solver.len() as f64;
    let mean_p = sink
        .diagnostics
        .iter()
        .map(|d| 0.5 * (d.static_xx + d.static_yy))
        .sum::<f64>()
        / sink.diagnostics.len() as f64;
    (unconverged, max_ov, mean_sweeps, mean_p)
}

#[test]
fn perfectly_inelastic_dense_shear_converges_with_small_overlaps() {
    // e = 0, ν = 0.82, N = 150, 3 strain at Δtγ̇ = 10⁻³: every step converged, overlaps
    // bounded by the per-step approach distance (≈ Δt·|u|, a few 10⁻³σ, plus solver drift
    // of persistent contacts): we require max overlap < 0.02σ, i.e. 2 % of σ.
    let scene = common::sheared(150, 0.82, 0.0, 3.0, 1e-3, 2);
    let mut w = World::new(&scene).unwrap();
    let mut sink = MemorySink::with_stride(u64::MAX);
    run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let (unconverged, max_ov, sweeps, p) = stats(&sink);
    eprintln!(
        "e=0 ν=0.82: unconverged {unconverged}, max overlap {max_ov:.3e}, mean sweeps {sweeps:.1}, ⟨p^s⟩ {p:.3}"
    );
    assert_eq!(unconverged, 0);
    assert!(max_ov < 0.02, "max overlap {max_ov}");
    assert!(p.is_finite() && p > 0.0);
}

#[test]
fn large_time_step_degrades_gracefully() {
    // Δtγ̇ = 0.05 (50× the default) at ν = 0.8, e = 0.5: no blow-up (finite state, every
    // step still converged); the overlap grows with Δt (measured and reported) but stays of
    // the order of one step's approach, far below a grain's size; compare with the same scene
    // at Δtγ̇ = 10⁻³. The largest overlap of the run is an extreme of a chaotic trajectory:
    // over seeds 1–8 (2026-12-21) it was 0.177–0.223 σ with the fixed rule and 0.181–0.270 σ
    // with the adaptive one (the default; equal in 5 of 8 seeds to 0.01 σ), so the bound is
    // 0.35 σ (a blow-up reaches σ).
    let mut ovs = Vec::new();
    for dt in [1e-3, 0.05] {
        let scene = common::sheared(150, 0.8, 0.5, 2.0, dt, 6);
        let mut w = World::new(&scene).unwrap();
        let mut sink = MemorySink::with_stride(u64::MAX);
        run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
        let (unconverged, max_ov, sweeps, p) = stats(&sink);
        eprintln!(
            "Δtγ̇ = {dt}: unconverged {unconverged}, max overlap {max_ov:.3e}, mean sweeps {sweeps:.1}, ⟨p^s⟩ {p:.3}"
        );
        assert_eq!(unconverged, 0);
        assert!(w.fluctuating_kinetic_energy().is_finite());
        ovs.push(max_ov);
    }
    assert!(ovs[1] > ovs[0]);
    assert!(ovs[1] < 0.35, "max overlap at Δtγ̇ = 0.05: {}", ovs[1]);
}

#[test]
fn elastic_dense_shear_runs() {
    // e = 1, ν = 0.8: no dissipation, the system heats steadily (to ≈ 25 γ̇σ rms velocity in
    // one strain); converged, finite, heated. Overlaps scale with Δt × the relative speed, so
    // the bound is 5 Δt v_rms(end) (measured ≈ 2 Δt v_rms).
    // Fixed steps named on purpose: this is the fixed-Δt solver on the hard case (a scene that
    // names none steps adaptively at e = 1 under shear).
    let scene = common::scene(
        "seed = 9\n[grains]\ncount = 150\n[flow]\npacking_fraction = 0.8\nrestitution = 1.0\n\
         [time]\ndt = 1e-3\nstrain = 1.0\nstepping = \"fixed\"\n[solver]\ntolerance = 1e-6\n\
         max_sweeps = 20000\n",
    );
    let mut w = World::new(&scene).unwrap();
    let e0 = w.fluctuating_kinetic_energy();
    let mut sink = MemorySink::with_stride(u64::MAX);
    run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let (unconverged, max_ov, sweeps, _) = stats(&sink);
    let e1 = w.fluctuating_kinetic_energy();
    eprintln!(
        "e=1 ν=0.8: unconverged {unconverged}, max overlap {max_ov:.3e}, mean sweeps {sweeps:.1}, E {e0:.3} → {e1:.3}"
    );
    assert_eq!(unconverged, 0);
    assert!(e1 > e0 && e1.is_finite());
    let v_rms = (2.0 * e1 / scene.mass.iter().sum::<f64>()).sqrt();
    assert!(
        max_ov < 5.0 * scene.dt * v_rms,
        "max overlap {max_ov}, Δt v_rms = {}",
        scene.dt * v_rms
    );
}

#[test]
fn shear_after_thousands_of_offset_wraps() {
    // Start a sheared world at step 5·10⁶ (strain 5000: δ has wrapped 5000 times, since
    // L_x = L_y). δ is computed from the step index, so nothing accumulates; the mean profile
    // stays affine (slope within 5 % over 1 strain of e = 0.92 flow, see shear.rs for the
    // statistics) and the overlaps stay small (a missed pair across the boundary would show
    // up as a growing overlap or a broken profile; the cell list itself is checked against
    // brute force at such offsets in the unit tests).
    let scene = common::sheared(200, 0.6, 0.92, 1.0, 1e-3, 3);
    // Run 337 steps normally (δ = 0.337 L_x), then restart at step 5·10⁶ + 337 where δ is the
    // same up to rounding, so the restarted configuration is overlap-free at its offset.
    let mut fresh = World::new(&scene).unwrap();
    run_until(&mut fresh, 337, 0, &mut grainflow_sim::NullSink, None).unwrap();
    let v = fresh.view();
    let n0 = 5_000_337u64;
    let d0 = v.lees_edwards_offset;
    let mut w = World::from_state(
        &scene,
        n0,
        n0 as f64 * scene.dt,
        v.grains.x.to_vec(),
        v.grains.y.to_vec(),
        v.grains.vx.to_vec(),
        v.grains.vy.to_vec(),
        &[],
    )
    .unwrap();
    assert!((w.view().lees_edwards_offset - d0).abs() < 1e-8 * scene.box_x);
    let ly = scene.box_y;
    let nbins = 4;
    let (mut sum, mut cnt) = (vec![0.0; nbins], vec![0.0; nbins]);
    let mut max_ov: f64 = 0.0;
    let mut sink = grainflow_sim::FnSink(|s: &grainflow_sim::StepView<'_>| {
        max_ov = max_ov.max(s.solver.max_overlap);
        for k in 0..s.grains.y.len() {
            let b = ((s.grains.y[k] / ly * nbins as f64) as usize).min(nbins - 1);
            sum[b] += s.grains.vx[k];
            cnt[b] += 1.0;
        }
    });
    run_until(&mut w, n0 + scene.total_steps, 0, &mut sink, None).unwrap();
    let yc: Vec<f64> = (0..nbins)
        .map(|b| (b as f64 + 0.5) * ly / nbins as f64)
        .collect();
    let v: Vec<f64> = (0..nbins).map(|b| sum[b] / cnt[b]).collect();
    let (slope, _) = common::fit_line(&yc, &v);
    eprintln!(
        "after 5000 wraps: slope {slope}, max overlap {max_ov:.3e}, δ = {}",
        w.view().lees_edwards_offset
    );
    assert!((slope - 1.0).abs() < 0.05);
    assert!(max_ov < 0.01);
}

#[test]
fn perfectly_inelastic_at_nu_083_converges() {
    // ν = 0.83, just below the generator's limit 0.84, where a small system shears through
    // nearly jammed states (p^s ≈ 2000, ~1000 sweeps per step): NLGS may reach the sweep
    // limit on rare steps, which must then be flagged, not accepted silently. Required: at
    // least 99 % of the steps converged, every unconverged step counted identically by the
    // run summary and the recorded solver statistics, overlaps below 3 % of σ (the ν = 0.82
    // bound plus margin), nothing non-finite.
    let scene = common::sheared(150, 0.83, 0.0, 1.0, 1e-3, 4);
    let mut w = World::new(&scene).unwrap();
    let mut sink = MemorySink::with_stride(u64::MAX);
    let summary = run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let (unconverged, max_ov, sweeps, p) = stats(&sink);
    eprintln!(
        "e=0 ν=0.83: unconverged {unconverged}, max overlap {max_ov:.3e}, mean sweeps {sweeps:.1}, ⟨p^s⟩ {p:.3}"
    );
    assert_eq!(summary.unconverged_steps as usize, unconverged);
    assert!(
        100 * unconverged <= sink.solver.len(),
        "{unconverged} unconverged steps"
    );
    assert!(max_ov < 0.03, "max overlap {max_ov}");
    assert!(p.is_finite() && p > 0.0);
}

#[test]
fn strongly_polydisperse_grains_shear_stably() {
    // Diameters uniform in [0.5, 1.5] before rescaling (ratio 3): the cell list is sized by
    // the largest grain, small grains fit in the gaps. Converged, overlap below 2 % of the
    // mean diameter, finite.
    let scene = common::scene(
        "seed = 5\n[grains]\ncount = 200\ndistribution = \"polydisperse\"\npolydispersity = 0.5\n\
         [flow]\npacking_fraction = 0.8\nrestitution = 0.5\n[time]\ndt = 1e-3\nstrain = 1.0\n",
    );
    let (dmin, dmax) = scene
        .diameter
        .iter()
        .fold((f64::INFINITY, 0.0f64), |a, &d| (a.0.min(d), a.1.max(d)));
    assert!(dmax / dmin > 2.5, "diameter ratio {}", dmax / dmin);
    let mut w = World::new(&scene).unwrap();
    let mut sink = MemorySink::with_stride(u64::MAX);
    run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let (unconverged, max_ov, sweeps, p) = stats(&sink);
    eprintln!(
        "polydisperse ratio {:.2}: unconverged {unconverged}, max overlap {max_ov:.3e}, mean sweeps {sweeps:.1}, ⟨p^s⟩ {p:.3}",
        dmax / dmin
    );
    assert_eq!(unconverged, 0);
    assert!(max_ov < 0.02, "max overlap {max_ov}");
    assert!(p.is_finite() && p > 0.0);
}

#[test]
fn grains_in_multi_contact_clusters_cross_the_sheared_boundary_cleanly() {
    // Dense e = 0 shear (N = 150, ν = 0.82, 1.5 strain): find every step in which a grain
    // holding ≥ 2 contacts crosses the sheared boundary (y jumps by ≈ L_y). Physical facts
    // checked at those steps: the solver converged, overlaps stay below the bulk bound of 2 %
    // of σ, and contacts persist through the crossing (rigid grains in a jammed cluster keep
    // their neighbours over one step of 10⁻³ strain): at least half of the crossing grain's
    // partners before the step are partners after it. A pair lost or mis-imaged at the
    // boundary would show as a missing partner and a growing overlap.
    let scene = common::sheared(150, 0.82, 0.0, 1.5, 1e-3, 8);
    let n = scene.grain_count();
    let ly = scene.box_y;
    let mut w = World::new(&scene).unwrap();
    let mut prev_y = w.view().grains.y.to_vec();
    let mut prev_partners: Vec<Vec<u32>> = vec![Vec::new(); n];
    let (mut events, mut kept, mut had, mut worst_ov, mut unconverged) = (0, 0, 0, 0.0f64, 0);
    let mut sink = grainflow_sim::FnSink(|s: &grainflow_sim::StepView<'_>| {
        let mut partners: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (&i, &j) in s.contacts.i.iter().zip(s.contacts.j) {
            partners[i as usize].push(j);
            partners[j as usize].push(i);
        }
        for k in 0..n {
            let crossed = (s.grains.y[k] - prev_y[k]).abs() > 0.5 * ly;
            if crossed && prev_partners[k].len() >= 2 {
                events += 1;
                had += prev_partners[k].len();
                kept += prev_partners[k]
                    .iter()
                    .filter(|p| partners[k].contains(p))
                    .count();
                worst_ov = worst_ov.max(s.solver.max_overlap);
                unconverged += usize::from(!s.solver.converged);
            }
        }
        prev_y.copy_from_slice(s.grains.y);
        prev_partners = partners;
    });
    run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    eprintln!(
        "cluster crossings: {events} events, partners kept {kept}/{had}, max overlap there {worst_ov:.2e}"
    );
    assert!(
        events >= 3,
        "too few crossings of multi-contact grains to test ({events})"
    );
    assert_eq!(unconverged, 0);
    assert!(worst_ov < 0.02, "max overlap at crossings {worst_ov}");
    assert!(
        2 * kept >= had,
        "partners kept through the crossing: {kept}/{had}"
    );
}
