//! `simulate --threads N`: the same recording, byte for byte, on 1 and 2 solver threads, for a
//! system large enough (≥ 4096 contacts) that the engine divides its sweeps; more threads than
//! cores are refused by nothing but warned about.

mod common;

use std::path::Path;
use std::process::Output;

use common::grainflow;

/// `grainflow simulate SCENE --out OUT --quiet --threads THREADS`.
fn simulate(scene: &Path, out: &Path, threads: &str) -> Output {
    grainflow(&[
        "simulate",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--threads",
        threads,
    ])
}

#[test]
fn one_and_two_threads_write_the_same_recording() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("dense.toml");
    // N = 3600, ν = 0.8, e = 0: ≈ 4400 contacts per step after a few steps.
    std::fs::write(
        &scene,
        "seed = 5\n[grains]\ncount = 3600\n[flow]\npacking_fraction = 0.8\nrestitution = 0.0\n\
         [time]\ndt = 1e-3\nstrain = 0.03\nwarmup_strain = 0.01\n",
    )
    .unwrap();
    let mut files = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}.mcap"));
        let o = simulate(&scene, &out, threads);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        files.push(std::fs::read(&out).unwrap());
    }
    assert!(
        files[0] == files[1],
        "1 and 2 threads wrote different recordings"
    );
    // The run used the parallel solve: some step had at least 4096 contacts in its system.
    let rec = grainflow_format::Recording::open(&dir.path().join("t2.mcap")).unwrap();
    let most = rec
        .steps(grainflow_format::StepRange::all())
        .map(|s| s.unwrap().solver.unwrap_or_default().candidates)
        .max()
        .unwrap();
    assert!(
        most as usize >= grainflow_sim::parallel::PARALLEL_MIN_ROWS,
        "largest system {most} contacts"
    );
}

#[test]
fn more_threads_than_cores_warn_and_still_run() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("small.toml");
    std::fs::write(&scene, common::small_scene(0.01, "")).unwrap();
    let out = dir.path().join("r.mcap");
    let o = simulate(&scene, &out, "64");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    if cores < 64 {
        assert!(err.contains("warning: --threads 64"), "stderr: {err}");
    }
}
