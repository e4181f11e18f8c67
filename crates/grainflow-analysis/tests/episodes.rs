//! Collision episodes on a synthetic recording with a known answer: flicker (P = 0 steps inside
//! an episode), micro-separations below and above ε, an episode across the sheared
//! Lees–Edwards boundary and episodes across MCAP chunk boundaries. The episode counts at the
//! three sensitivity thresholds, ω, the episode Σ^bc, the velocity-correlation exclusion and the
//! instantaneous networks are checked exactly against the hand-counted schedule.

mod common;

use common::series;
use grainflow_analysis::observables::networks::NetworkOptions;
use grainflow_analysis::observables::vcorr::VcorrOptions;
use grainflow_analysis::synthetic::{self, Contact};
use grainflow_analysis::{AnalysisOptions, Selection, analyze_run};
use grainflow_format::{WriterOptions, proto};

const STEPS: usize = 12;
const DT: f64 = 1e-3;
const E: f64 = 0.5;
const L: f64 = 10.0;

/// Schedule index k is recorded as step k + 1. Pair A = (0, 1) across the sheared boundary
/// (grain 1's image above grain 0, normal +ŷ),
/// pair B = (2, 3) in the bulk along x̂: per step, (gap of A at the end of the step, whether A
/// carried an impulse, the same for B). Comments: what the episode rule makes of it at
/// ε = 10⁻³ σ.
const SCHEDULE: [(f64, bool, f64, bool); STEPS] = [
    (0.5, false, 0.0, true),      // 0: no history; B taken as open
    (0.0, true, 0.0, true),       // 1: A starts; B continues
    (5e-4, false, 0.02, false),   // 2: A flickers within ε; B separates
    (0.0, true, 0.0, true),       // 3: A continues (chunk boundary before); B starts
    (9e-4, false, 1.5e-3, false), // 4: A micro-separation < 1e-3; B 1.5e-3 (> 1e-3, < 1e-2)
    (0.0, true, 0.0, true),       // 5: A continues; B starts at ε ≤ 1e-3 only
    (2e-3, false, 0.5, false),    // 6: A separates at ε ≤ 1e-3, not at 1e-2
    (0.0, true, 0.5, false),      // 7: A starts at ε ≤ 1e-3
    (0.0, true, 0.5, false),      // 8: A continues
    (0.3, false, 0.5, false),     // 9: A separates at every ε
    (0.0, true, 0.5, false),      // 10: A starts
    (0.3, false, 0.5, false),     // 11
];

fn u_pre(pair: usize, k: usize) -> f64 {
    -(k as f64 + 1.0) * if pair == 0 { 0.1 } else { 0.013 }
}

