//! Consistency with the real simulator: recordings written by grainflow-sim are analysed and
//! must reproduce its online stresses exactly; at e close to 1 and low density collisions are
//! binary and p^s/p^bc = 1 within its error bar, and χ and p^kt agree with kinetic theory.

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
}
