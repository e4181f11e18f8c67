//! Consistency with the real simulator: recordings written by grainflow-sim are analysed and
//! must reproduce its online stresses exactly; at e close to 1 and low density collisions are
//! binary and p^s/p^bc = 1 within its error bar, and χ and p^kt agree with kinetic theory.

mod common;

use common::series;
use grainflow_analysis::{AnalysisOptions, analyze_run};
use grainflow_sim::Scene;
use grainflow_sim::record::record_to_file;

fn record(dir: &std::path::Path, name: &str, toml: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    let scene = Scene::from_toml(toml).unwrap().resolve().unwrap();
    record_to_file(&scene, toml, &path, None).unwrap();
    path
}

fn opts() -> AnalysisOptions {
    AnalysisOptions {
        figures: false,
        jackknife_blocks: 8,
        ..AnalysisOptions::default()
    }
}

#[test]
fn analysis_reproduces_the_simulators_online_stresses_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let toml = "seed = 5\n[grains]\ncount = 120\n[flow]\npacking_fraction = 0.8\nrestitution = 0.3\n\
                [time]\ndt = 1e-3\nstrain = 0.4\nwarmup_strain = 0.1\n[record]\nflush_every_steps = 25\n";
    let path = record(dir.path(), "dense.mcap", toml);
    let run = analyze_run(
        &path,
        &AnalysisOptions {
            include_warmup: true,
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(run.steps_analysed, 401);
    let check = run
        .timeseries
        .column("stress_check")
        .unwrap()
        .f64()
        .unwrap();
    assert_eq!(check.null_count(), 0);
    assert!(
        check.iter().all(|v| v == Some(0.0)),
        "online and offline stresses differ"
    );
    let contacts = run.value("contacts").unwrap();
    assert!(
        contacts > 10.0,
        "a dense sheared run has contacts ({contacts})"
    );
    assert!(run.value("omega").unwrap() > 0.0);
    assert!(run.value("p_s").unwrap() > 0.0);
}

#[test]
fn nearly_elastic_dilute_flow_has_binary_collisions() {
    let dir = tempfile::tempdir().unwrap();
    let toml = "seed = 3\n[grains]\ncount = 200\n[flow]\npacking_fraction = 0.3\nrestitution = 0.98\n\
                initial_temperature = 1.0\n[time]\ndt = 1e-3\nstrain = 3.0\nwarmup_strain = 0.5\n";
    let path = record(dir.path(), "dilute.mcap", toml);
    let run = analyze_run(&path, &opts()).unwrap();
    let r = run.estimate("p_s_over_p_bc").unwrap();
    let (v, e) = (r.value.unwrap(), r.error.unwrap());
    eprintln!(
        "p_s/p_bc = {v} ± {e}; s_s/s_bc = {:?}; p_kt/p_bc = {:?}; χ = {:?}",
        run.value("s_s_over_s_bc"),
        run.value("p_kt_over_p_bc"),
        run.value("chi")
    );
    assert!((v - 1.0).abs() < 3.0 * e.max(1e-3), "p_s/p_bc = {v} ± {e}");
    // Kinetic theory holds here: χ from Eq. 6 is close to Henderson's pair correlation of hard
    // disks at contact, (1 − 7ν/16)/(1 − ν)², and p^kt matches p^bc.
    let nu = 0.3;
    let henderson = (1.0 - 7.0 * nu / 16.0) / (1.0f64 - nu).powi(2);
    let chi = run.value("chi").unwrap();
    assert!(
        (chi / henderson - 1.0).abs() < 0.1,
        "χ = {chi}, Henderson {henderson}"
    );
    let kt = run.value("p_kt_over_p_bc").unwrap();
    assert!((kt - 1.0).abs() < 0.06, "p_kt/p_bc = {kt}");
    // Binary collisions: the instantaneous networks are pairs (a third grain joins a pair
    // only if it collides within ε of the same moment).
    let (mean, weighted) = (
        run.value("cluster_mean").unwrap(),
        run.value("cluster_mean_w").unwrap(),
    );
    eprintln!("clusters: mean {mean}, weighted {weighted}");
    assert!(
        mean < 2.1 && weighted < 2.2,
        "mean {mean}, weighted {weighted}"
    );
}

/// The test that would have caught per-step collision counting: in dense inelastic flow
/// (ν = 0.8, e = 0) the number of collision episodes per unit time is the same at
/// Δt γ̇ = 3·10⁻⁴ and 5·10⁻⁵ (within the tolerance below), while the per-step count
/// "P > 0 now, P = 0 at the previous step" differs by more than 2×: it counts the solver's
/// flicker, whose number grows as Δt shrinks. (At 10⁻³ the episode ω at ε = 10⁻³ σ is still
/// 15 % below its Δt → 0 value, docs/observables.md, so the pair 10⁻³ / 3·10⁻⁴ would test the
/// time stepping rather than the definition.)
#[test]
fn episode_collision_frequency_converges_in_dt_where_the_per_step_count_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let scene = |dt: f64| {
        format!(
            "seed = 2\n[grains]\ncount = 200\n[flow]\npacking_fraction = 0.8\nrestitution = 0\n\
             [time]\ndt = {dt}\nstrain = 1.5\nwarmup_strain = 0.5\n[record]\nflush_every_steps = 500\n"
        )
    };
    let mut omega = Vec::new();
    for (name, dt) in [("dt3e-4.mcap", 3e-4), ("dt5e-5.mcap", 5e-5)] {
        let path = record(dir.path(), name, &scene(dt));
        let run = analyze_run(&path, &opts()).unwrap();
        let e = run.estimate("omega").unwrap().clone();
        let steps = run.value("omega_steps").unwrap();
        eprintln!(
            "Δt {dt}: ω = {:?} ± {:?}, per-step {steps}, ε = 1e-4: {:?}, 1e-2: {:?}",
            e.value,
            e.error,
            run.value("omega_eps_1e_4"),
            run.value("omega_eps_1e_2")
        );
        omega.push((e.value.unwrap(), e.error.unwrap(), steps));
    }
    let ((w1, e1, s1), (w2, e2, s2)) = (omega[0], omega[1]);
    assert!(
        s2 > 2.0 * s1,
        "per-step count {s1} → {s2}: should grow > 2×"
    );
    let tol = TOLERANCE_SIGMAS * e1.hypot(e2) + TOLERANCE_SYSTEMATIC * w1;
    assert!(
        (w1 - w2).abs() < tol,
        "episode ω {w1} ± {e1} vs {w2} ± {e2} (tolerance {tol})"
    );
}