fn recording(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("episodes.mcap");
    let n = 6;
    let h = synthetic::header(vec![1.0; n], L, L, E, 1.0, DT, STEPS as u64 + 1, 0);
    let mu = 0.5 * h.scene.as_ref().unwrap().mass[0];
    // Step 0, the initial state (no contacts, grains far apart), then the schedule at steps
    // 1..=12; the analysis starts at step 1, whose history is unknown.
    let initial = synthetic::step(
        &h,
        0,
        vec![1.0, 3.0, 5.0, 7.0, 9.0, 5.0],
        vec![1.0, 1.0, 1.0, 1.0, 1.0, 6.0],
        vec![0.0; n],
        vec![0.0; n],
        &[],
    );
    let steps: Vec<proto::Step> = std::iter::once(initial)
        .chain((0..STEPS).map(|k| {
            let (ga, ca, gb, cb) = SCHEDULE[k];
            let step = k as u64 + 1;
            let delta = (L * step as f64 * DT).rem_euclid(L);
            // Grain 1 wrapped at the bottom; its image (x + δ, y + L) sits 1 + g_A above 0.
            let x = vec![5.0, (5.0 - delta).rem_euclid(L), 2.0, 3.0 + gb, 8.0, 8.0];
            let y = vec![9.6, 0.6 + ga, 5.0, 5.0, 5.0, 2.0];
            let mut cs = Vec::new();
            let contact = |i, j, pair, n, image| Contact {
                i,
                j,
                n,
                impulse: mu * (1.0 + E) * -u_pre(pair, k),
                normal_velocity_pre: u_pre(pair, k),
                image,
            };
            if ca {
                cs.push(contact(0, 1, 0, (0.0, 1.0), (0, 1)));
            }
            if cb {
                cs.push(contact(2, 3, 1, (1.0, 0.0), (0, 0)));
            }
            // Velocities: A and B approach along their normals, the rest at rest in the
            // shear frame.
            let vx: Vec<f64> = (0..n).map(|a| y[a] - 0.5 * L).collect();
            let vy = vec![0.0; n];
            synthetic::step(&h, step, x, y, vx, vy, &cs)
        }))
        .collect();
    synthetic::write(
        &path,
        &h,
        steps,
        WriterOptions {
            flush_every_steps: 3,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    path
}

fn opts() -> AnalysisOptions {
    AnalysisOptions {
        selection: Selection::Steps(1, STEPS as u64 + 1),
        figures: false,
        vcorr: VcorrOptions {
            stride: 1,
            ..VcorrOptions::default()
        },
        networks: NetworkOptions { window: 0.0 },
        ..AnalysisOptions::default()
    }
}

/// Episode starts per step at ε = 10⁻³ from the schedule's comments.
const STARTS_1E3: [f64; STEPS] = [0., 1., 0., 1., 0., 1., 0., 1., 0., 0., 1., 0.];

#[test]
fn episode_counts_and_collisional_stress_follow_the_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let path = recording(dir.path());
    let run = analyze_run(&path, &opts()).unwrap();
    let starts = series(&run, "collisions");
    assert_eq!(starts[0], None, "no history at the first step");
    let want: Vec<Option<f64>> = std::iter::once(None)
        .chain(STARTS_1E3[1..].iter().map(|&v| Some(v)))
        .collect();
    assert_eq!(starts, want);
    let n = 6.0;
    let omega = series(&run, "omega");
    for k in 1..STEPS {
        assert_eq!(omega[k], Some(2.0 * STARTS_1E3[k] / (n * DT)), "step {k}");
    }
    // Totals at the three thresholds (hand-counted: A 5, 3, 2 and B 2, 2, 1 episodes).
    for (name, total) in [
        ("omega_eps_1e_4", 7.0),
        ("omega_eps_1e_3", 5.0),
        ("omega_eps_1e_2", 3.0),
    ] {
        let sum: f64 = series(&run, name).iter().flatten().sum();
        let want = 2.0 * total / (n * DT);
        assert!((sum - want).abs() < 1e-9 * want, "{name}: {sum} vs {want}");
    }
    // The per-step count sees every re-activation (A at 1, 3, 5, 7, 10; B at 3, 5).
    let steps_count: f64 = series(&run, "new_contacts").iter().flatten().sum();
    assert_eq!(steps_count, 7.0);
    // Episode Σ^bc: the binary impulse of the starting contacts only, exactly.
    let h = synthetic::header(vec![1.0; 6], L, L, E, 1.0, DT, 1, 0);
    let m = h.scene.as_ref().unwrap().mass[0];
    let mu = 0.5 * m;
    let p_bc = series(&run, "p_bc");
    let s_bc = series(&run, "s_bc");
    let p_bc_steps = series(&run, "p_bc_steps");
    for k in 1..STEPS {
        let (_, ca, _, cb) = SCHEDULE[k];
        // Starting pair at this step (ε = 1e-3): A at 1, 7, 10; B at 3, 5.
        let start_a = [1, 7, 10].contains(&k);
        let start_b = [3, 5].contains(&k);
        let fc = |pair| (1.0 + E) / (2.0 * DT) * mu * 2.0 * -u_pre(pair, k);
        let want = 0.5
            * (f64::from(u8::from(start_a)) * fc(0) + f64::from(u8::from(start_b)) * fc(1))
            / (L * L);
        // Exact up to the order of the floating-point operations.
        let got = p_bc[k].unwrap();
        assert!(
            (got - want).abs() <= 1e-14 * want,
            "p_bc at step {k}: {got} vs {want}"
        );
        assert_eq!(
            s_bc[k],
            Some(0.0),
            "s_bc at step {k} (normals along the axes)"
        );
        let literal =
            0.5 * (f64::from(u8::from(ca)) * fc(0) + f64::from(u8::from(cb)) * fc(1)) / (L * L);
        assert!(
            (p_bc_steps[k].unwrap() - literal).abs() <= 1e-15 * literal.abs(),
            "p_bc_steps at step {k}"
        );
    }
    // From step 0 on the history is known (no impulse before the initial state): B's contact
    // at the first scheduled step then starts an episode.
    let all = analyze_run(
        &path,
        &AnalysisOptions {
            selection: Selection::All,
            ..opts()
        },
    )
    .unwrap();
    let c = series(&all, "collisions");
    assert_eq!((c[0], c[1], c[2]), (Some(0.0), Some(1.0), Some(1.0)));
}

#[test]
fn pairs_in_an_episode_are_excluded_from_the_velocity_correlation_and_joined_in_networks() {
    let dir = tempfile::tempdir().unwrap();
    let path = recording(dir.path());
    let run = analyze_run(&path, &opts()).unwrap();
    // Pairs within 1.8 σ are A and B only; engaged = impulse now or episode open at the end.
    let engaged: [usize; STEPS] = [1, 2, 1, 2, 1, 2, 0, 1, 1, 0, 1, 0];
    let pairs = series(&run, "vcorr_pairs");
    let clusters = series(&run, "clusters");
    for k in 0..STEPS {
        assert_eq!(
            pairs[k],
            Some(2.0 - engaged[k] as f64),
            "vcorr pairs at step {k}"
        );
        assert_eq!(clusters[k], Some(engaged[k] as f64), "networks at step {k}");
    }
}
