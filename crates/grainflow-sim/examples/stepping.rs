//! Time-step convergence of the steady sheared state, old ("overlap") against new
//! ("predictive") contact activation (docs/bench/stepping.md):
//!
//! ```sh
//! cargo run --release -p grainflow-sim --example stepping -- [key=value ...] > runs.tsv
//! ```
//!
//! Keys (defaults in brackets): `n` [1000], `nu` [0.7,0.8,0.82], `e` [0,0.5,0.9],
//! `dt` [1e-3,3e-4,1e-4] (Δt·γ̇), `law` [overlap,predictive], `seeds` [4] (independent initial
//! configurations, seeds 1..=seeds), `warmup` [3] and `measure` [5] (strain), `jobs` [2]
//! (threads; every run is serial and deterministic, so the numbers do not depend on it),
//! `n_small` and `dt_small` (use N = n_small for Δt·γ̇ ≤ dt_small, to bound the cost).
//!
//! Each run shears a fresh packing for `warmup` strain, then averages over every step of
//! `measure` strain: T = δv² = ⟨|v − γ̇ (y − L_y/2) x̂|²⟩ (grain average, both components),
//! p^s = (Σ^s_xx + Σ^s_yy)/2 and s^s = −Σ^s_xy from the online diagnostics (static stress from
//! the impulses), plus steps/s and sweeps per step. One line per run on stdout (TSV, header
//! first); errors come from the scatter of independent seeds, computed with the Δt → 0 fit by
//! `docs/bench/stepping_table.py`.
use grainflow_sim::{FnSink, Scene, World, run_until};
use std::sync::Mutex;
use std::time::Instant;

struct Job {
    n: usize,
    nu: f64,
    e: f64,
    dt: f64,
    law: String,
    seed: u64,
}

fn list(v: &str) -> Vec<String> {
    v.split(',').map(|s| s.trim().to_string()).collect()
}

fn main() {
    let mut kv = std::collections::BTreeMap::<String, String>::new();
    for a in std::env::args().skip(1) {
        let (k, v) = a
            .split_once('=')
            .unwrap_or_else(|| panic!("argument {a:?} is not key=value"));
        kv.insert(k.to_string(), v.to_string());
    }
    let get = |k: &str, d: &str| kv.get(k).cloned().unwrap_or_else(|| d.to_string());
    let num = |k: &str, d: &str| -> f64 {
        get(k, d)
            .parse()
            .unwrap_or_else(|_| panic!("{k} must be a number"))
    };
    let n: usize = num("n", "1000") as usize;
    let n_small: usize = num("n_small", &n.to_string()) as usize;
    let dt_small = num("dt_small", "0");
    let seeds = num("seeds", "4") as u64;
    let seed0 = num("seed0", "1") as u64;
    let warmup = num("warmup", "3");
    let measure = num("measure", "5");
    let jobs_n = num("jobs", "2") as usize;
    let mut jobs = Vec::new();
    for nu in list(&get("nu", "0.7,0.8,0.82")) {
        for e in list(&get("e", "0,0.5,0.9")) {
            for dt in list(&get("dt", "1e-3,3e-4,1e-4")) {
                for law in list(&get("law", "overlap,predictive")) {
                    for seed in seed0..seed0 + seeds {
                        let dtv: f64 = dt.parse().unwrap();
                        jobs.push(Job {
                            n: if dtv <= dt_small { n_small } else { n },
                            nu: nu.parse().unwrap(),
                            e: e.parse().unwrap(),
                            dt: dtv,
                            law: law.clone(),
                            seed,
                        });
                    }
                }
            }
        }
    }
    // Longest first (small Δt), so the threads finish together.
    jobs.sort_by(|a, b| a.dt.total_cmp(&b.dt).then(b.nu.total_cmp(&a.nu)));
    println!(
        "n\tnu\te\tdt\tlaw\tseed\tT\tp_s\ts_s\tsteps_per_s\tsweeps_per_step\tcontacts_per_step\tunconverged\tmax_overlap"
    );
    let queue = Mutex::new(jobs.into_iter());
    let out = Mutex::new(());
    std::thread::scope(|sc| {
        for _ in 0..jobs_n.max(1) {
            sc.spawn(|| {
                loop {
                    let Some(j) = queue.lock().unwrap().next() else {
                        break;
                    };
                    let line = run(&j, warmup, measure);
                    let _g = out.lock().unwrap();
                    println!("{line}");
                }
            });
        }
    });
}

fn run(j: &Job, warmup: f64, measure: f64) -> String {
    let text = format!(
        "seed = {}\n[grains]\ncount = {}\n[flow]\npacking_fraction = {}\nrestitution = {}\n[time]\ndt = {}\nstrain = {}\n[solver]\nactivation = \"{}\"\n",
        j.seed,
        j.n,
        j.nu,
        j.e,
        j.dt,
        warmup + measure,
        j.law
    );
    let scene = Scene::from_toml(&text)
        .and_then(|s| s.resolve())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut w = World::new(&scene).unwrap();
    let warm_steps = (warmup / j.dt).round() as u64;
    run_until(&mut w, warm_steps, 0, &mut grainflow_sim::NullSink, None).unwrap();
    let (g, h) = (scene.shear_rate, 0.5 * scene.box_y);
    let (mut st, mut sp, mut ss, mut k) = (0.0, 0.0, 0.0, 0u64);
    let mut sink = FnSink(|v: &grainflow_sim::StepView<'_>| {
        let gr = &v.grains;
        let mut t = 0.0;
        for q in 0..gr.x.len() {
            let ux = gr.vx[q] - g * (gr.y[q] - h);
            t += ux * ux + gr.vy[q] * gr.vy[q];
        }
        st += t / gr.x.len() as f64;
        let d = &v.diagnostics;
        sp += 0.5 * (d.static_xx + d.static_yy);
        ss -= d.static_xy;
        k += 1;
    });
    let t0 = Instant::now();
    let s = run_until(&mut w, scene.total_steps, 0, &mut sink, None).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let kf = k as f64;
    format!(
        "{}\t{}\t{}\t{:e}\t{}\t{}\t{:.6e}\t{:.6e}\t{:.6e}\t{:.1}\t{:.2}\t{:.1}\t{}\t{:.3e}",
        j.n,
        j.nu,
        j.e,
        j.dt,
        j.law,
        j.seed,
        st / kf,
        sp / kf,
        ss / kf,
        s.steps as f64 / wall,
        s.total_sweeps as f64 / s.steps as f64,
        s.total_candidates as f64 / s.steps as f64,
        s.unconverged_steps,
        s.max_overlap
    )
}