/// Statistical part of the tolerance of the convergence test above: 3 standard errors of the
/// difference (blocking errors of the two runs).
const TOLERANCE_SIGMAS: f64 = 3.0;
/// Systematic part: the episode ω at ε = 10⁻³ σ moves by 3 % between Δt γ̇ = 3·10⁻⁴ and
/// 3·10⁻⁵ at ν = 0.8, e = 0 (N = 400, docs/observables.md, "Collision episodes").
const TOLERANCE_SYSTEMATIC: f64 = 0.05;

/// A run with adaptive time steps (e = 1 under shear): the analysis takes each step's own Δt_n
/// (the static stress P/Δt_n reproduces the online diagnostics exactly) and weights the means
/// by Δt_n, so that they are time averages: the summary's p^s equals Σ p^s_n Δt_n / Σ Δt_n of
/// the time series (recomputed here from the recorded times).
#[test]
fn adaptive_steps_are_analysed_with_their_own_dt_and_time_weighted_means() {
    let dir = tempfile::tempdir().unwrap();
    let toml = "seed = 4\n[grains]\ncount = 120\n[flow]\npacking_fraction = 0.7\nrestitution = 1.0\n\
                initial_temperature = 1.0\n[time]\ndt = 1e-3\nstrain = 0.5\nstepping = \"adaptive\"\n\
                [record]\nflush_every_steps = 100\n";
    let path = record(dir.path(), "adaptive.mcap", toml);
    let run = analyze_run(&path, &opts()).unwrap();
    let col = |name: &str| series(&run, name);
    assert!(col("stress_check").iter().all(|v| *v == Some(0.0)));
    let (t, ps) = (col("time"), col("p_s"));
    let dt: Vec<f64> = t
        .windows(2)
        .map(|w| w[1].unwrap() - w[0].unwrap())
        .collect();
    let (min, max) = dt
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
    assert!(max > 1.5 * min, "the steps do vary: {min}..{max}");
    // Step 0, the initial state, records no Δt: it stands for the header's dt.
    let mut w = vec![1e-3];
    w.extend_from_slice(&dt);
    let num: f64 = ps.iter().zip(&w).map(|(p, d)| p.unwrap() * d).sum();
    let den: f64 = w.iter().sum();
    let want = num / den;
    let got = run.value("p_s").unwrap();
    assert!((got - want).abs() < 1e-9 * want.abs(), "{got} vs {want}");
    let plain = ps.iter().map(|p| p.unwrap()).sum::<f64>() / ps.len() as f64;
    assert!(
        (plain - want).abs() > 1e3 * (got - want).abs(),
        "the weighting matters here: plain mean {plain} vs time mean {want}"
    );
    // A strain selection uses the recorded times (not n Δt).
    let sel = analyze_run(
        &path,
        &AnalysisOptions {
            selection: grainflow_analysis::Selection::Strain(0.2, 0.4),
            ..opts()
        },
    )
    .unwrap();
    let ts = series(&sel, "strain");
    let (first, last) = (ts[0].unwrap(), ts[ts.len() - 1].unwrap());
    let all_strain = series(&run, "strain");
    let before = all_strain[sel.first_step as usize - 1].unwrap();
    let after = all_strain[sel.last_step as usize + 1].unwrap();
    assert!(before < 0.2 && first >= 0.2, "{before} {first}");
    assert!(last < 0.4 && after >= 0.4, "{last} {after}");
}

