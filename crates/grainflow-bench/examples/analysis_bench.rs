//! Analysis throughput (not a timed test). Run with
//! `cargo run --release -p grainflow-bench --example analysis_bench -- MODE ...`:
//!
//! - `synth PATH STEPS` writes a synthetic N = 1000 recording (2000 contacts per step);
//! - `sim PATH STEPS` simulates and records N = 1000, ν = 0.8, e = 0.5 with grainflow-sim and
//!   prints the simulator's steps/s;
//! - `analyze PATH` analyses a recording with the default options and prints steps/s, MB/s of
//!   recording and the peak resident memory (VmHWM) of the process, then where the wall time
//!   went (decode, each observable, statistics; see `grainflow_analysis::run::Timings`);
//!   `VCORR_STRIDE` and `FORCE_STRIDE` override the strides, `WINDOW` the chunks decoded at once, `SUMMARY=FILE` writes every
//!   estimate as `name value error` lines (to compare two builds), `TABLES=DIR` writes
//!   the run's tables (C(ℓ), cluster sizes, ...) as CSV;
//! - `report OUT REF RECS...` runs the full analysis (tables, figures, N_c normalised on
//!   `REF`) of the recordings into `OUT` and prints ⟨ℓ⟩, N_c and p^s/p^bc per run.

use std::path::PathBuf;
use std::time::Instant;

use grainflow_analysis::synthetic;
use grainflow_analysis::{AnalysisOptions, analyze_run};

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map_or("", String::as_str);
    let path = PathBuf::from(args.get(2).map_or("bench.mcap", String::as_str));
    let steps: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2000);
    match mode {
        "synth" => {
            let n = 1000;
            let side = (n as f64 * std::f64::consts::PI / 4.0 / 0.8).sqrt();
            let h = synthetic::header(vec![1.0; n], side, side, 0.5, 1.0, 1e-3, steps, 0);
            let t = Instant::now();
            synthetic::write(
                &path,
                &h,
                synthetic::random_gas_steps(&h, steps, 4.0, 1),
                grainflow_format::WriterOptions::default(),
            )
            .unwrap();
            println!(
                "wrote {} steps in {:.1} s",
                steps,
                t.elapsed().as_secs_f64()
            );
        }
        "sim" => {
            let toml = format!(
                "seed = 1\n[grains]\ncount = 1000\n[flow]\npacking_fraction = 0.8\nrestitution = 0.5\n\
                 [time]\ndt = 1e-3\nstrain = {}\nwarmup_strain = 0.0\n",
                steps as f64 * 1e-3
            );
            let scene = grainflow_sim::Scene::from_toml(&toml)
                .unwrap()
                .resolve()
                .unwrap();
            let t = Instant::now();
            grainflow_sim::record::record_to_file(&scene, &toml, &path, None).unwrap();
            let s = t.elapsed().as_secs_f64();
            println!(
                "simulated and recorded {steps} steps of N = 1000 in {s:.2} s: {:.1} steps/s",
                steps as f64 / s
            );
        }
        "analyze" => {
            let bytes = std::fs::metadata(&path).unwrap().len() as f64;
            let t = Instant::now();
            let env = |k: &str, d: u64| {
                std::env::var(k)
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(d)
            };
            let opts = AnalysisOptions {
                figures: false,
                vcorr: grainflow_analysis::observables::vcorr::VcorrOptions {
                    stride: env("VCORR_STRIDE", 5),
                    ..Default::default()
                },
                forces: grainflow_analysis::observables::forces::ForceOptions {
                    stride: env("FORCE_STRIDE", 10),
                    ..Default::default()
                },
                window: env("WINDOW", 0) as usize,
                ..AnalysisOptions::default()
            };
            let run = analyze_run(&path, &opts).unwrap();
            let s = t.elapsed().as_secs_f64();
            println!(
                "analysed {} steps ({:.1} MB) in {s:.2} s: {:.1} steps/s, {:.1} MB/s; peak RSS {:.0} MB; threads {}",
                run.steps_analysed,
                bytes / 1e6,
                run.steps_analysed as f64 / s,
                bytes / 1e6 / s,
                peak_rss_mb(),
                rayon::current_num_threads()
            );
            let t = &run.timings;
            let per_step = |x: f64| x / run.steps_analysed as f64 * 1e6;
            println!(
                "  decode+check {:.3} s ({:.1} µs/step, concurrent with the observables; first chunk {:.3} s)",
                t.decode,
                per_step(t.decode),
                t.wait
            );
            for (name, secs) in &t.observables {
                println!("  {name:<12} {secs:.3} s ({:.1} µs/step)", per_step(*secs));
            }
            println!(
                "  pipeline     {:.3} s wall; statistics {:.3} s",
                t.pipeline, t.statistics
            );
            if let Ok(dir) = std::env::var("TABLES") {
                std::fs::create_dir_all(&dir).unwrap();
                for (name, table) in &run.tables {
                    let f = std::fs::File::create(format!("{dir}/{name}.csv")).unwrap();
                    use grainflow_analysis::polars::prelude::SerWriter as _;
                    grainflow_analysis::polars::prelude::CsvWriter::new(f)
                        .finish(&mut table.clone())
                        .unwrap();
                }
            }
            if let Ok(file) = std::env::var("SUMMARY") {
                let mut text = String::new();
                for e in &run.estimates {
                    text.push_str(&format!("{} {:?} {:?}\n", e.name, e.value, e.error));
                }
                std::fs::write(file, text).unwrap();
            }
        }
        "report" => {
            // bench report OUT REF.mcap REC.mcap...: the full analysis with figures and N_c.
            let out = PathBuf::from(args.get(2).map_or("report", String::as_str));
            let reference = PathBuf::from(args.get(3).map_or("", String::as_str));
            let runs: Vec<PathBuf> = args.iter().skip(4).map(PathBuf::from).collect();
            let opts = AnalysisOptions {
                nc_reference: Some(grainflow_analysis::NcReference::Recording(reference)),
                ..AnalysisOptions::default()
            };
            let t = Instant::now();
            let report = grainflow_analysis::analyze(&runs, &opts).unwrap();
            report.write(&out).unwrap();
            println!("{} runs in {:.1} s", runs.len(), t.elapsed().as_secs_f64());
            for r in &report.runs {
                let v = |k: &str| r.estimate(k).and_then(|e| e.value.zip(e.error));
                println!(
                    "{:<16} ν {:.2} e {:.2}: ⟨ℓ⟩ {:?} N_c {:?} p_s/p_bc {:?} warnings: {}",
                    r.name,
                    r.scene.packing_fraction,
                    r.scene.restitution,
                    v("mean_l"),
                    v("n_c"),
                    v("p_s_over_p_bc"),
                    r.warnings.join(" | ")
                );
            }
        }
        _ => eprintln!(
            "usage: bench synth|sim PATH STEPS | bench analyze PATH | bench report OUT REF REC..."
        ),
    }
}
