//! Synthetic recordings with known answers (see docs/analysis.md, "Tests").

mod common;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use common::series;
use grainflow_analysis::observables::forces::ForceOptions;
use grainflow_analysis::observables::networks::NetworkOptions;
use grainflow_analysis::observables::vcorr::VcorrOptions;
use grainflow_analysis::synthetic::{self, Contact, Rng};
use grainflow_analysis::{
    AnalysisError, AnalysisOptions, NcReference, RunResult, Selection, analyze, analyze_run,
};
use grainflow_format::{WriterOptions, proto};
use polars::prelude::*;

fn opts() -> AnalysisOptions {
    AnalysisOptions {
        figures: false,
        vcorr: VcorrOptions {
            stride: 1,
            ..VcorrOptions::default()
        },
        ..AnalysisOptions::default()
    }
}

fn small_chunks() -> WriterOptions {
    WriterOptions {
        flush_every_steps: 7,
        ..WriterOptions::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// Two grains of unequal size; at every step a binary collision with impulse
/// P = μ (1 + e)(−u⁻) along a random normal, sometimes across the sheared boundary. The
/// recorded end-of-step positions are far apart (the pair separates after every impulse), so
/// every step's contact is a new collision episode and the episode Σ^bc is the step's.
#[test]
fn binary_collision_gives_equal_static_and_collisional_stress() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("binary.mcap");
    let h = synthetic::header(vec![0.8, 1.2], 6.0, 5.0, 0.7, 1.0, 1e-3, 40, 0);
    let m = &h.scene.as_ref().unwrap().mass;
    let mu = 1.0 / (1.0 / m[0] + 1.0 / m[1]);
    let mut rng = Rng::new(3);
    let steps: Vec<proto::Step> = (0..40)
        .map(|k| {
            let th = rng.uniform() * 2.0 * PI;
            let u = -0.1 - rng.uniform();
            let c = Contact {
                i: 0,
                j: 1,
                n: (th.cos(), th.sin()),
                impulse: mu * (1.0 + 0.7) * (-u),
                normal_velocity_pre: u,
                image: (0, i32::from(k % 3 == 0)),
            };
            let contacts = if k == 0 { vec![] } else { vec![c] };
            synthetic::step(
                &h,
                k,
                vec![1.0, 3.5],
                vec![0.3, 2.5],
                vec![0.1, -0.2],
                vec![0.0, 0.3],
                &contacts,
            )
        })
        .collect();
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    for name in [
        ("p_s", "p_bc"),
        ("s_s", "s_bc"),
        ("sigma_s_xx", "sigma_bc_xx"),
        ("sigma_s_yy", "sigma_bc_yy"),
    ] {
        let (sa, sb) = (series(&run, name.0), series(&run, name.1));
        // Step 0, the initial state, has no contact and no open episode.
        assert_eq!(sb[0], Some(0.0));
        for (a, b) in sa.iter().zip(&sb) {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(rel(a, b) < 1e-14, "{name:?}: {a} vs {b}");
        }
    }
    let r = run.value("p_s_over_p_bc").unwrap();
    assert!((r - 1.0).abs() < 1e-13, "{r}");
    let r = run.value("s_s_over_s_bc").unwrap();
    assert!((r - 1.0).abs() < 1e-12, "{r}");
}

/// Three static contacts with prescribed impulses: Σ^s by hand.
#[test]
fn static_configuration_gives_the_hand_computed_static_stress() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("static.mcap");
    // Box 10 × 10 (A = 100), Δt = 0.01, unit diameters: ½ (D_i + D_j) = 1, F = P / Δt.
    let h = synthetic::header(vec![1.0; 4], 10.0, 10.0, 0.5, 0.0, 0.01, 3, 0);
    let cs = [
        Contact {
            i: 0,
            j: 1,
            n: (1.0, 0.0),
            impulse: 0.02,
            normal_velocity_pre: 0.0,
            image: (0, 0),
        }, // F = 2 → xx 2
        Contact {
            i: 1,
            j: 2,
            n: (0.0, 1.0),
            impulse: 0.03,
            normal_velocity_pre: 0.0,
            image: (0, 0),
        }, // F = 3 → yy 3
        Contact {
            i: 2,
            j: 3,
            n: (0.6, 0.8),
            impulse: 0.01,
            normal_velocity_pre: 0.0,
            image: (1, 0),
        }, // F = 1 → .36 .48 .64
    ];
    let x = vec![1.0, 2.0, 2.0, 2.6];
    let y = vec![1.0, 1.0, 2.0, 2.8];
    let steps: Vec<proto::Step> = (0..3)
        .map(|k| synthetic::step(&h, k, x.clone(), y.clone(), vec![0.0; 4], vec![0.0; 4], &cs))
        .collect();
    synthetic::write(&path, &h, steps, WriterOptions::default()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let close = |name: &str, want: f64| {
        let v = run.value(name).unwrap();
        assert!((v - want).abs() < 1e-15, "{name}: {v} vs {want}");
    };
    for (name, want) in [("sigma_s_xx", 0.0236), ("sigma_s_yy", 0.0364)] {
        for v in series(&run, name) {
            assert!((v.unwrap() - want).abs() < 1e-15, "{name}: {v:?} vs {want}");
        }
    }
    close("p_s", 0.03);
    close("s_s", 0.0048);
    close("p_k", 0.0);
    close("dv2", 0.0);
    close("p_bc", 0.0);
    // Total forces: grain 0 gets −2 x̂, grain 3 gets +(0.6, 0.8).
    assert_eq!(run.value("force_bearing"), Some(1.0));
    let f2 = (4.0 + (4.0 + 9.0) + (9.0 + 0.36 - 2.0 * 3.0 * 0.8 + 0.64) + 1.0) / 4.0;
    let got = run.value("f2").unwrap();
    assert!((got - f2).abs() < 1e-9, "{got} vs {f2}");
    // Steps 1 and 2 have the same pairs as before: no new contact; step 0 has no previous.
    assert_eq!(
        series(&run, "new_contacts"),
        vec![None, Some(0.0), Some(0.0)]
    );
}

/// Random sheared gas written with the simulator's online diagnostics: the analysis reproduces
/// Σ^s, Σ^bc and the kinetic energy exactly.
#[test]
fn stresses_reproduce_the_online_diagnostics_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gas.mcap");
    let n = 200;
    let mut rng = Rng::new(9);
    let d: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 0.8 } else { 1.2 }).collect();
    let h = synthetic::header(d, 15.0, 14.0, 0.9, 1.0, 2e-3, 60, 0);
    let steps: Vec<proto::Step> =
        synthetic::random_gas_steps(&h, 60, 3.0, rng.next_u64()).collect();
    let online: Vec<proto::Diagnostics> = steps.iter().map(|s| s.diagnostics.unwrap()).collect();
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let ps = series(&run, "p_s");
    let pbc = series(&run, "p_bc_steps");
    let sbc = series(&run, "s_bc_steps");
    let ke = series(&run, "kinetic_energy");
    for (k, d) in online.iter().enumerate() {
        assert!(rel(ps[k].unwrap(), 0.5 * (d.static_xx + d.static_yy)) < 1e-12);
        assert!(rel(pbc[k].unwrap(), 0.5 * (d.collisional_xx + d.collisional_yy)) < 1e-12);
        assert_eq!(sbc[k].unwrap(), d.collisional_xy);
        assert_eq!(ke[k].unwrap(), d.kinetic_energy);
    }
    for v in series(&run, "stress_check") {
        assert_eq!(v, Some(0.0));
    }
}