/// The analysis recomputes pair vectors from recorded positions (gaps of collision episodes,
/// C(ℓ), neighbour pairs) with the geometry the simulator found its contacts with: on the same
/// wrapped positions and offsets, the simulator's cell list with its pair vectors and the
/// analysis's neighbour grid yield the same pairs within a range and the same vectors, bit
/// for bit, across the sheared boundary and at every offset tried.
#[test]
fn simulator_and_analysis_pair_vectors_agree_bit_for_bit() {
    use grainflow_analysis::geometry::{LeesEdwardsBox, NeighbourGrid};
    use grainflow_sim::lees_edwards::CellList;
    let bx = LeesEdwardsBox {
        lx: 13.7,
        ly: 11.3,
        shear_rate: 1.0,
    };
    let mut rng = grainflow_analysis::synthetic::Rng::new(2024);
    let n = 400;
    let x: Vec<f64> = (0..n).map(|_| rng.uniform() * bx.lx).collect();
    let y: Vec<f64> = (0..n).map(|_| rng.uniform() * bx.ly).collect();
    let range = 1.6;
    for t in [0.0, 0.013, 0.31, 0.77, 1.0, 5.55] {
        let delta = bx.offset(t);
        let mut sim = Vec::new();
        let mut cells = CellList::default();
        cells.build(&bx, &x, &y, delta, range);
        cells.for_each_candidate(n, delta, |i, j| {
            let (i, j) = (i.min(j), i.max(j));
            let p = bx.pair_vector(x[i], y[i], x[j], y[j], delta);
            if p.dx * p.dx + p.dy * p.dy <= range * range {
                sim.push((i, j, p.dx.to_bits(), p.dy.to_bits()));
            }
        });
        let mut ana = Vec::new();
        let mut grid = NeighbourGrid::default();
        grid.build(&bx, &x, &y, range);
        grid.for_each_pair(&bx, &x, &y, delta, range, |a, b, dx, dy| {
            ana.push((a, b, dx.to_bits(), dy.to_bits()));
        });
        sim.sort_unstable();
        sim.dedup();
        ana.sort_unstable();
        assert!(sim.len() > n, "too few pairs to test ({})", sim.len());
        assert_eq!(sim, ana, "t = {t}, δ = {delta}");
    }
}
