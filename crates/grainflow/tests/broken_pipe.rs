//! A closed stdout or stderr (`grainflow run | head -1`) never panics and never loses work:
//! the command finishes, writes its files and exits 0. The pipes are closed before the child
//! starts, so every write it makes fails with EPIPE, deterministically.

mod common;

use common::small_scene;

use std::process::{Command, Output};

/// Runs grainflow with stdout (and stderr if `both`) connected to a pipe whose reader is
/// already gone.
fn with_closed_pipes(args: &[&str], both: bool) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grainflow"));
    cmd.args(args).stdout(writer.try_clone().unwrap());
    if both {
        cmd.stderr(writer);
    } else {
        drop(writer);
    }
    let out = cmd.output().expect("running grainflow");
    if !both {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{err}");
    }
    out
}

#[test]
fn the_main_job_finishes_its_files_when_nobody_reads_its_output() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, small_scene(0.05, "")).unwrap();
    let out = dir.path().join("out");
    for both in [false, true] {
        let _ = std::fs::remove_dir_all(&out);
        let r = with_closed_pipes(
            &[
                "run",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ],
            both,
        );
        assert_eq!(r.status.code(), Some(0), "{r:?}");
        assert!(out.join("s.mcap").is_file());
        assert!(out.join("analysis/summary.csv").is_file());
        assert!(out.join("analysis/s/timeseries.parquet").is_file());
    }
}

#[test]
fn inspect_and_simulate_exit_0_on_a_closed_stdout() {
    let sample = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../recordings/sample-nu080-e050.mcap"
    );
    let r = with_closed_pipes(&["inspect", sample], false);
    assert_eq!(r.status.code(), Some(0), "{r:?}");
    let r = with_closed_pipes(&["inspect", sample, "--json"], false);
    assert_eq!(r.status.code(), Some(0), "{r:?}");
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, small_scene(0.05, "")).unwrap();
    let rec = dir.path().join("r.mcap");
    let r = with_closed_pipes(
        &[
            "simulate",
            scene.to_str().unwrap(),
            "--out",
            rec.to_str().unwrap(),
        ],
        true,
    );
    assert_eq!(r.status.code(), Some(0), "{r:?}");
    let check = Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(["inspect", rec.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&check.stdout).contains("closed cleanly"),
        "{check:?}"
    );
}