fn velocity_run(dir: &Path, name: &str, correlated: bool) -> RunResult {
    let path = dir.join(name);
    let n = 400;
    let h = synthetic::header(vec![1.0; n], 20.0, 20.0, 0.9, 1.0, 1e-3, 30, 0);
    let mut rng = Rng::new(if correlated { 5 } else { 6 });
    let steps: Vec<proto::Step> = (0..30)
        .map(|k| {
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * 20.0).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * 20.0).collect();
            let (ux, uy) = if correlated { (0.7, -0.4) } else { (0.0, 0.0) };
            let vx: Vec<f64> = y
                .iter()
                .map(|&yy| (yy - 10.0) + ux + rng.normal() * if correlated { 0.05 } else { 1.0 })
                .collect();
            let vy: Vec<f64> = (0..n)
                .map(|_| uy + rng.normal() * if correlated { 0.05 } else { 1.0 })
                .collect();
            synthetic::step(&h, k, x, y, vx, vy, &[])
        })
        .collect();
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    analyze_run(&path, &opts()).unwrap()
}

/// δv_x² splits exactly into the mean flow's part and the agitation about it: a box of
/// 16 σ has four layers of 4 σ; the lower two flow at +A, the upper two at −A about the affine
/// profile, and within each layer half the grains carry +c, half −c (on δv_x and δv_y), so
/// the layer means are ±A exactly: dvx2_mean_flow = A², dv2_thermal = 2c², dv2 = A² + 2c².
/// With one layer (the whole box) the ±A would cancel and dvx2_mean_flow would read 0. The
/// square wave's longest mode, projected on the four layer centres (θ = π/4, 3π/4, 5π/4,
/// 7π/4), is b = ½ A (sin π/4 + sin 3π/4 − sin 5π/4 − sin 7π/4) = √2 A, a = 0.
#[test]
fn temperature_splits_into_the_mean_flow_and_the_agitation_about_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("secondary_flow.mcap");
    let (l, a, c) = (16.0, 0.3, 0.7);
    let per_layer: u32 = 8;
    let n = 4 * per_layer as usize;
    let h = synthetic::header(vec![1.0; n], l, l, 0.9, 1.0, 1e-3, 3, 0);
    let steps: Vec<proto::Step> = (0..3)
        .map(|k| {
            let (mut x, mut y, mut vx, mut vy) = (vec![], vec![], vec![], vec![]);
            for b in 0..4_u32 {
                for j in 0..per_layer {
                    let yy = 4.0 * f64::from(b) + 1.0 + 2.0 * f64::from(j % 2);
                    let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                    let flow = if b < 2 { a } else { -a };
                    x.push(2.0 * f64::from(j));
                    y.push(yy);
                    vx.push((yy - 0.5 * l) + flow + sign * c);
                    vy.push(sign * c);
                }
            }
            synthetic::step(&h, k, x, y, vx, vy, &[])
        })
        .collect();
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    for k in 0..3 {
        let mf = series(&run, "dvx2_mean_flow")[k].unwrap();
        let th = series(&run, "dv2_thermal")[k].unwrap();
        let dv2 = series(&run, "dv2")[k].unwrap();
        assert!(
            rel(mf, a * a) < 1e-12,
            "dvx2_mean_flow {mf}, expected {}",
            a * a
        );
        assert!(
            rel(th, 2.0 * c * c) < 1e-12,
            "dv2_thermal {th}, expected {}",
            2.0 * c * c
        );
        assert!(rel(dv2, a * a + 2.0 * c * c) < 1e-12, "dv2 {dv2}");
        let mode_cos = series(&run, "mean_flow_cos")[k].unwrap();
        let mode_sin = series(&run, "mean_flow_sin")[k].unwrap();
        assert!(
            mode_cos.abs() < 1e-12 * a,
            "mean_flow_cos {mode_cos}, expected 0"
        );
        assert!(
            rel(mode_sin, std::f64::consts::SQRT_2 * a) < 1e-12,
            "mean_flow_sin {mode_sin}, expected √2 A = {}",
            std::f64::consts::SQRT_2 * a
        );
    }
}

#[test]
fn uncorrelated_velocities_give_a_correlation_consistent_with_zero() {
    let dir = tempfile::tempdir().unwrap();
    let run = velocity_run(dir.path(), "white.mcap", false);
    let e = run.estimate("vcorr").unwrap();
    let (v, err) = (e.value.unwrap(), e.error.unwrap());
    assert!(err > 0.0 && err < 0.02, "error {err}");
    assert!(v.abs() < 3.0 * err, "vcorr {v} ± {err}");
    // Positive control: a common velocity U gives ⟨(U·n̂)²⟩/|U|² = 1/2.
    let run = velocity_run(dir.path(), "common.mcap", true);
    let v = run.value("vcorr").unwrap();
    assert!((v - 0.5).abs() < 0.03, "vcorr {v}");
}

/// A box-sized mean flow correlates neighbours' δv, and `vcorr_thermal` leaves it out. A box
/// of 20 σ has five layers of 4 σ (`dvx2_mean_flow`'s); grain velocities about the affine
/// profile are a layer flow ū_b = A cos 2π(b + ½)/5 plus white noise of unit variance per
/// component. Pairs within the radius share most of their flow, so vcorr reads about
/// ⟨ū² n_x²⟩/δv² ≈ (A²/2 · ½ · the pairs' share in one layer)/(2 + A²/2) ≈ 0.1 for A = 1.5
/// (asserted > 0.08), while the velocities about the layers are uncorrelated: vcorr_thermal is
/// zero up to its errors and the self-term of the layer means, −B/(4N) ≈ −0.003 (asserted
/// within 3 errors + 0.004). Positive control: dimers, two grains 1 σ apart with one random
/// velocity per dimer and no mean flow, correlate locally (200 dimer pairs with ⟨(u·n̂)²⟩ = 1
/// among ≈ 2000 uncorrelated pairs within 1.8 σ: vcorr ≈ 0.1/2), and vcorr_thermal keeps that:
/// equal to vcorr within 0.01, both > 0.03.
#[test]
fn the_thermal_velocity_correlation_leaves_out_the_layers_mean_flow() {
    let dir = tempfile::tempdir().unwrap();
    let n = 400;
    let (l, a) = (20.0, 1.5);
    let flow = |y: f64| a * (2.0 * PI * ((y / 4.0).floor() + 0.5) / 5.0).cos();
    let h = synthetic::header(vec![1.0; n], l, l, 0.9, 1.0, 1e-3, 30, 0);
    let mut rng = Rng::new(8);
    let steps: Vec<proto::Step> = (0..30)
        .map(|k| {
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            let vx = y
                .iter()
                .map(|&yy| (yy - 0.5 * l) + flow(yy) + rng.normal())
                .collect();
            let vy = (0..n).map(|_| rng.normal()).collect();
            synthetic::step(&h, k, x, y, vx, vy, &[])
        })
        .collect();
    let path = dir.path().join("layers.mcap");
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let v = run.value("vcorr").unwrap();
    assert!(
        v > 0.08,
        "vcorr {v}: the layer flow should correlate neighbours"
    );
    let e = run.estimate("vcorr_thermal").unwrap();
    let (t, err) = (e.value.unwrap(), e.error.unwrap());
    assert!(err > 0.0 && err < 0.02, "error {err}");
    assert!(t.abs() < 3.0 * err + 0.004, "vcorr_thermal {t} ± {err}");

    // Dimers: grains 2k and 2k + 1 a unit apart, one velocity each dimer.
    let mut rng = Rng::new(9);
    let steps: Vec<proto::Step> = (0..30)
        .map(|k| {
            let (mut x, mut y, mut vx, mut vy) = (vec![], vec![], vec![], vec![]);
            for _ in 0..n / 2 {
                let (x0, y0, th) = (
                    rng.uniform() * l,
                    rng.uniform() * l,
                    rng.uniform() * 2.0 * PI,
                );
                let (ux, uy) = (rng.normal(), rng.normal());
                for (xx, yy) in [(x0, y0), (x0 + th.cos(), y0 + th.sin())] {
                    let (xx, yy) = (xx.rem_euclid(l), yy.rem_euclid(l));
                    x.push(xx);
                    y.push(yy);
                    vx.push((yy - 0.5 * l) + ux);
                    vy.push(uy);
                }
            }
            synthetic::step(&h, k, x, y, vx, vy, &[])
        })
        .collect();
    let path = dir.path().join("dimers.mcap");
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let (v, t) = (
        run.value("vcorr").unwrap(),
        run.value("vcorr_thermal").unwrap(),
    );
    assert!(v > 0.03 && t > 0.03, "vcorr {v}, vcorr_thermal {t}");
    assert!((t - v).abs() < 0.01, "vcorr_thermal {t} against vcorr {v}");
}

/// Pairs that collided during the step are left out of the velocity correlation.
#[test]
fn colliding_pairs_are_excluded_from_the_velocity_correlation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pairs.mcap");
    // Two pairs 1.5 σ apart along x (gap 0.5 σ, no episode), far from each other. Pair (0,1)
    // approaches (δv_x = ±1: product −1); pair (2,3) moves together (+1). At step 1 pair (0,1)
    // is in contact and carries an impulse.
    let h = synthetic::header(vec![1.0; 4], 20.0, 20.0, 0.9, 0.0, 1e-3, 2, 0);
    let c = Contact {
        i: 0,
        j: 1,
        n: (1.0, 0.0),
        impulse: 0.1,
        normal_velocity_pre: -2.0,
        image: (0, 0),
    };
    let with = [c];
    let steps: Vec<proto::Step> = (0..2)
        .map(|k| {
            let x1 = if k == 1 { 3.0 } else { 3.5 };
            synthetic::step(
                &h,
                k,
                vec![2.0, x1, 12.0, 13.5],
                vec![5.0, 5.0, 15.0, 15.0],
                vec![1.0, -1.0, 1.0, 1.0],
                vec![0.0; 4],
                if k == 1 { &with[..] } else { &[] },
            )
        })
        .collect();
    synthetic::write(&path, &h, steps, WriterOptions::default()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    assert_eq!(series(&run, "dv1dv2"), vec![Some(0.0), Some(1.0)]);
    assert_eq!(series(&run, "vcorr_pairs"), vec![Some(2.0), Some(1.0)]);
}

/// A pair across the sheared boundary has the same velocity correlation as the same pair
/// inside the box: δv is invariant under the image map and n̂ uses the shifted image.
#[test]
fn velocity_correlation_across_the_sheared_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let (lx, ly, g, dt) = (10.0, 10.0, 1.0, 1e-2);
    let h = synthetic::header(vec![1.0; 2], lx, ly, 0.9, g, dt, 3, 0);
    let k = 2u64;
    let delta = (g * ly * k as f64 * dt).rem_euclid(lx);
    // Grain 0 near the top; grain 1's image above it at (x0 + 0.72, y0 + 0.96) relative
    // (1.2 σ along n̂ = (0.6, 0.8): a gap of 0.2 σ, no collision episode).
    let (x0, y0) = (4.0, 9.7);
    let (dvx0, dvy0, dvx1, dvy1) = (0.3, -0.2, -0.5, 0.4);
    let x1 = (x0 + 0.72 - delta).rem_euclid(lx);
    let y1 = y0 + 0.96 - ly;
    let lab = |y: f64, dvx: f64| g * (y - 0.5 * ly) + dvx;
    let s = synthetic::step(
        &h,
        k,
        vec![x0, x1],
        vec![y0, y1],
        vec![lab(y0, dvx0), lab(y1, dvx1)],
        vec![dvy0, dvy1],
        &[],
    );
    let path = dir.path().join("le.mcap");
    synthetic::write(&path, &h, [s], WriterOptions::default()).unwrap();
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            selection: Selection::Steps(2, 3),
            ..opts()
        },
    )
    .unwrap();
    let want = (dvx0 * 0.6 + dvy0 * 0.8) * (dvx1 * 0.6 + dvy1 * 0.8);
    let got = series(&run, "dv1dv2")[0].unwrap();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
}

/// Forces across the sheared boundary are binned at their minimum-image distance.
#[test]
fn force_correlation_uses_the_lees_edwards_minimum_image() {
    let dir = tempfile::tempdir().unwrap();
    let (lx, ly, g, dt) = (12.0, 12.0, 1.0, 1e-2);
    let h = synthetic::header(vec![1.0; 2], lx, ly, 0.9, g, dt, 5, 0);
    let k = 3u64;
    let delta = (g * ly * k as f64 * dt).rem_euclid(lx);
    let (x0, y0) = (6.0, 11.8);
    let x1 = (x0 + 0.3 - delta).rem_euclid(lx);
    let y1 = y0 + 0.95 - ly; // true distance √(0.09 + 0.9025) ≈ 0.9962
    let c = Contact {
        i: 0,
        j: 1,
        n: (0.3 / 0.9962, 0.95 / 0.9962),
        impulse: 0.01,
        normal_velocity_pre: -1.0,
        image: (0, 1),
    };
    let s = synthetic::step(
        &h,
        k,
        vec![x0, x1],
        vec![y0, y1],
        vec![0.0; 2],
        vec![0.0; 2],
        &[c],
    );
    let path = dir.path().join("le_force.mcap");
    synthetic::write(&path, &h, [s], WriterOptions::default()).unwrap();
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            selection: Selection::Steps(3, 4),
            forces: ForceOptions {
                stride: 1,
                ..ForceOptions::default()
            },
            ..opts()
        },
    )
    .unwrap();
    let fc = run.table("force_corr").unwrap();
    let pairs: Vec<f64> = fc
        .column("pairs")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let c: Vec<Option<f64>> = fc.column("c").unwrap().f64().unwrap().iter().collect();
    let bin = (0.9962f64 / 0.1) as usize;
    assert_eq!(pairs[bin], 1.0, "pair in bin {bin}: {pairs:?}");
    assert_eq!(pairs.iter().sum::<f64>(), 1.0);
    // Action–reaction: F_0 · F_1 = −|F|², so C = −1 at contact.
    assert!((c[bin].unwrap() + 1.0).abs() < 1e-12);
}

/// C(ℓ) cut at `corr_range`: the bins it keeps hold exactly the pairs of the full range and
/// the same sums (the skipped partners are all beyond it). With the range far below the box's
/// width the kernel also skips partners by x column, which adds the same products in another
/// order: the sums agree to rounding (1e-12), the pair counts exactly.
#[test]
fn a_shorter_correlation_range_keeps_the_same_bins() {
    let dir = tempfile::tempdir().unwrap();
    // Δt large enough that the Lees–Edwards offset γ̇ L_y t reaches a third of the box (the
    // partners across the sheared boundary are then looked up around x + δ, not x).
    let (l, n, dt) = (30.0, 400usize, 0.07);
    let h = synthetic::header(vec![1.0; n], l, l, 0.9, 1.0, dt, 6, 0);
    let mut rng = Rng::new(8);
    let steps: Vec<proto::Step> = (0..6)
        .map(|k| {
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            let contacts: Vec<Contact> = (0..n as u32 / 2)
                .map(|i| {
                    let a = 2.0 * PI * rng.uniform();
                    Contact {
                        i: 2 * i,
                        j: 2 * i + 1,
                        n: (a.cos(), a.sin()),
                        impulse: rng.uniform(),
                        normal_velocity_pre: -1.0,
                        image: (0, 0),
                    }
                })
                .collect();
            synthetic::step(&h, k, x, y, vec![0.0; n], vec![0.0; n], &contacts)
        })
        .collect();
    let path = dir.path().join("range.mcap");
    synthetic::write(&path, &h, steps, WriterOptions::default()).unwrap();
    let table = |range: f64| {
        let run = analyze_run(
            &path,
            &AnalysisOptions {
                forces: ForceOptions {
                    stride: 1,
                    corr_range: range,
                    ..ForceOptions::default()
                },
                ..opts()
            },
        )
        .unwrap();
        let fc = run.table("force_corr").unwrap();
        let col = |name: &str| -> Vec<Option<f64>> {
            fc.column(name).unwrap().f64().unwrap().iter().collect()
        };
        (col("ff"), col("pairs"), run.warnings)
    };
    let (ff_full, pairs_full, _) = table(100.0);
    let (ff, pairs, _) = table(4.0);
    assert_eq!(pairs_full.len(), 150, "half the box in bins of 0.1");
    assert_eq!(pairs.len(), 40);
    assert_eq!(pairs[..], pairs_full[..40]);
    for (k, (a, b)) in ff.iter().zip(&ff_full[..40]).enumerate() {
        let close = match (a, b) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * b.abs().max(1.0),
            (a, b) => a == b,
        };
        assert!(close, "bin {k}: {a:?} against {b:?}");
    }
    assert!(pairs.iter().flatten().sum::<f64>() > 1000.0);
}

/// A Gaussian random force field with covariance ∝ exp(−r/λ) (spectral synthesis on a periodic
/// box: modes k = 2π(p, q)/L, |p|, |q| ≤ M/2, amplitude² ∝ the 2D spectrum of the exponential
/// (1 + k²λ²)^{−3/2}, k = 0 removed), sampled at random grain positions; forces are put into
/// the recording through contacts to a hub grain. ⟨ℓ⟩ must match the same estimator applied to
/// the model covariance Σ_k S(k) J₀(kℓ) of this finite field over the same bins (5 %), and the
/// pure exponential's mean length over the integration range (15 %, the finite box and the
/// mode cut-off bend the tail).
#[test]
fn exponential_force_field_gives_its_decay_length() {
    let dir = tempfile::tempdir().unwrap();
    let (m, l, lambda) = (48usize, 24.0, 0.8);
    let npts = 2500;
    let n = npts + 1;
    let dt = 1e-3;
    let realisations = 32u64;
    let h = synthetic::header(vec![0.4; n], l, l, 0.9, 0.0, dt, realisations, 0);
    let mut rng = Rng::new(21);
    let half = m / 2;
    let kof = |p: usize| 2.0 * PI * (p as f64 - half as f64) / l;
    let spectrum =
        |p: usize, q: usize| (1.0 + (kof(p).powi(2) + kof(q).powi(2)) * lambda * lambda).powf(-1.5);
    let steps: Vec<proto::Step> = (0..realisations)
        .map(|step| {
            let x: Vec<f64> = (0..npts).map(|_| rng.uniform() * l).collect();
            let y: Vec<f64> = (0..npts).map(|_| rng.uniform() * l).collect();
            // cos/sin of k_x x and k_y y per grain and mode index.
            let tab = |v: &[f64]| -> Vec<(Vec<f64>, Vec<f64>)> {
                v.iter()
                    .map(|&z| {
                        (
                            (0..=m).map(|p| (kof(p) * z).cos()).collect(),
                            (0..=m).map(|p| (kof(p) * z).sin()).collect(),
                        )
                    })
                    .collect()
            };
            let (tx, ty) = (tab(&x), tab(&y));
            let mut f = [vec![0.0; npts], vec![0.0; npts]];
            for comp in &mut f {
                // Half of the modes (q > half, or q == half and p > half): cos and sin of each.
                for p in 0..=m {
                    for q in half..=m {
                        if q == half && p <= half {
                            continue;
                        }
                        let amp = spectrum(p, q).sqrt();
                        let (a, b) = (rng.normal() * amp, rng.normal() * amp);
                        for g in 0..npts {
                            let (cx, sx) = (tx[g].0[p], tx[g].1[p]);
                            let (cy, sy) = (ty[g].0[q], ty[g].1[q]);
                            comp[g] += a * (cx * cy - sx * sy) + b * (sx * cy + cx * sy);
                        }
                    }
                }
            }
            let cs: Vec<Contact> = (0..npts)
                .map(|g| {
                    let (fx, fy) = (f[0][g], f[1][g]);
                    let norm = fx.hypot(fy);
                    Contact {
                        i: g as u32,
                        j: npts as u32,
                        n: (-fx / norm, -fy / norm),
                        impulse: norm * dt,
                        normal_velocity_pre: -1.0,
                        image: (0, 0),
                    }
                })
                .collect();
            let (mut x, mut y) = (x, y);
            x.push(0.1);
            y.push(0.1);
            synthetic::step(&h, step, x, y, vec![0.0; n], vec![0.0; n], &cs)
        })
        .collect();
    let path = dir.path().join("expfield.mcap");
    synthetic::write(&path, &h, steps, small_chunks()).unwrap();
    let bin = 0.2;
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            forces: ForceOptions {
                stride: 1,
                corr_bin: bin,
                ..ForceOptions::default()
            },
            jackknife_blocks: 8,
            ..opts()
        },
    )
    .unwrap();
    let fc = run.table("force_corr").unwrap();
    let ell: Vec<f64> = fc
        .column("ell")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let lobe: Vec<bool> = fc
        .column("in_range")
        .unwrap()
        .bool()
        .unwrap()
        .iter()
        .map(|b| b.unwrap())
        .collect();
    // Model covariance of the synthesised field at the bin centres (angular average of cos(k·r)).
    let model: Vec<Option<f64>> = ell
        .iter()
        .map(|&r| {
            let mut c = 0.0;
            for p in 0..=m {
                for q in 0..=m {
                    if p == half && q == half {
                        continue;
                    }
                    let s = spectrum(p, q);
                    let (kx, ky) = (kof(p), kof(q));
                    let mut avg = 0.0;
                    for t in 0..32 {
                        let th = PI * f64::from(t) / 32.0;
                        avg += (r * (kx * th.cos() + ky * th.sin())).cos();
                    }
                    c += s * avg / 32.0;
                }
            }
            Some(c)
        })
        .collect();
    // The same estimator on the model, over the bins the measurement integrated.
    let range: Vec<usize> = (0..ell.len()).filter(|&k| lobe[k]).collect();
    let want_model =
        grainflow_analysis::observables::forces::mean_length_over(&ell, &model, &range).unwrap();
    let a = ell
        .iter()
        .zip(&lobe)
        .find(|(_, b)| **b)
        .map(|(l, _)| *l)
        .unwrap()
        - 0.5 * bin;
    let b = ell
        .iter()
        .zip(&lobe)
        .filter(|(_, b)| **b)
        .map(|(l, _)| *l)
        .next_back()
        .unwrap()
        + 0.5 * bin;
    let (ea, eb) = ((-a / lambda).exp(), (-b / lambda).exp());
    let want_exp = lambda + (a * ea - b * eb) / (ea - eb);
    let e = run.estimate("mean_l").unwrap();
    let got = e.value.unwrap();
    eprintln!(
        "⟨ℓ⟩ = {got} ± {:?}; model covariance: {want_model}; exponential over [{a}, {b}]: {want_exp}",
        e.error
    );
    if std::env::var("DEBUG_FC").is_ok() {
        eprintln!("{fc}");
    }
    assert!(
        (got - want_model).abs() < 0.05 * want_model,
        "⟨ℓ⟩ {got} vs model {want_model}"
    );
    assert!(
        (got - want_exp).abs() < 0.15 * want_exp,
        "⟨ℓ⟩ {got} vs exponential {want_exp}"
    );
    // C(ℓ) decays by e between λ and 2λ (within 15 %).
    let c: Vec<Option<f64>> = fc.column("c").unwrap().f64().unwrap().iter().collect();
    let at = |r: f64| c[(r / bin) as usize].unwrap();
    let ratio = at(2.0 * lambda + 0.05) / at(lambda + 0.05);
    assert!(
        (ratio / (-1.0f64).exp() - 1.0).abs() < 0.15,
        "C(2λ)/C(λ) = {ratio}"
    );
}

/// Hand-built contact graph over a window of two steps (grains far apart, so that the engaged
/// pairs are exactly the contacts of each step).
#[test]
fn contact_networks_of_a_hand_built_graph() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("graph.mcap");
    let n = 12;
    let h = synthetic::header(vec![1.0; n], 10.0, 10.0, 0.9, 0.0, 1e-3, 4, 0);
    let pair = |i, j| Contact {
        i,
        j,
        n: (1.0, 0.0),
        impulse: 0.1,
        normal_velocity_pre: -1.0,
        image: (0, 0),
    };
    let by_step: [Vec<Contact>; 4] = [
        vec![pair(0, 1), pair(3, 4)],
        vec![pair(1, 2), pair(6, 7), pair(7, 8), pair(8, 9), pair(6, 9)],
        vec![pair(10, 11)],
        vec![],
    ];
    let steps: Vec<proto::Step> = (0..4)
        .map(|k| {
            let x: Vec<f64> = (0..n).map(|a| (a % 4) as f64 * 2.5).collect();
            let y: Vec<f64> = (0..n).map(|a| (a / 4) as f64 * 3.0).collect();
            synthetic::step(&h, k as u64, x, y, vec![0.0; n], vec![0.0; n], &by_step[k])
        })
        .collect();
    synthetic::write(
        &path,
        &h,
        steps,
        WriterOptions {
            flush_every_steps: 1,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            networks: NetworkOptions { window: 2e-3 },
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(
        series(&run, "clusters"),
        vec![None, Some(3.0), None, Some(1.0)]
    );
    assert_eq!(
        series(&run, "cluster_max"),
        vec![None, Some(4.0), None, Some(2.0)]
    );
    assert_eq!(
        series(&run, "cluster_mean"),
        vec![None, Some(3.0), None, Some(2.0)]
    );
    assert_eq!(
        series(&run, "cluster_mean_w")[1],
        Some((16.0 + 9.0 + 4.0) / 9.0)
    );
    assert_eq!(series(&run, "cluster_fraction")[1], Some(9.0 / 12.0));
    let dist = run.table("cluster_sizes").unwrap();
    let sizes: Vec<u32> = dist
        .column("size")
        .unwrap()
        .u32()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let counts: Vec<u64> = dist
        .column("count")
        .unwrap()
        .u64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert_eq!(sizes, vec![2, 3, 4]);
    assert_eq!(counts, vec![2, 1, 1]);
    let snap = run.table("network_snapshot").unwrap();
    let comp: Vec<i32> = snap
        .column("component")
        .unwrap()
        .i32()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert_eq!(comp[10], 0);
    assert_eq!(comp[11], 0);
    assert!(comp[..10].iter().all(|&c| c == -1));
}

/// New contacts are counted once per pair, across chunk boundaries; the per-step frequency is
/// omega_steps = 2 N_new / (N Δt).
#[test]
fn new_contacts_and_collision_frequency_across_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("coll.mcap");
    let n = 10;
    let dt = 0.01;
    let h = synthetic::header(vec![1.0; n], 10.0, 10.0, 0.9, 0.0, dt, 9, 0);
    let pair = |i, j| Contact {
        i,
        j,
        n: (1.0, 0.0),
        impulse: 0.1,
        normal_velocity_pre: -1.0,
        image: (0, 0),
    };
    // Pair (0,1) persists for steps 1–5; (2,3) at steps 2, 3 (chunk boundary at 3/4 with
    // flush every 2 steps) and again at 5 (new again); (4,5) at every odd step.
    let steps: Vec<proto::Step> = (0..9u64)
        .map(|k| {
            let mut cs = Vec::new();
            if (1..=5).contains(&k) {
                cs.push(pair(0, 1));
            }
            if k == 2 || k == 3 || k == 5 {
                cs.push(pair(2, 3));
            }
            if k % 2 == 1 {
                cs.push(pair(4, 5));
            }
            synthetic::step(
                &h,
                k,
                vec![0.0; n],
                vec![0.0; n],
                vec![0.0; n],
                vec![0.0; n],
                &cs,
            )
        })
        .collect();
    synthetic::write(
        &path,
        &h,
        steps,
        WriterOptions {
            flush_every_steps: 2,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let want = vec![
        None,
        Some(2.0),
        Some(1.0),
        Some(1.0),
        Some(0.0),
        Some(2.0),
        Some(0.0),
        Some(1.0),
        Some(0.0),
    ];
    assert_eq!(series(&run, "new_contacts"), want);
    let omega = series(&run, "omega_steps");
    for (o, w) in omega.iter().zip(&want) {
        assert_eq!(*o, w.map(|w| 2.0 * w / (n as f64 * dt)));
    }
    // A selection starting at step 4 has no previous step for its first step.
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            selection: Selection::Steps(4, 9),
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(series(&run, "new_contacts")[0], None);
    assert_eq!(series(&run, "new_contacts")[1], Some(2.0));
}

/// Elastic, dilute, molecular chaos by construction: Maxwellian velocities and collisions
/// whose normal approach speeds are flux-weighted (Rayleigh with variance δv²). The formulas
/// (ω with 2/N, Eq. 6, Eq. 5, Σ^bc) must then satisfy Enskog's p^bc = (1+e) χ ν p*.
#[test]
fn elastic_molecular_chaos_data_satisfy_the_enskog_relation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("enskog.mcap");
    let n = 400;
    let (l, dt, e) = (60.0, 1e-3, 1.0);
    let h = synthetic::header(vec![1.0; n], l, l, e, 0.0, dt, 200, 0);
    let m = PI / 4.0;
    let mu = m / 2.0;
    let temp = 2.0; // δv² = ⟨|δv|²⟩
    let mut rng = Rng::new(77);
    let steps: Vec<proto::Step> = (0..200u64)
        .map(|k| {
            let s = (temp / 2.0f64).sqrt();
            let vx: Vec<f64> = (0..n).map(|_| rng.normal() * s).collect();
            let vy: Vec<f64> = (0..n).map(|_| rng.normal() * s).collect();
            // 30 collisions between grains 2c and 2c+1 shifted by the step, never repeated.
            let off = (k as usize * 61) % n;
            let mut cs: Vec<Contact> = (0..30)
                .map(|c| {
                    let a = ((2 * c + off) % n) as u32;
                    let b = ((2 * c + 1 + off) % n) as u32;
                    let g = temp.sqrt() * (-2.0 * rng.uniform().max(1e-300).ln()).sqrt();
                    let th = rng.uniform() * 2.0 * PI;
                    Contact {
                        i: a.min(b),
                        j: a.max(b),
                        n: (th.cos(), th.sin()),
                        impulse: mu * (1.0 + e) * g,
                        normal_velocity_pre: -g,
                        image: (0, 0),
                    }
                })
                .collect();
            if k % 2 == 1 {
                cs.clear(); // alternate steps without contacts: every pair is new
            }
            cs.sort_by_key(|c| (c.i, c.j));
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * l).collect();
            synthetic::step(&h, k, x, y, vx, vy, &cs)
        })
        .collect();
    synthetic::write(&path, &h, steps, WriterOptions::default()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let r = run.estimate("p_kt_over_p_bc").unwrap();
    let (v, err) = (r.value.unwrap(), r.error.unwrap());
    eprintln!("p_kt/p_bc = {v} ± {err}, χ = {:?}", run.value("chi"));
    assert!((v - 1.0).abs() < 0.03, "{v} ± {err}");
    assert!((v - 1.0).abs() < 4.0 * err + 0.005, "{v} ± {err}");
}

fn gas(dir: &Path, name: &str, steps: u64, warmup: u64, e: f64, n: usize) -> PathBuf {
    let path = dir.join(name);
    let h = synthetic::header(vec![1.0; n], 20.0, 20.0, e, 1.0, 1e-3, steps, warmup);
    let s: Vec<proto::Step> = synthetic::random_gas_steps(&h, steps, 2.0, 4).collect();
    synthetic::write(&path, &h, s, small_chunks()).unwrap();
    path
}

/// Isolated binary collisions at distances uniform in [`d`, `d` + `spread`)
/// (`synthetic::binary_pair_steps`): ⟨ℓ⟩ is the mean of the centres of their bins.
fn pairs(dir: &Path, name: &str, steps: u64, warmup: u64, e: f64, d: f64, spread: f64) -> PathBuf {
    let path = dir.join(name);
    let h = synthetic::header(vec![1.0; 150], 20.0, 20.0, e, 1.0, 1e-3, steps, warmup);
    let s: Vec<proto::Step> = synthetic::binary_pair_steps(&h, steps, d, spread, 9).collect();
    synthetic::write(&path, &h, s, small_chunks()).unwrap();
    path
}

fn assert_no_nan(df: &DataFrame) {
    for c in df.columns() {
        if let Ok(v) = c.f64() {
            assert!(
                v.iter().flatten().all(f64::is_finite),
                "non-finite value in column {}",
                c.name()
            );
        }
    }
}

#[test]
fn a_correlation_bin_too_fine_for_the_box_is_a_named_error() {
    // Box 20 σ: half of it in bins of 1e-3 σ is 10 000 bins, above the limit of 4096.
    let dir = tempfile::tempdir().unwrap();
    let path = gas(dir.path(), "fine.mcap", 4, 0, 0.9, 50);
    let o = AnalysisOptions {
        forces: ForceOptions {
            corr_bin: 1e-3,
            ..ForceOptions::default()
        },
        ..opts()
    };
    let err = analyze_run(&path, &o).unwrap_err();
    assert!(matches!(err, AnalysisError::Option(_)), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("--corr-bin") && msg.contains("4096"), "{msg}");
    // At the limit it runs.
    let o = AnalysisOptions {
        forces: ForceOptions {
            corr_bin: 10.0 / 4096.0,
            ..ForceOptions::default()
        },
        ..opts()
    };
    assert!(analyze_run(&path, &o).is_ok());
}

#[test]
fn other_schema_versions_are_refused_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    // Major 2 is the compact encoding (read); 3 is unknown. A release of 1 only refused 2 this
    // way (the same test then wrote 2).
    let path = dir.path().join("v3.mcap");
    let mut h = synthetic::header(vec![1.0; 2], 5.0, 5.0, 0.9, 1.0, 1e-3, 1, 0);
    h.schema_major = 3;
    let s = synthetic::step(
        &h,
        0,
        vec![1.0, 2.0],
        vec![1.0, 1.0],
        vec![0.0; 2],
        vec![0.0; 2],
        &[],
    );
    synthetic::write(&path, &h, [s], WriterOptions::default()).unwrap();
    let err = analyze_run(&path, &opts()).unwrap_err();
    assert!(matches!(err, AnalysisError::Format(_)), "{err}");
    assert!(err.to_string().contains("3.0"), "{err}");
}

#[test]
fn truncated_recordings_are_analysed_up_to_the_cut_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let path = gas(dir.path(), "cut.mcap", 60, 0, 0.9, 100);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let report = analyze(&[path], &opts()).unwrap();
    let run = &report.runs[0];
    assert!(run.truncated);
    assert!(run.last_step < 59);
    assert!(
        run.warnings.iter().any(|w| w.contains("truncated")),
        "{:?}",
        run.warnings
    );
    let summary = report.summary().unwrap();
    assert_no_nan(&summary);
    let w = summary
        .column("warnings")
        .unwrap()
        .str()
        .unwrap()
        .get(0)
        .unwrap()
        .to_owned();
    assert!(w.contains("truncated"));
}

#[test]
fn empty_selections_and_missing_references_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = gas(dir.path(), "short.mcap", 20, 50, 0.9, 50);
    // Warm-up longer than the run.
    let err = analyze_run(&path, &opts()).unwrap_err();
    assert!(matches!(err, AnalysisError::EmptySelection { .. }));
    assert!(err.to_string().contains("--include-warmup"), "{err}");
    assert!(
        analyze_run(
            &path,
            &AnalysisOptions {
                include_warmup: true,
                ..opts()
            }
        )
        .is_ok()
    );
    // Range beyond the recording.
    let o = AnalysisOptions {
        selection: Selection::Steps(100, 200),
        include_warmup: true,
        ..opts()
    };
    let err = analyze_run(&path, &o).unwrap_err();
    assert!(err.to_string().contains("holds steps 0..=19"), "{err}");
    // The same past the end without --include-warmup: the warm-up is not the reason.
    let o = AnalysisOptions {
        selection: Selection::Steps(100, 200),
        ..opts()
    };
    let err = analyze_run(&path, &o).unwrap_err().to_string();
    assert!(
        err.contains("ends before the requested range") && !err.contains("--include-warmup"),
        "{err}"
    );
    // Strain selection on an unsheared run, and a bad range string.
    assert!(Selection::parse("steps", "5..2").is_err());
    assert!(Selection::parse("time", "a..b").is_err());
    assert_eq!(
        Selection::parse("steps", "3..").unwrap(),
        Selection::Steps(3, u64::MAX)
    );
    // A reference run that does not exist.
    let o = AnalysisOptions {
        include_warmup: true,
        nc_reference: Some(NcReference::Recording(dir.path().join("nope.mcap"))),
        ..opts()
    };
    let err = analyze(std::slice::from_ref(&path), &o).unwrap_err();
    assert!(matches!(err, AnalysisError::Reference(_)), "{err}");
    // Not a recording at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"hello").unwrap();
    assert!(matches!(
        analyze_run(&junk, &opts()).unwrap_err(),
        AnalysisError::Format(_)
    ));
}

#[test]
fn n_c_is_two_on_the_reference_and_null_without_one() {
    let dir = tempfile::tempdir().unwrap();
    // Separations over three bins of 0.1 σ: [1.02, 1.28) and [1.52, 1.78).
    let a = pairs(dir.path(), "a.mcap", 40, 0, 0.92, 1.02, 0.26);
    let b = pairs(dir.path(), "b.mcap", 40, 0, 0.5, 1.52, 0.26);
    let o = AnalysisOptions {
        forces: ForceOptions {
            stride: 2,
            ..ForceOptions::default()
        },
        ..opts()
    };
    let report = analyze(&[a.clone(), b.clone()], &o).unwrap();
    assert!(report.runs.iter().all(|r| r.value("n_c").is_none()));
    assert!(report.warnings.iter().any(|w| w.contains("N_c reference")));
    assert_no_nan(&report.summary().unwrap());
    let o = AnalysisOptions {
        nc_reference: Some(NcReference::Recording(a.clone())),
        ..o
    };
    let report = analyze(&[a, b], &o).unwrap();
    assert_eq!(report.runs[0].value("n_c"), Some(2.0));
    let l0 = report.runs[0].value("mean_l").unwrap();
    let l1 = report.runs[1].value("mean_l").unwrap();
    let nc1 = report.runs[1].value("n_c").unwrap();
    assert!((nc1 - 2.0 * (l1 / l0).powi(2)).abs() < 1e-12);
    // Binary collisions: ⟨ℓ⟩ is the mean centre of the three contact bins (bins of 0.1 σ;
    // C = −1 there and noise elsewhere, of which a bin next to contact may be integrated: 2 %).
    assert!((l0 - 1.15).abs() < 0.02 * 1.15, "⟨ℓ⟩ of the reference {l0}");
    assert!((l1 - 1.65).abs() < 0.02 * 1.65, "⟨ℓ⟩ {l1}");
}

/// All pairs at one separation put C(ℓ) in one bin: ⟨ℓ⟩ would be that bin's centre, set by
/// --corr-bin, so ⟨ℓ⟩ and N_c are null and the warning says why (was 2 (1.55/1.05)² ± 10⁻¹³).
#[test]
fn n_c_is_null_with_the_reason_when_c_stands_in_one_bin() {
    let dir = tempfile::tempdir().unwrap();
    let a = pairs(dir.path(), "a.mcap", 40, 0, 0.92, 1.02, 0.26);
    let b = pairs(dir.path(), "b.mcap", 40, 0, 0.5, 1.52, 0.0);
    let o = AnalysisOptions {
        forces: ForceOptions {
            stride: 2,
            ..ForceOptions::default()
        },
        nc_reference: Some(NcReference::Recording(a.clone())),
        ..opts()
    };
    let report = analyze(&[a, b], &o).unwrap();
    assert_eq!(report.runs[0].value("n_c"), Some(2.0));
    let one = &report.runs[1];
    assert_eq!(one.value("mean_l"), None);
    assert_eq!(one.value("mean_l_abs"), None);
    assert_eq!(one.value("n_c"), None);
    assert!(
        one.warnings
            .iter()
            .any(|w| w.contains("no ⟨ℓ⟩ (nor N_c)") && w.contains("1 bin(s)")),
        "{:?}",
        one.warnings
    );
    assert_no_nan(&report.summary().unwrap());
}

/// A temperature that grows through the run has no steady state: blocking finds no plateau,
/// and the warning names the series, the error used (a lower bound) and the remedy.
#[test]
fn unconverged_error_bars_are_flagged_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("drift.mcap");
    let n = 50;
    let steps = 512u64;
    let h = synthetic::header(vec![1.0; n], 10.0, 10.0, 0.9, 0.0, 1e-3, steps, 0);
    let mut rng = Rng::new(3);
    let s: Vec<proto::Step> = (0..steps)
        .map(|k| {
            let amp = 1.0 + k as f64 / 50.0;
            let x: Vec<f64> = (0..n).map(|_| rng.uniform() * 10.0).collect();
            let y: Vec<f64> = (0..n).map(|_| rng.uniform() * 10.0).collect();
            let vx: Vec<f64> = (0..n).map(|_| amp * rng.normal()).collect();
            let vy: Vec<f64> = (0..n).map(|_| amp * rng.normal()).collect();
            synthetic::step(&h, k, x, y, vx, vy, &[])
        })
        .collect();
    synthetic::write(&path, &h, s, small_chunks()).unwrap();
    let run = analyze_run(&path, &opts()).unwrap();
    let w = run
        .warnings
        .iter()
        .find(|w| w.contains("no plateau"))
        .unwrap_or_else(|| panic!("no blocking warning in {:?}", run.warnings));
    assert!(w.contains("dv2 (512 samples"), "{w}");
    assert!(w.contains("lower bound") && w.contains("longer run"), "{w}");
    // The error is the largest blocking estimate, far above the naive standard error.
    let e = run.estimate("dv2").unwrap().error.unwrap();
    let dv2: Vec<f64> = run
        .timeseries
        .column("dv2")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let b = grainflow_analysis::stats::blocking(&dv2).unwrap();
    assert!(!b.converged && e == b.error, "{e} vs {b:?}");
}

#[test]
fn report_writes_tables_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let a = pairs(dir.path(), "r1.mcap", 40, 5, 0.92, 1.02, 0.26);
    let b = pairs(dir.path(), "r2.mcap", 40, 5, 0.6, 1.32, 0.26);
    let o = AnalysisOptions {
        figures: true,
        nc_reference: Some(NcReference::Recording(a.clone())),
        ..AnalysisOptions::default()
    };
    let report = analyze(&[a, b], &o).unwrap();
    let out = dir.path().join("out");
    let written = report.write(&out).unwrap();
    for f in [
        "summary.parquet",
        "summary.csv",
        "summary.json",
        "columns.csv",
        "r1/timeseries.parquet",
        "r1/timeseries_binned.parquet",
        "r1/force_corr.parquet",
        "r1/cluster_sizes.parquet",
        "r1/network_snapshot.parquet",
        "r1/timeseries.png",
        "r1/force_corr.png",
        "r1/network.png",
        "fig3_ratios.png",
        "fig4_pressures.png",
        "fig5_nc.png",
        "fig1_nc_map.png",
    ] {
        let p = out.join(f);
        assert!(p.exists(), "{f} missing; wrote {:?}", written.files);
        if f.ends_with(".png") {
            assert_eq!(&std::fs::read(&p).unwrap()[..4], b"\x89PNG");
        }
    }
    let df = ParquetReader::new(std::fs::File::open(out.join("summary.parquet")).unwrap())
        .finish()
        .unwrap();
    assert_eq!(df.height(), 2);
    for c in [
        "p_s", "s_s", "p_bc", "s_bc", "p_k", "p_kt", "chi", "omega", "n_c", "p_s_err", "mean_l",
        "vcorr",
    ] {
        assert!(df.column(c).is_ok(), "summary lacks {c}");
    }
    assert_eq!(
        df.column("first_step").unwrap().u64().unwrap().get(0),
        Some(5)
    );
    let cols = std::fs::read_to_string(out.join("columns.csv")).unwrap();
    for symbol in ["unit:σ", "unit:m", "unit:t"] {
        assert!(cols.contains(symbol), "columns.csv lacks {symbol}");
    }
    let json = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 2);
    let text = report.summary_text();
    assert!(text.contains("p_s") && text.contains("m/t²"), "{text}");
    assert!(
        text.starts_with("units: σ = mean grain diameter, m = mass unit"),
        "{text}"
    );
    // Every file was put in place complete: no temporary file is left anywhere.
    assert_eq!(partial_files(&out), Vec::<PathBuf>::new());

    // A file that cannot be put in place (a directory in its way): a named error, the files
    // already written stay complete, and no temporary file is left that could look valid.
    let blocked = dir.path().join("blocked");
    std::fs::create_dir_all(blocked.join("r1/timeseries_binned.parquet/x")).unwrap();
    let err = report.write(&blocked).unwrap_err().to_string();
    assert!(err.contains("timeseries_binned.parquet"), "{err}");
    assert_eq!(partial_files(&blocked), Vec::<PathBuf>::new());
    let df =
        ParquetReader::new(std::fs::File::open(blocked.join("r1/timeseries.parquet")).unwrap())
            .finish()
            .unwrap();
    assert_eq!(df.height(), report.runs[0].timeseries.height());
}

/// Files under `dir` with a temporary name (`grainflow_format::partial_path`).
fn partial_files(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            found.extend(partial_files(&p));
        } else if p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().contains(".partial"))
        {
            found.push(p);
        }
    }
    found
}

#[test]
fn export_writes_the_frames_as_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let path = gas(dir.path(), "ex.mcap", 30, 10, 0.9, 50);
    let out = dir.path().join("pq");
    let ex = grainflow_analysis::export::export_parquet(&path, &opts(), &out).unwrap();
    assert_eq!(ex.steps, 20);
    assert_eq!(partial_files(&out), Vec::<PathBuf>::new());
    // Every column of every frame has a unit and a meaning, in the file's key–value metadata;
    // every documented name is a column of some frame.
    let mut seen = std::collections::BTreeSet::new();
    for f in ["steps.parquet", "grains.parquet", "contacts.parquet"] {
        let mut reader = ParquetReader::new(std::fs::File::open(out.join(f)).unwrap());
        let kv: Vec<(String, String)> = reader
            .get_metadata()
            .unwrap()
            .key_value_metadata
            .clone()
            .unwrap_or_default()
            .into_iter()
            .map(|k| (k.key, k.value.unwrap_or_default()))
            .collect();
        let df = reader.finish().unwrap();
        for name in df.get_column_names() {
            let (unit, description) = grainflow_analysis::frames::column_doc(name.as_str())
                .unwrap_or_else(|| panic!("{f}: column {name} is not documented"));
            assert!(
                kv.contains(&(format!("grainflow.unit.{name}"), unit.to_owned())),
                "{f}: {name}"
            );
            assert!(
                kv.contains(&(
                    format!("grainflow.description.{name}"),
                    description.to_owned()
                )),
                "{f}: {name}"
            );
            seen.insert(name.to_string());
        }
    }
    let docs = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/analysis.md"),
    )
    .unwrap();
    for (name, unit, _) in grainflow_analysis::frames::COLUMN_DOCS {
        assert!(
            seen.contains(*name),
            "documented column {name} is in no frame"
        );
        let unit = if unit.is_empty() { "—" } else { unit };
        assert!(
            docs.contains(&format!("| `{name}` | {unit} |")),
            "docs/analysis.md has no row for {name} ({unit})"
        );
    }
    let read = |f: &str| {
        ParquetReader::new(std::fs::File::open(out.join(f)).unwrap())
            .finish()
            .unwrap()
    };
    let g = read("grains.parquet");
    assert_eq!(g.height(), 20 * 50);
    assert_eq!(g.column("step").unwrap().u64().unwrap().get(0), Some(10));
    let c = read("contacts.parquet");
    assert_eq!(c.height() as u64, ex.contact_rows);
    let w = c.column("was_active_prev").unwrap().bool().unwrap();
    let first_rows = c
        .column("step")
        .unwrap()
        .u64()
        .unwrap()
        .into_no_null_iter()
        .filter(|&s| s == 10)
        .count();
    assert_eq!(w.null_count(), first_rows);
    assert!(w.iter().flatten().any(|b| b));
    assert_eq!(read("steps.parquet").height(), 20);
}

/// `--force-window`: C(ℓ) and ⟨|F|²⟩ use the window-mean force Σ P n̂ / T. A pair with impulse
/// P at every other step has |F̄| = P / (2Δt) over windows of two steps, and P/Δt at its own
/// steps without a window.
#[test]
fn force_window_averages_the_impulses_over_its_duration() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("window.mcap");
    let (dt, p) = (1e-3, 0.02);
    let h = synthetic::header(vec![1.0; 4], 20.0, 20.0, 0.5, 0.0, dt, 8, 0);
    let c = Contact {
        i: 0,
        j: 1,
        n: (1.0, 0.0),
        impulse: p,
        normal_velocity_pre: -1.0,
        image: (0, 0),
    };
    let steps: Vec<proto::Step> = (0..8)
        .map(|k| {
            let cs = if k % 2 == 0 { vec![c] } else { vec![] };
            synthetic::step(
                &h,
                k,
                vec![2.0, 3.5, 10.0, 15.0],
                vec![5.0, 5.0, 10.0, 15.0],
                vec![0.0; 4],
                vec![0.0; 4],
                &cs,
            )
        })
        .collect();
    synthetic::write(&path, &h, steps, WriterOptions::default()).unwrap();
    let o = AnalysisOptions {
        forces: ForceOptions {
            stride: 1,
            ..ForceOptions::default()
        },
        ..opts()
    };
    let own = analyze_run(&path, &o).unwrap();
    let f2 = series(&own, "f2");
    assert_eq!(f2[0], Some((p / dt).powi(2)));
    assert_eq!(f2[1], None, "no force at odd steps");
    let windowed = analyze_run(
        &path,
        &AnalysisOptions {
            forces: ForceOptions {
                window: 2.0 * dt,
                ..o.forces
            },
            ..o.clone()
        },
    )
    .unwrap();
    let f2 = series(&windowed, "f2");
    let want = (p / (2.0 * dt)).powi(2);
    assert_eq!(f2[0], None, "the first window ends at step 1");
    for k in [1, 3, 5, 7] {
        let got = f2[k].unwrap();
        assert!(
            (got - want).abs() < 1e-9 * want,
            "step {k}: {got} vs {want}"
        );
    }
    // The stride counts steps, not windows: with C(ℓ) every 4 steps, windows of 2 steps are
    // sampled at steps 1 and 5 (the first, then 4 steps later), as a per-step run samples
    // every 4th step; counting windows would sample only the first of these four.
    let strided = analyze_run(
        &path,
        &AnalysisOptions {
            forces: ForceOptions {
                window: 2.0 * dt,
                stride: 4,
                ..o.forces
            },
            ..o
        },
    )
    .unwrap();
    let f2 = series(&strided, "f2");
    let sampled: Vec<usize> = (0..8).filter(|&k| f2[k].is_some()).collect();
    assert_eq!(sampled, [1, 5]);
}

/// The step's own forces are the force window W = Δt: on a real recording (the committed
/// sample, ν = 0.8, e = 0.5), `--force-window` of one step gives the per-step C(ℓ), ⟨|F|²⟩ and
/// force-correlation lengths to rounding (Σ P n̂ / T with T = Δt against P n̂ / Δt). This is
/// the identity behind docs/observables.md's reading of the per-step N_c as N_c(W = Δt); it
/// fails if a window of one step drops or double-counts a step at the window edges.
#[test]
fn a_force_window_of_one_step_is_the_per_step_force() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../recordings/sample-nu080-e050.mcap");
    let o = AnalysisOptions {
        observables: vec!["forces".into()],
        ..opts()
    };
    let per_step = analyze_run(&path, &o).unwrap();
    let dt = per_step.scene.dt;
    let windowed = analyze_run(
        &path,
        &AnalysisOptions {
            forces: ForceOptions {
                window: dt * per_step.scene.shear_rate,
                ..o.forces
            },
            ..o.clone()
        },
    )
    .unwrap();
    let c = |r: &grainflow_analysis::RunResult| -> Vec<f64> {
        r.table("force_corr")
            .unwrap()
            .column("c")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect()
    };
    let (a, b) = (c(&per_step), c(&windowed));
    assert_eq!(a.len(), b.len());
    assert!(
        a.iter().any(|v| v.is_finite() && *v != 0.0),
        "C(ℓ) measured"
    );
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(
            (x.is_nan() && y.is_nan()) || rel(*x, *y) < 1e-12,
            "bin {k}: {x} vs {y}"
        );
    }
    for name in ["f2", "force_bearing", "mean_l_abs"] {
        let (x, y) = (per_step.value(name), windowed.value(name));
        assert!(
            x.zip(y).is_some_and(|(x, y)| rel(x, y) < 1e-12) || (x.is_none() && y.is_none()),
            "{name}: {x:?} vs {y:?}"
        );
    }
}

/// Each observable run alone (`analyze --observables NAME`), the frame builder computing only
/// the histories it declares (`Observable::inputs`), gives its series and summary values bit
/// for bit as in the run of all observables, on a real recording (the committed sample,
/// ν = 0.8, e = 0.5). An observable that reads a history it does not declare finds an empty
/// slice and fails here (stress declaring no episodes: an index out of bounds).
#[test]
fn each_observable_alone_equals_its_part_of_the_run_of_all() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../recordings/sample-nu080-e050.mcap");
    let all = analyze_run(&path, &opts()).unwrap();
    let bits = |v: Vec<Option<f64>>| -> Vec<Option<u64>> {
        v.into_iter().map(|x| x.map(f64::to_bits)).collect()
    };
    for name in grainflow_analysis::registry::OBSERVABLE_NAMES {
        let alone = analyze_run(
            &path,
            &AnalysisOptions {
                observables: vec![name.into()],
                ..opts()
            },
        )
        .unwrap();
        let columns: Vec<String> = alone
            .timeseries
            .columns()
            .iter()
            .filter(|c| c.dtype() == &polars::prelude::DataType::Float64)
            .map(|c| c.name().to_string())
            .filter(|c| !["time", "strain"].contains(&c.as_str()))
            .collect();
        assert!(!columns.is_empty(), "{name}: no series");
        for c in &columns {
            assert_eq!(
                bits(series(&alone, c)),
                bits(series(&all, c)),
                "{name}: series {c}"
            );
        }
        let mut compared = 0;
        for e in &alone.estimates {
            if matches!(
                e.kind,
                grainflow_analysis::EstimateKind::Mean | grainflow_analysis::EstimateKind::Scalar
            ) {
                let full = all.estimate(&e.name).unwrap();
                assert_eq!(
                    (e.value.map(f64::to_bits), e.error.map(f64::to_bits)),
                    (full.value.map(f64::to_bits), full.error.map(f64::to_bits)),
                    "{name}: {}",
                    e.name
                );
                compared += 1;
            }
        }
        assert!(compared > 0, "{name}: no summary value");
    }
}
